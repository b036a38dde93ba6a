"""``stlplan falsify SPEC --plan PLAN.json``: search for the disturbance (initial state,
parameters) under which the tracked plan violates the mission (issue 19).

Exit 1: falsified (the best input found, executed again by ``track``, violates the
original formula; ``-o found.json`` replays it with ``stlplan track PLAN --spec SPEC
--disturbance-file found.json``); 3: not falsified within the budget, which is NOT a
proof of safety (``stlplan verify`` proves tubes safe); 2: bad input; 130: interrupted
(Ctrl-C), the best input so far kept in ``-o``. Never says "safe".
Cheap to import: numpy, the optimisers and the simulation load inside ``run``.
"""

from __future__ import annotations

import argparse
import sys

from stlplan import cli_types as T

OPTIMIZERS = ("cmaes", "random", "lhs", "annealing", "nelder-mead")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "falsify", help="search for a disturbance under which a tracked plan violates SPEC",
        description="Robustness-guided falsification of the closed loop `stlplan track` "
        "runs: search piecewise constant/linear disturbances inside --disturbance (and "
        "optionally initial states, plant parameters, gains) for the execution of "
        "PLAN.json with the lowest robustness of SPEC's original formula. Exit 1 "
        "falsified, 3 not falsified within the budget (not a proof of safety: that is "
        "what `stlplan verify` is for), 2 bad input, 130 interrupted.")
    p.add_argument("spec", metavar="SPEC", type=T.input_path)
    p.add_argument("--plan", metavar="PLAN.json", type=T.input_path, required=True,
                   help="the plan to track (from `stlplan plan -o`)")
    p.add_argument("--optimizer", choices=OPTIMIZERS, default="cmaes",
                   help="cmaes (default), random, lhs, annealing, nelder-mead")
    p.add_argument("--budget", type=T.COUNT, default=100, metavar="N",
                   help="at most N simulations (default 100)")
    p.add_argument("--time-limit", type=T.SECONDS, default=None, metavar="S",
                   help="at most S seconds (checked between batches)")
    p.add_argument("--batch", type=T.COUNT, default=8, metavar="N",
                   help="candidates per batch, one vectorised simulation (default 8; the "
                   "sequential annealing and nelder-mead use 1)")
    p.add_argument("--pieces", type=T.COUNT, default=4, metavar="K",
                   help="pieces of the disturbance signal over the plan (default 4)")
    p.add_argument("--signal", choices=["constant", "linear"], default="constant",
                   help="piecewise constant (default) or linear disturbance")
    p.add_argument("--disturbance", type=T.BOUND, required=True, metavar="D",
                   help="bound on ||w|| (m/s; m/s^2 for the double integrator)")
    p.add_argument("--initial-box", metavar="HW|NAME=HW,...",
                   help="also search initial-state offsets: half-widths by state name, or "
                   "one number for x and y (metres)")
    p.add_argument("--param", metavar="NAME=LO:HI,...",
                   help="also search plant parameters, e.g. R=0.018:0.022 (omni)")
    p.add_argument("--gain-range", metavar="NAME=LO:HI,...",
                   help="also search controller gains, e.g. k1=1:3")
    p.add_argument("--objective", default="robustness", metavar="EXPR",
                   help="robustness (default) or robustness+W*initial+W*energy: extra "
                   "terms favour violations near the nominal initial state / with small "
                   "disturbances")
    p.add_argument("--seed", type=T.SEED, default=0, help="optimiser seed (and the "
                   "tracking's noise seed)")
    p.add_argument("--workers", type=T.COUNT, default=None, metavar="N",
                   help="evaluate each batch over N worker processes (campaign engine)")
    p.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="an existing Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--plant", choices=["unicycle", "omni", "double_integrator"], default=None)
    p.add_argument("--controller", choices=["lyapunov", "fl", "omni", "pd"], default=None)
    p.add_argument("--gains", metavar="K=V,...", help="controller gains (fixed)")
    p.add_argument("--trigger", default="state:0.05", type=T.trigger)
    p.add_argument("--rate", type=T.RATE, default=100.0, help="simulation rate, Hz")
    p.add_argument("--noise", type=T.BOUND, default=0.0, help="measurement noise bound")
    p.add_argument("-o", "--output", metavar="found.json", type=T.output_path,
                   help="write the most violating input found (replayable by track)")
    p.add_argument("--plot", metavar="curve.png", type=T.output_path,
                   help="robustness against the number of simulations")
    from stlplan.mission.overrides import add_set_argument
    add_set_argument(p)
    p.set_defaults(run=run)


def options(args):
    """The TrackOptions of the loop (as ``stlplan track`` would take them)."""
    from stlplan.control.command import TrackOptions, _gains
    return TrackOptions(plant=args.plant, controller=args.controller, gains=_gains(args.gains),
                        trigger=args.trigger, rate=args.rate, noise=args.noise, seed=args.seed)


def run(args) -> int:
    from stlplan.campaign.falsify import Objective, TrackLoop, falsify, robustness_figure
    from stlplan.campaign.search_space import parse_half_widths, parse_ranges
    from stlplan.io import write_atomic
    from stlplan.mission.fingerprint import check_plan_matches
    from stlplan.mission.loader import load_mission
    from stlplan.results import Plan
    from stlplan.status import EXIT_INTERRUPTED, EXIT_NO, EXIT_UNKNOWN

    objective = Objective.parse(args.objective)
    initial = parse_half_widths(args.initial_box)
    params = parse_ranges(args.param, "--param")
    gains = parse_ranges(args.gain_range, "--gain-range")
    from stlplan.mission.overrides import overrides
    mission = load_mission(args.spec, overrides(args))
    plan = Plan.read(args.plan)
    check_plan_matches(mission, plan, args.plan, args.spec)
    loop = TrackLoop(plan, mission, options(args))
    space = loop.space(args.disturbance, args.pieces, args.signal, initial, params, gains)
    print(f"search     {space.describe()}; {args.optimizer}, budget {args.budget} "
          "simulations" + (f", {args.time_limit:g} s" if args.time_limit else ""))
    result = falsify(loop, space, args.optimizer, args.budget, args.time_limit, args.seed,
                     args.batch, objective, args.workers, args.scheduler)
    o = loop.options
    print(f"loop       plant {loop.plant.name}, controller {loop.law.name}, trigger "
          f"{o.trigger}, {o.rate:g} Hz" + (f", noise {o.noise:g}" if o.noise else ""))
    print(f"runs       {result.simulations} simulations in {result.trace.seconds:.3g} s "
          f"(stopped: {result.trace.reason})")
    if result.robustness is not None:
        print(f"robustness {result.robustness:.6g}: the lowest found, of the executed "
              "trajectory against the original formula (monitor, executed again by track)")
    if objective.weights:
        print(f"objective  {objective} = {result.trace.best_value:.6g}")
    interrupted = result.interrupted
    print(f"verdict    {result.verdict()}")
    inputs = (args.spec, args.plan)
    if args.output:
        write_atomic(args.output, result.to_json(), inputs)
        if result.falsified:
            print(f"replay     stlplan track {args.plan} --spec {args.spec} "
                  f"--disturbance-file {args.output}" + _loop_flags(args))
    if args.plot:
        write_atomic(args.plot, robustness_figure(result), inputs)
    if interrupted:
        print("stlplan falsify: interrupted (Ctrl-C); the best input so far is kept"
              + (f" in {args.output}" if args.output else ""), file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_NO if result.falsified else EXIT_UNKNOWN


def _loop_flags(args) -> str:
    """The tracking options given, as flags for the replay line."""
    out = ""
    for flag, value, default in (("--plant", args.plant, None),
                                 ("--controller", args.controller, None),
                                 ("--gains", args.gains, None),
                                 ("--trigger", args.trigger, "state:0.05"),
                                 ("--rate", args.rate, 100.0), ("--noise", args.noise, 0.0),
                                 ("--seed", args.seed, 0)):
        if value != default:
            out += f" {flag} {value:g}" if isinstance(value, float) else f" {flag} {value}"
    return out
