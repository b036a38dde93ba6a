"""An infeasible plan model is a verdict only when ``exact_check`` proves it.

The plan's model is conservative (robustness >= margin, inter-sample rows, circles
inscribed where entered); ``exact_check`` (stlplan/milp/planner.py) solves the
relaxation that decides. Oracle: a single integrator's reachable set at step k is the
box start +- k v_max dt, so ``F in(G)`` can be met with robustness > 0 iff the last
box meets G's interior (shapely and the exact circle, written here).
"""

import numpy as np
import pytest
from shapely.geometry import Point, box

from stlplan.milp import planner
from stlplan.milp.planner import MilpOptions, plan_milp
from stlplan.milp.solvers import SolveOptions, solve
from stlplan.mission.loader import loads_mission
from stlplan.status import Status

STRIP = """
mission strip
time step 1 horizon 50
workspace box(0, 10, 0, 10)
region R0 = box(3.70, 4.65, 0.61, 2.04)
region R1 = box(6.30, 7.22, 3.60, 5.58)
obstacle O0 = box(2.33, 4.61, 0.62, 2.16)
agent r : double_integrator {
  start (8.07, 8.13)
  input |ax| <= 0.5, |ay| <= 0.5
  state |vx| <= 1, |vy| <= 1
}
require task: !in(R1) U[0,49] in(R0) & F in(R1)
require avoid: G (!in(O0))
"""


def test_a_goal_beside_an_obstacle_narrower_than_the_bulge_is_planned_not_called_infeasible():
    # R0 sticks out of O0 by 0.04 m, less than the double integrator's bulge (|a| dt^2 / 8
    # = 0.0625 m) that the inter-sample rows add: the plan model has no solution, yet a
    # trajectory meets the formula at the samples (found in a user-like corpus, where
    # `plan` said "no trajectory ... satisfies the formula").
    m = loads_mission(STRIP, "strip.stl")
    built = planner.build(m, 1e-3)
    assert solve(built.model, "scip", SolveOptions(60.0)).status is Status.INFEASIBLE
    p = plan_milp(m, MilpOptions(time_limit=60))
    assert p.status is Status.FEASIBLE and p.robustness > 0
    assert p.guarantee == "sampled"
    assert any("has no solution" in n for n in p.notes)


def _mission(kind: str, depth: float, steps: int, size: float, flip: int) -> str:
    """F in(G) for a single integrator at (5, 5), |v| <= 1, G reaching ``depth`` into the
    last reachable box (negative: a gap), on the side ``flip`` (0..3)."""
    edge = 5.0 + steps
    if kind == "box":
        x0, x1, y0, y1 = edge - depth, edge - depth + size, 5 - size / 2, 5 + size / 2
        pts = np.array([[x0, y0], [x1, y1]]) - 5
        pts = pts @ _rotation(flip).T + 5
        (a, b), (c, d) = pts.min(0), pts.max(0)
        shape = f"box({a:.6f}, {c:.6f}, {b:.6f}, {d:.6f})"
    else:
        cx, cy = (np.array([edge + size - depth, 5.0]) - 5) @ _rotation(flip).T + 5
        shape = f"circle(({cx:.6f}, {cy:.6f}), {size:.6f})"
    return (f"mission reach\ntime step 1 horizon {steps}\nworkspace box(0, 20, 0, 20)\n"
            f"region goal = {shape}\n"
            "agent r : single_integrator { start (5, 5)  input |vx| <= 1, |vy| <= 1 }\n"
            "require reach: F in(goal)\n")


def _rotation(k: int) -> np.ndarray:
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][k]
    return np.array([[c, -s], [s, c]], dtype=float)


def _oracle(text: str, steps: int) -> bool:
    """Whether some sample can lie in G's interior: the last reachable box meets it."""
    m = loads_mission(text, "reach.stl")
    reach = box(5 - steps, 5 - steps, 5 + steps, 5 + steps)
    shape = m.regions["goal"].shape
    if shape.kind == "circle":
        cx, cy, r = shape.data
        return reach.distance(Point(cx, cy)) < r - 1e-12
    xmin, xmax, ymin, ymax = shape.data
    return reach.intersection(box(xmin, ymin, xmax, ymax)).area > 1e-12


@pytest.mark.parametrize("kind", ["box", "circle"])
def test_infeasible_and_satisfied_agree_with_the_reachable_box(kind):
    rng = np.random.default_rng(7 if kind == "box" else 8)
    branch = 0
    for _ in range(14):
        steps = int(rng.integers(1, 4))
        depth = float(rng.choice([rng.uniform(-0.003, 0.003), rng.uniform(-0.05, 0.05)]))
        text = _mission(kind, depth, steps, float(rng.uniform(0.5, 2.0)), int(rng.integers(4)))
        m = loads_mission(text, "reach.stl")
        p = plan_milp(m, MilpOptions(time_limit=60))
        truth = _oracle(text, steps)
        if p.status is Status.INFEASIBLE:
            assert not truth, text
        if p.trajectories and p.robustness > 0:
            assert truth, text
        if kind == "box":                       # boxes are exact: a plan whenever one exists
            assert truth == (p.status is not Status.INFEASIBLE), text
            assert truth == bool(p.trajectories and p.robustness > 0), text
        branch += "exact_check_seconds" in p.stats and p.status is not Status.INFEASIBLE
    assert branch > 0                           # the check decided some case the model could not
