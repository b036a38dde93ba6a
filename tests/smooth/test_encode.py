"""The continuous-time Bezier encoding: randomized differential test of the certified
bound against an independent dense monitor, and the encoding's refusals."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from stlplan.errors import StlplanError
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace
from stlplan.mission.loader import loads_mission
from stlplan.smooth.bernstein import derivative_matrix, evaluate
from stlplan.smooth.planner import BernsteinOptions, plan_bernstein
from stlplan.smooth.teams import wants_team

DENSE = 200          #: the oracle's samples per segment (10x the planner's own check)

TEMPLATES = [
    "F[{a},{b}] in(R1)",
    "G[0,{h}] !in(O)",
    "F[{a},{b}] G[0,{c}] in(R1)",
    "F in(R1) | F in(R2)",
    "G[{a},{b}] (in(R1) | !in(R2))",
    "!in(R2) U[0,{b}] in(R1)",
    "G[0,{c}] F[0,{d}] in(R2)",
    "F[{a},{b}] (x >= {x} & y <= {y})",
]


def random_box(rng, lo=0.5, hi=9.5, size=(1.5, 4.0)) -> tuple[float, float, float, float]:
    w, h = rng.uniform(*size, 2)
    x0, y0 = rng.uniform(lo, hi - w), rng.uniform(lo, hi - h)
    return round(x0, 2), round(x0 + w, 2), round(y0, 2), round(y0 + h, 2)


def random_mission(rng, k: int) -> str:
    H = 8
    boxes = {"R1": random_box(rng), "R2": random_box(rng)}
    while True:
        o = random_box(rng, size=(1.0, 3.0))
        if not (o[0] <= 1.0 <= o[1] and o[2] <= 1.0 <= o[3]):
            break
    motion = ["", f" moving ({rng.uniform(-0.4, 0.4):.2f}, {rng.uniform(-0.4, 0.4):.2f})",
              f" closed during [{int(rng.integers(0, 3))}, {int(rng.integers(4, 8))}]"][k % 3]
    parts = rng.choice(len(TEMPLATES), size=int(rng.integers(1, 3)), replace=False)
    reqs = []
    for i, j in enumerate(parts):
        a = int(rng.integers(0, 4))
        reqs.append(f"require q{i}: " + TEMPLATES[j].format(
            a=a, b=a + int(rng.integers(1, 4)), c=int(rng.integers(1, 3)), h=H,
            d=int(rng.integers(1, 3)), x=round(rng.uniform(2, 6), 1),
            y=round(rng.uniform(4, 8), 1)))
    return _mission_text(f"random{k}", H, boxes, o, motion, [], reqs)


#: the double integrator r of every random mission (tests below)
AGENT_R = ["agent r : double_integrator {", "  start x = 1, y = 1, vx = 0, vy = 0",
           "  input |ax| <= 1.5, |ay| <= 1.5", "  state |vx| <= 3, |vy| <= 3", "}"]


def _mission_text(name: str, H: int, boxes: dict, o, motion: str, agents: list[str],
                  reqs: list[str]) -> str:
    """A random mission's text: boxes, one obstacle O, agent r, more ``agents`` lines."""
    return "\n".join([
        f"mission {name}", "dialect STL", f"time step 1 horizon {H}",
        "workspace box(0, 10, 0, 10)",
        *(f"region {n} = box({b[0]}, {b[1]}, {b[2]}, {b[3]})" for n, b in boxes.items()),
        f"obstacle O = box({o[0]}, {o[1]}, {o[2]}, {o[3]}){motion}", *AGENT_R, *agents,
        *reqs, "maximize robustness", ""])


def dense_robustness(mission, plan) -> float:
    """The monitor on DENSE samples per segment of the plan's curves (the oracle)."""
    ctrl = plan.coefficients["r"]
    T = plan.durations[0]
    tau = np.arange(DENSE) / DENSE
    pts = np.concatenate([evaluate(c, tau) for c in ctrl] + [ctrl[-1, -1:]])
    times = np.arange(len(pts)) * (T / DENSE)
    return robustness(mission.formula, Trace(times, {"r.x": pts[:, 0], "r.y": pts[:, 1]}),
                      mission.regions)


def test_certified_bound_never_exceeds_the_dense_monitor_on_random_missions():
    """Random regions, an obstacle that is still, moving or closed during a window, and
    one or two requirements from TEMPLATES: every certified bound is at most the
    monitor's robustness on 200 samples per segment."""
    rng = np.random.default_rng(16)
    solved = 0
    for k in range(16):
        text = random_mission(rng, k)
        m = loads_mission(text, f"random{k}.stl")
        K = int(rng.choice([4, 8]))
        p = plan_bernstein(m, BernsteinOptions(degree=int(rng.integers(3, 6)), segments=K,
                                               margin=0.0))
        if not p.trajectories:
            assert p.status.value == "infeasible", text
            continue
        solved += 1
        cert = p.milp_robustness
        oracle = dense_robustness(m, p)
        assert oracle >= cert - 1e-6, (text, cert, oracle)
        assert p.robustness >= cert - 1e-6
        assert p.guarantee == ("continuous-time certified" if cert > 0 else "sampled")
    assert solved >= 5


def test_clearance_and_bounds_hold_between_samples():
    m = loads_mission(open("specs/smooth_reach_avoid.stl").read(), "smooth_reach_avoid.stl")
    p = plan_bernstein(m, BernsteinOptions(segments=5))
    ctrl, T = p.coefficients["r"], p.durations[0]
    tau = np.linspace(0, 1, 2000)
    pts = np.concatenate([evaluate(c, tau) for c in ctrl])
    wall = m.regions["wall"].shape.polygon
    oracle = shapely.distance(shapely.LineString(pts), wall)
    clearance = p.stats["clearance.r.wall"]
    printed = float(p.notes[-1].split(">= ")[1].split(" m")[0])
    assert printed <= clearance          # the printed bound is rounded down
    assert clearance <= oracle + 1e-9 and clearance >= p.milp_robustness - 1e-3
    # continuous-time speed and acceleration bounds (|v| <= 1, |a| <= 0.5 per axis)
    for c in ctrl:
        vel = evaluate(derivative_matrix(5, T) @ c, tau)
        acc = evaluate(derivative_matrix(4, T) @ (derivative_matrix(5, T) @ c), tau)
        assert np.abs(vel).max() <= 1 + 1e-7 and np.abs(acc).max() <= 0.5 + 1e-7
    # C^1 joints and the start state
    assert np.allclose(ctrl[:-1, -1], ctrl[1:, 0])
    assert np.allclose(ctrl[:-1, -1] - ctrl[:-1, -2], ctrl[1:, 1] - ctrl[1:, 0])
    assert np.allclose(ctrl[0, 0], [1, 2]) and np.allclose(ctrl[0, 1], ctrl[0, 0])


BASE = """mission bad
dialect STL
time step 1 horizon 6
workspace box(0, 10, 0, 10)
region A = box(6, 8, 6, 8)
agent r : {model} {{
  start x = 1, y = 1{extra}
}}
agent s : single_integrator {{
  start x = 9, y = 1
}}
require q: {formula}
"""


@pytest.mark.parametrize("model,extra,formula,what", [
    ("quadrotor_hover", ", z = 0", "F[0,6] in(r, A)", "quadrotor_hover"),
    ("unicycle", ", theta = 0", "F[0,6] r.v >= 1", "linear in the Bezier control points"),
    ("unicycle", ", theta = 0", "G r.theta <= 1", "r.theta of unicycle"),
])
def test_what_is_not_encoded_is_refused_by_name(model, extra, formula, what):
    m = loads_mission(BASE.format(model=model, extra=extra, formula=formula), "bad.stl")
    with pytest.raises(StlplanError, match=what):
        plan_bernstein(m, BernsteinOptions(segments=3))


def test_too_few_segments_for_a_short_window_is_infeasible_not_wrong():
    # with 2 segments of 3 s, the stay in A at t = 3 needs all of segment [3, 6] in A, and
    # F[4,5] in(B) (no joint in [4, 5]) needs B on that same segment: no certified plan,
    # though the mission is satisfiable; with 6 segments it is planned and certified
    text = BASE.format(model="double_integrator", extra="",
                       formula="F[2,3] G[0,1] in(r, A) & F[4,5] in(r, B)").replace(
        "region A", "region B = box(6, 8, 1, 3)\nregion A")
    m = loads_mission(text, "stay.stl")
    coarse = plan_bernstein(m, BernsteinOptions(segments=2))
    assert coarse.status.value == "infeasible" and not coarse.trajectories
    assert any("infeasible in continuous time for this segmentation" in n for n in coarse.notes)
    fine = plan_bernstein(m, BernsteinOptions(segments=6))
    assert fine.guarantee == "continuous-time certified" and fine.robustness > 0


# -- the whole language: several agents, dist, velocities, X, release, nested until

TEAM_TEMPLATES = [
    "G dist(r, s) >= {d}",
    "F[{a},{b}] dist(r, s) <= {e}",
    "G[{a},{b}] (r.x - s.x <= {c})",
    "F[{a},{b}] (r.y + s.y >= {y2})",
    "G r.vx <= {v}",
    "F[{a},{b}] s.vy >= {v}",
    "F[8,8] (r.ax >= -0.5 & s.vx <= 0.5 & s.vx >= -0.5)",
    "F[{a},{b}] (r.x + 2 * r.vx >= {x})",
    "F[{a},{b}] X in(r, R1)",
    "G[{a},{b}] (!in(r, R2) | X X in(r, R2))",
    "in(s, R1) R[0,{b}] !in(r, R2)",
    "G[0,{c}] (in(s, R1) R[0,{d2}] !in(s, R2))",
    "G[0,{c}] (!in(s, R2) U[0,{b}] in(s, R1))",
    "F[{a},{b}] (in(r, R1) U[0,{d2}] in(r, R2)) | F in(s, R2)",
    "!(!in(r, R1) U[1,{b}] in(r, O))",
    "G s.vx <= -1 & X X s.x >= {xs}",
]


def random_team_mission(rng, k: int) -> str:
    """Agents r (double integrator) and s (single integrator, velocity = input), two
    regions, a still obstacle, one to three requirements from TEAM_TEMPLATES."""
    H = 8
    boxes = {"R1": random_box(rng), "R2": random_box(rng)}
    o = random_box(rng, lo=3.0, hi=7.0, size=(1.0, 2.0))
    parts = rng.choice(len(TEAM_TEMPLATES), size=int(rng.integers(1, 4)), replace=False)
    if k < len(TEAM_TEMPLATES):          # every template at least once
        parts = np.unique(np.concatenate([[k], parts[:1]]))
    reqs = []
    for i, j in enumerate(parts):
        a = int(rng.integers(0, 4))
        reqs.append(f"require q{i}: " + TEAM_TEMPLATES[j].format(
            a=a, b=a + int(rng.integers(1, 4)), c=int(rng.integers(1, 3)),
            d=round(rng.uniform(0.3, 2.0), 2), e=round(rng.uniform(1.0, 4.0), 2),
            d2=int(rng.integers(1, 3)), x=round(rng.uniform(2, 6), 1),
            y2=round(rng.uniform(4, 12), 1), v=round(rng.uniform(-0.5, 1.0), 2),
            xs=round(rng.uniform(4.5, 5.5), 2)))
    return _mission_text(f"team{k}", H, boxes, o, "", [
        "agent s : single_integrator {", "  start x = 9, y = 2", "  input |vx| <= 2, |vy| <= 2",
        "}"], reqs)


def dense_team_trace(plan) -> Trace:
    """Positions, velocities and accelerations of every agent at DENSE samples per
    segment (at a joint: the value of the segment that starts there; the final sample:
    the end of the last segment), straight from the control points."""
    T = plan.durations[0]
    tau = np.arange(DENSE) / DENSE
    cols = {}
    for name, ctrl in plan.coefficients.items():
        N = ctrl.shape[1] - 1
        curves = [ctrl, np.einsum("ij,kjd->kid", derivative_matrix(N, T), ctrl)]
        curves.append(np.einsum("ij,kjd->kid", derivative_matrix(N - 1, T), curves[1]))
        for prefix, C in zip(("", "v", "a"), curves, strict=True):
            vals = np.concatenate([evaluate(c, tau) for c in C] + [C[-1, -1:]])
            cols[f"{name}.{prefix}x"], cols[f"{name}.{prefix}y"] = vals[:, 0], vals[:, 1]
    n = len(cols["r.x"])
    return Trace(np.arange(n) * (T / DENSE), cols)


def test_team_language_certified_bound_never_exceeds_the_dense_monitor():
    """Random missions over two agents with dist (>= and <=), linear predicates across
    agents, velocity/acceleration predicates (held inputs at the final joint
    included), X, release (written, and from a negated until) and until inside G / a
    disjunction: the certified bound is at most the monitor's robustness on 200
    samples per segment (X read as one mission step: the oracle's formula says
    G[1,1]), and the certified separation at most the distance of the dense
    difference polyline from the origin (shapely), and at least the required one."""
    rng = np.random.default_rng(1616)
    solved = 0
    for k in range(20):
        text = random_team_mission(rng, k)
        m = loads_mission(text, f"team{k}.stl")
        oracle_m = loads_mission(text.replace("X ", "G[1,1] "), f"team{k}.stl")
        assert not wants_team(m)            # an integrator team: the MILP plans it
        K = int(rng.choice([4, 8]))
        p = plan_bernstein(m, BernsteinOptions(degree=int(rng.integers(3, 6)), segments=K,
                                               margin=0.0))
        if not p.trajectories:
            assert p.status.value == "infeasible", text
            continue
        solved += 1
        cert = p.milp_robustness
        tr = dense_team_trace(p)
        assert robustness(oracle_m.formula, tr, m.regions) >= cert - 1e-6, (text, cert)
        assert p.robustness >= cert - 1e-6
        if "dist(" not in text:
            continue
        diff = np.column_stack([tr.column("r.x") - tr.column("s.x"),
                                tr.column("r.y") - tr.column("s.y")])
        measured = shapely.distance(shapely.LineString(diff), shapely.Point(0, 0))
        sep = p.stats["separation.r.s"]
        assert sep <= measured + 1e-6, (text, sep, measured)
        for line in text.splitlines():
            if line.startswith("require") and ": G dist(r, s) >= " in line and cert > 0:
                d = float(line.split(">= ")[1])
                assert sep >= d + cert - 2e-3, (text, sep, d, cert)
    assert solved >= 8


def certified_for_fixed_curves(m, coeffs: dict[str, np.ndarray], N: int) -> float:
    """The largest rho the encoding certifies for m's formula with every control point
    fixed (one segment): the encoder as a pure checker of given curves."""
    from stlplan.logic.rewrite import nnf
    from stlplan.milp.model import ModelBuilder
    from stlplan.milp.solvers import SolveOptions, solve
    from stlplan.smooth.encode import BezierEncoder
    mb = ModelBuilder()
    enc = BezierEncoder(m, mb, N, 1, -50.0, pinned=False)
    rho = enc.root(nnf(m.formula))
    for name, v in enc.agents.items():
        vals = coeffs[name].ravel()
        mb.add_rows(v.P.ravel()[:, None], 1.0, vals, vals)
    mb.add_cost(np.array([rho]), -1.0)
    res = solve(mb.build(), "scip", SolveOptions())
    return float(res.x[rho]) if res.x is not None else -np.inf


@pytest.mark.parametrize("formula", ["G dist(r, s) >= {d}", "G dist(r, s) <= {d}",
                                     "F dist(r, s) <= {d}", "F dist(r, s) >= {d}"])
def test_dist_rows_on_fixed_random_curves_never_exceed_the_exact_distance(formula):
    """Random cubic curves of two point agents (the encoder only checks them): the
    certified dist robustness is at most the exact one (|p_r - p_s| - d, or d - |..|,
    min / max over 2000 samples: both polygons' corners are visited by random
    directions); for agents standing still, at most the polygons' conservatism below."""
    rng = np.random.default_rng(7)
    N = 3
    for trial in range(8):
        P = {a: rng.uniform(1, 9, (1, N + 1, 2)).round(4) for a in "rs"}
        still = trial % 2 == 1                  # agents standing still: points
        if still:
            P = {a: np.repeat(p[:, :1], N + 1, axis=1) for a, p in P.items()}
        d = round(float(rng.uniform(0.5, 3.0)), 2)
        text = "\n".join([
            "mission fixed", "dialect STL", "time step 1 horizon 2",
            "workspace box(0, 10, 0, 10)",
            *(f"agent {a} : single_integrator {{\n  start x = {P[a][0, 0, 0]:.4f}, "
              f"y = {P[a][0, 0, 1]:.4f}\n}}" for a in "rs"),
            "require q: " + formula.format(d=d), ""])
        m = loads_mission(text, "fixed.stl")
        cert = certified_for_fixed_curves(m, P, N)
        tau = np.linspace(0, 1, 2000)
        gap = np.linalg.norm(evaluate(P["r"][0], tau) - evaluate(P["s"][0], tau), axis=1)
        margin = gap - d if ">=" in formula else d - gap
        exact = margin.min() if formula.startswith("G") else margin.max()
        assert cert <= exact + 1e-6, (formula, P, cert, exact)
        if still:        # only the polygons' conservatism: cos(pi/8) out, 1/cos(pi/16) in
            g = gap[0]
            least = g * np.cos(np.pi / 8) - d if ">=" in formula else d - g / np.cos(np.pi / 16)
            assert cert >= least - 1e-6, (formula, P, cert, least)
