"""``stlplan track SPEC --plan PLAN.json`` and ``stlplan run SPEC``: refine a plan on a plant.

Cheap to import: numpy, shapely and the solvers are imported inside the commands.
Exit codes: 0 the executed trajectory satisfies the original formula (and stays in
its tube when one is given), 1 it does not, 2 bad input, 3 the plan could not be
made (solver gave up) or the execution could not be monitored, 130 interrupted
(Ctrl-C; during ``run``'s planning the plan is kept and nothing is tracked; during the
simulation the execution so far is reported and written by ``-o``/``--plot`` with
status "interrupted", not judged: no verdict, the online monitor's bounds instead).
"""

from __future__ import annotations

import argparse
import sys

from stlplan import cli_types as T
from stlplan.cli_args import (add_bounds, add_mission_and_plan, add_plan_options, add_seed,
                              add_trigger, mission_and_plan, plan_options)


def __getattr__(name: str):
    """Import ``TrackOptions`` lazily, when asked for.

    ``TrackOptions`` lives with ``track`` (numpy): imported when asked for, so that
    ``stlplan --help`` stays cheap.
    """
    if name == "TrackOptions":
        from stlplan.control.track import TrackOptions
        return TrackOptions
    raise AttributeError(name)


def execute(mission, plan, options):
    """Run the tracking step of ``run``/``track``: (mission, plan, TrackOptions) -> Execution.

    Parameters
    ----------
    mission : Mission or None
        The mission whose original formula the execution is monitored against; None
        (``track`` without SPEC) monitors nothing.
    plan : Plan
        The plan to track (its trajectories are the reference).
    options : TrackOptions
        Plant, controller, trigger, rate (Hz), bounds and seed of the closed loop.

    Returns
    -------
    Execution
        The simulated execution: trajectories, updates, deviation (m), the monitor's
        robustness and verdict (``stlplan.control.track.track``).
    """
    from stlplan.control.track import track
    return track(plan, options, mission=mission)


def _gains(text: str | None) -> dict:
    import math

    from stlplan.errors import StlplanError
    out = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        key, eq, value = part.partition("=")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            raise StlplanError(f"bad gain {part.strip()!r}: expected NAME=NUMBER") from None
        if not eq or not math.isfinite(out[key.strip()]):
            raise StlplanError(f"bad gain {part.strip()!r}: expected NAME=NUMBER")
    return out


def add_loop_args(p: argparse.ArgumentParser,
                  seeded: str = "disturbance and measurement noise") -> None:
    """Add the closed loop's flags (plant, law, trigger, rate, noise, seed) to a command.

    The closed loop's flags (plant, law, trigger, rate, noise, seed): track, run and
    falsify take them alike (a falsification replays through track); ``seeded`` says
    what ``--seed`` seeds.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser; the flags are added to it.
    seeded : str
        What ``--seed`` seeds, in words, for its help text.
    """
    p.add_argument("--plant", choices=["unicycle", "omni", "double_integrator"], default=None,
                   help="plant to track on (default: from the plan's model)")
    p.add_argument("--controller", choices=["lyapunov", "fl", "omni", "pd"], default=None,
                   help="tracking law (default: lyapunov for the unicycle, omni, pd)")
    p.add_argument("--gains", metavar="K=V,...", help="controller gains, e.g. k1=2,k2=4,k3=4")
    add_trigger(p)
    p.add_argument("--rate", type=T.RATE, default=100.0, help="simulation rate, Hz (default 100)")
    add_bounds(p, "--noise", "measurement noise bound per state (m, rad), seeded")
    add_seed(p, seeded)


def _tracking_args(p: argparse.ArgumentParser) -> None:
    add_loop_args(p)
    add_bounds(p, "--disturbance", "bound on the additive disturbance on the plant's "
               "disturbed states (m/s; m/s^2 for the double integrator; a number bounds "
               "||w||), seeded")
    p.add_argument("--tube", type=T.LENGTH, default=None, metavar="R",
                   help="tube radius (m) the deviation must stay in (run: default --epsilon)")
    p.add_argument("--alarm", type=T.THRESHOLD, default=None, metavar="THRESH",
                   help="record an alarm when the online bound falls below THRESH")
    p.add_argument("--alarm-bound", choices=["upper", "lower"], default="upper",
                   help="which online bound the alarm watches (default upper: the best "
                        "robustness still possible)")
    p.add_argument("--heading", type=T.ANGLE, default=None, metavar="RAD",
                   help="constant heading reference (rad) instead of the plan's/path's")
    p.add_argument("--replan", action="store_true", help="plan again from the current state "
                   "when the alarm goes off")
    p.add_argument("-o", "--output", metavar="EXEC.json", type=T.output_path,
                   help="write the execution as JSON")
    p.add_argument("--plot", metavar="EXEC.png", type=T.output_path,
                   help="draw trajectory, tube, updates, bounds")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``track`` and ``run`` commands to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The CLI's subparsers (``stlplan.cli``); ``track`` and ``run`` are added.
    """
    from stlplan.mission.overrides import add_set_argument
    p = sub.add_parser("track", help="track a plan on a nonlinear plant, event-triggered",
                       description="Simulate a plant tracking the plan with an event-"
                       "triggered controller; monitor the execution against the mission's "
                       "ORIGINAL formula (`stlplan track SPEC --plan PLAN.json`; without "
                       "SPEC nothing is monitored). Exit 0 satisfied (and within --tube), "
                       "1 not, 2 bad input, 3 not monitored (no SPEC), 130 interrupted.")
    add_mission_and_plan(p, mission="optional", plan="required",
                         plan_help="the plan to track (from `stlplan plan -o`)")
    add_set_argument(p)
    p.add_argument("--disturbance-file", metavar="found.json", type=T.input_path,
                   help="replay the input `stlplan falsify -o` found (its disturbance "
                   "signal, initial offset, parameters) instead of seeded disturbances")
    _tracking_args(p)
    p.set_defaults(run=cmd_track)

    p = sub.add_parser("run", help="plan a mission, then track the plan on a plant",
                       description="Plan SPEC (as `stlplan plan`, with every plan option), "
                       "then track the plan (as `stlplan track`); a mission with a `network` "
                       "block is coordinated instead (as `stlplan coordinate`). Exit 0 the "
                       "execution satisfies the original formula (coordinated, for a team), "
                       "1 it does not or no plan exists, 2 bad input, 3 the solver gave up "
                       "without a plan (a team: or the execution could not be monitored), "
                       "130 interrupted.")
    p.add_argument("spec", metavar="SPEC", type=T.input_path)
    add_set_argument(p)
    add_plan_options(p)
    p.add_argument("--plan-output", metavar="PLAN.json", type=T.output_path,
                   help="also write the plan")
    _tracking_args(p)
    p.set_defaults(run=cmd_run)


def _options(args, tube):
    """Build the TrackOptions of parsed arguments (``tube``: the radius to judge by)."""
    from stlplan.control.track import TrackOptions
    return TrackOptions(plant=args.plant, controller=args.controller, gains=_gains(args.gains),
                        trigger=args.trigger, rate=args.rate, disturbance=args.disturbance,
                        noise=args.noise, seed=args.seed, tube=tube, alarm=args.alarm,
                        alarm_bound=args.alarm_bound, replan=args.replan, heading=args.heading,
                        epsilon=getattr(args, "epsilon", None))


def _report(mission, plan, ex, args, inputs) -> int:
    from stlplan.io import write_atomic
    out = [f"mission    {ex.mission}",
           f"plant      {ex.plant}, controller {ex.controller}, trigger {ex.trigger}, "
           f"{ex.rate:g} Hz" + (f", disturbance {ex.disturbance:g}" if ex.disturbance else "")
           + (f", noise {ex.noise:g}" if ex.noise else "") + f", seed {ex.seed}",
           f"updates    {ex.n_updates} of {ex.samples} samples"
           + (f"; smallest inter-event time {ex.min_inter_event:.3g} s"
              if ex.min_inter_event is not None else ""),
           f"deviation  {ex.max_deviation:.4g} m from the plan"
           + (f" (tube {ex.tube:g}: {_tube_word(ex)})" if ex.tube is not None else "")]
    if ex.interrupted:
        out.append(f"verdict    not judged: interrupted (Ctrl-C) at t = "
                   f"{ex.trajectories[0].times[-1]:g}")
        if len(ex.monitor_times):
            out.append(f"online     bounds [{ex.lower[-1]:.4g}, {ex.upper[-1]:.4g}] after the "
                       f"sample at t = {ex.monitor_times[-1]:g} (plan rate)")
    elif ex.robustness is not None:
        out.append(f"robustness {ex.robustness:.6g} of the executed trajectory against the "
                   "original formula (monitor, simulation rate)")
        if ex.online_robustness is not None:
            out.append(f"online     final {ex.online_robustness:.6g} at the plan's rate")
        out.append(f"verdict    {'satisfied' if ex.satisfied else 'VIOLATED'}")
    for t, lo, hi in ex.alarms:
        out.append(f"alarm      t={t:g}: bounds [{lo:.4g}, {hi:.4g}]")
    out += [f"note       {n}" for n in ex.notes]
    print("\n".join(out))
    if args.output:
        write_atomic(args.output, ex.to_json(), inputs)
    if args.plot:
        if mission is None:
            from stlplan.errors import StlplanError
            raise StlplanError("--plot needs the mission (--spec) to draw the regions")
        from stlplan.control.figure import execution_figure
        write_atomic(args.plot, execution_figure(mission, plan, ex), inputs)
    if ex.interrupted:
        from stlplan.status import EXIT_INTERRUPTED
        print(f"stlplan {args.command}: interrupted (Ctrl-C) at t = "
              f"{ex.trajectories[0].times[-1]:g}; the execution so far is kept"
              + (f" in {args.output}" if args.output else ""), file=sys.stderr)
        return EXIT_INTERRUPTED
    if ex.robustness is None:
        return 3
    return 0 if ex.satisfied and ex.within_tube is not False else 1


def _tube_word(ex) -> str:
    """Describe inside / OUTSIDE the tube, or "inside so far" for an interrupted execution."""
    if ex.within_tube is None:
        return "inside so far"
    return "inside" if ex.within_tube else "OUTSIDE"


def cmd_track(args) -> int:
    """Run ``stlplan track``; return its exit code (``status.exit_code``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``track`` arguments.

    Returns
    -------
    int
        The exit code: 0 satisfied (and within ``--tube``), 1 violated or outside the tube,
        3 not monitored (no SPEC), 130 interrupted.

    Raises
    ------
    StlplanError
        ``--plot`` without SPEC, a plan that does not match SPEC, a bad ``--gains`` or
        ``--disturbance-file``.
    """
    from stlplan.errors import StlplanError
    from stlplan.results import Plan
    mission_and_plan(args)
    if args.plot and not args.spec:
        raise StlplanError("--plot needs the mission (SPEC) to draw the regions")
    options = _options(args, args.tube)
    plan = Plan.read(args.plan)
    mission = None
    inputs = [args.plan]
    if args.spec:
        from stlplan.mission.fingerprint import check_plan_matches
        from stlplan.mission.loader import load_mission
        from stlplan.mission.overrides import overrides
        mission = load_mission(args.spec, overrides(args))
        inputs.append(args.spec)
        check_plan_matches(mission, plan, args.plan, args.spec)
    if args.disturbance_file:
        from stlplan.campaign.falsify import replay_options
        options = replay_options(args.disturbance_file, options, plan, mission)
        inputs.append(args.disturbance_file)
    ex = execute(mission, plan, options)
    return _report(mission, plan, ex, args, tuple(inputs))


def cmd_run(args) -> int:
    """Run ``stlplan run`` (plan, then track); return its exit code (``status.exit_code``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``run`` arguments (every ``plan`` option and the tracking flags).

    Returns
    -------
    int
        The exit code: 0 satisfied (coordinated, for a team), 1 violated or no plan
        exists, 3 the solver gave up or nothing could be monitored, 130 interrupted.

    Raises
    ------
    StlplanError
        A bad SPEC, ``--set`` or ``--gains``, or a per-name bound naming no agent.
    """
    from stlplan.io import write_atomic
    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides
    tube = args.tube if args.tube is not None else args.epsilon
    options = _options(args, tube)          # every option checked before planning
    mission = load_mission(args.spec, overrides(args))
    if mission.network is not None:
        _refuse_tracking_options(args)
    from stlplan.control.track import check_bound_names
    check_bound_names(options, mission)     # per-name bounds: before planning
    p = _plan_for_run(mission, args)
    if mission.network is None:
        rho = "none" if p.robustness is None else f"{p.robustness:.6g}"
        print(f"plan       {p.backend}: {p.status}, robustness {rho} (original formula)")
    if args.plan_output and p.trajectories:
        write_atomic(args.plan_output, p.to_json(), (args.spec,))
    if p.status == "interrupted":    # Ctrl-C while planning: the plan is kept, not tracked
        from stlplan.status import EXIT_INTERRUPTED
        print("stlplan run: interrupted (Ctrl-C) while planning; nothing tracked"
              + ("" if p.trajectories else " (no plan found yet)"), file=sys.stderr)
        return EXIT_INTERRUPTED
    if not p.trajectories:
        print(f"stlplan run: no plan to track ({p.status})", file=sys.stderr)
        from stlplan.status import Status, exit_code
        return exit_code(Status.of(p.status))
    if mission.network is not None:        # a team over a network: coordinate (issue 6)
        from stlplan.control.coordination_command import report
        return report(mission, p, (args.spec,), seed=args.seed, disturbance=args.disturbance,
                      output=args.output, plot=args.plot)
    ex = execute(mission, p, options)
    return _report(mission, p, ex, args, (args.spec,))


#: ``run``'s tracking options and their defaults: a mission with a network is
#: coordinated (as ``coordinate``), which takes none of them
_TRACK_ONLY = {"plant": None, "controller": None, "gains": None, "trigger": "state:0.05",
               "rate": 100.0, "noise": 0.0, "tube": None, "alarm": None,
               "alarm_bound": "upper", "heading": None, "replan": False}


def _refuse_tracking_options(args) -> None:
    """Refuse ``run``'s tracking options on a mission that is coordinated instead.

    Coordination (``coordinate``) takes ``--disturbance``, ``--seed``, ``-o`` and
    ``--plot`` only; a tracking option given would otherwise be ignored silently, and a
    ``--tube`` seem checked when it is not.
    """
    from stlplan.errors import StlplanError
    given = [k for k, default in _TRACK_ONLY.items()
             if getattr(args, k, default) != default]
    if given:
        flags = ", ".join("--" + k.replace("_", "-") for k in given)
        raise StlplanError(f"{args.spec}: the mission has a `network` block, so `run` "
                           f"coordinates it (as `stlplan coordinate`) instead of tracking: "
                           f"{flags} {'is' if len(given) == 1 else 'are'} not used there",
                           hint="drop them, or track one vehicle's plan with `stlplan track`")


def _plan_for_run(mission, args):
    """Plan for ``run`` with every plan option given (as ``stlplan plan``).

    ``run``'s plan, with every plan option given (as ``stlplan plan``); a mission with
    a network is planned with the margin coordination needs (``plan_with_margin``).
    """
    from dataclasses import fields

    from stlplan.backends import plan_with
    from stlplan.cli import ProgressLine
    progress = None if args.quiet or args.verbose else ProgressLine()
    options = plan_options(args, progress)
    try:
        if mission.network is None:
            return plan_with(mission, args.backend, options)
        from stlplan.control.coordination_command import plan_with_margin
        given = {f.name: getattr(options, f.name) for f in fields(options)
                 if f.name != "epsilon"}
        return plan_with_margin(mission, args.backend, args.epsilon, args.disturbance, **given)
    finally:
        if progress:
            progress.close()
