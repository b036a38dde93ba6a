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
    np.testing.assert_allclose(r.clearance, [4 - 0.4 - 0.2, 1 - 0.4 - 0.2, -0.2], atol=1e-12)
    assert r.first_unsafe == 2 and r.conflicts[0].other == "agent b"


def test_pairwise_prefilter_matches_brute_force():
    """The per-step minimum over agent pairs equals shapely's distance on every pair."""
    import shapely
    rng = np.random.default_rng(5)
    t = np.arange(30.0)
    occs = [check.sample_occupancy(f"a{i}", t, rng.uniform(0, 6, (30, 2)),
                                   rng.normal(scale=0.3, size=(30, 2, 3)), 0.05)
            for i in range(6)]
    r = check.check_occupancies(occs, [], t)
    brute = np.full(30, np.inf)
    for i in range(6):
        for j in range(i + 1, 6):
            d = shapely.distance(occs[i].polygons(), occs[j].polygons()) - 0.1
            brute = np.minimum(brute, d)
    np.testing.assert_allclose(r.clearance, brute, atol=1e-12)
    assert (~r.safe_steps).sum() == (brute <= 0).sum()
