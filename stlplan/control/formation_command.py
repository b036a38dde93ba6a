"""``stlplan formation SPEC``: run a mission's ``formation`` block, then check it.

``stlplan formation SPEC``: run a mission's ``formation`` block (virtual structure with
consensus-based frame estimation over the mission's ``network``), then check the
mission's requirements on the executed run with the monitor.

Exit 0: every requirement holds on the executed trace (robustness > 0 by
``stlplan.logic.robustness``) and the graph guarantees the formation
(``consensus_theory.guarantee``); 1: a requirement fails on the run, or the graph
cannot guarantee the formation; 2: bad input; 3: the run could not be monitored (too
short for the formula); 130: interrupted (Ctrl-C), the run so far kept and written.
Cheap to import: numpy and the simulation load inside ``run``.
"""

from __future__ import annotations

import argparse

from stlplan import cli_types as T

#: exit code of each verdict (stlplan.status)
VERDICT_EXIT = {"satisfied": 0, "violated": 1, "not guaranteed": 1, "unknown": 3,
                "interrupted": 130}
#: metres: the settling time printed is when the team's error stays below this
SETTLE_TOL = 0.01


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``formation`` command to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The CLI's subparsers (``stlplan.cli``); ``formation`` is added.
    """
    p = sub.add_parser(
        "formation", help="run a formation (virtual structure, consensus estimation)",
        description="Simulate the mission's `formation` block over its `network`: each "
        "vehicle estimates the formation frame by consensus (leaders know its motion) and "
        "tracks its place in it. The verdict is the monitor's on the executed run plus "
        "the graph's guarantee. Exit 0 satisfied, 1 violated or not guaranteed, 2 bad "
        "input, 3 could not be monitored, 130 interrupted.")
    p.add_argument("spec", type=T.input_path, help="mission file (*.stl) with a `formation` "
                   "and a `network` block")
    p.add_argument("-o", "--output", metavar="OUT.json", type=T.output_path,
                   help="write the run, errors and theory as JSON")
    p.add_argument("--plot", metavar="OUT.png", type=T.output_path,
                   help="paths, formation shapes, errors against time, links over time")
    from stlplan.cli_args import add_bounds, add_seed, add_trigger
    add_bounds(p, "--disturbance", "bound of the additive disturbance, redrawn every second "
               "(names: the disturbed states; m/s on x, y of single integrators and "
               "unicycles, m/s^2 on vx, vy of double integrators, N m on wx, wy, wz of "
               "rigid bodies), seeded; a number bounds ||w|| (default 0)")
    add_seed(p, "disturbance, and of drop-outs when the network gives no seed")
    p.add_argument("--duration", type=T.SECONDS, default=None, metavar="T",
                   help="seconds to simulate (default: the mission horizon)")
    p.add_argument("--rate", type=T.RATE, default=100.0,
                   help="control and estimation rate (default 100 Hz)")
    p.add_argument("--frame-plan", type=T.input_path, default=None, metavar="PLAN.json",
                   help="the plan (stlplan.plan/2, either planner) whose agent a "
                        "`frame plan(agent = NAME)` follows")
    add_trigger(p, ("state", "continuous"), None)   # state:E: estimate/error moved by E
    from stlplan.mission.overrides import add_set_argument
    add_set_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    """Run ``stlplan formation``; return the exit code of the verdict.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``formation`` arguments.

    Returns
    -------
    int
        The exit code (``VERDICT_EXIT``): 0 satisfied, 1 violated or not guaranteed,
        3 not monitored, 130 interrupted.

    Raises
    ------
    StlplanError
        A bad SPEC or ``--set``, a mission without a ``formation`` block, ``--frame-plan``
        for a frame that follows no plan, or bad simulation options
        (``simulate_formation``).
    """
    from stlplan.control.formation import simulate_formation
    from stlplan.errors import StlplanError
    from stlplan.io import write_atomic
    from stlplan.mission.loader import load_mission
    from stlplan.status import EXIT_INTERRUPTED

    from stlplan.mission.overrides import overrides
    mission = load_mission(args.spec, overrides(args))
    if mission.formation is None:
        raise StlplanError(f"{args.spec}: the mission has no `formation` block",
                           hint="formation square(side = 0.6) { leader r1 "
                                "frame line(speed = 0.1) }")
    frame = mission.formation.frame
    plan = None
    if args.frame_plan is not None:
        if frame is None or frame.kind != "plan":
            raise StlplanError(f"--frame-plan {args.frame_plan}: the formation's frame is not "
                               "`frame plan(agent = NAME)`", hint="frame plan(agent = frame)")
        from stlplan.results import Plan
        plan = Plan.read(args.frame_plan)
    inputs = (args.spec,) + (() if plan is None else (args.frame_plan,))
    print(f"mission    {mission.name}  ({args.spec})")
    try:
        r = simulate_formation(mission, duration=args.duration, rate=args.rate,
                               disturbance=args.disturbance, seed=args.seed,
                               trigger=args.trigger, frame_plan=plan)
    except KeyboardInterrupt:
        print("verdict    interrupted (Ctrl-C) before the first update; nothing to keep")
        return EXIT_INTERRUPTED
    print_result(mission, r)
    if args.output:
        every = max(1, round(mission.dt / float(r.times[1] - r.times[0])))
        write_atomic(args.output, r.to_json(every), inputs)
    if args.plot:
        from stlplan.control.formation_plot import formation_figure
        write_atomic(args.plot, formation_figure(r, mission), inputs)
    return VERDICT_EXIT[r.verdict]


def print_result(mission, r) -> None:
    """Print the result's lines, ending with the verdict and why.

    Parameters
    ----------
    mission : Mission
        The mission (its ``formation`` block).
    r : FormationResult
        The monitored run.
    """
    f = mission.formation
    th = r.theory
    h = float(r.times[1] - r.times[0])
    print(f"formation  {f.shape} of {len(r.agents)} {r.model} agents; "
          + (f"leaders {', '.join(f.leaders)}, frame {f.frame.kind}" if f.leaders
             else "leaderless (consensus on a common attitude)" if f.shape == "attitude"
             else "leaderless (consensus on a common frame)")
          + f"; control at {1 / h:.4g} Hz for {r.times[-1]:g} s")
    eig = ", ".join(f"{m.real if abs(m.real) > 1e-9 else 0.0:.3g}"
                    + (f"{m.imag:+.3g}i" if abs(m.imag) > 1e-9 else "") for m in th.eigenvalues)
    switches = len(r.topology.switches())
    which = f"of the mean graph over the first {th.window_s:g} s" if switches else "at t=0"
    print(f"network    {'directed' if r.topology.directed else 'undirected'}, "
          f"{switches} switches; Laplacian eigenvalues {which}: {eig}")
    est = "n/a" if f.leaders == () else f"{th.estimation_rate:.4g}"
    print(f"theory     predicted decay rate {th.predicted_rate:.4g}/s (estimation "
          f"{est}, tracking {th.tracking_rate:.4g}, relative "
          f"{th.relative_rate:.4g}); second-order critical gamma {th.critical_gamma:.3g}")
    if th.delay:
        bound = "none known for this case" if th.delay_bound is None else (
            f"pi / (2 k lambda_max) = {th.delay_bound:.4g} s (Olfati-Saber and Murray 2004): "
            + (("below, converges" if th.guaranteed else "below")
               if th.delay < th.delay_bound else "NOT below, diverges"))
        print(f"delay      {th.delay:g} s on every message; bound {bound}")
    print(f"guarantee  {'yes' if th.guaranteed else 'NO'}: {th.reason}")
    settle = r.settling_time(SETTLE_TOL)
    measured = "none (nothing to fit)" if r.measured_rate is None \
        else f"{r.measured_rate:.4g}/s"
    unit = "rad" if r.model == "rigid_body" else "m"    # attitude: the largest angle
    print(f"error      formation max {r.team_error.max():.3g} {unit}, final "
          f"{r.team_error[-1]:.3g} {unit}, below {SETTLE_TOL:g} {unit} from "
          + ("never" if settle is None else f"t = {settle:.3g} s")
          + f"; measured decay rate {measured}")
    if r.clearance is not None:
        print(f"clearance  the desired frame path keeps {r.clearance:.3g} m from the obstacles;"
              f" the formation's radius plus allowance is {r.radius:.3g} m"
              + ("" if r.clearance >= r.radius else " (TOO CLOSE: see the note)"))
    if r.frame is not None:
        print(f"estimate   frame estimation error final {r.estimation_error[-1].max():.3g} m, "
              f"heading {r.heading_error[-1].max():.3g} rad")
    print(f"messages   {r.messages} (periodic broadcast would send {r.messages_periodic})")
    from stlplan.control.report_lines import failures, monitor_lines, verdict_line
    on = "the executed run"
    print("\n".join(monitor_lines(r.requirements, r.notes, on, r.robustness, f"{h:g} s",
                                   r.horizon)))
    why = {
        "satisfied": "",
        "violated": failures(r.failed, on),
        "not guaranteed": ": the network cannot guarantee the formation",
        "unknown": ": the mission formula could not be evaluated on the run",
        "interrupted": " (Ctrl-C): the run so far is kept",
    }
    print(verdict_line(r.verdict, why, ("satisfied", "interrupted", "unknown")))
