"""``Region.signed_distance`` against geometry computed independently, point by point,
with shapely's scalar API: distance to the boundary, sign from ``contains``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
import shapely.affinity
from shapely.geometry import Point, Polygon, box

from stlplan.mission.geometry import Region, Shape


def _points(xmin, xmax, ymin, ymax, n=400) -> np.ndarray:
    """Random points (the same for the same arguments, whatever runs first) plus a lattice
    that hits edges, corners and vertices exactly."""
    rng = np.random.default_rng(20240607)
    rand = np.column_stack([rng.uniform(xmin, xmax, n), rng.uniform(ymin, ymax, n)])
    gx, gy = np.meshgrid(np.arange(xmin, xmax + 0.25, 0.5), np.arange(ymin, ymax + 0.25, 0.5))
    return np.vstack([rand, np.column_stack([gx.ravel(), gy.ravel()])])


def reference(poly: Polygon, xy: np.ndarray) -> np.ndarray:
    """Signed distance, one shapely call per point: + inside, - outside, 0 on the boundary."""
    out = []
    for x, y in xy:
        p = Point(x, y)
        d = poly.boundary.distance(p) if not poly.is_empty else math.inf
        out.append(d if poly.contains(p) else -d)
    return np.array(out)


def sd(region: Region, xy: np.ndarray, t: float | np.ndarray = 0.0, buffer: float = 0.0):
    return region.signed_distance(xy, np.broadcast_to(np.asarray(t, float), len(xy)), buffer)


BOX = Shape("box", (1.0, 4.0, -1.0, 2.0))
# non-convex (an L) so that "distance to the nearest edge" is not "distance to the hull"
L_SHAPE = Shape("polygon", ((0.0, 0.0), (4.0, 0.0), (4.0, 1.0), (1.0, 1.0), (1.0, 3.0),
                            (0.0, 3.0)))
TRIANGLE = Shape("polygon", ((0.0, 0.0), (3.0, 0.5), (1.0, 2.5)))
CIRCLE = Shape("circle", (2.0, -1.0, 1.5))


@pytest.mark.parametrize("shape, poly", [
    (BOX, box(1.0, -1.0, 4.0, 2.0)),
    (L_SHAPE, Polygon(L_SHAPE.data)),
    (TRIANGLE, Polygon(TRIANGLE.data)),
], ids=["box", "L-polygon", "triangle"])
def test_static_shapes_match_shapely(shape, poly):
    xy = _points(-2, 6, -3, 5)
    got = sd(Region("R", shape), xy)
    np.testing.assert_allclose(got, reference(poly, xy), atol=1e-12, rtol=0)
    # the sample is worth something: points inside, outside and exactly on the boundary
    assert (got > 0).any() and (got < 0).any() and (got == 0).any()


def test_box_values_by_hand():
    xy = np.array([[2.5, 0.5], [1.5, 0.0], [0.0, 0.0], [0.0, -2.0], [5.0, 3.0], [4.0, 2.0]])
    np.testing.assert_allclose(sd(Region("R", BOX), xy),
                               [1.5, 0.5, -1.0, -math.sqrt(2), -math.sqrt(2), 0.0])


def test_circle_is_exact_not_its_polygon():
    """r - |p - c| exactly; a fine shapely disc agrees to its chord error."""
    cx, cy, r = CIRCLE.data
    xy = _points(-1, 5, -4, 2)
    got = sd(Region("R", CIRCLE), xy)
    exact = np.array([r - Point(cx, cy).distance(Point(x, y)) for x, y in xy])
    np.testing.assert_allclose(got, exact, atol=1e-12, rtol=0)
    fine = Point(cx, cy).buffer(r, quad_segs=512)
    np.testing.assert_allclose(got, reference(fine, xy), atol=r * 1e-5, rtol=0)
    assert sd(Region("R", CIRCLE), np.array([[cx, cy]]))[0] == r


@pytest.mark.parametrize("shape, poly", [
    (BOX, box(1.0, -1.0, 4.0, 2.0)),
    (L_SHAPE, Polygon(L_SHAPE.data)),
], ids=["box", "L-polygon"])
def test_moving_obstacle_is_translated_by_velocity_times_t(shape, poly):
    v = (0.3, -0.2)
    region = Region("cart", shape, obstacle=True, velocity=v)
    xy = _points(-2, 10, -6, 5, n=100)
    for t in (0.0, 1.0, 7.5, 20.0):
        moved = shapely.affinity.translate(poly, v[0] * t, v[1] * t)
        np.testing.assert_allclose(sd(region, xy, t), reference(moved, xy), atol=1e-12)
        assert region.at(t).equals(moved)
    # times differ per point: each point sees the obstacle where it is at its own time
    t = np.linspace(0, 20, len(xy))
    want = [reference(shapely.affinity.translate(poly, v[0] * ti, v[1] * ti), p[None])[0]
            for ti, p in zip(t, xy, strict=True)]
    np.testing.assert_allclose(region.signed_distance(xy, t), want, atol=1e-12)


def test_moving_circle():
    region = Region("ball", CIRCLE, velocity=(1.0, 0.5))
    xy = np.array([[2.0, -1.0], [4.0, 0.0], [0.0, 0.0]])
    # at t = 2 the centre has moved from (2, -1) to (4, 0)
    np.testing.assert_allclose(sd(region, xy, 2.0), [1.5 - math.hypot(2, 1), 1.5, 1.5 - 4.0])


def test_door_is_absent_outside_its_windows():
    door = Region("door", BOX, obstacle=True, closed=((0.0, 4.0), (10.0, 12.0)))
    xy = np.array([[2.5, 0.5], [0.0, 0.0]])
    static = sd(Region("R", BOX), xy)
    for t in (0.0, 2.0, 4.0, 10.0, 11.5, 12.0):
        np.testing.assert_array_equal(sd(door, xy, t), static)
        assert door.at(t) is not None
    for t in (4.5, 9.5, 12.5, 100.0):
        np.testing.assert_array_equal(sd(door, xy, t), [-np.inf, -np.inf])
        assert door.at(t) is None
    t = np.array([3.5, 5.0])
    np.testing.assert_array_equal(door.signed_distance(xy, t), [static[0], -np.inf])
    np.testing.assert_array_equal(door.present(np.array([0, 4, 4.5, 10, 12, 12.5])),
                                  [True, True, False, True, True, False])


def test_moving_door_combines_both():
    region = Region("d", BOX, velocity=(1.0, 0.0), closed=((2.0, 3.0),))
    xy = np.array([[4.5, 0.5]])
    assert sd(region, xy, 1.0)[0] == -np.inf
    assert sd(region, xy, 2.0)[0] == pytest.approx(1.5)  # box at x in [3, 6]


@pytest.mark.parametrize("b", [0.5, -0.5, 0.25, -1.2])
def test_box_buffer_is_the_grown_box(b):
    xmin, xmax, ymin, ymax = BOX.data
    want = box(xmin - b, ymin - b, xmax + b, ymax + b)
    xy = _points(-2, 7, -4, 5)
    np.testing.assert_allclose(sd(Region("R", BOX), xy, buffer=b), reference(want, xy),
                               atol=1e-12)


def test_box_buffer_by_hand_and_shrunk_to_nothing():
    r = Region("R", BOX)
    centre = np.array([[2.5, 0.5]])
    assert sd(r, centre, buffer=0.5)[0] == 2.0
    assert sd(r, centre, buffer=-1.0)[0] == 0.5
    assert sd(r, np.array([[0.5, 0.5]]), buffer=0.5)[0] == 0.0
    np.testing.assert_array_equal(sd(r, _points(0, 5, -2, 3, 20), buffer=-1.5), -np.inf)


@pytest.mark.parametrize("b", [0.5, -0.5, -1.4])
def test_circle_buffer_changes_the_radius_exactly(b):
    cx, cy, r = CIRCLE.data
    xy = _points(-1, 5, -4, 2, n=200)
    exact = np.array([r + b - Point(cx, cy).distance(Point(x, y)) for x, y in xy])
    np.testing.assert_allclose(sd(Region("R", CIRCLE), xy, buffer=b), exact, atol=1e-12)


def test_circle_shrunk_to_nothing():
    np.testing.assert_array_equal(sd(Region("R", CIRCLE), np.array([[2.0, -1.0]]), buffer=-1.5),
                                  [-np.inf])


@pytest.mark.parametrize("b", [0.3, -0.2], ids=["grown", "shrunk"])
def test_polygon_buffer_follows_shapely(b):
    poly = Polygon(L_SHAPE.data)
    xy = _points(-2, 6, -2, 5)
    got = sd(Region("R", L_SHAPE), xy, buffer=b)
    want = reference(poly.buffer(b, join_style="mitre", mitre_limit=10.0), xy)
    np.testing.assert_allclose(got, want, atol=1e-9)
    # conservative both ways against the exact offset (round joins): grown, the mitred L
    # contains the Minkowski sum (an obstacle only gets bigger); shrunk, it lies inside the
    # erosion, whose inner corner is an arc (a region only gets smaller)
    exact = reference(poly.buffer(b, quad_segs=256), xy)
    chord = 1e-5  # the 256-segment arcs lie inside the true ones by at most this
    if b > 0:
        assert (got >= exact - chord).all() and (got > exact + 1e-3).any()
    else:
        assert (got <= exact + chord).all() and (got < exact - 1e-3).any()


def test_moving_obstacle_with_buffer():
    region = Region("cart", BOX, velocity=(0.3, 0.0))
    xy = np.array([[5.5, 0.5]])
    # at t = 10 the box spans x in [4, 7]; grown by 0.5 its top edge is 2.5 above y = 0.5
    assert sd(region, xy, 10.0, buffer=0.5)[0] == pytest.approx(2.0)


def test_task1_regions():
    """The loaded mission's regions, against the same references."""
    from pathlib import Path

    from stlplan.mission.loader import load_mission
    m = load_mission(Path(__file__).resolve().parents[2] / "specs" / "task1.stl")
    xy = _points(0, 10, 0, 10, n=100)
    cart_at_10 = box(3.0, 4.5, 4.0, 5.5)
    np.testing.assert_allclose(sd(m.regions["cart"], xy, 10.0), reference(cart_at_10, xy),
                               atol=1e-12)
    c = Polygon(((7, 1), (9, 1), (9, 3), (7, 3)))
    np.testing.assert_allclose(sd(m.regions["C"], xy, 3.0), reference(c, xy), atol=1e-12)
    assert (sd(m.regions["door"], xy, 5.0) == -np.inf).all()
    np.testing.assert_allclose(sd(m.regions["door"], xy, 11.0),
                               reference(box(5, 0, 6, 1), xy), atol=1e-12)
