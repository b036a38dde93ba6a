"""Certified distances against an independent oracle: shapely on 2000-point polylines
of the curve (the polyline's vertices lie on the curve, so its distance is an upper
bound of the curve's; the chord error of the polyline bounds how far below it the true
minimum may be)."""

from __future__ import annotations

import doctest

import numpy as np
import pytest
import shapely

from stlplan.smooth import distance as dist
from stlplan.smooth.bernstein import evaluate

SAMPLES = 2000


def chord_error(pts: np.ndarray) -> float:
    """An upper bound of how far the curve strays from the polyline through ``pts``:
    the longest chord (the curve between two samples stays within one chord length of
    either end, generously)."""
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).max())


def test_doctests():
    assert doctest.testmod(dist).failed == 0


def random_convex_polygon(rng) -> np.ndarray:
    pts = rng.uniform(3, 7, size=(8, 2))
    return np.asarray(shapely.MultiPoint(pts).convex_hull.exterior.coords)[:-1]


def test_curve_polygon_distance_brackets_shapely_on_dense_polylines():
    rng = np.random.default_rng(2026)
    tau = np.linspace(0, 1, SAMPLES)
    touching = 0
    for _ in range(150):
        N = int(rng.integers(1, 9))
        ctrl = rng.uniform(0, 10, size=(N + 1, 2))
        poly = random_convex_polygon(rng)
        d = dist.curve_polygon_distance(ctrl, poly, tol=1e-3)
        pts = evaluate(ctrl, tau)
        oracle = shapely.distance(shapely.LineString(pts), shapely.Polygon(poly))
        touching += oracle == 0
        assert d.converged and d.upper - d.lower <= 1e-3 + 1e-12
        # lower is certified: never above the curve's true distance (<= the polyline's)
        assert d.lower <= oracle + 1e-9
        # upper is a real point of the curve: at least the true distance, which is at
        # least the polyline's minus its chord error
        assert d.upper >= oracle - chord_error(pts) - 1e-9
        # the witness time is a point within upper
        p = evaluate(ctrl, [d.t])[0]
        assert shapely.distance(shapely.Point(p), shapely.Polygon(poly)) <= d.upper + 1e-9
    assert 0 < touching < 150           # both cases were exercised


def test_curve_curve_distance_brackets_dense_sampling_in_2d_and_3d():
    rng = np.random.default_rng(5)
    tau = np.linspace(0, 1, 20001)
    for dim in (2, 3):
        for _ in range(40 if dim == 2 else 20):
            a = rng.uniform(0, 5, size=(int(rng.integers(1, 7)), dim))
            b = rng.uniform(0, 5, size=(int(rng.integers(1, 7)), dim))
            d = dist.curve_curve_distance(a, b, tol=1e-3, t0=2.0, tf=4.0)
            gaps = np.linalg.norm(evaluate(a, tau) - evaluate(b, tau), axis=1)
            assert d.converged
            assert d.lower <= gaps.min() + 1e-9
            assert d.upper >= gaps.min() - 1e-3          # 20001 samples: tiny chord error
            assert 2.0 <= d.t <= 4.0


def test_curves_that_cross_have_distance_zero():
    a = np.array([[0.0, 0.0], [2.0, 2.0]])
    b = np.array([[0.0, 2.0], [2.0, 0.0]])
    d = dist.curve_curve_distance(a, b)
    assert d.lower == 0.0 and d.upper <= 1e-3 and abs(d.t - 0.5) <= 1e-3


def test_bad_input_raises():
    with pytest.raises(ValueError):
        dist.curve_polygon_distance(np.zeros((3, 3)), np.eye(3)[:, :2])
    with pytest.raises(ValueError):
        dist.curve_curve_distance(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError):
        dist.curve_polygon_distance(np.zeros((3, 2)), [[0, 0], [1, 0], [1, 1]], tol=0.0)
