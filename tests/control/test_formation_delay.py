"""Communication delays in formations (the network's ``delay D``): the couplings use
the states of D seconds ago (Olfati-Saber and Murray, IEEE TAC 2004). The printed
bound tau < pi / (2 k lambda_max(L)) for leaderless first-order consensus on an
undirected graph is checked against the simulation: just below it the team converges,
just above it diverges; and the guarantee says so."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from stlplan.control.consensus_theory import delay_bound
from stlplan.control.formation import simulate_formation
from stlplan.errors import SpecError, StlplanError
from stlplan.mission.loader import loads_mission

RATE = 50.0


def team(n: int, edges, k: float, delay: float, starts, horizon: float = 40) -> str:
    agents = "\n".join(f"agent a{i + 1} : single_integrator {{ start ({x!r}, {y!r}) }}"
                       for i, (x, y) in enumerate(starts))
    net = ", ".join(f"a{i + 1} - a{j + 1}" for i, j in edges)
    return (f"time step 0.1 horizon {horizon:g}\nworkspace box(-90, 90, -90, 90)\n{agents}\n"
            f"require meet: F[0,{horizon - 5:g}] G[0,5] formation_error <= 0.05\n"
            f"network undirected {{ edges {net}  delay {delay!r} }}\n"
            f"formation point {{ gains k = {k!r} }}\n")


def random_graph(rng) -> tuple[int, list[tuple[int, int]]]:
    """A random connected undirected graph on 4 to 6 vertices."""
    n = int(rng.integers(4, 7))
    while True:
        g = nx.gnp_random_graph(n, 0.5, seed=int(rng.integers(1 << 30)))
        if nx.is_connected(g):
            return n, sorted(g.edges())


@pytest.mark.parametrize("seed", range(3))
def test_the_delay_bound_separates_convergence_from_divergence(seed):
    rng = np.random.default_rng(seed)
    n, edges = random_graph(rng)
    k = float(rng.uniform(0.5, 1.5))
    adj = nx.to_numpy_array(nx.Graph(edges), nodelist=range(n))
    lam = max(np.linalg.eigvalsh(np.diag(adj.sum(1)) - adj))
    bound = np.pi / (2 * k * lam)
    assert delay_bound(adj, k) == pytest.approx(bound)
    starts = [tuple(float(v) for v in p) for p in rng.uniform(-3, 3, (n, 2))]
    for factor, converges in ((0.85, True), (1.15, False)):
        delay = round(factor * bound * RATE) / RATE        # a whole number of updates
        r = simulate_formation(loads_mission(team(n, edges, k, delay, starts)), rate=RATE)
        err = r.team_error
        assert r.theory.delay_bound == pytest.approx(bound)
        assert r.theory.guaranteed is converges
        if converges:
            assert err[-1] < 1e-3 * err[0], (delay, bound, err[-1])
            assert r.verdict == "satisfied"
        else:
            assert err[-1] > 10 * err[0], (delay, bound, err[-1])
            assert r.verdict == "violated"


def test_no_delay_no_bound_and_a_delay_on_a_leader_case_is_not_guaranteed():
    starts = [(1.0, -2.0), (-2.0, 0.5), (0.5, 2.0), (3.0, 1.0)]
    text = team(4, [(0, 1), (1, 2), (2, 3)], 1.0, 0.0, starts, 20)
    assert simulate_formation(loads_mission(text), rate=RATE).theory.delay_bound is None
    lead = text.replace("formation point { gains k = 1.0 }",
                        "formation line(spacing = 1) { leader a1 "
                        "frame line(start = (0, 0), speed = 0.1) }").replace(
        "delay 0.0", "delay 0.1")
    r = simulate_formation(loads_mission(lead), rate=RATE)
    assert not r.theory.guaranteed and "no delay bound is known" in r.theory.reason
    assert r.verdict in ("not guaranteed", "violated")


def test_a_delay_with_event_triggering_is_refused():
    m = loads_mission(team(4, [(0, 1), (1, 2), (2, 3)], 1.0, 0.2,
                           [(1.0, -2.0), (-2.0, 0.5), (0.5, 2.0), (3.0, 1.0)], 20))
    with pytest.raises(StlplanError, match="event-triggered broadcasting with a "
                                           "communication delay"):
        simulate_formation(m, trigger=0.01)


@pytest.mark.parametrize("delay, message", [("-1", "seconds in \\[0, 20\\)"),
                                            ("20", "seconds in \\[0, 20\\)")])
def test_bad_delays_are_located(delay, message):
    text = team(4, [(0, 1)], 1.0, 0.0, [(0.0, 0.0)] * 4, 20).replace("delay 0.0",
                                                                     f"delay {delay}")
    with pytest.raises(SpecError, match=message) as exc:
        loads_mission(text)
    assert (exc.value.loc.line, exc.value.loc.column) == (8, 37)     # at `delay`


def test_the_command_prints_the_bound(stlplan_cli, tmp_path):
    spec = tmp_path / "delayed.stl"
    spec.write_text(team(4, [(0, 1), (1, 2), (2, 3), (3, 0)], 1.0, 0.5,
                         [(1.0, -2.0), (-2.0, 0.5), (0.5, 2.0), (3.0, 1.0)], 20))
    r = stlplan_cli("formation", spec, "--rate", "50")
    assert "bound pi / (2 k lambda_max) = 0.3927 s" in r.stdout, r.stdout + r.stderr
    assert "NOT below, diverges" in r.stdout and r.returncode == 1
