"""``stlplan coordinate SPEC``: plan a cooperative mission, then coordinate the team's
progress along the planned paths over the mission's network (virtual time).

Exit 0: the network guarantees coordination, every agent arrived and the separation
requirements hold on the executed trajectories (re-checked by the monitor); 1: the
plan is infeasible, the network cannot guarantee coordination, an agent never
arrived, or separation is violated; 2: bad input; 3: the planner gave up.
Cheap to import: numpy, shapely and the solvers load inside ``run``.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "coordinate", help="plan, then coordinate the vehicles' arrivals over the network",
        description="Plan a mission with a `network` block, then re-time each vehicle's "
        "progress along its path with the distributed virtual-time law so that they "
        "arrive together (or at the set intervals). Exit 0 coordinated and separated, "
        "1 not guaranteed / separation violated / infeasible, 2 bad input, 3 planner "
        "gave up.")
    p.add_argument("spec", help="mission file (*.stl) with a `network` block")
    p.add_argument("--plan", metavar="PLAN.json", help="coordinate this plan (from "
                   "`stlplan plan -o`) instead of planning")
    p.add_argument("--backend", choices=["milp", "automata"], default=None)
    p.add_argument("--epsilon", type=float, default=None, metavar="EPS",
                   help="plan for the EPS-robust formula, so that tracking errors below EPS "
                        "metres keep the original formula's spatial margins")
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbance and "
                   "of drop-outs when the network gives no seed (default 0)")
    p.add_argument("--disturbance", type=float, default=0.0, metavar="D",
                   help="bound of the additive disturbance (m/s^2 on double integrators)")
    p.add_argument("--trigger", type=float, default=None, metavar="E",
                   help="broadcast gamma only when it leaves the neighbours' prediction "
                        "by more than E (default: every step)")
    p.add_argument("--delay", action="append", default=[], metavar="AGENT=T",
                   help="start AGENT's virtual time T time units late (repeatable)")
    p.add_argument("-o", "--output", metavar="OUT.json", help="write the result as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="coordination errors and topology")
    p.set_defaults(run=run)


def run(args) -> int:
    import numpy as np

    from stlplan.backends import plan as make_plan
    from stlplan.errors import StlplanError
    from stlplan.mission.loader import load_mission
    from stlplan.results import Plan

    mission = load_mission(args.spec)
    if mission.network is None:
        raise StlplanError(f"{args.spec}: the mission has no `network` block",
                           hint="network undirected { edges a - b, b - c }")
    if args.disturbance < 0 or not np.isfinite(args.disturbance):
        raise StlplanError("--disturbance takes a bound >= 0")
    if args.trigger is not None and not args.trigger > 0:
        raise StlplanError("--trigger takes a threshold > 0")
    names = [a.name for a in mission.agents]
    gamma0 = np.zeros(len(names))
    for item in args.delay:
        agent, _, value = item.partition("=")
        if agent not in names:
            raise StlplanError(f"--delay {item}: no agent {agent!r} (agents: {', '.join(names)})")
        try:
            gamma0[names.index(agent)] = -float(value)
        except ValueError:
            raise StlplanError(f"--delay {item}: expected AGENT=T with T a number") from None
    if args.plan:
        p = Plan.read(args.plan)
    else:
        p = make_plan(mission, args.backend, epsilon=args.epsilon)
    print(f"mission    {mission.name}  ({args.spec})")
    print(f"plan       {p.backend}: {p.status}, robustness {p.robustness}")
    if not p.trajectories:
        print("verdict    no plan to coordinate")
        return 3 if "time" in p.status else 1
    inputs = (args.spec,) + ((args.plan,) if args.plan else ())
    return report(mission, p, inputs, seed=args.seed, disturbance=args.disturbance,
                  trigger=args.trigger, gamma0=gamma0, output=args.output, plot=args.plot)


def report(mission, p, inputs: tuple[str, ...], *, seed: int = 0, disturbance: float = 0.0,
           trigger: float | None = None, gamma0=None, output: str | None = None,
           plot: str | None = None) -> int:
    """Coordinate plan ``p`` of ``mission``, print the result, write ``output`` (JSON) and
    ``plot`` (PNG); the exit code (also used by ``stlplan run`` on a mission with a
    network)."""
    from stlplan.control.coordination import coordinate
    from stlplan.io import write_atomic

    r = coordinate(mission, p, seed=seed, disturbance=disturbance, trigger=trigger,
                   gamma0=gamma0)
    net = r.network
    print(f"network    {'directed' if r.topology.directed else 'undirected'}, "
          f"{len(net.switch_times)} topology switches, mu = {net.mu:.4g} over T = "
          f"{net.window:g}, rate estimate {net.rate:.4g}")
    print(f"guarantee  {'yes' if r.guaranteed else 'NO'}: {r.reason}")
    print("arrival    planned " + ", ".join(f"{a} {t:g}" for a, t in
                                            zip(r.agents, r.planned_arrival, strict=True)))
    print("           target  " + ", ".join(f"{a} {t:g}" for a, t in
                                            zip(r.agents, r.target_arrival, strict=True)))
    print("           actual  " + ", ".join(f"{a} {'never' if t is None else f'{t:.3g}'}"
                                            for a, t in zip(r.agents, r.arrival_times,
                                                            strict=True)))
    print(f"spread     {r.arrival_spread:.3g} time units (arrival minus scheduled offset)")
    print(f"error      coordination max {r.error.max():.3g}, final {r.error[-1]:.3g}; "
          f"path-following max {r.path_error.max():.3g} m")
    print(f"messages   {r.messages} (periodic broadcast would send {r.messages_periodic})")
    for name, rho in r.separation:
        print(f"separation {name}: robustness {rho:.4g} by the monitor on the execution "
              f"({'holds' if rho > 0 else 'VIOLATED'})")
    if r.robustness is not None:
        print(f"formula    robustness {r.robustness:.4g} of the original formula on the "
              "execution (timed requirements are re-timed by coordination)")
    for note in r.notes:
        print(f"note       {note}")
    if output:
        write_atomic(output, r.to_json(), inputs)
    if plot:
        from stlplan.control.coordination_plot import coordination_figure
        write_atomic(plot, coordination_figure(r), inputs)
    ok = (r.guaranteed and r.separation_holds
          and all(t is not None for t in r.arrival_times))
    print(f"verdict    {'coordinated' if ok else 'NOT coordinated'}")
    return 0 if ok else 1
