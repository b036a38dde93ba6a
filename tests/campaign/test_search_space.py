"""The falsifier's search space and the explicit disturbance signal (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.campaign.search_space import (Range, SearchSpace, cube_to_ball, parse_half_widths,
                                           parse_ranges)
from stlplan.control.simulate import DisturbanceSignal
from stlplan.errors import StlplanError

RNG = np.random.default_rng(19)


def space(**kw) -> SearchSpace:
    base = dict(agents=("a", "b"), state_names=("x", "y", "theta"), dim=2, bound=0.05,
                t0=1.0, duration=24.0)
    return SearchSpace(**(base | kw))


def test_cube_to_ball_maps_shells_to_spheres():
    z = RNG.uniform(-1, 1, (2000, 3))
    w = cube_to_ball(z)
    # the sup-norm shell ||z||_inf = r goes to the sphere of radius r, same direction
    assert np.allclose(np.linalg.norm(w, axis=1), np.abs(z).max(axis=1))
    cos = (w * z).sum(1) / np.linalg.norm(w, axis=1) / np.linalg.norm(z, axis=1)
    assert np.allclose(cos, 1.0)
    assert np.array_equal(cube_to_ball(np.zeros((1, 3))), np.zeros((1, 3)))


@pytest.mark.parametrize("kind", ["constant", "linear"])
def test_decoded_disturbance_stays_in_the_ball_at_every_instant(kind):
    sp = space(kind=kind, pieces=5)
    assert sp.size == 2 * sp.knots * 2 and sp.knots == 5 + (kind == "linear")
    c = sp.decode(RNG.random((50, sp.size)))
    for t in np.linspace(0.0, 26.0, 301):          # before, inside and after the span
        assert np.linalg.norm(c.signal.at(t), axis=-1).max() <= 0.05 + 1e-12
    corner = sp.decode(np.ones((1, sp.size)))         # a cube corner: on the sphere
    assert np.allclose(np.linalg.norm(corner.signal.values, axis=-1), 0.05)


def test_signal_against_an_independent_evaluation():
    """Piecewise constant: the value of the piece the time falls in (searchsorted);
    piecewise linear: np.interp between the pieces' ends, per component."""
    v = RNG.uniform(-1, 1, (3, 2, 4, 2)) * 0.3
    const = DisturbanceSignal(v, 2.0, 8.0, 1.0, "constant")
    lin = DisturbanceSignal(v, 2.0, 8.0, 1.0, "linear")
    assert const.pieces == 4 and lin.pieces == 3
    for t in RNG.uniform(2.0, 10.0, 200):
        piece = np.searchsorted(np.linspace(2, 10, 5)[1:-1], t, side="right")
        assert np.array_equal(const.at(t), v[:, :, piece])
        ends = np.linspace(2, 10, 4)
        want = np.stack([[[np.interp(t, ends, v[r, a, :, d]) for d in range(2)]
                          for a in range(2)] for r in range(3)])
        assert np.allclose(lin.at(t), want, atol=1e-14)


def test_signal_refuses_values_outside_its_bound():
    with pytest.raises(StlplanError, match="exceed their bound 0.1"):
        DisturbanceSignal(np.full((1, 1, 2, 2), 0.08), 0.0, 1.0, 0.1)
    with pytest.raises(StlplanError, match="kind constant or linear"):
        DisturbanceSignal(np.zeros((1, 1, 2, 2)), 0.0, 1.0, 0.1, "cubic")
    with pytest.raises(StlplanError, match="more knots"):
        DisturbanceSignal(np.zeros((1, 1, 1, 2)), 0.0, 1.0, 0.1, "linear")


def test_initial_offsets_and_ranges_decode_inside_their_boxes():
    sp = space(initial=(("x", 0.1), ("theta", 0.2)),
               params=(Range("R", 0.018, 0.022),), gains=(Range("k1", 1.0, 3.0),))
    assert sp.size == 2 * (4 * 2 + 2) + 2
    Z = RNG.random((100, sp.size))
    c = sp.decode(Z)
    assert np.abs(c.offsets[..., 0]).max() <= 0.1 and np.abs(c.offsets[..., 2]).max() <= 0.2
    assert not c.offsets[..., 1].any()                  # y not searched
    assert all(0.018 <= p["R"] <= 0.022 for p in c.params)
    assert all(1.0 <= g["k1"] <= 3.0 for g in c.gains)
    assert not c.shared and space().decode(Z[:, :16]).shared
    # the unit cube's ends are the boxes' ends
    lo, hi = sp.decode(np.zeros((1, sp.size))), sp.decode(np.ones((1, sp.size)))
    assert lo.params[0]["R"] == 0.018 and hi.gains[0]["k1"] == 3.0
    assert np.allclose(hi.offsets[0, :, [0, 2]].T, [[0.1, 0.2], [0.1, 0.2]])


def test_bad_spaces_and_options_are_named():
    with pytest.raises(StlplanError, match="--initial-box: unknown state 'vx'"):
        space(initial=(("vx", 0.1),))
    with pytest.raises(StlplanError, match="--pieces"):
        space(pieces=0)
    with pytest.raises(StlplanError, match="kind 'cubic'"):
        space(kind="cubic")
    with pytest.raises(StlplanError, match="--param: bad range 'R=2'"):
        parse_ranges("R=2", "--param")
    with pytest.raises(StlplanError, match="--gain-range: bad range 'k1=3:1'"):
        parse_ranges("k1=3:1", "--gain-range")
    with pytest.raises(StlplanError, match="--initial-box: bad half-width 'x'"):
        parse_half_widths("x")
    assert parse_half_widths("0.2") == (("x", 0.2), ("y", 0.2))
    assert parse_half_widths("x=0.1,theta=0.3") == (("x", 0.1), ("theta", 0.3))
    assert parse_ranges("R=0.01:0.03, k=1:2", "--param") == (Range("R", 0.01, 0.03),
                                                             Range("k", 1.0, 2.0))
