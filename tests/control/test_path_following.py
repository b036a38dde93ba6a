"""Path following and tracking of one underactuated AUV (stlplan.control.path_following):
the Lyapunov function of the backstepping design is non-increasing along the
simulated closed loop, the path error (by geometry) decays, r_d' matches the
derivative of r_d along the simulated motion, and the temporal assignment is met."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.control import path_following as pf
from stlplan.control import paths as P
from stlplan.control.coordinated_paths import Vehicle, path_errors, simulate, stack_params
from stlplan.dynamics.auv import derivative

CASES = {
    "line": (P.line((0, 0), (100, 0)), (0, -5, 0.3, 1.0, 0, 0)),
    "circle": (P.circle((0, 0), 15), (0, -10, 0, 1, 0, 0)),
    "bezier": (P.bezier([(0, 0), (30, 0), (45, 30), (80, 30)]), (0, -3, 0, 1, 0, 0)),
}


@pytest.mark.parametrize("name", CASES)
def test_lyapunov_function_never_increases_and_the_path_error_decays(name):
    path, start = CASES[name]
    run = simulate([Vehicle("a", path, start, 1.5)], 12, 0.1)
    V = run.V[:, 0]
    assert V[0] > 10
    assert np.diff(V).max() <= 1e-6 * V[0], np.diff(V).max()    # integration error only
    assert V[-1] < 1e-6 * V[0]
    err = path_errors(run, [path])[:, 0]
    assert err[0] > 2.5 and err[-1] < 0.005


def test_yaw_rate_reference_derivative_matches_the_motion():
    """r_d' (central difference along the model's flow) against r_d differenced along
    the actual closed-loop derivative."""
    path, start = CASES["bezier"]
    p, g = stack_params([Vehicle("a", path, start, 1.5)]), pf.FollowGains()
    rng = np.random.default_rng(0)
    for _ in range(5):
        st = np.array([[rng.uniform(0, 40), rng.uniform(-4, 4), rng.uniform(-0.5, 0.5),
                        rng.uniform(0.5, 2), rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2)]])
        s = path.project(st[:, :2])
        u_d = np.array([1.5])
        c = pf.control(p, g, st, s, u_d, [path])
        eps = 1e-6
        c2 = pf.control(p, g, st + eps * derivative(st, c.tau, p), s + eps * c.frame.s_dot,
                        u_d, [path])
        measured = (c2.frame.r_d - c.frame.r_d) / eps
        # what the controller used: solve tau_r's law for r_d'
        used = ((c.tau[:, 1] + p.m_uv * st[:, 3] * st[:, 4]
                 - (p.d_r + p.d_rr * np.abs(st[:, 5])) * st[:, 5]) / p.m_r
                + g.k_r * c.z + c.frame.a * c.frame.e / g.gamma)
        assert np.allclose(used, measured, rtol=1e-3, atol=1e-4)


def test_path_tracking_meets_the_temporal_assignment():
    path = P.line((0, 0), (200, 0))
    v = Vehicle("a", path, (0, -3, 0, 0.5, 0, 0), 1.2, track=True, s0=6.0)
    run = simulate([v], 25, 0.1)
    s_real = path.project(run.states[:, 0, :2])
    lag = 6.0 + 1.2 * run.times - s_real
    assert abs(lag[0]) > 5
    assert abs(lag[-1]) < 0.15 and abs(lag[-1]) < abs(lag[len(lag) // 2])
    assert path_errors(run, [path])[-1, 0] < 0.01


def test_smooth_transition_from_fully_to_underactuated_keeps_V_decreasing():
    """Starting slowly (0.2 m/s): below U_low the sway thruster works, above U_high it
    is off; the same V decreases throughout, the thruster is really used (less
    side-slip than without it) and unused at speed."""
    path, _ = CASES["line"]
    start = (0, -4, 0.5, 0.2, 0.0, 0.0)
    runs = {tr: simulate([Vehicle("a", path, start, 1.5)], 12, 0.1,
                         gains=pf.FollowGains(transition=tr)) for tr in [(0.3, 0.9), None]}
    run = runs[(0.3, 0.9)]
    V = run.V[:, 0]
    assert np.diff(V).max() <= 1e-6 * V[0]
    tau_v = run.inputs[:, 0, 2]
    assert np.abs(tau_v[:10]).max() > 1
    assert np.all(tau_v[run.states[:, 0, 3] > 0.9 + 1e-9] == 0)
    early = slice(0, 5)                      # the first 0.5 s, below U_low
    assert (np.abs(run.states[early, 0, 4]).max()
            < 0.5 * np.abs(runs[None].states[early, 0, 4]).max())
    assert path_errors(run, [path])[-1, 0] < 0.01


def test_transition_weight_is_a_smooth_step():
    w = pf.transition_weight(np.array([0.0, 0.3, 0.6, 0.9, 2.0]), 0.3, 0.9)
    assert w == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0])
    assert np.all(np.diff(pf.transition_weight(np.linspace(0, 1, 101), 0.3, 0.9)) <= 0)
