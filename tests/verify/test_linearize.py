"""The unicycle tube (linearised along the nominal, Lagrange remainder as disturbance)
holds the disturbed *nonlinear* closed loop; a shrunk tube does not."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import shapely

from stlplan.verify import linearize
from stlplan.verify.reach import Uncertainty
from stlplan.verify.zonotope import polygon_vertices_batch


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(0)
    x, u, h = rng.normal(size=(6, 3)), rng.normal(size=(6, 2)), 0.5
    A, B = linearize.unicycle_jacobians(x, u, h)
    eps = 1e-6
    for j in range(3):
        dx = np.zeros(3)
        dx[j] = eps
        step = linearize.unicycle_step
        fd = (step(x + dx, u, h) - step(x - dx, u, h)) / (2 * eps)
        np.testing.assert_allclose(fd, A[:, :, j], atol=1e-8)
    for j in range(2):
        du = np.zeros(2)
        du[j] = eps
        step = linearize.unicycle_step
        fd = (step(x, u + du, h) - step(x, u - du, h)) / (2 * eps)
        np.testing.assert_allclose(fd, B[:, :, j], atol=1e-8)


def test_step_map_is_the_exact_unicycle():
    """The closed-form step against a fine RK4 integration of the ODE."""
    x0, u, h = np.array([1.0, 2.0, 0.3]), np.array([0.8, 1.1]), 0.7
    x, n = x0.copy(), 2000
    f = lambda s: np.array([u[0] * np.cos(s[2]), u[0] * np.sin(s[2]), u[1]])  # noqa: E731
    dt = h / n
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(linearize.unicycle_step(x0, u, h), x, atol=1e-10)


@pytest.fixture(scope="module")
def case():
    # a curving plan: an arc then a straight leg, samples of the exact unicycle
    N, dt = 40, 0.25
    u = np.column_stack([np.full(N, 1.0), np.where(np.arange(N) < 20, 0.6, -0.2)])
    x = [np.array([0.0, 0.0, 0.0])]
    for k in range(N):
        x.append(linearize.unicycle_step(x[-1], u[k], dt))
    unc = Uncertainty(np.array([0.05, 0.05, 0.03]), np.array([0.05, 0.05]),
                      np.array([0.01, 0.01, 0.005]))
    ut = linearize.unicycle_tube(np.array(x), u, dt, unc)
    X = linearize.simulate_unicycle(ut.loop, unc, 3000, np.random.default_rng(2))
    return ut.tube, X


def test_tube_holds_the_nonlinear_runs(case):
    tube, X = case
    L = np.vstack([np.eye(3), -np.eye(3), np.random.default_rng(1).normal(size=(200, 3))])
    assert np.all(np.einsum("krn,dn->krd", X, L).max(axis=1) <= tube.support(L) + 1e-9)
    xy = tube.project((0, 1))
    polys = shapely.buffer(shapely.polygons(polygon_vertices_batch(xy.centers, xy.generators)),
                           1e-9)
    for k in range(len(xy)):
        assert shapely.contains_xy(polys[k], X[k, :, 0], X[k, :, 1]).all()


def test_shrunk_tube_fails(case):
    tube, X = case
    L = np.vstack([np.eye(3), -np.eye(3)])
    assert not np.all(np.einsum("krn,dn->krd", X, L).max(axis=1)
                      <= tube.scaled(0.5).support(L) + 1e-9)


def test_remainder_bound_dominates_the_true_linearisation_error():
    """Sampled points (vertices and interior of the deviation box): the Taylor error of
    the exact step map never exceeds the bound, for any heading or for the heading
    and turn rate given, and reaches a fair share of it (the bound is not vacuous)."""
    rng = np.random.default_rng(6)
    h = 0.5
    worst = 0.0
    for _ in range(200):
        x = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
        u = np.array([rng.uniform(0.2, 2.0), rng.uniform(-1.0, 1.0)])
        dth, dom, dv = rng.uniform(0.01, 0.5, 3)
        bound = linearize.remainder_bound(u[0], dth, dom, dv, h,
                                          *((x[2], u[1]) if rng.random() < 0.5 else ()))
        A, B = linearize.unicycle_jacobians(x[None], u[None], h)
        s = np.vstack([rng.choice([-1.0, 1.0], (32, 3)), rng.uniform(-1, 1, (32, 3))]) \
            * np.array([dth, dom, dv])
        dx = np.column_stack([np.zeros((64, 2)), s[:, 0]])
        du = np.column_stack([s[:, 2], s[:, 1]])
        err = (linearize.unicycle_step(x + dx, u + du, h) - linearize.unicycle_step(x, u, h)
               - dx @ A[0].T - du @ B[0].T)
        assert np.all(np.abs(err[:, :2]) <= bound + 1e-12)
        assert np.all(np.abs(err[:, 2]) <= 1e-12)
        worst = max(worst, float((np.abs(err[:, :2]) / bound).max()))
    assert worst > 0.3


def test_verify_a_unicycle_plan(tmp_path, capsys):
    """car_reach (0 <= v <= 1.5): the closed-loop nominal stays within the input bounds
    (before, it commanded v = -0.166), saturated runs stay in the tube, and the output
    says once, per agent, what the occupancy covers (issue 13)."""
    from stlplan.cli import main
    from stlplan.mission.loader import load_mission
    from stlplan.results import Plan
    from stlplan.verify.tubes import UncertaintySpec, verify_plan
    spec = Path(__file__).resolve().parents[2] / "specs" / "car_reach.stl"
    plan = tmp_path / "car.json"
    assert main(["plan", str(spec), "-o", str(plan)]) == 0
    capsys.readouterr()
    assert main(["verify", str(plan), "--spec", str(spec), "--x0-box", "0.02",
                 "--disturbance", "0.05", "--plot", str(tmp_path / "car.png")]) == 0
    out = capsys.readouterr().out
    assert "nonlinear" in out and "samples and between them" in out
    assert "samples only" not in out
    assert main(["verify", str(plan), "--spec", str(spec), "--samples-only"]) == 0
    assert "at the samples only" in capsys.readouterr().out
    mission = load_mission(spec)
    v = verify_plan(mission, Plan.read(str(plan)), UncertaintySpec(0.02, 0.05, 0.0))
    loop = v.tubes[0].loop
    assert loop.inputs[:, 0].min() >= 0.0 and loop.inputs[:, 0].max() <= 1.5
    assert np.abs(loop.inputs[:, 1]).max() <= 1.0
    X = linearize.simulate_unicycle(loop, v.tubes[0].uncertainty, 2000,
                                    np.random.default_rng(3))
    L = np.vstack([np.eye(3), -np.eye(3)])
    assert np.all(np.einsum("krn,dn->krd", X, L).max(axis=1)
                  <= v.tubes[0].tube.support(L) + 1e-9)


def test_saturation_chord_encloses_the_clip():
    """clip(z, lo, hi) = alpha z + beta + gamma xi on [a, b], checked on a fine grid
    of z for random intervals and bounds (inside, straddling one bound, both)."""
    from stlplan.verify.reach import saturation_chord
    rng = np.random.default_rng(4)
    for _ in range(300):
        lo, hi = np.sort(rng.uniform(-2, 2, 2))
        a, b = np.sort(rng.uniform(-3, 3, 2))
        alpha, beta, gamma = (float(v[0]) for v in saturation_chord(
            np.array([a]), np.array([b]), np.array([lo]), np.array([hi])))
        z = np.linspace(a, b, 401)
        err = np.clip(z, lo, hi) - (alpha * z + beta)
        assert np.all(np.abs(err) <= gamma + 1e-12)
        if lo <= a and b <= hi:
            assert (alpha, beta, gamma) == (1.0, 0.0, 0.0)
