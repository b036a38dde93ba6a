"""Coordinated paths following and tracking (stlplan.control.coordinated_paths): the
along-path coordination error (by geometry) decays under leader-follower and the
centralised reference point; decentralised consensus on the path parameters
converges over a connected graph at the rate the Laplacian predicts, and not over a
disconnected one; delays and event-triggered broadcasting."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.control import paths as P
from stlplan.control.coordinated_paths import (Comms, Coordination, Vehicle, along_path,
                                               coordination_error, simulate)
from stlplan.errors import StlplanError

LINES = [P.line((0, 10 * i), (300, 10 * i)) for i in range(3)]
STARTS = [(8, -1, 0.2, 1.5, 0, 0), (0, 11, -0.1, 1.5, 0, 0), (-6, 19, 0, 1.5, 0, 0)]


def _team(**kw):
    return [Vehicle(f"a{i + 1}", LINES[i], STARTS[i], 1.5, **kw) for i in range(3)]


def _coord_error(run, vehicles):
    return coordination_error(along_path(run, [v.path for v in vehicles],
                                         [v.offset for v in vehicles]))


@pytest.mark.parametrize("mode, factor", [("leader", 0.3), ("reference", 0.02)])
def test_coordination_error_decays(mode, factor):
    """a3 starts 14 m behind a1 (6 m before its path's start); the followers catch up
    at most k_c = 0.5 m/s faster than the leader's 1.5 m/s."""
    team = _team()
    run = simulate(team, 25, 0.5, Coordination(mode, "a1" if mode == "leader" else None),
                   substep=0.25)
    e = _coord_error(run, team)
    assert e.max() > 0.03
    assert e[-1] < factor * e.max()
    W = e[len(e) // 4:]                      # after the approach: never growing
    assert np.diff(W).max() <= 1e-5


@pytest.mark.slow
def test_offsets_shift_the_formation():
    team = [Vehicle(v.name, v.path, v.start, v.speed, offset=o)
            for v, o in zip(_team(), [0.0, 0.02, -0.02], strict=True)]
    run = simulate(team, 60, 0.25, Coordination("leader", "a1"), substep=0.25)
    eta = along_path(run, LINES, [0, 0, 0])[-1]
    assert eta[1] - eta[0] == pytest.approx(0.02, abs=2e-3)
    assert eta[2] - eta[0] == pytest.approx(-0.02, abs=2e-3)


def _consensus(adjacency, duration=10, **kw):
    team = _team()
    comms = Comms(lambda t: adjacency, **kw)
    return team, simulate(team, duration, 0.5, Coordination("consensus", k_tau=0.5),
                          comms=comms)


LINE_GRAPH = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], float)
SPLIT = np.array([[0, 1, 0], [1, 0, 0], [0, 0, 0]], float)     # a3 hears no one


def test_consensus_converges_on_a_connected_graph_at_the_predicted_rate():
    team, run = _consensus(LINE_GRAPH)
    tau = run.reference
    spread = tau.max(axis=1) - tau.min(axis=1)
    lam2 = np.sort(np.linalg.eigvalsh(np.diag(LINE_GRAPH.sum(1)) - LINE_GRAPH))[1]
    rate = -np.polyfit(run.times[1:], np.log(spread[1:]), 1)[0]
    predicted = -np.log(1 - 0.5 * 0.5 * lam2) / 0.5        # the sampled (held) law
    assert rate == pytest.approx(predicted, rel=0.02)
    assert spread[-1] < 5e-3 * spread[0]


def test_consensus_does_not_converge_without_a_spanning_tree():
    team, run = _consensus(SPLIT)
    tau = run.reference
    gap = tau[:, 2] - (tau[:, 0] + tau[:, 1]) / 2          # a3 against the pair's mean
    assert abs(gap[0]) > 0.01
    assert gap[-1] == pytest.approx(gap[0], rel=1e-9)
    assert abs(tau[-1, 0] - tau[-1, 1]) < 5e-3 * abs(tau[0, 0] - tau[0, 1])


def test_consensus_with_delays_and_event_triggered_broadcasts_still_converges():
    _, periodic = _consensus(LINE_GRAPH)
    team, run = _consensus(LINE_GRAPH, delays=(0.5, 0.0, 1.0), trigger=1e-3)
    assert run.messages < 0.6 * periodic.messages
    spread = run.reference.max(axis=1) - run.reference.min(axis=1)
    assert spread[-1] < 0.05 * spread[0]


def test_consensus_needs_a_network():
    with pytest.raises(StlplanError, match="network"):
        simulate(_team(), 1, 0.2, Coordination("consensus"))
