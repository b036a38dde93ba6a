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
    return "\n".join([
        f"mission random{k}", "dialect STL", f"time step 1 horizon {H}",
        "workspace box(0, 10, 0, 10)",
        *(f"region {n} = box({b[0]}, {b[1]}, {b[2]}, {b[3]})" for n, b in boxes.items()),
        f"obstacle O = box({o[0]}, {o[1]}, {o[2]}, {o[3]}){motion}",
        "agent r : double_integrator {", "  start x = 1, y = 1, vx = 0, vy = 0",
        "  input |ax| <= 1.5, |ay| <= 1.5", "  state |vx| <= 3, |vy| <= 3", "}",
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
    ("double_integrator", "", "G dist(r, s) >= 1", "Dist"),
    ("double_integrator", "", "F X in(r, A)", "Next"),
    ("double_integrator", "", "G (in(r, A) U[0,2] in(r, A))", "Until"),
    ("quadrotor_hover", ", z = 0", "F[0,6] in(r, A)", "quadrotor_hover"),
    ("double_integrator", "", "F[0,6] r.vx >= 1", "position"),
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
