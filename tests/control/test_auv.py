"""The AUV model (stlplan.dynamics.auv) against an independent integration: the
seed's equations written out again here, integrated by scipy's solve_ivp."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlplan.dynamics.auv import REMUS, AUVParams, derivative, rk4_step
from stlplan.errors import StlplanError


def _oracle(t, x, tau_u, tau_r, P):
    """Xiang, Lapierre, Jouvencel's horizontal AUV model, written independently."""
    X, Y, psi, u, v, r = x
    m_u, m_v, m_r = P["m_u"], P["m_v"], P["m_r"]
    du = (P["d_u"] + P["d_uu"] * abs(u)) * u
    dv = (P["d_v"] + P["d_vv"] * abs(v)) * v
    dr = (P["d_r"] + P["d_rr"] * abs(r)) * r
    return [u * np.cos(psi) - v * np.sin(psi), u * np.sin(psi) + v * np.cos(psi), r,
            (tau_u + m_v * v * r - du) / m_u,
            (-m_u * u * r - dv) / m_v,
            (tau_r + (m_u - m_v) * u * v - dr) / m_r]


@pytest.mark.parametrize("seed", range(2))
def test_rk4_matches_solve_ivp_for_random_states_and_inputs(seed):
    rng = np.random.default_rng(seed)
    P = dict(REMUS, d_u=rng.uniform(0, 5), d_v=rng.uniform(0, 50), d_r=rng.uniform(0, 5))
    p = AUVParams(**P)
    n = 3
    x0 = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-3, 3, n),
                          rng.uniform(0, 2, n), rng.uniform(-0.3, 0.3, n),
                          rng.uniform(-0.5, 0.5, n)])
    tau = np.column_stack([rng.uniform(0, 30, n), rng.uniform(-10, 10, n)])
    x, h, T = x0.copy(), 0.02, 3.0
    for _ in range(round(T / h)):
        x = rk4_step(x, tau, p, h)
    for i in range(n):
        ref = solve_ivp(_oracle, (0, T), x0[i], args=(tau[i, 0], tau[i, 1], P),
                        rtol=1e-9, atol=1e-9).y[:, -1]
        assert np.allclose(x[i], ref, atol=1e-6), (i, x[i], ref)


def test_derivative_is_vectorised_and_per_vehicle_parameters_apply():
    a, b = AUVParams(), AUVParams(m_u=20.0)
    x = np.array([[0, 0, 0.3, 1.0, 0.1, 0.05]] * 2)
    tau = np.array([[10.0, 1.0]] * 2)
    both = AUVParams(**{k: np.array([getattr(a, k), getattr(b, k)]) for k in REMUS})
    d = derivative(x, tau, both)
    assert np.allclose(d[0], derivative(x[:1], tau[:1], a)[0])
    assert np.allclose(d[1], derivative(x[:1], tau[:1], b)[0])
    assert not np.allclose(d[0], d[1])


def test_no_sway_actuator_sway_is_driven_by_the_turn_only():
    """With tau_v = 0, v' = -(m_u u r + d_v(v) v) / m_v: turning makes side-slip."""
    p = AUVParams()
    d = derivative(np.array([[0, 0, 0, 1.5, 0, 0.2]]), np.array([[0.0, 0.0]]), p)
    assert d[0, 4] == pytest.approx(-p.m_u * 1.5 * 0.2 / p.m_v)
    assert p.m_uv == pytest.approx(REMUS["m_u"] - REMUS["m_v"])


@pytest.mark.parametrize("bad, message", [({"m_u": 0.0}, "positive"),
                                          ({"d_v": -1.0}, ">= 0"),
                                          ({"m_u": 70.0}, "m_v > m_u"),
                                          ({"m_r": float("nan")}, "finite")])
def test_bad_parameters_are_refused(bad, message):
    with pytest.raises(StlplanError, match=message):
        AUVParams(**bad)
