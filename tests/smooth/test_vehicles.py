"""Nonlinear vehicle models (stlplan.smooth.vehicles): the numpy and casadi right-hand
sides agree, the quadrotor linearises to the MILP's hover matrices, bad models fail
clearly."""

import numpy as np
import pytest

from stlplan.dynamics.models import MODELS, resolve_model
from stlplan.errors import StlplanError
from stlplan.smooth.vehicles import VEHICLES, vehicle


def _make(name):
    params, sig = resolve_model(name, {})
    return vehicle(name, params, sig.states, sig.inputs)


@pytest.mark.parametrize("name", VEHICLES)
def test_numpy_and_casadi_agree(name):
    import casadi
    v = _make(name)
    rng = np.random.default_rng(3)
    x_sym, u_sym = casadi.MX.sym("x", len(v.states)), casadi.MX.sym("u", len(v.inputs))
    f = casadi.Function("f", [x_sym, u_sym], [v.f_casadi(x_sym, u_sym)])
    for _ in range(20):
        x, u = rng.normal(size=len(v.states)), rng.normal(size=len(v.inputs))
        np.testing.assert_allclose(np.asarray(f(x, u)).ravel(), v.f(x, u), atol=1e-12)


def test_unicycle_equations():
    v = _make("unicycle")
    np.testing.assert_allclose(v.f(np.array([0, 0, np.pi / 2]), np.array([2.0, 0.3])),
                               [0.0, 2.0, 0.3], atol=1e-12)


def test_fixed_wing_speed_is_constant_and_turn_rate_bounded():
    params, sig = resolve_model("fixed_wing", {"speed": 1.5, "max_turn_rate": 0.5})
    v = vehicle("fixed_wing", params, sig.states, sig.inputs)
    rng = np.random.default_rng(0)
    for th in rng.uniform(-5, 5, 10):
        d = v.f(np.array([0.0, 0.0, th]), np.array([0.2]))
        assert abs(np.hypot(d[0], d[1]) - 1.5) < 1e-12
    assert v.builtin_bounds["omega"] == (-0.5, 0.5)


def test_quadrotor_linearises_to_the_hover_matrices():
    params, _ = resolve_model("quadrotor_hover", {})
    v = _make("quadrotor_hover")
    A, B, _, _ = MODELS["quadrotor_hover"].matrices(params)
    x0, u0 = np.zeros(10), np.array([params["mass"] * params["g"], 0.0, 0.0])
    h = 1e-6
    J_x = np.column_stack([(v.f(x0 + h * e, u0) - v.f(x0 - h * e, u0)) / (2 * h)
                           for e in np.eye(10)])
    J_u = np.column_stack([(v.f(x0, u0 + h * e) - v.f(x0, u0 - h * e)) / (2 * h)
                           for e in np.eye(3)])
    np.testing.assert_allclose(J_x, A, atol=1e-6)
    np.testing.assert_allclose(J_u, B, atol=1e-6)
    np.testing.assert_allclose(v.f(x0, u0), 0.0, atol=1e-12)       # hover is an equilibrium


def test_unknown_model_is_a_clear_error():
    params, sig = resolve_model("omni", {})
    with pytest.raises(StlplanError, match="no nonlinear model for 'omni'"):
        vehicle("omni", params, sig.states, sig.inputs)


def test_fixed_wing_bad_parameter_is_refused():
    with pytest.raises(StlplanError, match="max_turn_rate"):
        resolve_model("fixed_wing", {"max_turn_rate": -1.0})
