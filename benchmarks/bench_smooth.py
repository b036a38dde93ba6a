"""Continuous-time planning of stlpy's six scenarios with piecewise Bezier curves
(``--backend bernstein``), beside the sampled optimum rho* of the same scenarios.

Usage::

    python benchmarks/bench_smooth.py [--scenarios all] [--degree 5] [--time-limit 60]
                                      [--solver scip|highs] [--write-specs DIR]

The six double-integrator scenarios of ``stlpy.benchmarks`` (ReachAvoid, EitherOr,
NarrowPassage, RandomMultitarget, DoorPuzzle, SteppingStones) with the boxes, start
states, bounds (|a| <= 0.5, |v| <= 1 per axis) and horizons of stlpy's example scripts
(the same settings as ``bench_milp.py``), posed in natural form: each rectangle is a
``region`` or ``obstacle`` box, the agent a continuous-time ``double_integrator``, the
objective ``maximize robustness``. The bernstein backend plans the position as C^1
piecewise Bezier curves (default segments and degree) whose control points satisfy
every requirement, so each plan's certified robustness is a lower bound of its
continuous-time robustness; the planner's own checks (dense monitor >= certified
bound, certified clearances, bounds on dense samples) run on every plan.

Peer columns: rho*, the optimal *sampled* robustness of stlpy's own MILP (the
generated ``benchmarks/specs/<scenario>_T<T>.stl``: stlpy's discrete dynamics, dt = 1,
the stlpy formula's polyhedral robustness), planned by the MILP backend with the same
solver in the same run; and the sampled MILP (``--backend milp``, zero-order-hold
double integrator, dt = 1, inter-sample avoidance) on the very natural-form missions
the bernstein backend plans, whose time is the ratio's denominator. A continuous-time
plan satisfies its formula at every instant, the sampled one at the 1-s samples only,
so rho* is a reference, not a bound.

Where no certified plan exists at stlpy's horizon for the default segmentation, the
horizon (and every [0, T] window) is lengthened one time unit at a time up to twice
the horizon, and the shortest horizon with a certified plan is reported. "Infeasible"
means no certified piecewise Bezier plan for that segmentation: the encoding is
conservative, so it is not a proof that the mission has no trajectory.

A seventh row, ``integrator_team`` (not in the six's total): the team mission
``specs/smooth_integrator_team.stl`` (three double integrators, regions in order,
pairwise ``dist >= 0.5`` at every instant, velocity predicates), which the bernstein
backend routes to the Bezier MILP, with its certified pairwise separations, beside the
sampled MILP on the same mission.

Exit code 1 when a plan is neither certified nor resolved by a longer horizon, or the
total exceeds TARGET_TOTAL; 2 for bad options or a missing package.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

# Measure the checkout this file lives in, whatever stlplan is installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan.backends import plan as stlplan_plan  # noqa: E402
from stlplan.mission.loader import load_mission, loads_mission  # noqa: E402

TARGET_TOTAL = 10.0        #: s: the six scenarios' bernstein plans (build + solve), SCIP
SPECS = Path(__file__).resolve().parent / "specs"
BOUNDS = "  input |ax| <= 0.5, |ay| <= 0.5\n  state |vx| <= 1, |vy| <= 1"


def _box(b) -> str:
    return "box({:g}, {:g}, {:g}, {:g})".format(*b)


@dataclass(frozen=True)
class Scenario:
    name: str
    horizon: int
    start: tuple[float, float]
    workspace: tuple[float, float, float, float]
    #: T -> (region lines, requirement lines) in natural form
    body: object


def _reach_avoid(T):
    from stlpy.benchmarks import ReachAvoid
    s = ReachAvoid((7, 8, 8, 9), (3, 5, 4, 6), T)
    return ([f"region goal = {_box(s.goal_bounds)}", f"obstacle obs = {_box(s.obstacle_bounds)}"],
            [f"require avoid: G[0,{T}] !in(obs)", f"require reach: F[0,{T}] in(goal)"])


def _either_or(T):
    from stlpy.benchmarks import EitherOr
    s = EitherOr((7, 8, 8, 9), (1, 2, 6, 7), (7, 8, 4.5, 5.5), (3, 5, 4, 6), T, 5)
    d = s.T_dwell
    return ([f"region goal = {_box(s.goal)}", f"region t1 = {_box(s.target_one)}",
             f"region t2 = {_box(s.target_two)}", f"obstacle obs = {_box(s.obstacle)}"],
            [f"require either: F[0,{T - d}] (G[0,{d}] in(t1) | G[0,{d}] in(t2))",
             f"require avoid: G[0,{T}] !in(obs)", f"require reach: F[0,{T}] in(goal)"])


def _narrow_passage(T):
    from stlpy.benchmarks import NarrowPassage
    s = NarrowPassage(T)
    regions = [f"region g{i} = {_box(g)}" for i, g in enumerate(s.goals)]
    regions += [f"obstacle o{i} = {_box(o)}" for i, o in enumerate(s.obstacles)]
    goals = " | ".join(f"in(g{i})" for i in range(len(s.goals)))
    avoid = " & ".join(f"!in(o{i})" for i in range(len(s.obstacles)))
    return regions, [f"require reach: F[0,{T}] ({goals})", f"require avoid: G[0,{T}] ({avoid})"]


def _multitarget(T):
    from stlpy.benchmarks import RandomMultitarget
    s = RandomMultitarget(1, 5, 2, T, seed=0)
    regions = [f"obstacle o{i} = {_box(o)}" for i, o in enumerate(s.obstacles)]
    reqs = [f"require avoid: G[0,{T}] (" + " & ".join(
        f"!in(o{i})" for i in range(len(s.obstacles))) + ")"]
    for g, group in enumerate(s.targets):
        regions += [f"region t{g}_{j} = {_box(t)}" for j, t in enumerate(group)]
        reqs.append(f"require group{g}: F[0,{T}] (" + " | ".join(
            f"in(t{g}_{j})" for j in range(len(group))) + ")")
    return regions, reqs


def _door_puzzle(T):
    from stlpy.benchmarks import DoorPuzzle
    s = DoorPuzzle(T, 2)
    regions = [f"region goal = {_box(s.goal_bounds)}"]
    regions += [f"obstacle o{i} = {_box(getattr(s, f'obs{i}_bounds'))}" for i in range(1, 6)]
    regions += [f"region door{i} = {_box(getattr(s, f'door{i}_bounds'))}" for i in (1, 2)]
    regions += [f"region key{i} = {_box(getattr(s, f'key{i}_bounds'))}" for i in (1, 2)]
    return regions, [
        f"require avoid: G[0,{T}] (" + " & ".join(f"!in(o{i})" for i in range(1, 6)) + ")",
        *(f"require key{i}: !in(door{i}) U[0,{T}] in(key{i})" for i in (1, 2)),
        f"require reach: F[0,{T}] in(goal)"]


def stones_disconnected(T: int) -> bool:
    """SteppingStones' proof of infeasibility in continuous time: a continuous path that
    is on some stone at every instant stays in one connected component of the union of
    the (closed) stones, so when the start's component does not meet the target, no
    continuous trajectory satisfies G (on a stone) & F (on the target), at any horizon."""
    import shapely
    from stlpy.benchmarks import SteppingStones
    s = SteppingStones(15, T, seed=1)
    union = shapely.unary_union([shapely.box(b[0], b[2], b[1], b[3]) for b in s.stones])
    parts = getattr(union, "geoms", [union])
    start = shapely.Point(SCENARIOS[-1].start)
    target = shapely.box(s.target[0], s.target[2], s.target[1], s.target[3])
    home = [p for p in parts if p.intersects(start)]
    return not home or not home[0].intersects(target)


def _stepping_stones(T):
    from stlpy.benchmarks import SteppingStones
    s = SteppingStones(15, T, seed=1)
    regions = [f"region s{i} = {_box(b)}" for i, b in enumerate(s.stones)]
    stones = " | ".join(f"in(s{i})" for i in range(len(s.stones)))
    return regions, [f"require stones: G[0,{T}] ({stones})",
                     f"require reach: F[0,{T}] in(s{len(s.stones) - 1})"]


SCENARIOS = (
    Scenario("reach_avoid", 15, (1.0, 2.0), (0, 10, 0, 10), _reach_avoid),
    Scenario("either_or", 20, (2.0, 2.0), (0, 10, 0, 10), _either_or),
    Scenario("narrow_passage", 25, (3.0, 3.6), (0, 10, 0, 10), _narrow_passage),
    Scenario("multitarget", 15, (5.0, 2.0), (0, 10, 0, 10), _multitarget),
    Scenario("door_puzzle", 30, (6.0, 1.0), (0, 15, 0, 10), _door_puzzle),
    Scenario("stepping_stones", 15, (2.0, 1.3), (0, 10, 0, 10), _stepping_stones),
)


def mission_text(s: Scenario, T: int) -> str:
    regions, reqs = s.body(T)
    return "\n".join([
        f"# stlpy's {s.name} in natural form (benchmarks/bench_smooth.py), horizon {T}",
        f"mission smooth_{s.name}_T{T}", "dialect STL", f"time step 1 horizon {T}", "",
        f"workspace {_box(s.workspace)}", *regions, "",
        "agent r : double_integrator {",
        f"  start x = {s.start[0]:g}, y = {s.start[1]:g}, vx = 0, vy = 0", BOUNDS, "}", "",
        *reqs, "maximize robustness", ""])


@dataclass
class Row:
    name: str
    horizon: int
    status: str
    certified: float | None
    dense: float | None
    seconds: float
    binaries: int
    segments: int
    shortest: int | None
    rho_star: float | None
    rho_star_seconds: float | None
    proved: bool = False        #: infeasible in continuous time at every horizon (a proof)
    natural: float | None = None           #: sampled MILP optimum of the natural form
    natural_seconds: float | None = None


def _bezier(text: str, name: str, args):
    m = loads_mission(text, f"{name}.stl")
    t0 = time.perf_counter()
    p = stlplan_plan(m, "bernstein", solver=args.solver, degree=args.degree,
                     time_limit=args.time_limit)
    return p, time.perf_counter() - t0


def _sampled(m, args) -> tuple[float | None, float]:
    """The sampled MILP's optimal robustness (None unless proved optimal) and the time
    (build + solve, s) of ``stlplan plan --backend milp`` on ``m``."""
    t0 = time.perf_counter()
    q = stlplan_plan(m, "milp", solver=args.solver, margin=0.0, time_limit=args.time_limit)
    rho = q.milp_robustness if q.status.value == "optimal" else None
    return rho, time.perf_counter() - t0


def run_one(s: Scenario, args) -> Row:
    text = mission_text(s, s.horizon)
    if args.write_specs:
        Path(args.write_specs, f"smooth_{s.name}_T{s.horizon}.stl").write_text(text)
    p, seconds = _bezier(text, s.name, args)
    certified = p.milp_robustness if p.trajectories else None
    shortest = None
    proof = s.name == "stepping_stones" and p.status.value == "infeasible" \
        and stones_disconnected(s.horizon)
    if p.guarantee != "continuous-time certified" and not proof:
        for T in range(s.horizon + 1, 2 * s.horizon + 1):
            q, _ = _bezier(mission_text(s, T), s.name, args)
            if q.guarantee == "continuous-time certified":
                shortest = T
                break
    rho_star = rho_seconds = natural = natural_seconds = None
    peer = SPECS / f"{s.name}_T{s.horizon}.stl"
    if peer.exists() and not args.no_peer:
        try:
            rho_star, rho_seconds = _sampled(load_mission(peer), args)
        except Exception as exc:            # the peer's file, not this benchmark, failed
            print(f"bench_smooth: {peer.name} could not be planned ({exc!r}); rho* left "
                  "out", file=sys.stderr)
    if not args.no_peer:
        natural, natural_seconds = _sampled(loads_mission(text, f"{s.name}.stl"), args)
    return Row(s.name, s.horizon, p.status.value + ("*" if proof else ""), certified,
               p.robustness if p.trajectories else None, seconds,
               p.report.binaries if p.report else 0, int(p.stats.get("segments", 0)),
               shortest, rho_star, rho_seconds, proof, natural, natural_seconds)


TEAM_SPEC = Path(__file__).resolve().parents[1] / "specs" / "smooth_integrator_team.stl"
TEAM = "integrator_team"     #: the extra row: three double integrators, dist and speed


def run_team(args) -> tuple[Row, dict[str, float]]:
    """specs/smooth_integrator_team.stl planned by the bernstein backend (routed to the
    Bezier MILP: an integrator team), beside the sampled MILP on the same mission; and
    the plan's certified pairwise separations (metres)."""
    text = TEAM_SPEC.read_text()
    p, seconds = _bezier(text, TEAM, args)
    natural = natural_seconds = None
    if not args.no_peer:
        natural, natural_seconds = _sampled(loads_mission(text, TEAM_SPEC.name), args)
    m = loads_mission(text, TEAM_SPEC.name)
    seps = {k.split(".", 1)[1]: v for k, v in p.stats.items() if k.startswith("separation.")}
    return Row(TEAM, int(m.horizon), p.status.value,
               p.milp_robustness if p.trajectories else None,
               p.robustness if p.trajectories else None, seconds,
               p.report.binaries if p.report else 0, int(p.stats.get("segments", 0)),
               None, None, None, False, natural, natural_seconds), seps


def _fmt(v, spec=".4f") -> str:
    return "-" if v is None else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", default="all",
                    help="comma list of " + ", ".join(s.name for s in SCENARIOS))
    ap.add_argument("--degree", type=int, default=None)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--solver", choices=["scip", "highs"], default="scip")
    ap.add_argument("--write-specs", metavar="DIR", default=None)
    ap.add_argument("--no-peer", action="store_true", help="skip the sampled rho* column")
    args = ap.parse_args(argv)
    try:
        import stlpy  # noqa: F401
    except ImportError:
        print("bench_smooth: needs stlpy (pip install 'stlplan[bench]')", file=sys.stderr)
        return 2
    by_name = {s.name: s for s in SCENARIOS}
    names = [*by_name, TEAM] if args.scenarios == "all" else args.scenarios.split(",")
    bad = [n for n in names if n not in by_name and n != TEAM]
    if bad:
        print(f"bench_smooth: unknown scenario(s) {', '.join(bad)}", file=sys.stderr)
        return 2
    rows = [run_one(by_name[n], args) for n in names if n != TEAM]
    team, seps = run_team(args) if TEAM in names else (None, {})
    print(f"{'scenario':16} {'T':>3} {'K':>3} {'status':10} {'certified':>9} {'dense':>8} "
          f"{'bezier s':>8} {'bin':>5} {'shortest T':>10} {'rho* (stlpy)':>12} {'milp s':>7} "
          f"{'rho (natural)':>13} {'milp s':>7}")
    for r in rows + ([team] if team else []):
        print(f"{r.name:16} {r.horizon:3d} {r.segments:3d} {r.status:10} {_fmt(r.certified):>9} "
              f"{_fmt(r.dense):>8} {r.seconds:8.2f} {r.binaries:5d} "
              f"{_fmt(r.shortest, 'd'):>10} {_fmt(r.rho_star):>12} "
              f"{_fmt(r.rho_star_seconds, '.2f'):>7} {_fmt(r.natural):>13} "
              f"{_fmt(r.natural_seconds, '.2f'):>7}")
    total = sum(r.seconds for r in rows)
    unresolved = [r.name for r in rows if not (r.certified and r.certified > 0)
                  and r.shortest is None and not r.proved]
    for r in rows:
        if r.proved:
            print(f"* {r.name}: proved infeasible in continuous time at every horizon (the "
                  "start's connected component of the union of stones misses the target)")
    peer = sum(r.natural_seconds or 0.0 for r in rows)
    if peer:
        print(f"sampled MILP on the same natural-form missions, same run: {peer:.2f} s "
              f"(bernstein / sampled = {total / peer:.2f})")
    if team:
        ok = team.certified is not None and team.certified > 0
        print(f"{TEAM} (specs/{TEAM_SPEC.name}, not in the total): "
              f"{'continuous-time certified' if ok else 'NOT certified'}; "
              "certified separations " + ", ".join(f"{k} >= {v:.3f} m" for k, v in seps.items())
              + " (required 0.5 m)")
    print(f"total bernstein time {total:.2f} s (target < {TARGET_TOTAL:g} s with SCIP); "
          f"certified {sum(bool(r.certified and r.certified > 0) for r in rows)}/{len(rows)}"
          + (f"; unresolved: {', '.join(unresolved)}" if unresolved else ""))
    team_bad = team is not None and not (team.certified is not None and team.certified > 0)
    return 1 if unresolved or team_bad or (len(rows) == len(SCENARIOS)
                                           and total > TARGET_TOTAL) else 0


if __name__ == "__main__":
    sys.exit(main())
