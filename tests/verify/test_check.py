"""The collision checker against geometry computed by hand (and shapely directly)."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.mission.geometry import Region, Shape
from stlplan.verify import check


def one_cell(agent, x, y, half, t=0.0, radius=0.0):
    return check.sample_occupancy(agent, np.array([t]), np.array([[x, y]]),
                                  np.array([np.diag([half, half])]), radius)


def test_clearance_to_a_box_is_the_distance_minus_the_radius():
    wall = Region("wall", Shape("box", (3.0, 4.0, 0.0, 10.0)), obstacle=True)
    occ = one_cell("a", 1.0, 5.0, 0.5, radius=0.25)        # box edge at x = 1.5
    r = check.check_occupancies([occ], [wall], np.array([0.0]))
    assert r.safe and r.min_clearance == pytest.approx(3.0 - 1.5 - 0.25)
    occ = one_cell("a", 2.5, 5.0, 0.5, radius=0.25)        # edge at x = 3: touching
    r = check.check_occupancies([occ], [wall], np.array([0.0]))
    assert not r.safe and r.first_unsafe == 0
    assert r.conflicts[0].other == "obstacle wall"


def test_circle_moving_obstacle_and_door():
    rock = Region("rock", Shape("circle", (5.0, 0.0, 1.0)), obstacle=True)
    occ = one_cell("a", 2.0, 0.0, 0.5)                      # nearest point x = 2.5
    r = check.check_occupancies([occ], [rock], np.array([0.0]))
    assert r.min_clearance == pytest.approx(5.0 - 1.0 - 2.5)
    cart = Region("cart", Shape("box", (10.0, 11.0, -1.0, 1.0)), obstacle=True,
                  velocity=(-1.0, 0.0))
    far = one_cell("a", 2.0, 0.0, 0.5, t=0.0)
    near = one_cell("a", 2.0, 0.0, 0.5, t=7.0)              # cart at [3, 4] then
    clear = check.check_occupancies([far], [cart], np.array([0.0])).min_clearance
    assert clear == pytest.approx(7.5)
    clear = check.check_occupancies([near], [cart], np.array([7.0])).min_clearance
    assert clear == pytest.approx(0.5)
    door = Region("door", Shape("box", (2.0, 3.0, -1.0, 1.0)), obstacle=True, closed=((5.0, 6.0),))
    assert check.check_occupancies([one_cell("a", 2.0, 0.0, 0.5, t=1.0)], [door],
                                   np.array([1.0])).safe
    assert not check.check_occupancies([one_cell("a", 2.0, 0.0, 0.5, t=5.5)], [door],
                                       np.array([5.5])).safe


def test_a_span_sweeps_the_moving_obstacle():
    """Over [0, 4] the cart sweeps x in [6, 11]: a cell spanning that time at x = 5 must
    see it at 0.5 m, though neither end sample is that close."""
    cart = Region("cart", Shape("box", (10.0, 11.0, -1.0, 1.0)), obstacle=True,
                  velocity=(-1.0, 0.0))
    occ = check.Occupancy("a", np.array([0.0]), np.array([4.0]), np.array([0]),
                          np.array([[5.0, 0.0]]), np.array([np.diag([0.5, 0.5])]))
    clear = check.check_occupancies([occ], [cart], np.array([0.0])).min_clearance
    assert clear == pytest.approx(0.5)


def test_agents_pairwise_per_step():
    t = np.arange(3.0)
    a = check.sample_occupancy("a", t, np.array([[0, 0], [1, 0], [2, 0.0]]),
                               np.tile(np.diag([0.2, 0.2]), (3, 1, 1)), 0.1)
    b = check.sample_occupancy("b", t, np.array([[4, 0], [2, 0], [2.1, 0.0]]),
                               np.tile(np.diag([0.2, 0.2]), (3, 1, 1)), 0.1)
    r = check.check_occupancies([a, b], [], t)
    # step 2: the squares overlap by 0.3 m along x (penetration depth), minus both radii
    np.testing.assert_allclose(r.clearance, [4 - 0.4 - 0.2, 1 - 0.4 - 0.2, -0.3 - 0.2],
                               atol=1e-12)
    assert r.first_unsafe == 2 and r.conflicts[0].other == "agent b"


def _sat_signed_distance(P, Q) -> float:
    """Signed distance of two convex shapely polygons: shapely's distance when apart;
    when they overlap, minus the penetration depth, which for convex polygons is the
    smallest overlap of their projections on the edge normals of either (the
    separating axis theorem)."""
    import shapely
    d = shapely.distance(P, Q)
    if d > 0:
        return d
    a, b = np.asarray(P.exterior.coords)[:-1], np.asarray(Q.exterior.coords)[:-1]
    best = np.inf
    for V in (a, b):
        edges = np.roll(V, -1, axis=0) - V
        for n in np.column_stack([-edges[:, 1], edges[:, 0]]):
            if np.hypot(*n) < 1e-12:
                continue
            n = n / np.hypot(*n)
            pa, pb = a @ n, b @ n
            best = min(best, min(pa.max() - pb.min(), pb.max() - pa.min()))
    return -best


def test_pairwise_prefilter_matches_brute_force():
    """The per-step minimum over agent pairs equals a brute-force signed distance on
    every pair (shapely apart, separating axes when overlapping): the prefilter drops
    nothing and overlaps report their depth."""
    rng = np.random.default_rng(5)
    t = np.arange(30.0)
    occs = [check.sample_occupancy(f"a{i}", t, rng.uniform(0, 6, (30, 2)),
                                   rng.normal(scale=0.3, size=(30, 2, 3)), 0.05)
            for i in range(6)]
    r = check.check_occupancies(occs, [], t)
    brute = np.full(30, np.inf)
    for i in range(6):
        for j in range(i + 1, 6):
            d = [_sat_signed_distance(P, Q) - 0.1
                 for P, Q in zip(occs[i].polygons(), occs[j].polygons(), strict=True)]
            brute = np.minimum(brute, d)
    assert (brute < -0.1).sum() >= 3           # overlaps deeper than the radii occur
    np.testing.assert_allclose(r.clearance, brute, atol=1e-9)
    assert (~r.safe_steps).sum() == (brute <= 0).sum()


def _apart(P, shape: Shape) -> bool:
    """Whether the polygon P and the obstacle's exact shape are apart."""
    import shapely
    if shape.kind == "circle":
        cx, cy, r = shape.data
        return shapely.distance(P, shapely.Point(cx, cy)) > r
    return shapely.distance(P, shape.polygon) > 0


@pytest.mark.parametrize("seed", range(3))
def test_overlap_depth_is_the_shortest_separating_translation(seed):
    """Cells overlapping a box, a convex polygon, a non-convex polygon (an L) and a
    circle report minus the penetration depth: no translation of the cell shorter than
    the depth (by 1e-3, 64 directions) separates it from the obstacle, and one of
    length 1.01 depth + 1e-6 (720 directions) does. Apart, the clearance is shapely's
    distance."""
    import shapely
    import shapely.affinity
    rng = np.random.default_rng(seed)
    shapes = [Shape("box", (2.0, 4.0, 1.0, 3.0)),
              Shape("polygon", ((2.0, 1.0), (5.0, 1.5), (3.5, 4.0))),
              Shape("polygon", ((2.0, 1.0), (5.0, 1.0), (5.0, 2.0), (3.0, 2.0), (3.0, 4.0),
                                (2.0, 4.0))),
              Shape("circle", (3.0, 2.0, 1.0))]
    t = np.zeros(8)
    occ = check.Occupancy.of_cells("a", t, t, np.arange(8), rng.uniform(1.5, 4.5, (8, 2)),
                                   rng.normal(scale=0.3, size=(8, 2, 3)), 0.0)
    def directions(n):
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.column_stack([np.cos(a), np.sin(a)])
    overlaps = 0
    for shape in shapes:
        clear = check._obstacle_clearance(occ, occ.polygons(), Region("o", shape, obstacle=True))
        for k, P in enumerate(occ.polygons()):
            if _apart(P, shape):
                exact = shapely.distance(P, shape.polygon) if shape.kind != "circle" else \
                    shapely.distance(P, shapely.Point(shape.data[:2])) - shape.data[2]
                assert clear[k] == pytest.approx(exact, abs=1e-9)
                continue
            depth = -clear[k]
            overlaps += depth > 0.05
            short = max(depth - 1e-3, 0.0)
            assert not any(_apart(shapely.affinity.translate(P, *(short * u)), shape)
                           for u in directions(64))
            long = 1.01 * depth + 1e-6
            assert any(_apart(shapely.affinity.translate(P, *(long * u)), shape)
                       for u in directions(720))
    assert overlaps >= 8
