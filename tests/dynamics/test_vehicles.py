"""The one definition per vehicle (stlplan.dynamics.vehicles) against independent
oracles: central finite differences of f for the Jacobians, fine RK4 integration of f
and the circle's closed form for the exact steps, and the flat outputs integrated back
to the path they came from."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.dynamics import vehicles as vm
from stlplan.dynamics.models import MODELS, resolve_model
from stlplan.errors import StlplanError

FD = 1e-6


def _model(name: str) -> vm.VehicleModel:
    params, _ = resolve_model(name, {})
    return vm.vehicle_model(name, params)


def _sample(model: vm.VehicleModel, rng: np.random.Generator, k: int):
    """k random states and inputs (unit quaternions for the rigid body; speeds of a few
    m/s for the AUV, whose quadratic damping is large)."""
    x = rng.normal(size=(k, model.n))
    u = rng.normal(size=(k, model.m))
    if model.name == "rigid_body":
        x[:, 2:6] /= np.linalg.norm(x[:, 2:6], axis=1, keepdims=True)
    if model.name == "quadrotor_hover":
        u[:, 0] = 9.81 + rng.normal(size=k)
    return x, u


def _central(fun, z: np.ndarray, width: int) -> np.ndarray:
    """(k, n, width): central differences of fun at the rows of z (k, width)."""
    cols = [(fun(z + FD * e) - fun(z - FD * e)) / (2 * FD) for e in np.eye(width)]
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("name", sorted(vm.VEHICLES))
def test_jacobians_are_the_finite_differences_of_f(name):
    model = _model(name)
    rng = np.random.default_rng(sum(map(ord, name)))
    x, u = _sample(model, rng, 25)
    A, B = model.jacobians(x, u)
    assert A.shape == (25, model.n, model.n) and B.shape == (25, model.n, model.m)
    scale = 1.0 + np.abs(model.f(x, u)).max()
    np.testing.assert_allclose(A, _central(lambda z: model.f(z, u), x, model.n),
                               atol=1e-6 * scale * 100)
    np.testing.assert_allclose(B, _central(lambda z: model.f(x, z), u, model.m),
                               atol=1e-6 * scale * 100)


@pytest.mark.parametrize("name", sorted(vm.VEHICLES))
def test_f_is_vectorised_over_leading_axes(name):
    model = _model(name)
    x, u = _sample(model, np.random.default_rng(5), 6)
    together = model.f(x.reshape(2, 3, -1), u.reshape(2, 3, -1)).reshape(6, -1)
    for i in range(6):
        np.testing.assert_allclose(together[i], model.f(x[i], u[i]), rtol=1e-13, atol=1e-13)
    # leading axes that only broadcast: (2, 3, n) states with (3, m) inputs, and one
    # state with many inputs
    mixed = model.f(x.reshape(2, 3, -1), u[:3])
    for i in range(6):
        np.testing.assert_allclose(mixed.reshape(6, -1)[i], model.f(x[i], u[i % 3]),
                                   rtol=1e-13, atol=1e-13)
    fan = model.f(x[0], u)
    for i in range(6):
        np.testing.assert_allclose(fan[i], model.f(x[0], u[i]), rtol=1e-13, atol=1e-13)


def _rk4(model: vm.VehicleModel, x: np.ndarray, u: np.ndarray, h: float, n: int) -> np.ndarray:
    """An independent fine integration of f (classical RK4, n substeps)."""
    dt = h / n
    for _ in range(n):
        k1 = model.f(x, u)
        k2 = model.f(x + dt / 2 * k1, u)
        k3 = model.f(x + dt / 2 * k2, u)
        k4 = model.f(x + dt * k3, u)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("name", ["unicycle", "fixed_wing", "single_integrator",
                                  "double_integrator"])
def test_exact_step_is_the_integrated_flow(name):
    model = _model(name)
    rng = np.random.default_rng(11)
    x, u = _sample(model, rng, 20)
    u[:5, -1] = 0.0                       # straight lines too
    u[5:10, -1] *= 20.0                   # and turns of many radians in one step
    h = 0.7
    np.testing.assert_allclose(model.step(x, u, h), _rk4(model, x, u, h, 4000), atol=1e-9)


def test_unicycle_at_constant_speed_and_turn_rate_runs_on_its_circle():
    """Closed form: centre c = p0 + (v/w) (-sin th0, cos th0), radius v / |w|."""
    uni = vm.Unicycle()
    rng = np.random.default_rng(2)
    for _ in range(10):
        x0 = rng.normal(size=3)
        v, w = rng.uniform(0.2, 2.0), rng.choice([-1, 1]) * rng.uniform(0.1, 3.0)
        t = np.linspace(0.0, 2 * np.pi / abs(w), 9)
        th = x0[2] + w * t
        circle = np.column_stack([x0[0] + v / w * (np.sin(th) - np.sin(x0[2])),
                                  x0[1] - v / w * (np.cos(th) - np.cos(x0[2])), th])
        np.testing.assert_allclose(uni.step(x0, np.array([v, w]), t), circle, atol=1e-12)
        T = t[3]
        np.testing.assert_allclose(_rk4(uni, x0, np.array([v, w]), T, 2000), circle[3],
                                   atol=1e-10)


def test_unicycle_step_jacobians_are_finite_differences_of_the_step():
    uni = vm.Unicycle()
    rng = np.random.default_rng(4)
    x, u = rng.normal(size=(30, 3)), rng.normal(size=(30, 2))
    u[:6, 1] = rng.normal(size=6) * 1e-3       # near-straight: the series branch
    u[6:10, 1] = 0.0
    h = 0.4
    A, B = uni.step_jacobians(x, u, h)
    np.testing.assert_allclose(A, _central(lambda z: uni.step(z, u, h), x, 3), atol=1e-8)
    np.testing.assert_allclose(B, _central(lambda z: uni.step(x, z, h), u, 2), atol=1e-8)


def test_unicycle_linearisation_is_the_first_order_expansion():
    uni = vm.Unicycle()
    for th in np.linspace(-2 * np.pi, 2 * np.pi, 9):
        A, B, c = uni.linearise(th, 1.3)
        x0, u0 = np.array([0.0, 0.0, th]), np.array([1.3, 0.0])
        np.testing.assert_allclose(A @ x0 + B @ u0 + c, uni.f(x0, u0), atol=1e-12)
        dx, du = np.array([0.1, -0.2, 1e-4]), np.array([0.05, 0.3])
        np.testing.assert_allclose(A @ (x0 + dx) + B @ (u0 + du) + c,
                                   uni.f(x0 + dx, u0 + du), atol=1e-3)


def test_milp_linearisations_come_from_the_vehicle():
    params, _ = resolve_model("unicycle", {"headings": 4, "speed": 0.7})
    lin = MODELS["unicycle"].linearisations(params)
    assert len(lin) == 8
    for th, A, B, c in lin:
        x0, u0 = np.array([0.0, 0.0, th]), np.array([0.7, 0.0])
        J_x = _central(lambda z, u0=u0: vm.Unicycle().f(z, u0[None]), x0[None], 3)[0]
        J_u = _central(lambda z, x0=x0: vm.Unicycle().f(x0[None], z), u0[None], 2)[0]
        np.testing.assert_allclose(A, J_x, atol=1e-8)
        np.testing.assert_allclose(B, J_u, atol=1e-8)
        np.testing.assert_allclose(A @ x0 + B @ u0 + c, vm.Unicycle().f(x0, u0), atol=1e-12)


def test_quadrotor_hover_is_its_jacobian_at_hover():
    q = vm.Quadrotor(mass=0.7, Ix=0.02, Iy=0.03, g=9.81)
    A, B, c = q.hover()
    x0, u0 = np.zeros(10), np.array([0.7 * 9.81, 0.0, 0.0])
    Aj, Bj = q.jacobians(x0, u0)
    np.testing.assert_allclose(A, Aj, atol=1e-12)
    np.testing.assert_allclose(B, Bj, atol=1e-12)
    np.testing.assert_allclose(A @ x0 + B @ u0 + c, q.f(x0, u0), atol=1e-12)


def test_flat_outputs_integrate_back_to_the_path():
    """Heading, speed and turn rate from the derivatives of a curved path; the unicycle
    driven by them (fine RK4 of f) retraces the path."""
    t = np.linspace(0.0, 2.0, 2001)
    p = np.column_stack([t + 0.3 * t ** 2, 0.5 * np.sin(1.5 * t)])
    dp = np.column_stack([1 + 0.6 * t, 0.75 * np.cos(1.5 * t)])
    ddp = np.column_stack([np.full_like(t, 0.6), -1.125 * np.sin(1.5 * t)])
    theta, v, omega = vm.Unicycle.flat(dp, ddp)
    uni = vm.Unicycle()
    x = np.array([p[0, 0], p[0, 1], theta[0]])
    h = t[1] - t[0]
    for k in range(len(t) - 1):        # RK4 with the inputs at the stage times
        um, ue = (np.array([np.interp(t[k] + s, t, v), np.interp(t[k] + s, t, omega)])
                  for s in (h / 2, h))
        us = np.array([v[k], omega[k]])
        k1 = uni.f(x, us)
        k2 = uni.f(x + h / 2 * k1, um)
        k3 = uni.f(x + h / 2 * k2, um)
        k4 = uni.f(x + h * k3, ue)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, [p[-1, 0], p[-1, 1], theta[-1]], atol=1e-5)


def test_omni_wheels_invert_f():
    o = vm.Omni(R=0.03, L=0.25)
    rng = np.random.default_rng(9)
    theta, vel = rng.uniform(-4, 4, 40), rng.normal(size=(40, 3))
    x = np.column_stack([np.zeros(40), np.zeros(40), theta])
    np.testing.assert_allclose(o.f(x, o.wheels(theta, vel)), vel, atol=1e-12)


def test_signatures_match_the_mission_models():
    """A vehicle's state and input names are those a mission's bounds and formulas use."""
    for name in vm.VEHICLES:
        params, sig = resolve_model(name, {})
        model = vm.vehicle_model(name, params)
        assert (model.states, model.inputs) == (sig.states, sig.inputs), name
    params, sig = resolve_model("double_integrator", {"dim": 3})
    model = vm.vehicle_model("double_integrator", params)
    assert (model.states, model.inputs) == (sig.states, sig.inputs)


def test_bad_vehicle_names_and_parameters_are_clear_errors():
    with pytest.raises(StlplanError, match="no vehicle model 'lti'.*unicycle"):
        vm.vehicle_model("lti", {})
    with pytest.raises(StlplanError, match="R > 0"):
        vm.vehicle_model("omni", {"R": -1.0})
    with pytest.raises(StlplanError, match="dim must be 2 or 3"):
        vm.vehicle_model("double_integrator", {"dim": 4})
    with pytest.raises(NotImplementedError, match="no closed-form step"):
        vm.Quadrotor().step(np.zeros(10), np.zeros(3), 0.1)


def test_planar_flows_on_complex_vectors_are_the_real_steps():
    """The formation simulation steps planar vectors as complex numbers x + i y."""
    rng = np.random.default_rng(6)
    p, v, a = (rng.normal(size=(5, 2)) for _ in range(3))
    z = lambda r: r[:, 0] + 1j * r[:, 1]          # noqa: E731
    h = 0.3
    single = vm.SingleIntegrator(2).step(p, v, h)
    np.testing.assert_allclose(vm.SingleIntegrator.flow(z(p), z(v), h), z(single))
    double = vm.DoubleIntegrator(2).step(np.hstack([p, v]), a, h)
    zp, zv = vm.DoubleIntegrator.flow2(z(p), z(v), z(a), h)
    np.testing.assert_allclose(zp, z(double[:, :2]))
    np.testing.assert_allclose(zv, z(double[:, 2:]))
    uni = vm.Unicycle()
    xs, us = rng.normal(size=(5, 3)), rng.normal(size=(5, 2))
    np.testing.assert_allclose(np.column_stack(vm.arc(*xs.T, *us.T, h)), uni.step(xs, us, h))
