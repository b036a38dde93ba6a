"""Plants, RK4 and the simulation helpers (stlplan.control.plants, .simulate)."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.control.plants import PLANTS, make_plant, omni_geometry
from stlplan.control.simulate import Disturbance, rk4_step, simulate_open_loop
from stlplan.errors import StlplanError


def test_omni_wheels_invert_the_kinematics():
    p = PLANTS["omni"]()
    rng = np.random.default_rng(0)
    theta = rng.uniform(-np.pi, np.pi, 50)
    vel = rng.normal(size=(50, 3))
    x = np.column_stack([np.zeros(50), np.zeros(50), theta])
    np.testing.assert_allclose(p.f(x, p.wheels(theta, vel)), vel, atol=1e-12)


def test_omni_geometry_is_the_seed_matrix():
    B = omni_geometry(0.2)
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    np.testing.assert_allclose(B, [[0, c, -c], [-1, s, s], [0.2, 0.2, 0.2]])
    # equal wheel speeds turn the robot in place at R w / L
    p = PLANTS["omni"](R=0.02, L=0.2)
    np.testing.assert_allclose(p.f(np.zeros(3), np.full(3, 5.0)), [0, 0, 0.02 * 5 / 0.2],
                               atol=1e-12)


def test_rk4_unicycle_circle_is_fourth_order():
    p = PLANTS["unicycle"]()
    v, om, T = 1.0, 0.5, 2.0
    exact = np.array([v / om * np.sin(om * T), v / om * (1 - np.cos(om * T)), om * T])
    errs = []
    for steps in (10, 20):
        x = np.zeros(3)
        for _ in range(steps):
            x = rk4_step(p, x, np.array([v, om]), T / steps)
        errs.append(np.linalg.norm(x - exact))
    assert errs[1] < errs[0] / 12          # ~16 for a fourth-order method


def test_vectorised_over_runs_equals_one_by_one():
    p = PLANTS["double_integrator"]()
    rng = np.random.default_rng(1)
    x, u, w = rng.normal(size=(5, 4)), rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    together = rk4_step(p, x, u, 0.1, w)
    for i in range(5):
        np.testing.assert_allclose(together[i], rk4_step(p, x[i], u[i], 0.1, w[i]))


def test_disturbance_is_bounded_and_reproducible():
    d = Disturbance(0.3, seed=7)
    a = np.array([d.sampler(20, 2)(k) for k in range(100)])
    b = np.array([d.sampler(20, 2)(k) for k in range(100)])
    assert np.linalg.norm(a, axis=-1).max() <= 0.3
    assert np.linalg.norm(a, axis=-1).max() > 0.25       # it does use the ball
    np.testing.assert_array_equal(a, b)
    c = np.array([Disturbance(0.3, seed=8).sampler(20, 2)(k) for k in range(100)])
    assert not np.array_equal(a, c)


def test_disturbance_moves_a_plant_by_at_most_its_bound():
    p = PLANTS["unicycle"]()
    xs = simulate_open_loop(p, np.zeros((30, 3)), np.zeros((100, 30, 2)), 0.01,
                            Disturbance(0.2, seed=3))
    assert np.linalg.norm(xs[-1, :, :2], axis=-1).max() <= 0.2 * 1.0 + 1e-12


def test_unknown_plant_and_parameters():
    with pytest.raises(StlplanError, match="known plants"):
        make_plant("boat")
    with pytest.raises(StlplanError, match="plant omni"):
        make_plant("omni", radius=3)
    with pytest.raises(StlplanError, match="R > 0"):
        make_plant("omni", R=-1)
