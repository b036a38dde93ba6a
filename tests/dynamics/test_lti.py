"""Exact zero-order-hold discretisation against closed forms and an ODE solver."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlplan.dynamics.lti import zoh
from stlplan.dynamics.models import MODELS


def test_double_integrator_matches_the_closed_form():
    A, B, c, discrete = MODELS["double_integrator"].matrices({"dim": 2})
    d = zoh(A, B, c, 0.5)
    x, u = np.array([1.0, 2.0, 0.3, -0.4]), np.array([0.7, -1.1])
    p, v = x[:2], x[2:]
    expected = np.concatenate([p + 0.5 * v + 0.5 * u * 0.25, v + 0.5 * u])
    assert not discrete
    np.testing.assert_allclose(d.step(x, u), expected, atol=1e-12)


@pytest.mark.parametrize("model", ["quadrotor_hover", "single_integrator", "double_integrator"])
def test_zoh_matches_integrating_the_ode(model):
    spec = MODELS[model]
    A, B, c, _ = spec.matrices(spec.defaults)
    rng = np.random.default_rng(3)
    x0, u = rng.normal(size=A.shape[0]), rng.normal(size=B.shape[1])
    sol = solve_ivp(lambda t, x: A @ x + B @ u + c, (0, 0.3), x0, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(zoh(A, B, c, 0.3).step(x0, u), sol.y[:, -1], atol=1e-8)


def test_quadrotor_hovers_at_weight_thrust():
    spec = MODELS["quadrotor_hover"]
    params = {**spec.defaults, "mass": 1.5}
    A, B, c, _ = spec.matrices(params)
    d = zoh(A, B, c, 0.5)
    np.testing.assert_allclose(d.step(np.zeros(10), np.array([1.5 * 9.81, 0, 0])), 0, atol=1e-12)
    assert d.step(np.zeros(10), np.array([2 * 9.81, 0, 0]))[7] > 0   # more thrust climbs


@pytest.mark.parametrize("value", ["0.5", "-1", "1e-9", "2"])
def test_lti_discrete_must_be_0_or_1(value):
    """Issue 18: `discrete = 0.5` (or -1, 1e-9) used to be taken as discrete silently;
    the loader now refuses it at the parameter, exit 2 from the CLI."""
    from stlplan.errors import SpecError
    from stlplan.mission.loader import loads_mission
    text = ("mission t\ntime step 1 horizon 2\nworkspace box(0, 10, 0, 10)\n"
            f"agent r : lti(A = [[0, 1], [0, 0]], B = [[0], [1]], discrete = {value}) {{\n"
            "  start (1, 1)\n}\nrequire go: F r.x >= 1\n")
    with pytest.raises(SpecError, match="'discrete' of lti must be 0 .no. or 1 .yes.") as e:
        loads_mission(text)
    assert e.value.loc is not None and e.value.loc.line == 4
    for ok in ("0", "1"):
        m = loads_mission(text.replace(f"discrete = {value}", f"discrete = {ok}"))
        assert MODELS["lti"].matrices(m.agents[0].params)[3] is (ok == "1")
