"""Falsification benchmark (issue 19): stlplan's optimisers beside psy-taliro's on the
same closed loop, ARCH-COMP style -- falsification rate over ``--trials`` trials and the
median number of simulations to falsify.

The instances (``--instance``): the seed unicycle mission (specs/falsify_unicycle.stl)
planned WITH a margin (``--epsilon``, default 0.1), tracked by the default
event-triggered loop at ``--rate`` Hz (default 20, to keep a trial short), under a
piecewise-constant disturbance of ``--pieces`` pieces per component inside the ball
||w|| <= ``--disturbance``:

- ``unicycle``: on the unicycle plant, 4 pieces, ||w|| <= 0.07 m/s (8 dimensions);
- ``double-integrator``: on the double-integrator plant (its PD law), 6 pieces,
  ||w|| <= 0.35 m/s^2 (12 dimensions). There uniform sampling violates in about 1 % of
  the cube and no corner of 256 sampled violates (on the unicycle 9 % of the corners
  do), so the corner design does not carry the search.

Every tool searches the same unit cube, decoded by ``stlplan.campaign.search_space``
and simulated by the same ``TrackLoop``:

- stlplan: ``falsify(loop, space, optimiser, budget)`` (batches of 8, one vectorised
  simulation per batch; annealing and nelder-mead one point at a time);
- psy-taliro (``staliro``, the bench extra): its ``Blackbox`` model (the cube's
  coordinates as static inputs, the closed loop simulated for each sample, the executed
  trajectory returned as its Trace) and a specification that runs stlplan's monitor on
  that trajectory; optimisers ``UniformRandom`` and ``DualAnnealing``, each stopping at
  the first negative cost (``min_cost=0``).

A falsification is a simulation whose monitored robustness is negative; each found one
is confirmed by executing it again through ``stlplan track``'s own path.

    python benchmarks/bench_falsify.py                      # 10 trials, budget 150
    python benchmarks/bench_falsify.py --trials 3 --budget 60 --tools cmaes,psy-taliro-da
    python benchmarks/bench_falsify.py --instance double-integrator --trials 10
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stlplan.campaign.falsify import TrackLoop, falsify  # noqa: E402
from stlplan.control.command import TrackOptions  # noqa: E402

OURS = ("cmaes", "random", "lhs", "annealing", "nelder-mead")
#: instance -> (plant, pieces, disturbance bound)
INSTANCES = {"unicycle": ("unicycle", 4, 0.07), "double-integrator": ("double_integrator", 6, 0.35)}
PSY = ("psy-taliro-random", "psy-taliro-da")


def make_loop(args) -> TrackLoop:
    from stlplan.backends import plan as make_plan
    from stlplan.mission.loader import load_mission
    mission = load_mission(ROOT / "specs" / "falsify_unicycle.stl")
    plan = make_plan(mission, epsilon=args.epsilon)
    if not plan.trajectories:
        sys.exit(f"no plan: {plan.status}")
    return TrackLoop(plan, mission, TrackOptions(plant=INSTANCES[args.instance][0],
                                                 rate=args.rate))


def run_ours(loop: TrackLoop, space, name: str, budget: int, seed: int) -> tuple[int | None, int]:
    """(simulations to the first violation or None, simulations run)."""
    res = falsify(loop, space, name, budget, seed=seed, batch=8)
    if res.simulations_to_falsify is not None:
        assert res.falsified, "a violation found in the batch is not confirmed by track"
    return res.simulations_to_falsify, res.simulations


def run_psy(loop: TrackLoop, space, name: str, budget: int, seed: int) -> tuple[int | None, int]:
    """psy-taliro on the same cube and closed loop (one trial)."""
    import staliro
    from staliro import models, optimizers

    from stlplan.logic.robustness import robustness
    from stlplan.results import Trajectory, trajectories_trace

    names = loop.plant.state_names

    @staliro.blackbox(step_size=1.0)
    def blackbox(inputs):
        z = np.array([inputs.static[f"z{i}"] for i in range(space.size)])
        runs = loop.simulate(space.decode(z[None]))
        states = runs.X[:, 0, 0]
        return models.Trace(times=runs.times.tolist(), states=states.tolist())

    @staliro.specification
    def spec(trace):
        times = np.array(list(trace.times))
        X = np.array(list(trace.states))
        tr = Trajectory(loop.agents[0], times, names, X, loop.plant.input_names,
                        np.zeros((len(times) - 1, loop.plant.m)))
        return robustness(loop.mission.formula, trajectories_trace((tr,)), loop.mission.regions)

    opt = (optimizers.UniformRandom(min_cost=0.0) if name == "psy-taliro-random"
           else optimizers.DualAnnealing(min_cost=0.0))
    options = staliro.TestOptions(static_inputs={f"z{i}": (0.0, 1.0) for i in range(space.size)},
                                  iterations=budget, runs=1, seed=seed + 1)
    run = staliro.staliro(blackbox, spec, opt, options)[0]
    costs = [float(e.cost) for e in run.evaluations]
    first = next((i + 1 for i, c in enumerate(costs) if c < 0), None)
    if first is not None:        # confirm through track's own path
        ev = run.evaluations[first - 1]
        z = np.array([ev.inputs.static[f"z{i}"] for i in range(space.size)])
        assert loop.execute(space.decode(z[None]), 0).robustness < 0
    return first, len(costs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--budget", type=int, default=150)
    ap.add_argument("--instance", choices=list(INSTANCES), default="unicycle")
    ap.add_argument("--disturbance", type=float, default=None,
                    help="default: the instance's (0.07 unicycle, 0.35 double integrator)")
    ap.add_argument("--pieces", type=int, default=None, help="default: the instance's")
    ap.add_argument("--epsilon", type=float, default=0.1)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--tools", default=",".join(OURS + PSY))
    args = ap.parse_args()
    _, pieces, bound = INSTANCES[args.instance]
    args.pieces = args.pieces or pieces
    args.disturbance = bound if args.disturbance is None else args.disturbance
    tools = args.tools.split(",")
    bad = [t for t in tools if t not in OURS + PSY]
    if bad or args.trials < 1 or args.budget < 1:
        ap.error(f"unknown tools {bad}; known: {', '.join(OURS + PSY)}" if bad
                 else "--trials and --budget must be >= 1")
    loop = make_loop(args)
    space = loop.space(args.disturbance, args.pieces)
    print(f"instance: falsify_unicycle planned with epsilon {args.epsilon}, "
          f"{loop.plant.name} at "
          f"{args.rate:g} Hz, {space.describe()}; {args.trials} trials, budget {args.budget}")
    print(f"{'tool':<20} {'rate':>7} {'median sims':>12} {'mean sims':>10} {'s/trial':>8}")
    rows = {}
    for tool in tools:
        found, spent = [], 0.0
        for trial in range(args.trials):
            t0 = time.perf_counter()
            if tool in OURS:
                first, _ = run_ours(loop, space, tool, args.budget, trial)
            else:
                first, _ = run_psy(loop, space, tool, args.budget, trial)
            spent += time.perf_counter() - t0
            found.append(first)
        hits = [f for f in found if f is not None]
        median = float(np.median(hits)) if hits else math.inf
        mean = float(np.mean(hits)) if hits else math.inf
        rows[tool] = (len(hits) / args.trials, median)
        print(f"{tool:<20} {len(hits):>3}/{args.trials:<3} {median:>12.1f} {mean:>10.1f} "
              f"{spent / args.trials:>8.1f}", flush=True)
    if "cmaes" in rows and any(p in rows for p in PSY):
        # the target against EACH psy-taliro optimiser (the best by rate and the best by
        # median may differ): a rate at least its rate, a median at most half its median
        rate, median = rows["cmaes"]
        met = []
        for p in (p for p in PSY if p in rows):
            ok = rate >= rows[p][0] and median <= rows[p][1] / 2
            met.append(ok)
            print(f"target vs {p}: cmaes rate {rate:.0%} >= {rows[p][0]:.0%} and median "
                  f"{median:.1f} <= {rows[p][1] / 2:.1f}: {'met' if ok else 'NOT met'}")
        print(f"target (against every psy-taliro optimiser): {'met' if all(met) else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
