"""The Bernstein toolkit against independent oracles: numpy.polynomial (power basis)
for the basis, derivatives and integrals; dense sampling for subdivision, elevation and
hull bounds."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from stlplan.smooth import bernstein as bz


def power_coefficients(ctrl: np.ndarray) -> np.ndarray:
    """Power-basis coefficients (N+1, d) in tau of the Bezier curve, by expanding
    b_{k,N}(tau) = C(N,k) tau^k (1 - tau)^(N-k) with numpy.polynomial (the oracle)."""
    N = ctrl.shape[0] - 1
    out = np.zeros_like(ctrl, dtype=float)
    for k in range(N + 1):
        poly = math.comb(N, k) * npoly.polymul(npoly.polypow([0, 1], k),
                                               npoly.polypow([1, -1], N - k))
        out[: len(poly)] += np.outer(poly, ctrl[k])
    return out


def test_doctests():
    assert doctest.testmod(bz).failed == 0


@pytest.mark.parametrize("N", [0, 1, 3, 7, 12])
def test_basis_matches_power_expansion_and_partition_of_unity(N):
    rng = np.random.default_rng(N)
    ctrl = rng.normal(size=(N + 1, 2))
    tau = np.linspace(0, 1, 101)
    ref = np.column_stack([npoly.polyval(tau, power_coefficients(ctrl)[:, j]) for j in range(2)])
    assert np.allclose(bz.basis(N, tau) @ ctrl, ref, atol=1e-10)
    assert np.allclose(bz.basis(N, tau).sum(axis=1), 1.0)
    assert (bz.basis(N, tau) >= 0).all()


@pytest.mark.parametrize("N,T", [(1, 1.0), (4, 2.5), (9, 0.3)])
def test_derivative_matrix_is_the_time_derivative(N, T):
    rng = np.random.default_rng(7)
    ctrl = rng.normal(size=(N + 1, 3))
    t0 = 1.7
    t = np.linspace(t0, t0 + T, 57)
    # oracle: differentiate the power form in tau, chain rule d tau / dt = 1/T
    pc = power_coefficients(ctrl)
    ref = np.column_stack([npoly.polyval((t - t0) / T, npoly.polyder(pc[:, j])) / T
                           for j in range(3)])
    got = bz.evaluate(bz.derivative_matrix(N, T) @ ctrl, t, t0, t0 + T)
    assert np.allclose(got, ref, atol=1e-9)


@pytest.mark.parametrize("N,T", [(0, 2.0), (5, 1.5), (11, 4.0)])
def test_integral_weights_integrate_exactly(N, T):
    ctrl = np.random.default_rng(N).normal(size=(N + 1, 2))
    pc = power_coefficients(ctrl)
    ref = np.array([T * npoly.polyval(1.0, npoly.polyint(pc[:, j])) for j in range(2)])
    assert np.allclose(bz.integral_weights(N, T) @ ctrl, ref)


@pytest.mark.parametrize("N,M", [(0, 3), (2, 2), (3, 8), (6, 13)])
def test_elevation_keeps_the_curve_and_shrinks_the_hull(N, M):
    ctrl = np.random.default_rng(M).normal(size=(N + 1, 2))
    E = bz.elevation_matrix(N, M)
    tau = np.linspace(0, 1, 200)
    assert np.allclose(bz.basis(M, tau) @ (E @ ctrl), bz.basis(N, tau) @ ctrl, atol=1e-12)
    assert np.allclose(E.sum(axis=1), 1.0) and (E >= 0).all()
    lo, hi = bz.hull_bounds(E @ ctrl)
    lo0, hi0 = bz.hull_bounds(ctrl)
    assert (lo >= lo0 - 1e-12).all() and (hi <= hi0 + 1e-12).all()


@pytest.mark.parametrize("s", [0.01, 0.3, 0.5, 0.93])
def test_subdivision_reproduces_both_halves(s):
    ctrl = np.random.default_rng(3).normal(size=(7, 2))
    left, right = bz.subdivide(ctrl, s)
    u = np.linspace(0, 1, 50)
    assert np.allclose(bz.evaluate(left, u), bz.evaluate(ctrl, s * u), atol=1e-12)
    assert np.allclose(bz.evaluate(right, u), bz.evaluate(ctrl, s + (1 - s) * u), atol=1e-12)
    L, R = bz.split_matrices(6, s)
    assert np.allclose(L @ ctrl, left) and np.allclose(R @ ctrl, right)


def test_hull_bounds_enclose_dense_samples_of_random_curves_and_derivatives():
    rng = np.random.default_rng(11)
    t = np.linspace(0, 2.0, 4001)
    for _ in range(50):
        N = int(rng.integers(2, 10))
        ctrl = rng.normal(size=(N + 1, 2)) * 3
        pts = bz.evaluate(ctrl, t, 0.0, 2.0)
        lo, hi = bz.hull_bounds(ctrl)
        assert (pts >= lo - 1e-12).all() and (pts <= hi + 1e-12).all()
        vel = np.gradient(pts, t, axis=0)[2:-2]
        vlo, vhi = bz.derivative_hull_bounds(ctrl, 2.0, 1)
        assert (vel >= vlo - 1e-3).all() and (vel <= vhi + 1e-3).all()


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        bz.subdivide(np.zeros((3, 2)), 1.0)
    with pytest.raises(ValueError):
        bz.elevation_matrix(4, 3)
    with pytest.raises(ValueError):
        bz.derivative_matrix(3, 0.0)
    with pytest.raises(ValueError):
        bz.basis(-1, [0.5])
