"""Zonotopes and reachable tubes: the tube holds every simulated disturbed run, and a
tube that is too small or empty is caught by the same check."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from stlplan.dynamics.lti import zoh
from stlplan.dynamics.models import MODELS
from stlplan.verify import reach
from stlplan.verify.zonotope import Zonotope, polygon_vertices_batch

RNG_SEED = 7


def quad_model(dt: float = 0.1):
    spec = MODELS["quadrotor_hover"]
    A, B, c, _ = spec.matrices(spec.defaults)
    return A, B, c, zoh(A, B, c, dt)


# ---------------------------------------------------------------- zonotopes

def test_minkowski_sum_and_linear_map_support():
    rng = np.random.default_rng(RNG_SEED)
    Z1 = Zonotope(rng.normal(size=4), rng.normal(size=(4, 6)))
    Z2 = Zonotope(rng.normal(size=4), rng.normal(size=(4, 3)))
    M = rng.normal(size=(3, 4))
    L = rng.normal(size=(50, 4))
    np.testing.assert_allclose((Z1 + Z2).support(L), Z1.support(L) + Z2.support(L))
    L3 = rng.normal(size=(50, 3))
    np.testing.assert_allclose(Z1.linear_map(M).support(L3), Z1.support(L3 @ M))


def test_reduction_encloses_and_bounds_generators():
    rng = np.random.default_rng(RNG_SEED)
    Z = Zonotope(rng.normal(size=5), rng.normal(size=(5, 60)))
    R = Z.reduce(3)
    assert R.generators.shape[1] <= 15
    L = rng.normal(size=(500, 5))
    assert np.all(R.support(L) >= Z.support(L) - 1e-9)
    lo, hi = Z.interval_hull()
    rlo, rhi = R.interval_hull()
    np.testing.assert_allclose(rlo, lo)         # boxing keeps the interval hull
    np.testing.assert_allclose(rhi, hi)


def test_polygon_vertices_are_the_convex_hull():
    rng = np.random.default_rng(RNG_SEED)
    Z = Zonotope(rng.normal(size=2), rng.normal(size=(2, 5)))
    poly = shapely.Polygon(Z.vertices_2d())
    assert poly.is_valid
    corners = Z.center + (Z.generators @ np.array(
        np.meshgrid(*[[-1, 1]] * 5)).reshape(5, -1)).T
    hull = shapely.MultiPoint(corners).convex_hull
    assert abs(poly.area - hull.area) < 1e-9 * hull.area
    assert poly.symmetric_difference(hull).area < 1e-9


def test_contains_and_convex_hull():
    Z = Zonotope.box(np.zeros(2), np.ones(2))
    assert Z.contains(np.array([0.99, -0.99]))
    assert not Z.contains(np.array([1.01, 0.0]))
    W = Z.translate(np.array([3.0, 0.0]))
    H = Z.convex_hull(W)
    for p in ([0, 0], [3, 0], [1.5, 0.9], [-1, -1], [4, 1]):
        assert H.contains(np.array(p, float))


# ---------------------------------------------------------------- soundness

def _inside(E: np.ndarray, tube: reach.Tube, L: np.ndarray, tol: float = 1e-9) -> bool:
    """Every point E[k, r] below the tube's support in each direction of L."""
    vals = np.einsum("krn,dn->krd", E, L).max(axis=1)
    return bool(np.all(vals <= tube.support(L) + tol))


def _inside_xy(E: np.ndarray, tube: reach.Tube, tol: float = 1e-9) -> bool:
    """Exact membership of the (x, y) projections in the projected sets (shapely)."""
    xy = tube.project((0, 1))
    polys = shapely.polygons(polygon_vertices_batch(xy.centers, xy.generators))
    grown = shapely.buffer(polys, tol)
    for k in range(len(xy)):
        if not np.all(shapely.contains_xy(grown[k], E[k, :, 0], E[k, :, 1])):
            return False
    return True


def _worst(Phi, Bd, K, unc, k, ell):
    """The error at step k under the disturbance sequence that maximises l.e[k] (it
    attains the exact reachable set's support)."""
    e = np.sign(ell @ np.linalg.matrix_power(Phi, k)) * unc.x0
    for j in range(k):
        P = np.linalg.matrix_power(Phi, k - 1 - j)
        d = np.sign(ell @ P @ Bd) * unc.disturbance
        v = -np.sign(ell @ P @ Bd @ K) * unc.noise
        e = Phi @ e + Bd @ d - Bd @ K @ v
    return e


@pytest.fixture(scope="module")
def quad_case():
    A, B, c, model = quad_model()
    K = reach.lqr_gain(model)
    unc = reach.Uncertainty(np.full(10, 0.01), np.array([0.2, 0.005, 0.005]), np.full(10, 0.002))
    steps = 100
    Phi = reach.closed_loop(model, K)
    X0 = Zonotope.box(np.zeros(10), unc.x0)
    W = reach.error_disturbance(model, K, unc)
    rng = np.random.default_rng(RNG_SEED)
    E = np.concatenate([reach.simulate_errors(Phi, model.B, K, unc, steps, 400, rng, True),
                        reach.simulate_errors(Phi, model.B, K, unc, steps, 200, rng, False)],
                       axis=1)
    return model, K, unc, steps, Phi, X0, W, E


@pytest.mark.parametrize("scheme", reach.SCHEMES)
def test_tube_holds_every_simulated_run(quad_case, scheme):
    model, K, unc, steps, Phi, X0, W, E = quad_case
    tube = reach.discrete_tube(Phi, X0, W, steps, model.dt, scheme=scheme)
    L = np.random.default_rng(1).normal(size=(300, 10))
    L = np.vstack([L, np.eye(10), -np.eye(10)])
    assert _inside(E, tube, L)
    assert _inside_xy(E, tube)
    # exact membership (LP) of the runs farthest out in x at a few steps
    for k in (1, 10, 50, 100):
        r = int(np.argmax(E[k, :, 0]))
        assert tube.set(k).contains(E[k, r])


@pytest.mark.parametrize("scheme", reach.SCHEMES)
def test_shrunk_or_empty_tube_fails_the_same_check(quad_case, scheme):
    model, K, unc, steps, Phi, X0, W, E = quad_case
    tube = reach.discrete_tube(Phi, X0, W, steps, model.dt, scheme=scheme)
    L = np.vstack([np.eye(10), -np.eye(10), np.random.default_rng(1).normal(size=(300, 10))])
    assert not _inside(E, tube.scaled(0.5), L)
    assert not _inside_xy(E, tube.scaled(0.5))
    assert not _inside(E, tube.scaled(0.0), L)
    assert not _inside(E, tube.scaled(0.9), L)    # even 10 % too small is caught


def test_adversarial_runs_touch_the_tube(quad_case):
    """The worst disturbance for a direction reaches the exact set's support; the
    iterative tube holds it and is not much larger (tight)."""
    model, K, unc, steps, Phi, X0, W, E = quad_case
    tube = reach.discrete_tube(Phi, X0, W, steps, model.dt, scheme="iterative")
    L = np.vstack([np.eye(10)[:3], np.random.default_rng(3).normal(size=(3, 10))])
    for k in (5, 40):
        pts = np.array([_worst(Phi, model.B, K, unc, k, ell) for ell in L])
        attained = np.einsum("dn,dn->d", pts, L)
        sup = tube.support(L)[k]
        assert np.all(attained <= sup + 1e-9)
        assert np.all(attained >= 0.9 * sup)
        assert not np.all(attained <= 0.95 * sup)


def test_iterative_is_no_looser_than_recursive(quad_case):
    model, K, unc, steps, Phi, X0, W, E = quad_case
    it = reach.discrete_tube(Phi, X0, W, steps, model.dt, scheme="iterative")
    rec = reach.discrete_tube(Phi, X0, W, steps, model.dt, scheme="recursive")
    w_it = np.diff(np.array(it.interval_hull()), axis=0)[0][-1]
    w_rec = np.diff(np.array(rec.interval_hull()), axis=0)[0][-1]
    assert np.all(w_it <= w_rec + 1e-12)


def test_continuous_tube_holds_runs_between_samples():
    """Girard 2005: set i holds x(t) for all t in [i dt, (i+1) dt]; runs simulated with
    20 sub-steps per step and piecewise-constant disturbances at the box's vertices."""
    Ac = np.array([[0.0, 1.0], [-2.0, -0.8]])
    mu, dt, steps, sub = 0.05, 0.2, 40, 20
    X0 = Zonotope.box(np.array([1.0, 0.0]), np.array([0.1, 0.05]))
    tube = reach.continuous_tube(Ac, X0, mu, dt, steps)
    h = dt / sub
    F = zoh(Ac, np.eye(2), None, h)
    rng = np.random.default_rng(RNG_SEED)
    R = 300
    x = X0.center + rng.uniform(-1, 1, (R, 2)) * np.array([0.1, 0.05])
    pts = np.empty((steps, sub + 1, R, 2))
    for i in range(steps):
        pts[i, 0] = x
        for j in range(sub):
            w = rng.choice([-mu, mu], (R, 2))
            x = x @ F.A.T + w @ F.B.T
            pts[i, j + 1] = x
    E = pts.transpose(0, 2, 1, 3).reshape(steps, R * (sub + 1), 2)
    L = np.vstack([np.eye(2), -np.eye(2), rng.normal(size=(100, 2))])
    assert _inside(E, tube, L)
    assert not _inside(E, tube.scaled(0.5), L)


def test_intersample_enclosure_holds_the_continuous_plant():
    """Positions of the continuous quadrotor between samples, under the held input of
    the sampled controller, lie in the inter-sample pieces."""
    A, B, c, model = quad_model(0.2)
    K = reach.lqr_gain(model)
    unc = reach.Uncertainty(np.full(10, 0.02), np.array([0.3, 0.01, 0.01]), np.full(10, 0.002))
    N, s, fine = 30, 4, 8
    rng = np.random.default_rng(RNG_SEED)
    u_ref = np.tile([9.81, 0.0, 0.0], (N, 1)) + rng.normal(scale=[0.5, 0.002, 0.002], size=(N, 3))
    x_ref = model.rollout(np.zeros(10), u_ref)
    err = reach.tracking_tube(x_ref, model, K, unc)
    cs, gs = reach.intersample_xy(x_ref, u_ref, A, B, c, K, unc, err, (0, 1), s)
    polys = shapely.polygons(polygon_vertices_batch(cs.reshape(-1, 2),
                                                    gs.reshape(N * s, 2, -1))).reshape(N, s)
    h = model.dt / (s * fine)
    F = zoh(A, B, c, h)
    R = 100
    x = x_ref[0] + rng.uniform(-1, 1, (R, 10)) * unc.x0
    bad = 0
    shrunk_bad = 0
    shrunk = shapely.polygons(polygon_vertices_batch(
        cs.reshape(-1, 2), 0.5 * gs.reshape(N * s, 2, -1))).reshape(N, s)
    for k in range(N):
        v = rng.choice([-1, 1], (R, 10)) * unc.noise
        d = rng.choice([-1, 1], (R, 3)) * unc.disturbance
        u = u_ref[k] - (x + v - x_ref[k]) @ K.T + d
        for j in range(s):
            for f in range(fine + 1):      # the piece's end is the next piece's start
                if f:
                    x = x @ F.A.T + u @ F.B.T + F.c
                inside = shapely.contains_xy(shapely.buffer(polys[k, j], 1e-9), x[:, 0], x[:, 1])
                bad += int(np.sum(~inside))
                shrunk_bad += int(np.sum(~shapely.contains_xy(shrunk[k, j], x[:, 0], x[:, 1])))
    assert bad == 0
    assert shrunk_bad > 0
