"""Bernstein polynomials and Bezier curves: the numerical toolkit of the smooth planner.

A Bezier curve of degree N on the time interval [t0, tf] is

    x_N(t) = sum_{k=0}^{N} c_k b_{k,N}(tau),   tau = (t - t0) / (tf - t0),
    b_{k,N}(tau) = C(N, k) tau^k (1 - tau)^(N - k),

with control points c_k (rows of an ``(N+1, d)`` array).  The properties the planner
relies on (Farouki, "The Bernstein polynomial basis: a centennial retrospective", CAGD
2012; Cichella, Kaminer et al., "Optimal multi-vehicle motion planning using Bernstein
approximants", IEEE TAC 2021):

* partition of unity and non-negativity, hence the **convex hull property**: the curve
  lies in the convex hull of its control points (``hull_bounds``);
* **derivative** (hodograph): x_N'(t) = sum_{k=0}^{N-1} N/T (c_{k+1} - c_k) b_{k,N-1}(tau),
  T = tf - t0 (``derivative_matrix``);
* **integral**: int_{t0}^{tf} x_N(t) dt = T/(N+1) sum_k c_k (``integral_weights``);
* **degree elevation** to M >= N keeps the curve and tightens the hull
  (``elevation_matrix``);
* **de Casteljau subdivision** at any s in (0, 1) splits the curve into two Bezier curves
  of the same degree whose hulls are tighter (``subdivide``).

All functions are vectorised numpy; none loops over coefficients in Python except over
the N de Casteljau levels.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "basis",
    "evaluate",
    "derivative_matrix",
    "elevation_matrix",
    "subdivide",
    "integral_weights",
    "hull_bounds",
    "derivative_hull_bounds",
    "split_matrices",
]


def comb(n, k) -> np.ndarray:
    """Compute binomial coefficients C(n, k) elementwise as floats (0 outside 0 <= k <= n).

    Exact integers from math.comb (no scipy import on the CLI's path).
    """
    n, k = np.broadcast_arrays(np.asarray(n), np.asarray(k))
    out = [float(math.comb(int(a), int(b))) if 0 <= b <= a else 0.0
           for a, b in zip(n.ravel(), k.ravel(), strict=True)]
    return np.array(out).reshape(n.shape)


@lru_cache(maxsize=256)
def _binomials(N: int) -> np.ndarray:
    row = comb(N, np.arange(N + 1))
    row.setflags(write=False)
    return row


def _check_degree(N: int) -> int:
    if int(N) != N or N < 0:
        raise ValueError(f"Bernstein degree must be a non-negative integer, got {N!r}")
    return int(N)


def _as_ctrl(ctrl: np.ndarray) -> tuple[np.ndarray, bool]:
    """Control points as an (N+1, d) float array; remembers whether the input was 1-D."""
    c = np.asarray(ctrl, dtype=float)
    if c.ndim == 1:
        return c[:, None], True
    if c.ndim != 2 or c.shape[0] < 1:
        raise ValueError(f"control points must be (N+1, d), got shape {c.shape}")
    return c, False


def basis(N: int, tau: ArrayLike) -> np.ndarray:
    """Bernstein basis matrix B[i, k] = b_{k,N}(tau_i) = C(N,k) tau_i^k (1-tau_i)^(N-k).

    ``tau`` in [0, 1]; the result has shape (len(tau), N+1) and each row sums to 1.

    >>> basis(2, [0.0, 0.5, 1.0]).round(3).tolist()
    [[1.0, 0.0, 0.0], [0.25, 0.5, 0.25], [0.0, 0.0, 1.0]]
    """
    N = _check_degree(N)
    t = np.atleast_1d(np.asarray(tau, dtype=float))[:, None]
    k = np.arange(N + 1)[None, :]
    binom = _binomials(N)[None, :]
    # 0**0 == 1 in numpy, so the endpoints are exact.
    return binom * t**k * (1.0 - t) ** (N - k)


def evaluate(ctrl: np.ndarray, t: ArrayLike, t0: float = 0.0, tf: float = 1.0) -> np.ndarray:
    """Curve values x_N(t) for times ``t`` in [t0, tf]; ctrl (N+1, d) -> (len(t), d).

    A 1-D ``ctrl`` (scalar curve) gives a 1-D result.

    >>> evaluate(np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]]), [0.0, 1.0, 2.0], 0.0, 2.0).tolist()
    [[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]]
    """
    c, flat = _as_ctrl(ctrl)
    if not tf > t0:
        raise ValueError(f"need tf > t0, got [{t0}, {tf}]")
    tau = (np.atleast_1d(np.asarray(t, dtype=float)) - t0) / (tf - t0)
    out = basis(c.shape[0] - 1, np.clip(tau, 0.0, 1.0)) @ c
    return out[:, 0] if flat else out


@lru_cache(maxsize=256)
def _derivative_matrix(N: int, duration: float) -> np.ndarray:
    D = np.zeros((N, N + 1))
    idx = np.arange(N)
    D[idx, idx] = -N / duration
    D[idx, idx + 1] = N / duration
    D.setflags(write=False)
    return D


def derivative_matrix(N: int, duration: float) -> np.ndarray:
    """Hodograph matrix D (N, N+1): the derivative's control points are D @ ctrl.

    (D @ c)_k = N / T (c_{k+1} - c_k), T = ``duration`` (time units); the derivative is a
    Bezier curve of degree N-1 on the same interval.

    >>> derivative_matrix(2, 2.0).tolist()
    [[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]]
    """
    N = _check_degree(N)
    if N < 1:
        raise ValueError("a degree-0 curve has no hodograph (use degree >= 1)")
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration}")
    return _derivative_matrix(N, float(duration)).copy()


@lru_cache(maxsize=256)
def _elevation_matrix(N: int, M: int) -> np.ndarray:
    # Degree elevation N -> M (Farouki 2012, eq. (14)):
    # e_{j,k} = C(N,k) C(M-N, j-k) / C(M, j) for max(0, j-M+N) <= k <= min(N, j).
    j = np.arange(M + 1)[:, None]
    k = np.arange(N + 1)[None, :]
    valid = (j - k >= 0) & (j - k <= M - N)
    E = np.where(
        valid,
        comb(N, k) * comb(M - N, np.clip(j - k, 0, None)) / comb(M, j),
        0.0,
    )
    E.setflags(write=False)
    return E


def elevation_matrix(N: int, M: int) -> np.ndarray:
    """Return the degree-elevation matrix E (M+1, N+1), M >= N.

    The degree-M control points of the same curve are E @ ctrl (rows are convex
    combinations, so the hull only shrinks).

    >>> elevation_matrix(1, 2).tolist()
    [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
    """
    N, M = _check_degree(N), _check_degree(M)
    if M < N:
        raise ValueError(f"cannot elevate degree {N} to lower degree {M}")
    return _elevation_matrix(N, M).copy()


@lru_cache(maxsize=256)
def _split_matrices(N: int, s: float) -> tuple[np.ndarray, np.ndarray]:
    # de Casteljau on the identity: row j of L is the j-th left control point as a
    # combination of the original ones (L[j] = sum_k b_{k,j}(s) e_k), and R mirrors it.
    lvl = np.eye(N + 1)
    left = [lvl[0]]
    right = [lvl[N]]
    for _ in range(N):
        lvl = (1.0 - s) * lvl[:-1] + s * lvl[1:]
        left.append(lvl[0])
        right.append(lvl[-1])
    L = np.array(left)
    R = np.array(right[::-1])
    L.setflags(write=False)
    R.setflags(write=False)
    return L, R


def split_matrices(N: int, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the de Casteljau split at s as matrices (L, R), each (N+1, N+1).

    left = L @ ctrl, right = R @ ctrl (linear in the control points, so usable inside an
    MILP).
    """
    N = _check_degree(N)
    if not 0.0 < s < 1.0:
        raise ValueError(f"split parameter must be in (0, 1), got {s}")
    L, R = _split_matrices(N, float(s))
    return L.copy(), R.copy()


def subdivide(ctrl: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Split a Bezier curve at s in (0, 1) by de Casteljau's algorithm.

    The control points of the curve on [0, s] and on [s, 1] (same degree, same
    dimension): c_k^{(r)} = (1-s) c_k^{(r-1)} + s c_{k+1}^{(r-1)}; left = (c_0^{(0)},
    ..., c_0^{(N)}), right = (c_0^{(N)}, c_1^{(N-1)}, ..., c_N^{(0)}).

    >>> l, r = subdivide(np.array([[0.0], [2.0], [0.0]]), 0.5)
    >>> l.ravel().tolist(), r.ravel().tolist()
    ([0.0, 1.0, 1.0], [1.0, 1.0, 0.0])
    """
    c, flat = _as_ctrl(ctrl)
    if not 0.0 < s < 1.0:
        raise ValueError(f"split parameter must be in (0, 1), got {s}")
    N = c.shape[0] - 1
    lvl = c
    left = [lvl[0]]
    right = [lvl[-1]]
    for _ in range(N):
        lvl = (1.0 - s) * lvl[:-1] + s * lvl[1:]
        left.append(lvl[0])
        right.append(lvl[-1])
    lo, hi = np.array(left), np.array(right[::-1])
    return (lo[:, 0], hi[:, 0]) if flat else (lo, hi)


def integral_weights(N: int, duration: float) -> np.ndarray:
    """Return the quadrature weights w (N+1,), each T/(N+1), exact for Bezier curves.

    int_{t0}^{t0+T} x_N(t) dt = w @ ctrl exactly (the integral of every b_{k,N} over
    [0, 1] is 1/(N+1)).

    >>> integral_weights(3, 2.0).tolist()
    [0.5, 0.5, 0.5, 0.5]
    """
    N = _check_degree(N)
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration}")
    return np.full(N + 1, duration / (N + 1))


def hull_bounds(ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bound the curve per axis: (lower, upper), the min/max of the control points.

    Convex hull property; certified, not necessarily tight -- tighten by ``subdivide``
    or ``elevation_matrix``.

    >>> hull_bounds(np.array([[0.0, 1.0], [2.0, -1.0], [1.0, 0.0]]))
    (array([ 0., -1.]), array([2., 1.]))
    """
    c, _ = _as_ctrl(ctrl)
    return c.min(axis=0), c.max(axis=0)


def derivative_hull_bounds(
    ctrl: np.ndarray, duration: float, order: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Bound the ``order``-th time derivative per axis on an interval of length ``duration``.

    The hull bounds of the repeated hodograph D_{N-order+1} ... D_N ctrl.
    """
    c, _ = _as_ctrl(ctrl)
    N = c.shape[0] - 1
    if order > N:
        zero = np.zeros(c.shape[1])
        return zero, zero
    for r in range(order):
        c = derivative_matrix(N - r, duration) @ c
    return hull_bounds(c)
