"""``maximal_cliques`` against networkx's ``find_cliques`` on random graphs."""

import networkx as nx
import numpy as np
import pytest

from stlplan.milp.cliques import maximal_cliques


@pytest.mark.parametrize("seed", range(40))
def test_maximal_cliques_are_networkx_s(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 25))
    density = rng.uniform(0.0, 1.0)
    edges = [(i, j) for i in range(n) for j in range(i) if rng.random() < density]
    g = nx.Graph()
    g.add_nodes_from(range(n))
    g.add_edges_from(edges)
    ours = maximal_cliques(n, edges)
    assert sorted(map(tuple, ours)) == sorted(tuple(sorted(c)) for c in nx.find_cliques(g))
    assert len(set(map(tuple, ours))) == len(ours)         # each found once


def test_no_vertices_no_cliques():
    assert maximal_cliques(0, []) == []
