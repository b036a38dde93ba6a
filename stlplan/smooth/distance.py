"""Certified minimum distances of Bezier curves, by convex hulls and subdivision.

The method of Cichella, Kaminer et al. ("Optimal multi-vehicle motion planning using
Bernstein approximants", IEEE TAC 2021, Sec. IV): a Bezier curve lies in the convex hull
of its control points, so the distance between that hull and a convex set is a lower
bound of the curve's distance to it, and the distance of any point on the curve (its
first and last control points are such points) is an upper bound.  de Casteljau
subdivision at s = 1/2 splits every piece whose lower bound is still below the best
upper bound; the hulls converge to the curve (quadratically in the piece length), so the
gap closes.  The result is a *certified* interval [lower, upper] that contains the true
minimum distance, with ``upper - lower <= tol`` unless the piece budget ran out (then
the interval is still valid, only wider; ``converged`` says which).

Hull-to-polygon distances are exact 2-D polygon distances (shapely / GEOS). The
curve-to-curve distance is the distance of the difference curve a(t) - b(t) (again a
Bezier curve, by linearity) to the origin; in d != 2 dimensions its hull distance is
bounded below by a separating hyperplane through the witness direction (any unit u gives
|x(t)| >= min_k u . c_k), which converges to the hull distance as pieces shrink.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely

from stlplan.smooth.bernstein import elevation_matrix, split_matrices

__all__ = ["CertifiedDistance", "curve_polygon_distance", "curve_curve_distance"]

#: the most pieces kept at once before the search gives up tightening (the interval
#: returned is still certified, only wider than ``tol``)
MAX_PIECES = 4096
#: the most halvings of a piece (2^-40 of the interval: far below any useful tolerance)
MAX_DEPTH = 40


@dataclass(frozen=True)
class CertifiedDistance:
    """A certified interval for min_t dist(curve(t), set): lower <= true <= upper.

    ``t`` is a time (in [t0, tf]) at which the curve is within ``upper`` of the set;
    ``converged`` is True when ``upper - lower <= tol`` was reached.
    """

    lower: float
    upper: float
    t: float
    converged: bool = True


LowerFn = Callable[[np.ndarray], np.ndarray]   # pieces (P, N+1, d) -> (P,)
PointFn = Callable[[np.ndarray], np.ndarray]   # points (P, d) -> (P,)


def _certified_min(ctrl: np.ndarray, lower_fn: LowerFn, point_fn: PointFn, tol: float,
                   t0: float, tf: float) -> CertifiedDistance:
    """Branch and bound over de Casteljau pieces (all pieces of a level at once)."""
    if not tol > 0:
        raise ValueError(f"tolerance must be positive, got {tol}")
    if not tf > t0:
        raise ValueError(f"need tf > t0, got [{t0}, {tf}]")
    N = ctrl.shape[0] - 1
    halves = split_matrices(N, 0.5) if N >= 1 else None   # a point (N = 0) never splits
    pieces = ctrl[None]
    start = np.array([0.0])
    width = 1.0
    ends = np.array([ctrl[0], ctrl[-1]])
    end_d = point_fn(ends)
    best = int(np.argmin(end_d))
    upper, t_best = float(end_d[best]), float(best)
    retired_lower = np.inf          # smallest lower bound of a pruned piece
    for _ in range(MAX_DEPTH + 1):
        lower = lower_fn(pieces)
        firsts, lasts = pieces[:, 0], pieces[:, -1]
        d_first, d_last = point_fn(firsts), point_fn(lasts)
        cand = np.concatenate([d_first, d_last])
        i = int(np.argmin(cand))
        if cand[i] < upper:
            upper = float(cand[i])
            t_best = float(start[i % len(start)] + (width if i >= len(start) else 0.0))
        keep = lower < upper - tol
        retired_lower = min(retired_lower, float(lower[~keep].min(initial=np.inf)))
        if not keep.any() or halves is None:
            active_lower = float(lower[keep].min(initial=np.inf))
            lo = min(retired_lower, active_lower, upper)
            return _result(lo, upper, t_best, t0, tf, upper - lo <= tol)
        if 2 * int(keep.sum()) > MAX_PIECES:
            lo = min(retired_lower, float(lower[keep].min()))
            return _result(lo, upper, t_best, t0, tf, False)
        pieces, start = pieces[keep], start[keep]
        width /= 2.0
        L, R = halves
        pieces = np.concatenate([np.einsum("ij,pjd->pid", L, pieces),
                                 np.einsum("ij,pjd->pid", R, pieces)])
        start = np.concatenate([start, start + width])
    lo = min(retired_lower, float(lower_fn(pieces).min()))
    return _result(lo, upper, t_best, t0, tf, upper - lo <= tol)


def _result(lower: float, upper: float, tau: float, t0: float, tf: float,
            converged: bool) -> CertifiedDistance:
    return CertifiedDistance(max(0.0, lower), upper, t0 + tau * (tf - t0), converged)


def _ctrl2(ctrl: np.ndarray, what: str) -> np.ndarray:
    c = np.asarray(ctrl, dtype=float)
    if c.ndim != 2 or c.shape[0] < 1 or not np.isfinite(c).all():
        raise ValueError(f"{what}: control points must be a finite (N+1, d) array, "
                         f"got shape {c.shape}")
    return c


def _hulls(pieces: np.ndarray) -> np.ndarray:
    """Convex hulls (shapely geometries) of each piece's 2-D control points."""
    P, n, _ = pieces.shape
    mp = shapely.multipoints(pieces.reshape(-1, 2), indices=np.repeat(np.arange(P), n))
    return shapely.convex_hull(mp)


def curve_polygon_distance(ctrl: np.ndarray, polygon_vertices: np.ndarray,
                           tol: float = 1e-3, t0: float = 0.0,
                           tf: float = 1.0) -> CertifiedDistance:
    """Certify the distance from a 2-D Bezier curve to a polygon over t in [t0, tf].

    0 when they touch or the curve enters it. Valid for any simple polygon; exact hull
    distances via GEOS.

    Parameters
    ----------
    ctrl : numpy.ndarray
        Control points (N+1, 2).
    polygon_vertices : numpy.ndarray
        The polygon's vertices (m, 2).
    tol : float, default 1e-3
        Subdivide until upper - lower <= tol (metres).
    t0, tf : float, default 0.0, 1.0
        The curve's time interval.

    Returns
    -------
    CertifiedDistance
        lower <= min_t distance <= upper.

    Examples
    --------
    >>> d = curve_polygon_distance(np.array([[0., 0.], [1., 2.], [2., 0.]]),
    ...                            np.array([[0., 2.], [2., 2.], [2., 3.], [0., 3.]]))
    >>> round(d.lower, 2), round(d.upper, 2), d.lower <= 1.0 <= d.upper
    (1.0, 1.0, True)
    """
    c = _ctrl2(ctrl, "curve")
    if c.shape[1] != 2:
        raise ValueError(f"curve_polygon_distance needs a planar curve, got d = {c.shape[1]}")
    poly = shapely.Polygon(np.asarray(polygon_vertices, dtype=float))
    if poly.is_empty or not poly.is_valid:
        raise ValueError("polygon_vertices do not form a valid polygon")
    shapely.prepare(poly)
    return _certified_min(
        c,
        lambda pieces: shapely.distance(_hulls(pieces), poly),
        lambda pts: shapely.distance(shapely.points(pts), poly),
        tol, t0, tf)


def _plane_lower(pieces: np.ndarray) -> np.ndarray:
    """Bound below min |x| over each piece's hull, any dimension.

    The larger of the bounding-box distance and the separating plane along the mean
    control point.
    """
    lo, hi = pieces.min(axis=1), pieces.max(axis=1)
    box = np.linalg.norm(np.maximum(0.0, np.maximum(lo, -hi)), axis=1)
    u = pieces.mean(axis=1)
    norm = np.linalg.norm(u, axis=1, keepdims=True)
    u = np.divide(u, norm, out=np.zeros_like(u), where=norm > 0)
    plane = np.einsum("pkd,pd->pk", pieces, u).min(axis=1)
    return np.maximum(box, np.maximum(plane, 0.0))


def curve_curve_distance(ctrl_a: np.ndarray, ctrl_b: np.ndarray, tol: float = 1e-3,
                         t0: float = 0.0, tf: float = 1.0) -> CertifiedDistance:
    """Certify min over t in [t0, tf] of |a(t) - b(t)| for two Bezier curves.

    On the same interval, any dimension; the lower degree is elevated to the higher one.

    Parameters
    ----------
    ctrl_a, ctrl_b : numpy.ndarray
        Control points (Na+1, d) and (Nb+1, d).
    tol : float, default 1e-3
        Subdivide until upper - lower <= tol.
    t0, tf : float, default 0.0, 1.0
        The curves' time interval.

    Returns
    -------
    CertifiedDistance
        lower <= min_t |a(t) - b(t)| <= upper, and a time ``t`` attaining ``upper``.

    Examples
    --------
    >>> a = np.array([[0., 0.], [2., 0.]]); b = np.array([[2., 1.], [0., 1.]])
    >>> d = curve_curve_distance(a, b); round(d.lower, 3), round(d.t, 2)
    (1.0, 0.5)
    """
    a, b = _ctrl2(ctrl_a, "curve a"), _ctrl2(ctrl_b, "curve b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"curves of different dimensions: {a.shape[1]} and {b.shape[1]}")
    n = max(a.shape[0], b.shape[0]) - 1
    a = elevation_matrix(a.shape[0] - 1, n) @ a
    b = elevation_matrix(b.shape[0] - 1, n) @ b
    diff = a - b
    norm = lambda pts: np.linalg.norm(pts, axis=1)  # noqa: E731
    if diff.shape[1] == 2:
        origin = shapely.Point(0.0, 0.0)
        lower = lambda pieces: shapely.distance(_hulls(pieces), origin)  # noqa: E731
    else:
        lower = _plane_lower
    return _certified_min(diff, lower, norm, tol, t0, tf)
