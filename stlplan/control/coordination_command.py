"""``stlplan coordinate SPEC``: plan a cooperative mission, then coordinate the team.

``stlplan coordinate SPEC``: plan a cooperative mission, then coordinate the team's
progress along the planned paths over the mission's network (virtual time).

Exit 0: the mission's formula holds on the executed trajectories (robustness > 0 by
the monitor, over the mission horizon), the network guarantees coordination and every
agent arrived; 1: the plan is infeasible, the formula is violated on the execution
(the failing requirements are named), the network cannot guarantee coordination, or
an agent never arrived; 2: bad input; 3: the planner gave up, or the execution could
not be monitored; 130: interrupted (Ctrl-C), with the result so far kept.

Unless ``--epsilon`` or ``--plan`` is given, the plan is made for the epsilon-robust
formula with the margin the coordination needs (``coordination_margin``), where the
mission allows it, and the margin used is printed.
Cheap to import: numpy, shapely and the solvers load inside ``run``.
"""

from __future__ import annotations

import argparse

from stlplan import cli_types as T


#: ``--disturbance`` of coordinate: the bounds ``coordination.coordinate`` takes
DISTURBANCE_HELP = ("bound of the additive disturbance, redrawn every time unit (m/s^2 on "
                    "double integrators: names vx, vy; m/s on single integrators: x, y), "
                    "seeded; a number bounds ||w||")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``coordinate`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The CLI's subparsers (``stlplan.cli``); ``coordinate`` is added.
    """
    p = sub.add_parser(
        "coordinate", help="plan, then coordinate the vehicles' arrivals over the network",
        description="Plan a mission with a `network` block, then re-time each vehicle's "
        "progress along its path with the distributed virtual-time law so that they "
        "arrive together (or at the set intervals). Exit 0 coordinated and every "
        "requirement satisfied, 1 a requirement violated / not coordinated / infeasible, "
        "2 bad input, 3 planner gave up or the execution could not be monitored, "
        "130 interrupted.")
    p.add_argument("spec", type=T.input_path, help="mission file (*.stl) with a `network` block")
    from stlplan.mission.overrides import add_set_argument
    add_set_argument(p)
    p.add_argument("--plan", metavar="PLAN.json", type=T.input_path,
                   help="coordinate this plan (from "
                   "`stlplan plan -o`) instead of planning")
    from stlplan.cli_args import add_plan_options
    add_plan_options(p, only=("backend", "epsilon"))
    from stlplan.cli_args import Renamed, add_bounds, add_seed, add_trigger
    add_seed(p, "disturbance, and of drop-outs when the network gives no seed")
    add_bounds(p, "--disturbance", DISTURBANCE_HELP)
    add_trigger(p, ("state", "continuous"), None)   # state:E: gamma left the prediction by E
    # a start delay; --delay is the network's communication delay (follow, `delay`)
    p.add_argument("--start-delay", dest="delay", action="append", default=[],
                   metavar="AGENT=T", help="start AGENT's virtual time T time units late "
                   "(repeatable)")
    p.add_argument("--delay", dest="delay", action=Renamed, new="--start-delay", append=True)
    p.add_argument("-o", "--output", metavar="OUT.json", type=T.output_path,
                   help="write the result as JSON")
    p.add_argument("--plot", metavar="OUT.png", type=T.output_path,
                   help="coordination errors and topology")
    p.set_defaults(run=run)


def run(args) -> int:
    """Run ``stlplan coordinate``; return the exit code of the verdict.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``coordinate`` arguments.

    Returns
    -------
    int
        The exit code (``report``).

    Raises
    ------
    StlplanError
        A bad SPEC or ``--set``, a mission without a ``network`` block, a ``--trigger``
        that is not > 0, a bad ``--start-delay`` or ``--plan``.
    """
    import numpy as np

    from stlplan.errors import StlplanError
    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides
    from stlplan.results import Plan

    mission = load_mission(args.spec, overrides(args))
    if mission.network is None:
        raise StlplanError(f"{args.spec}: the mission has no `network` block",
                           hint="network undirected { edges a - b, b - c }")
    if args.trigger is not None and not args.trigger > 0:
        raise StlplanError("--trigger takes a threshold > 0")
    names = [a.name for a in mission.agents]
    starts = T.agent_times(args.delay, names, "--start-delay")
    gamma0 = np.array([-starts[a] if a in starts else 0.0 for a in names])
    if args.plan:                          # read (and validated) before any output
        from stlplan.mission.fingerprint import check_plan_matches
        p = Plan.read(args.plan)
        check_plan_matches(mission, p, args.plan, args.spec)
    print(f"mission    {mission.name}  ({args.spec})")
    if args.plan:
        print(f"margin     that of the given plan {args.plan}")
    else:
        p = plan_with_margin(mission, args.backend, args.epsilon, args.disturbance)
    inputs = (args.spec,) + ((args.plan,) if args.plan else ())
    return report(mission, p, inputs, seed=args.seed, disturbance=args.disturbance,
                  trigger=args.trigger, gamma0=gamma0, output=args.output, plot=args.plot)


def plan_with_margin(mission, backend: str | None, epsilon: float | None,
                     disturbance: float | tuple | dict, **kw):
    """Plan ``mission`` for coordination and print the margin used.

    For the
    ``epsilon``-robust formula, by default (None) with ``coordination_margin`` metres,
    falling back to the formula as written when the mission does not allow that margin
    (the robust formula is infeasible). ``disturbance``: a number or per name, as
    ``coordinate`` takes it (names checked here, before planning; the margin is that
    of the largest bound, whose ball holds the ellipsoid). ``kw`` goes to
    ``stlplan.backends.plan`` (also used by ``stlplan run`` on a mission with a network).

    Parameters
    ----------
    mission : Mission
        A mission with a ``network`` block.
    backend : str or None
        The planner backend (None: the default).
    epsilon : float or None
        The margin, m (0: the formula as written); None: ``coordination_margin``.
    disturbance : float or tuple or dict
        The disturbance bound (m/s^2 on double integrators, m/s on single integrators).
    **kw
        Further plan options for ``stlplan.backends.plan``.

    Returns
    -------
    Plan
        The plan.

    Raises
    ------
    StlplanError
        An unknown disturbance name, or a team coordination cannot simulate.
    """
    from stlplan.backends import plan as make_plan
    from stlplan.control.coordination import (DEFAULT_MARGIN, coordination_margin,
                                              disturbance_bounds)
    from stlplan.status import Status

    disturbance = disturbance_bounds(mission, disturbance)[0]

    if epsilon is not None:
        p = make_plan(mission, backend, epsilon=epsilon or None, **kw)
        print(f"margin     {epsilon:g} m (--epsilon)")
        return p
    margin = coordination_margin(mission, disturbance)
    p = make_plan(mission, backend, epsilon=margin, **kw)
    why = (f"default {DEFAULT_MARGIN:g} m + disturbance bound {margin - DEFAULT_MARGIN:.3g} m"
           if disturbance else f"default {DEFAULT_MARGIN:g} m")
    if Status.of(p.status) is Status.INFEASIBLE:
        print(f"margin     0 m: the mission does not allow the margin of {margin:.3g} m "
              f"({why}); planned for the formula as written")
        return make_plan(mission, backend, **kw)
    print(f"margin     {margin:.3g} m ({why}): planned for the {margin:.3g}-robust formula")
    return p


def report(mission, p, inputs: tuple[str, ...], *, seed: int = 0,
           disturbance: float | tuple | dict = 0.0,
           trigger: float | None = None, gamma0=None, output: str | None = None,
           plot: str | None = None) -> int:
    """Coordinate plan ``p`` of ``mission``, print and write the result.

    Coordinate plan ``p`` of ``mission``, print the result, write ``output`` (JSON) and
    ``plot`` (PNG); the exit code of the verdict (``CoordinationResult.verdict``; also
    used by ``stlplan run`` on a mission with a network). A plan the user interrupted
    is still coordinated (its best trajectories), and the result is marked interrupted.

    Parameters
    ----------
    mission : Mission
        A mission with a ``network`` block.
    p : Plan
        Its plan (possibly interrupted, possibly without trajectories).
    inputs : tuple of str
        The input files, never overwritten by ``output`` or ``plot``.
    seed : int
        Seeds the disturbance (and drop-outs when the network gives no seed).
    disturbance : float or tuple or dict
        The disturbance bound (m/s^2 on double integrators, m/s on single integrators).
    trigger : float or None
        Event-triggered broadcast threshold, virtual time units; None: periodic.
    gamma0 : numpy.ndarray or None
        Initial virtual times, time units (None: 0).
    output : str or None
        Path of the JSON result to write.
    plot : str or None
        Path of the PNG figure to write.

    Returns
    -------
    int
        The exit code: 0 coordinated, 1 violated or not coordinated (or no plan: the
        plan's own status code), 3 not monitored, 130 interrupted.
    """
    from dataclasses import replace

    from stlplan.control.coordination import coordinate
    from stlplan.io import write_atomic
    from stlplan.logic.horizon_cut import horizon_warnings
    from stlplan.status import EXIT_INTERRUPTED, Status, exit_code

    status = Status.of(p.status)
    print(f"plan       {p.backend}: {p.status}, robustness {p.robustness}")
    if not p.trajectories:
        print("verdict    no plan to coordinate")
        return exit_code(status, None)
    for warning in horizon_warnings(mission, p):
        print(f"warning    {warning}")
    try:
        r = coordinate(mission, p, seed=seed, disturbance=disturbance, trigger=trigger,
                       gamma0=gamma0)
    except KeyboardInterrupt:         # before a single sample was simulated
        print("verdict    interrupted (Ctrl-C) before the first sample; nothing to keep")
        return EXIT_INTERRUPTED
    if status is Status.INTERRUPTED:
        r = replace(r, interrupted=True, notes=r.notes + (
            "the planner was interrupted (Ctrl-C): its best plan was coordinated",))
    _print(r)
    if output:
        write_atomic(output, r.to_json(), inputs)
    if plot:
        from stlplan.control.coordination_plot import coordination_figure
        write_atomic(plot, coordination_figure(r), inputs)
    return VERDICT_EXIT[r.verdict]


#: exit code of each verdict (stlplan.status)
VERDICT_EXIT = {"coordinated": 0, "violated": 1, "not coordinated": 1, "unknown": 3,
                "interrupted": 130}


def _print(r) -> None:
    """Print the result's lines, ending with the verdict and why."""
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
    h = float(r.times[1] - r.times[0])
    from stlplan.control.report_lines import failures, monitor_lines, verdict_line
    on = "the executed trajectories"
    print("\n".join(monitor_lines(r.requirements, r.notes, on, r.robustness, f"{h:g}",
                                   r.horizon)))
    why = {
        "coordinated": "",
        "violated": failures(r.failed, on),
        "not coordinated": (": the network cannot guarantee coordination" if not r.guaranteed
                            else ": " + ", ".join(a for a, t in zip(r.agents, r.arrival_times,
                                                                   strict=True) if t is None)
                            + " never arrived"),
        "unknown": ": the mission formula could not be evaluated on the execution",
        "interrupted": " (Ctrl-C): the result so far is kept",
    }
    print(verdict_line(r.verdict, why, ("coordinated", "interrupted", "unknown")))
