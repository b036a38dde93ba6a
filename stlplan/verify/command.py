"""``stlplan verify SPEC.stl --plan PLAN.json``: whether a plan is safe under uncertainty.

The plan is followed by a tracking controller under uncertainty. Exit 0 safe, 1 unsafe,
2 bad input.

Cheap to import: numpy, shapely and scipy are imported inside ``run``.
"""

from __future__ import annotations

import argparse

from stlplan import cli_types as T

DESCRIPTION = (
    "Reachable tubes around a plan followed by a tracking controller (LQR on the "
    "discretised model, Q = I, R = I, unless --gain) under initial-state error, input "
    "disturbance and sensor noise (boxes of half-widths: a number for every entry, or "
    "NAME=VALUE,... with state/input names, optionally AGENT.NAME). The actuator "
    "saturates at the agent's input bounds (modelled where the inputs reach them). Each "
    "step's occupancy (tube plus vehicle size, between samples too unless --samples-only) "
    "is checked against every obstacle and every other agent; clearances are signed "
    "(minus the penetration depth on overlap). The plan must be of the mission (name, "
    "fingerprint, agents, time step, horizon). "
    "Exit 0 safe, 1 unsafe, 2 bad input.")


#: the most pieces per step of the inter-sample enclosure (each costs a matrix
#: exponential and a set per agent and step)
MAX_SUBSTEPS = 10000


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``verify`` and ``control-sets`` commands to the CLI's subparsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The CLI's subparsers, from ``ArgumentParser.add_subparsers``.
    """
    from stlplan.mission.overrides import add_set_argument
    p = sub.add_parser("verify", help="reachable tubes around a plan: safe under uncertainty?",
                       description=DESCRIPTION)
    from stlplan.cli_args import add_bounds, add_mission_and_plan
    add_mission_and_plan(p, plan_help="the plan to verify (written by `stlplan plan -o`); "
                         "SPEC is the mission it is for (obstacles, agents' models, sizes)")
    add_set_argument(p)
    add_bounds(p, "--x0-box", "initial-state error half-widths (state units)")
    add_bounds(p, "--disturbance", "input disturbance half-widths (input units, held over "
               "each step)")
    add_bounds(p, "--noise", "sensor noise half-widths (state units)")
    p.add_argument("--gain", metavar="GAIN.json", type=T.input_path,
                   help="tracking gains K (u = u_ref - K (x - x_ref)): one matrix for every "
                        "agent, or {\"agent\": matrix, ...}")
    p.add_argument("--scheme", choices=["iterative", "recursive"], default="iterative",
                   help="tube scheme: iterative (A_i, S_i, V_i; Girard, Le Guernic, Maler "
                        "2006) or recursive (Omega_i+1 = Phi Omega_i + W)")
    p.add_argument("--order", type=T.ORDER, default=20.0,
                   help="zonotope order kept (generators per state dimension; default 20)")
    p.add_argument("--samples-only", action="store_true",
                   help="check the sample times only, not the motion between samples")
    p.add_argument("--substeps", type=T.COUNT, default=4,
                   help="pieces per step of the inter-sample enclosure (default 4)")
    p.add_argument("--separation", type=T.LENGTH, default=0.0, metavar="D",
                   help="metres demanded between agents beyond their sizes (default 0: "
                        "no collision)")
    p.add_argument("--steps", action="store_true", help="print every step's clearance")
    p.add_argument("-o", "--output", metavar="REPORT.json", type=T.output_path,
                   help="write the verdict, clearances and tube widths as JSON")
    p.add_argument("--plot", metavar="OUT.png", type=T.output_path,
                   help="draw the tubes and sampled trajectories")
    p.add_argument("--samples", type=T.SAMPLES, default=30,
                   help="simulated disturbed runs drawn with --plot (default 30)")
    p.set_defaults(run=run)

    p = sub.add_parser("control-sets", help="ellipsoidal collision-avoidance control sets "
                       "for two vehicles (cvxpy), re-checked by the tube checker",
                       description="Largest ellipsoidal control sets E(q, Q^T Q) inside each "
                       "vehicle's input bounds such that the two reachable sets are separated "
                       "along l* by the distance of the mission's requirement "
                       "G[a,b] dist(p, q) >= d at those times. The result is verified by "
                       "stlplan's own support functions and collision checker. Exit 0 "
                       "verified, 1 infeasible or not verified, 2 bad input.")
    p.add_argument("spec", metavar="SPEC.stl", type=T.input_path,
                   help="a mission with two agents and a "
                   "separation requirement (e.g. specs/verify/two_quadrotors.stl)")
    p.add_argument("--relax", action="store_true",
                   help="the seeds' relaxation: ||Q||_2 times the sum of norms (conservative)")
    p.add_argument("--solver", type=str.lower, choices=["clarabel", "scs"], default="clarabel",
                   help="conic solver (cvxpy), lower case like every --solver "
                        "(default clarabel)")
    p.add_argument("--direction", metavar="LX,LY", help="separation direction l* "
                   "(default: between the vehicles, or across their relative motion)")
    p.add_argument("--distance", type=T.LENGTH, default=None, metavar="D",
                   help="override the requirement's distance d of G[a,b] dist(p, q) >= d "
                        "(metres between the vehicles' positions)")
    from stlplan.cli_args import Renamed
    p.add_argument("--separation", dest="distance", action=Renamed, new="--distance",
                   type=T.real("a length >= 0 in metres", 0))
    p.add_argument("--plot", metavar="OUT.png", type=T.output_path,
                   help="draw the reachable positions under the sets, with sampled runs")
    p.set_defaults(run=run_control_sets)


def run_control_sets(args) -> int:
    """Run ``stlplan control-sets``: exit code 0 verified, 1 not (bad input raises StlplanError).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``control-sets`` options (spec, relax, solver, direction, distance,
        plot, and the ``--set`` overrides).

    Returns
    -------
    int
        0 when the checker verifies the synthesised sets, 1 when the synthesis is
        infeasible or the sets are not verified.

    Raises
    ------
    StlplanError
        On a mission that does not have exactly two agents or no separation
        requirement, a bad ``--direction``, or another bad input.
    """
    import numpy as np

    from stlplan.errors import StlplanError
    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides
    from stlplan.verify.synthesis import synthesize_pair, vehicles_from_mission

    mission = load_mission(args.spec, overrides(args))
    vehicles, d, steps = vehicles_from_mission(mission)
    if len(vehicles) != 2:
        raise StlplanError(f"control-sets needs exactly two agents, {mission.name} has "
                           f"{len(vehicles)}")
    if args.distance is not None:
        d = args.distance
    direction = None
    if args.direction:
        try:
            direction = np.array([float(t) for t in args.direction.split(",")])
        except ValueError:
            raise StlplanError(f"--direction: expected LX,LY, got {args.direction!r}") from None
        if direction.shape != (2,) or not np.all(np.isfinite(direction)) \
                or np.linalg.norm(direction) == 0:
            raise StlplanError("--direction: two finite numbers, not both zero")
    v1, v2 = vehicles
    r = synthesize_pair(v1, v2, d, steps, direction, args.relax, args.solver.upper())
    times = ", ".join(f"{k * mission.dt:g}" for k in steps)
    out = [f"mission    {mission.name}: {v1.name} and {v2.name}, {d:g} m apart at t = {times}",
           f"direction  l* = ({r.direction[0] + 0.0:.4g}, {r.direction[1] + 0.0:.4g}); "
           + ("relaxed (||Q||_2)" if args.relax else "exact sum of norms")
           + f"; {args.solver}, {r.seconds:.3f} s",
           f"status     {r.status}"]
    for v in vehicles:
        U = r.sets.get(v.name)
        if U is None:
            continue
        axes = np.linalg.svd(U.shape_root, compute_uv=False)
        inputs = mission.agent(v.name).inputs
        centre = ", ".join(f"{n}={c:.4g}" for n, c in zip(inputs, U.center, strict=True))
        out.append(f"set        {v.name}: centre ({centre}); semi-axes "
                   f"{', '.join(f'{a:.4g}' for a in axes)}; log det {U.volume_log():.4g}")
    if r.separation is not None and r.report is not None:   # verify_pair sets both
        out.append(f"separation {r.separation:.6g} m along l* (checker); in the plane the "
                   f"sets' signed distance is {r.report.min_clearance + d:.6g} m at the "
                   "closest (negative: overlapping)")
    for note in r.notes:
        out.append(f"note       {note}")
    out.append("verdict    " + ("verified: the reachable sets are separated at every "
                                "enforced step" if r.verified else "NOT verified"))
    print("\n".join(out))
    if args.plot and r.sets:
        from stlplan.io import write_atomic
        from stlplan.verify.figure import control_sets_figure
        write_atomic(args.plot, control_sets_figure(mission, vehicles, r), (args.spec,))
    return 0 if r.verified else 1


def _gains(path: str | None):
    if path is None:
        return None
    import numpy as np

    from stlplan.errors import StlplanError
    from stlplan.io import read_json
    body = read_json(path, "stlplan.gain/1")

    def matrix(v, who: str) -> np.ndarray:
        try:
            K = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise StlplanError(f"{path}: the gain for {who} is not a matrix of numbers") from None
        if K.ndim != 2 or not np.all(np.isfinite(K)):
            raise StlplanError(f"{path}: the gain for {who} must be a finite matrix")
        return K

    if isinstance(body, dict):
        return {k: matrix(v, k) for k, v in body.items()}
    return matrix(body, "every agent")


def uncertainty(args):
    """Build the ``UncertaintySpec`` of the parsed ``--x0-box``, ``--disturbance``, ``--noise``.

    The ``UncertaintySpec`` of ``--x0-box``, ``--disturbance``, ``--noise`` (each a
    number or NAME=B,... pairs, ``cli_types.bounds``; the names are checked against the
    mission by ``verify_plan``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options ``x0_box``, ``disturbance`` and ``noise`` (each a number or
        a tuple of (name, half-width) pairs).

    Returns
    -------
    UncertaintySpec
        The half-widths as given (names not checked yet).
    """
    from stlplan.verify.tubes import UncertaintySpec

    def spec(value):
        return dict(value) if isinstance(value, tuple) else float(value)
    return UncertaintySpec(spec(args.x0_box), spec(args.disturbance), spec(args.noise))


def run(args) -> int:
    """Run ``stlplan verify``: exit code 0 safe, 1 unsafe (bad input raises StlplanError).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed ``verify`` options (spec, plan, uncertainty, gain, scheme, order,
        samples_only, substeps, separation, steps, output, plot, samples).

    Returns
    -------
    int
        0 when every occupancy set is safe, 1 when some step is unsafe.

    Raises
    ------
    StlplanError
        On ``--order < 1``, a negative or infinite ``--separation``, ``--substeps < 1``,
        a plan that is not of the mission, a bad gain file, or another bad input.
    """
    from stlplan.errors import StlplanError
    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides
    from stlplan.results import Plan
    from stlplan.cli_args import mission_and_plan
    from stlplan.verify.tubes import verify_plan

    mission_and_plan(args)
    if args.order < 1:
        raise StlplanError(f"--order must be >= 1, got {args.order:g}")
    if not 0 <= args.separation < float("inf"):
        raise StlplanError(f"--separation must be >= 0 metres, got {args.separation:g}")
    if not 1 <= args.substeps <= MAX_SUBSTEPS:
        raise StlplanError(f"--substeps must be in 1..{MAX_SUBSTEPS}, got {args.substeps}")
    mission = load_mission(args.spec, overrides(args))
    plan = Plan.read(args.plan)
    unc = uncertainty(args)
    v = verify_plan(mission, plan, unc, _gains(args.gain), args.order, args.scheme,
                    not args.samples_only, args.substeps, args.separation,
                    (args.plan, args.spec))
    r = v.report
    out = [f"plan       {args.plan}  (mission {mission.name}, {len(v.tubes)} agent(s), "
           f"{len(r.times)} samples)",
           f"tubes      zonotope order {args.order:g}"]
    widths = []
    for t in v.tubes:
        hw = t.tube.interval_hull()
        ix, iy = t.tube.state_names.index("x"), t.tube.state_names.index("y")
        width = float(max((hw[1][:, ix] - hw[0][:, ix]).max(), (hw[1][:, iy] - hw[0][:, iy]).max()))
        widths.append(width)
        kind = ("nonlinear: linearised along the closed-loop nominal, Lagrange remainder "
                "added" if t.loop is not None else "linear")
        if t.saturated:
            kind += "; inputs saturate at their bounds"
        scheme = args.scheme if t.loop is None and not t.saturated else "recursive"
        where = "samples and between them" if t.between else "at the samples only"
        out.append(f"agent      {t.agent}: largest position width {width:.4g} m, "
                   f"gain |K| {float(abs(t.gain).max()):.4g} ({kind}; {scheme} scheme; {where})")
    if args.steps:
        for k, (tk, c) in enumerate(zip(r.times, r.clearance, strict=True)):
            out.append(f"  step {k:4d}  t = {tk:8.4g}  clearance {c:10.4g}"
                       + ("" if c > 0 else "  UNSAFE"))
    out.append(f"clearance  min {r.min_clearance:.4g} m ({r.nearest})")
    if r.safe:
        out.append("verdict    safe: every occupancy set avoids every obstacle and agent")
    else:
        c = r.conflicts[0]
        out.append(f"verdict    UNSAFE: first at step {r.first_unsafe} (t = {c.time:g}): "
                   f"{c.agent} to {c.other}, clearance {c.clearance:.4g} m; "
                   f"{len(r.conflicts)} unsafe step(s)")
    print("\n".join(out))
    if args.output:
        from stlplan.io import dumps_json, write_atomic
        write_atomic(args.output, dumps_json({
            "schema": "stlplan.verify/1", "plan": str(args.plan), "mission": mission.name,
            "verdict": "safe" if r.safe else "unsafe", "first_unsafe": r.first_unsafe,
            "min_clearance": r.min_clearance, "nearest": r.nearest,
            "times": r.times.tolist(), "clearance": r.clearance.tolist(),
            "conflicts": [{"step": c.step, "time": c.time, "agent": c.agent,
                           "other": c.other, "clearance": c.clearance} for c in r.conflicts],
            "widths": {t.agent: w for t, w in zip(v.tubes, widths, strict=True)}}),
            (args.plan, args.spec))
    if args.plot:
        from stlplan.io import write_atomic
        from stlplan.verify.figure import tube_figure
        write_atomic(args.plot, tube_figure(mission, plan, v, args.samples),
                     (args.plan, args.spec))
    return 0 if r.safe else 1
