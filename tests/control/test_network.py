"""The communication graph over time: Laplacians, spanning trees, drop-outs and the
connectivity-in-the-mean figure mu, checked against independent computations
(networkx's algebraic connectivity, eigenvalues of hand-built averages)."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from stlplan.control.network import (analyse, connectivity_in_the_mean, has_spanning_tree,
                                     laplacians, q_matrix, rate_estimate, realise,
                                     scheduled_edges, spanning_tree_roots,
                                     union_has_spanning_tree)
from stlplan.mission.model import Network

AG = ("a", "b", "c", "d")


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_q_matrix_is_an_orthonormal_complement_of_ones(n):
    q = q_matrix(n)
    assert q.shape == (n - 1, n)
    np.testing.assert_allclose(q @ np.ones(n), 0, atol=1e-12)
    np.testing.assert_allclose(q @ q.T, np.eye(n - 1), atol=1e-12)


def test_laplacian_of_an_undirected_path_matches_networkx():
    top = realise(Network(False, (("a", "b"), ("b", "c"), ("c", "d"))), AG, 1.0, 3)
    lap = laplacians(top.adjacency[0])
    ref = nx.laplacian_matrix(nx.path_graph(AG), nodelist=AG).toarray()
    np.testing.assert_array_equal(lap, ref)
    np.testing.assert_allclose(lap.sum(axis=1), 0)


def test_directed_edges_go_one_way():
    top = realise(Network(True, (("a", "b"),)), AG[:2], 1.0, 1)
    # b hears a: row b has the entry
    np.testing.assert_array_equal(top.adjacency[0], [[0, 0], [1, 0]])
    np.testing.assert_array_equal(laplacians(top.adjacency[0]), [[0, 0], [-1, 1]])


@pytest.mark.parametrize("edges, directed, roots", [
    ((("a", "b"), ("b", "c"), ("c", "d")), True, ("a",)),
    ((("a", "b"), ("c", "b"), ("b", "d")), True, ()),                  # a and c both roots
    ((("a", "b"), ("b", "c"), ("c", "d")), False, AG),
    ((("a", "b"), ("c", "d")), False, ()),
])
def test_spanning_tree_roots(edges, directed, roots):
    top = realise(Network(directed, edges), AG, 1.0, 1)
    assert spanning_tree_roots(top.adjacency[0], AG) == roots
    assert has_spanning_tree(top.adjacency[0], AG) == bool(roots)


def test_periodic_schedule_repeats_and_explicit_one_holds():
    net = Network(False, (("a", "b"),), ((0.0, (("b", "c"),)), (2.0, ())), every=2.0)
    assert scheduled_edges(net, 1.0) == (("a", "b"), ("b", "c"))
    assert scheduled_edges(net, 3.0) == (("a", "b"),)
    assert scheduled_edges(net, 5.0) == (("a", "b"), ("b", "c"))      # period 4
    held = Network(False, (), ((0.0, (("b", "c"),)), (2.0, ())))
    assert scheduled_edges(held, 9.0) == ()


def test_mu_of_a_fixed_graph_is_its_algebraic_connectivity_over_n():
    g = nx.cycle_graph(5)
    names = tuple(str(v) for v in g.nodes)
    top = realise(Network(False, tuple((str(u), str(v)) for u, v in g.edges)), names, 0.5, 6)
    mu = connectivity_in_the_mean(top, 1.0)
    assert mu == pytest.approx(nx.algebraic_connectivity(g, normalized=False) / 5, rel=1e-9)


def test_mu_of_a_switching_graph_connected_only_in_the_mean():
    net = Network(False, (), ((0.0, (("a", "b"),)), (1.0, (("b", "c"),))), every=1.0)
    top = realise(net, AG[:3], 0.5, 12)
    assert connectivity_in_the_mean(top, 1.0) == 0.0          # one link: disconnected
    q = q_matrix(3)
    l1, l2 = laplacians(top.adjacency[0]), laplacians(top.adjacency[2])
    expected = np.linalg.eigvalsh(q @ (l1 + l2) @ q.T / 2)[0] / 3
    assert connectivity_in_the_mean(top, 2.0) == pytest.approx(expected, rel=1e-9)
    assert expected > 0
    assert not has_spanning_tree(top.adjacency[0], AG[:3])
    assert union_has_spanning_tree(top, 2.0) and not union_has_spanning_tree(top, 1.0)


def test_dropouts_are_seeded_symmetric_and_at_the_given_rate():
    net = Network(False, (("a", "b"), ("b", "c"), ("c", "d"), ("a", "d")), dropout=0.3, seed=4)
    top = realise(net, AG, 0.1, 4000)
    again = realise(net, AG, 0.1, 4000)
    np.testing.assert_array_equal(top.adjacency, again.adjacency)
    np.testing.assert_array_equal(top.adjacency, np.swapaxes(top.adjacency, 1, 2))
    kept = top.adjacency.sum() / top.scheduled.sum()
    assert kept == pytest.approx(0.7, abs=0.02)
    other = realise(net, AG, 0.1, 4000, seed=5)
    assert not np.array_equal(other.adjacency, top.adjacency)


def test_disconnected_network_is_not_guaranteed():
    top = realise(Network(False, (("a", "b"),)), AG[:3], 1.0, 10)
    rep = analyse(top, 2.0, 1.0, 2.0)
    assert not rep.guaranteed and rep.mu == 0.0 and rep.rate == 0.0
    assert "not connected in the mean" in rep.reason


def test_directed_chain_is_guaranteed_by_its_spanning_tree():
    top = realise(Network(True, (("a", "b"), ("b", "c"))), AG[:3], 1.0, 4)
    rep = analyse(top, 1.0, 1.0, 2.0)
    assert rep.guaranteed and "spanning tree" in rep.reason
    sink = realise(Network(True, (("a", "c"), ("b", "c"))), AG[:3], 1.0, 4)
    assert not analyse(sink, 1.0, 1.0, 2.0).guaranteed


def test_rate_estimate_formula():
    # lambda = (a/b) n mu / (T (1 + (a/b) n T)^2)
    assert rate_estimate(1.0, 2.0, 3, 0.5, 2.0) == pytest.approx(0.5 * 3 * 0.5 / (2 * 16))
    assert rate_estimate(1.0, 2.0, 3, 0.0, 2.0) == 0.0
