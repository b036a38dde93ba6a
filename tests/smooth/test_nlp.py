"""The nonlinear refinement (stlplan.smooth.nlp.refine), checked against oracles
written here: the test's own unicycle integration (scipy solve_ivp on the plan's
inputs), shapely for obstacle clearance, and the certified bound against the monitor."""

import numpy as np
import pytest
import shapely
from scipy.integrate import solve_ivp

from stlplan.errors import StlplanError
from stlplan.logic.robustness import robustness
from stlplan.mission.loader import load_mission
from stlplan.results import Plan, Trajectory
from stlplan.smooth import nlp

MISSION = """
mission uni_small
dialect STL
time step 1 horizon 8
workspace box(0, 10, 0, 10)
region goal = box(6, 8, 6, 8)
obstacle wall = box(3, 5, 2, 5)
agent car : unicycle {
  start x = 1, y = 1, theta = 0
  input |v| <= 1.8, |omega| <= 1.2
}
require reach: F[6,8] in(goal)
require avoid: G !in(wall)
minimize effort
"""


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    p = tmp_path_factory.mktemp("m") / "uni_small.stl"
    p.write_text(MISSION)
    return load_mission(p)


def _sampled_reference(mission):
    """A sampled plan (as the MILP or automata backends give): waypoints around the wall."""
    t = np.arange(9.0)
    way_t, way = [0, 4, 8], np.array([[1, 1], [2, 6.5], [7, 7]])
    xy = np.column_stack([np.interp(t, way_t, way[:, i]) for i in range(2)])
    tr = Trajectory("car", t, ("x", "y"), xy, (), np.zeros((8, 0)))
    return Plan("uni_small", "milp", "optimal", (tr,))


@pytest.fixture(scope="module")
def refined(mission):
    return nlp.refine(mission, _sampled_reference(mission), nlp.RefineOptions())


def _own_unicycle(plan):
    """The test's own integration of x' = v cos th, y' = v sin th, th' = omega under the
    plan's dense input samples (linear between them)."""
    tr = plan.trajectories[0]
    t, u = tr.times[:-1], tr.inputs

    def rhs(s, x):
        v, w = (np.interp(s, t, u[:, j]) for j in range(2))
        return [v * np.cos(x[2]), v * np.sin(x[2]), w]

    sol = solve_ivp(rhs, (0, tr.times[-2]), tr.states[0], rtol=1e-10, atol=1e-10,
                    t_eval=tr.times[:-1])
    return sol.y.T, tr.states[:-1]


def test_refined_plan_is_dynamically_consistent(refined):
    assert refined.status == "optimal" and refined.trajectories
    sim, planned = _own_unicycle(refined)
    assert np.max(np.abs(sim[:, :2] - planned[:, :2])) < 0.02
    assert refined.stats["sim_max_deviation"] < 0.02
    tr = refined.trajectories[0]
    assert np.all(np.abs(tr.inputs[:, 0]) <= 1.8 + 1e-6)
    assert np.all(np.abs(tr.inputs[:, 1]) <= 1.2 + 1e-6)


def test_refined_plan_is_satisfied_and_certified(mission, refined):
    dense = robustness(mission.formula, refined.trace(), mission.regions)
    assert dense == pytest.approx(refined.robustness)
    assert refined.satisfied and refined.guarantee == nlp.CONTINUOUS
    assert 0 < refined.milp_robustness <= dense + 1e-6
    # shapely: the planned path (dense polyline) keeps the certified margin from the wall
    path = shapely.LineString(refined.trajectories[0].states[:, :2])
    wall = mission.regions["wall"].shape.polygon
    assert path.distance(wall) >= refined.milp_robustness - 1e-6


def test_refine_from_a_bezier_plan_keeps_its_coefficients(mission):
    from stlplan.smooth.planner import BernsteinOptions, plan_bernstein
    ref = plan_bernstein(mission, BernsteinOptions(time_limit=30))
    out = nlp.refine(mission, ref, ref and BernsteinOptions())
    K = len(ref.durations)
    assert out.coefficients["car"].shape == (K, ref.coefficients["car"].shape[1], 2)
    at = out.evaluate(np.linspace(0, 8, 33))["car"]
    tr = out.trajectories[0]
    np.testing.assert_allclose(at, np.column_stack([np.interp(np.linspace(0, 8, 33), tr.times,
                                                              tr.states[:, j]) for j in (0, 1)]),
                               atol=0.05)
    assert out.satisfied


def test_separation_rows_bound_the_squared_distance():
    rng = np.random.default_rng(1)
    from stlplan.smooth import bernstein as bz
    for _ in range(20):
        N = int(rng.integers(2, 8))
        q = rng.normal(size=(N + 1, 2))
        rows = np.array(nlp.separation_rows(np, q, N))
        t = np.linspace(0, 1, 401)
        dense = np.sum(bz.evaluate(q, t) ** 2, axis=1)
        # the rows are the exact degree-2N Bernstein coefficients of |q|^2 ...
        np.testing.assert_allclose(bz.evaluate(rows, t), dense, atol=1e-9)
        assert rows.min() <= dense.min() + 1e-12        # ... so their min bounds it below


def test_empty_reference_is_refused(mission):
    with pytest.raises(StlplanError, match="no trajectories"):
        nlp.refine(mission, Plan("uni_small", "milp", "infeasible"))


def test_batched_simulation_matches_each_vehicle_alone_and_the_closed_form():
    """simulate_batch (the team check's one solve_ivp for many vehicles) against each
    vehicle simulated alone and, for constant inputs, the unicycle's closed-form arc."""
    from stlplan.smooth.vehicles import vehicle
    veh = vehicle("unicycle", {}, ("x", "y", "theta"), ("v", "omega"))
    rng = np.random.default_rng(5)
    V, N, T = 4, 5, 3.0
    starts = rng.uniform(-1, 1, (V, 3))
    U = np.repeat(rng.uniform(0.2, 1.0, (V, 1, 1, 2)), N + 1, axis=2)     # constant inputs
    times = np.linspace(0, T, 31)
    batch = nlp.simulate_batch(veh, starts, U, T, times)
    for i in range(V):
        alone = nlp.simulate(veh, starts[i], U[i], T, times)
        np.testing.assert_allclose(batch[i], alone, atol=1e-7)
        v, w = U[i, 0, 0]
        x0, y0, th0 = starts[i]
        th = th0 + w * times
        exact = np.column_stack([x0 + v / w * (np.sin(th) - np.sin(th0)),
                                 y0 - v / w * (np.cos(th) - np.cos(th0)), th])
        np.testing.assert_allclose(batch[i], exact, atol=1e-6)
