"""Event triggers (stlplan.control.triggers) on hand-made plans, checked against the test's
own reference and simulations: the state rule on the tracking error, the tube trigger's
dwell (its minimum inter-event time), its refusal, and the exact parabola heading."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.control.controllers import make_controller
from stlplan.control.plants import make_plant
from stlplan.control.reference import Reference, tracking_error
from stlplan.control.simulate import rk4_step
from stlplan.control.track import SimulateOptions, bind_tube, initial_state, simulate, track
from stlplan.control.triggers import Context, StateDeviation, Tube, parse_trigger
from stlplan.errors import StlplanError
from stlplan.results import Plan, Trajectory

H = 0.01                     # simulation step at the default 100 Hz


def di_plan(acc: np.ndarray, dt: float = 1.0, v0=(0.0, 0.0), p0=(0.0, 0.0)) -> Plan:
    """A double-integrator plan with the piecewise-constant accelerations ``acc`` (N, 2),
    integrated exactly (the parabola the reference follows)."""
    p, v = [np.array(p0, float)], [np.array(v0, float)]
    for a in acc:
        p.append(p[-1] + v[-1] * dt + 0.5 * a * dt ** 2)
        v.append(v[-1] + a * dt)
    states = np.column_stack([np.array(p), np.array(v)])
    tr = Trajectory("r", dt * np.arange(len(acc) + 1), ("x", "y", "vx", "vy"), states,
                    ("ax", "ay"), np.asarray(acc, float))
    return Plan("m", "milp", "optimal", (tr,))


def parabola(plan: Plan, t: np.ndarray) -> np.ndarray:
    """The test's own reference positions (T, 2): p_k + v_k s + a_k s^2 / 2."""
    tr = plan.trajectories[0]
    dt = tr.times[1] - tr.times[0]
    k = np.minimum((t // dt).astype(int), len(tr.inputs) - 1)
    s = (t - k * dt)[:, None]
    return tr.states[k, :2] + tr.states[k, 2:] * s + 0.5 * tr.inputs[k] * s ** 2


def gaps(fired: np.ndarray) -> np.ndarray:
    """Every inter-event time (s) of every run and agent of a (K, R, A) fired mask."""
    out = [np.diff(np.flatnonzero(fired[:, r, a])) * H
           for r in range(fired.shape[1]) for a in range(fired.shape[2])]
    return np.concatenate(out) if out else np.zeros(0)


def turning_plan(rng: np.random.Generator, n: int = 8) -> Plan:
    """Random accelerations (|a| <= 0.4) after a start from rest: a plan that turns."""
    return di_plan(rng.uniform(-0.4, 0.4, (n, 2)))


def context(x, x_ref_p, e_k, plant) -> Context:
    x = np.asarray(x, float)[None, None]
    return Context(0, 0.0, np.zeros((1, 1)), x, H,
                   tracking_error(x, _point(x_ref_p), plant.state_names),
                   np.asarray(e_k, float)[None, None], np.zeros((1, 1, plant.m)), plant,
                   np.asarray(x_ref_p, float)[None])


def _point(p):
    from stlplan.control.reference import RefPoint
    return RefPoint(np.asarray(p, float)[None], np.zeros((1, 2)), np.zeros((1, 2)),
                    np.zeros(1), np.zeros(1))


def test_state_rule_measures_the_tracking_error_not_the_state():
    """Issue 13: the rule ||x - x_k|| > delta missed a reference leaving a robot at rest.
    Written on the error e = x - x_r it fires exactly when the error has changed by
    more than delta, whether the robot or the reference moved."""
    plant = make_plant("omni")
    trig = StateDeviation(0.05)
    at_rest = [0.0, 0.0, 0.0]
    # the robot has not moved, the reference has left by 0.06 m: fire
    assert trig.fire(context(at_rest, [0.06, 0.0], [0.0, 0.0, 0.0], plant)).all()
    # both moved by 0.3 m together: the error is unchanged, nothing to do
    moved = [0.3, 0.0, 0.0]
    assert not trig.fire(context(moved, [0.3, 0.0], [0.0, 0.0, 0.0], plant)).any()
    # the heading error is wrapped: 2 pi - 0.01 rad away is 0.01 rad
    turned = [0.0, 0.0, 2 * np.pi - 0.01]
    assert not trig.fire(context(turned, [0.0, 0.0], [0.0, 0.0, 0.0], plant)).any()


def test_state_trigger_follows_a_reference_that_leaves_a_robot_at_rest():
    """The seed symptom (omni robot, a plan starting from rest): the old trigger held the
    zero input of t = 0 until the next plan sample (0.28 m here, 23 updates). Now it
    does as well as a periodic trigger with as many updates (periodic:0.5: 6, 0.106 m)."""
    plan = di_plan(np.array([[0.4, 0.4], [0.0, 0.0], [-0.4, -0.4]]))
    ex = track(plan, plant="omni", trigger="state:0.05")
    ref = parabola(plan, ex.trajectories[0].times)
    own = np.linalg.norm(ex.trajectories[0].states[:, :2] - ref, axis=1).max()
    assert own == pytest.approx(ex.max_deviation, abs=1e-9)
    periodic = track(plan, plant="omni", trigger="periodic:0.5")
    assert ex.n_updates <= periodic.n_updates
    assert ex.max_deviation <= 1.05 * periodic.max_deviation


def test_state_trigger_is_quiet_while_the_error_does_not_change():
    """A straight line at constant speed, started on it: the held input is exact, so one
    update (the first) is all it takes; the old heartbeat updated at every plan sample."""
    plan = di_plan(np.zeros((6, 2)), v0=(0.3, 0.1))
    ex = track(plan, plant="omni", trigger="state:0.05", disturbance=0.0)
    assert ex.n_updates == 1 and ex.max_deviation < 1e-9


def test_parabola_heading_is_the_velocity_direction():
    plan = turning_plan(np.random.default_rng(3))
    ref = Reference.from_trajectories(plan.trajectories)
    t = np.linspace(0, ref.end, 2001)
    r = ref.sample(t)
    speed = np.linalg.norm(r.v[:, 0], axis=1)
    fast = speed >= 0.06
    assert fast.mean() > 0.5
    direction = np.arctan2(r.v[:, 0, 1], r.v[:, 0, 0])
    np.testing.assert_allclose(np.cos(r.theta[fast, 0] - direction[fast]), 1.0, atol=1e-12)
    # omega_r is the heading's rate: compare with central differences where both
    # neighbours are fast and on the same parabola
    ok = fast[1:-1] & fast[:-2] & fast[2:]
    ok &= np.floor(t[:-2] / ref.dt) == np.floor(t[2:] / ref.dt)
    fd = (np.unwrap(r.theta[:, 0])[2:] - np.unwrap(r.theta[:, 0])[:-2]) / (t[2:] - t[:-2])
    np.testing.assert_allclose(r.omega[1:-1, 0][ok], fd[ok], atol=2e-3)


def test_continuous_feedback_follows_a_turning_parabola_closely():
    """With the sampled path heading the Lyapunov law lagged every turn of the parabola
    (0.18 m on the seed plan even with continuous feedback, which made tube:0.25 refuse);
    with the exact heading the continuous loop stays within centimetres."""
    rng = np.random.default_rng(5)
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    for _ in range(2):
        plan = di_plan(np.vstack([[[0.3, 0.3]], rng.uniform(-0.3, 0.3, (5, 2))]))
        ref = Reference.from_trajectories(plan.trajectories)
        x0 = initial_state(plant, plan.trajectories, ref)
        runs = simulate(ref, plant, law, parse_trigger("continuous", H), x0=x0)
        assert runs.deviation().max() < 0.02


@pytest.mark.parametrize("seed", range(2))
def test_tube_trigger_never_updates_sooner_than_its_dwell(seed):
    """Random turning plans, tube widths and disturbance bounds, 4 disturbed runs each:
    every inter-event time (from the fired steps) is at least the dwell, which is
    positive; the tube verdict is the test's own deviation."""
    rng = np.random.default_rng(100 + seed)
    plan = turning_plan(rng, 6)
    eps, w = rng.uniform(0.15, 0.4), rng.uniform(0.0, 0.3)
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    ref = Reference.from_trajectories(plan.trajectories)
    x0 = initial_state(plant, plan.trajectories, ref)
    runs = simulate(ref, plant, law, Tube(eps), SimulateOptions(runs=4, disturbance=w, seed=seed),
                    x0=x0)
    tau = runs.trigger.dwell
    assert tau > 0
    g = gaps(runs.fired)
    assert len(g) and g.min() >= tau - 1e-9
    own = np.linalg.norm(runs.X[:, :, 0, :2] - parabola(plan, runs.times)[:, None], axis=-1)
    np.testing.assert_allclose(own, runs.deviation()[:, :, 0], atol=1e-9)
    assert runs.fired.sum() / 4 < 0.05 * len(runs.times)


def test_tube_is_not_refused_for_a_disturbance_that_continuous_feedback_rejects():
    """Issue 13: tube:0.25 with |w| <= 0.2 was refused as "too narrow" although the loop
    stays inside. The refusal now needs d_c + s_1 >= epsilon; this run is judged by its
    own deviation."""
    plan = turning_plan(np.random.default_rng(8))
    ex = track(plan, plant="unicycle", trigger="tube:0.25", disturbance=0.2, tube=0.25, seed=2)
    ref = parabola(plan, ex.trajectories[0].times)
    own = np.linalg.norm(ex.trajectories[0].states[:, :2] - ref, axis=1).max()
    assert ex.within_tube is bool(own <= 0.25)
    assert ex.within_tube


def _own_continuous_deviation(plan: Plan, plant, law, x0: np.ndarray) -> float:
    """The test's own continuous-feedback loop: the law every step, RK4, no disturbance."""
    ref = Reference.from_trajectories(plan.trajectories)
    x, worst = x0.copy(), 0.0
    for j in range(int(round(ref.end / H))):
        worst = max(worst, float(np.linalg.norm(x[:, :2] - ref.at(j * H).p, axis=1).max()))
        x = rk4_step(plant, x, law(x, ref.at(j * H)), H)
    return max(worst, float(np.linalg.norm(x[:, :2] - ref.at(ref.end).p, axis=1).max()))


def test_a_tube_refusal_is_true():
    """A unicycle started facing away from its plan: even continuous feedback leaves the
    narrow tube, so the refusal is right; a tube wider than that is accepted."""
    plan = di_plan(np.array([[0.3, 0.0], [0.0, 0.0], [-0.3, 0.0]]))
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    ref = Reference.from_trajectories(plan.trajectories)
    x0 = initial_state(plant, plan.trajectories, ref)
    x0[:, 2] = np.pi / 2                              # facing away from the motion
    d_c = _own_continuous_deviation(plan, plant, law, x0)
    assert d_c > 0.02
    with pytest.raises(StlplanError, match="too narrow") as err:
        bind_tube(Tube(d_c * 0.9), ref, plant, law, 100.0, ref.end, x0, 0.0)
    assert f"{d_c:.3g} m" in str(err.value)
    bound = bind_tube(Tube(d_c * 1.5), ref, plant, law, 100.0, ref.end, x0, 0.0)
    assert bound.twin_deviation == pytest.approx(d_c, abs=1e-9)
    assert d_c < bound.level < d_c * 1.5 and bound.dwell > 0
