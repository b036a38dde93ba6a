"""Paths (stlplan.control.paths): arc-length parameterisation, tangent angle and
curvature checked by finite differences of the points, the Serret-Frenet frame,
and distances against a brute-force oracle; Bezier points against de Casteljau."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stlplan.control import paths as P

PATHS = {
    "line": P.line((1, 2), (31, -8)),
    "arc_ccw": P.arc((0, 0), 5, -0.5, 2.0),
    "arc_cw": P.arc((3, 1), 8, 1.0, -1.5),
    "circle": P.circle((2, 2), 6),
    "circle_cw": P.circle((0, 0), 4, clockwise=True),
    "waypoints": P.waypoints([(0, 0), (10, 0), (10, 10), (25, 12)], radius=2),
    "bezier": P.bezier([(0, 0), (6, 0), (10, 8), (16, 8)]),
}


@pytest.mark.parametrize("name", PATHS)
def test_unit_speed_tangent_and_curvature_by_finite_differences(name):
    path = PATHS[name]
    rng = np.random.default_rng(1)
    s = rng.uniform(0.01, 0.99, 40) * path.length
    h = 1e-4 * path.length
    d = (path.point(s + h) - path.point(s - h)) / (2 * h)
    assert np.allclose(np.hypot(d[:, 0], d[:, 1]), 1, atol=1e-4)        # arc length
    heading = path.heading(s)
    assert np.allclose(np.cos(heading), d[:, 0], atol=1e-4)
    assert np.allclose(np.sin(heading), d[:, 1], atol=1e-4)
    dh = np.angle(np.exp(1j * (path.heading(s + h) - path.heading(s - h)))) / (2 * h)
    smooth = np.abs(path.curvature(s + h) - path.curvature(s - h)) < 1e-9
    if name == "bezier":
        smooth[:] = True
    assert smooth.sum() > 20
    assert np.allclose(dh[smooth], path.curvature(s)[smooth], atol=1e-3)


def test_lengths_and_ends():
    assert PATHS["line"].length == pytest.approx(math.hypot(30, 10))
    assert PATHS["arc_ccw"].length == pytest.approx(5 * 2.5)
    assert PATHS["circle"].length == pytest.approx(2 * math.pi * 6)
    assert np.allclose(PATHS["circle"].point([0.0]), [[2, -4]])        # starts heading east
    assert PATHS["circle"].heading([0.0])[0] == pytest.approx(0)
    assert np.allclose(PATHS["circle_cw"].point([0.0]), [[0, 4]])
    assert PATHS["circle_cw"].curvature([1.0])[0] == pytest.approx(-0.25)
    w = PATHS["waypoints"]
    assert np.allclose(w.point([0.0, w.length]), [[0, 0], [25, 12]])
    b = PATHS["bezier"]
    assert np.allclose(b.point([0.0, b.length]), [[0, 0], [16, 8]], atol=1e-9)


def test_bezier_points_match_de_casteljau():
    ctrl = np.array([(0, 0), (6, 0), (10, 8), (16, 8)], float)
    b = PATHS["bezier"]
    tt = np.linspace(0, 1, 20001)
    curve = _casteljau(ctrl, tt)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(curve, axis=0).T))])
    for k in range(0, 20001, 2500):      # the point at parameter t, found by arc length
        assert np.allclose(b.point([s[k]])[0], curve[k], atol=2e-3)


def _casteljau(ctrl: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (len(t), 2) by de Casteljau's repeated linear interpolation."""
    pts = np.repeat(ctrl[None], len(t), axis=0)
    w = t[:, None, None]
    while pts.shape[1] > 1:
        pts = (1 - w) * pts[:, :-1] + w * pts[:, 1:]
    return pts[:, 0]


@pytest.mark.parametrize("name", PATHS)
def test_frame_errors_and_distance(name):
    path = PATHS[name]
    rng = np.random.default_rng(2)
    s = rng.uniform(0.1, 0.9, 20) * path.length
    off = rng.uniform(-0.3, 0.3, 20)
    h = path.heading(s)
    xy = path.point(s) + off[:, None] * np.column_stack([-np.sin(h), np.cos(h)])
    x_e, y_e = path.frame_errors(xy, s)
    assert np.allclose(x_e, 0, atol=1e-9) and np.allclose(y_e, off, atol=1e-9)
    dense = path.point(np.linspace(0, path.length, 20001))           # brute force
    brute = np.min(np.hypot(*(xy[:, None, :] - dense[None]).transpose(2, 0, 1)), axis=1)
    assert np.allclose(path.distance(xy), brute, atol=2e-3)


def test_open_paths_continue_along_their_end_tangents():
    line = PATHS["line"]
    d = np.array([30, -10]) / math.hypot(30, 10)
    assert np.allclose(line.point([-2.0, line.length + 3]),
                       [np.array([1, 2]) - 2 * d, np.array([31, -8]) + 3 * d])
    arc = PATHS["arc_ccw"]
    assert arc.curvature([arc.length + 1])[0] == 0


@pytest.mark.parametrize("make, message", [
    (lambda: P.line((1, 1), (1, 1)), "two different points"),
    (lambda: P.circle((0, 0), 0), "radius > 0"),
    (lambda: P.waypoints([(0, 0), (1, 0), (1, 10)], radius=3), "too short"),
    (lambda: P.waypoints([(0, 0), (0, 0)]), "same point"),
    (lambda: P.waypoints([(0, 0), (5, 0), (0, 0)]), "turns back"),
    (lambda: P.bezier([(0, 0), (0, 0)]), "stops"),
])
def test_degenerate_paths_are_refused(make, message):
    with pytest.raises(P.PathError, match=message):
        make()
