"""consensus_theory against independent oracles: numpy eigenvalues of the block matrices,
brute-force reachability, and the decay measured on simulations."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.control import consensus as C
from stlplan.control import consensus_theory as T
from tests.control.test_consensus import random_digraph


def lap(a):
    return np.diag(a.sum(1)) - a


def block(a, gamma):
    n = len(a)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-lap(a), -gamma * lap(a)]])


def same_multiset(a, b, tol):
    """Whether two lists of complex numbers agree up to ``tol`` after the best pairing
    (repeated eigenvalues come out of numpy perturbed by ~sqrt(eps))."""
    from scipy.optimize import linear_sum_assignment
    a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    return len(a) == len(b) and cost[rows, cols].max() < tol


@pytest.mark.parametrize("seed", range(6))
def test_second_order_eigenvalues_match_block_matrix(seed):
    rng = np.random.default_rng(seed)
    a = random_digraph(rng, 5, 0.3)
    gamma = float(rng.uniform(0.2, 2.0))
    mu = -np.linalg.eigvals(lap(a))                       # Ren: eigenvalues of -L
    ours = T.second_order_eigenvalues(mu, gamma)
    ref = np.linalg.eigvals(block(a, gamma))
    assert same_multiset(ours, ref, 1e-5)


def _max_re_nonzero(a, gamma):
    ev = np.linalg.eigvals(block(a, gamma))
    ev = ev[np.abs(ev) > 1e-7]                            # the double zero of consensus
    return ev.real.max()


def test_critical_gamma_separates_stable_from_unstable():
    # directed ring of 5: complex Laplacian eigenvalues, gamma_bar > 0
    n = 5
    a = np.zeros((n, n))
    for i in range(n):
        a[(i + 1) % n, i] = 1.0
    g = T.critical_gamma(a)
    assert g > 0.1
    assert _max_re_nonzero(a, 1.05 * g) < 0
    assert _max_re_nonzero(a, 0.95 * g) > 0
    assert T.second_order_rate(a, 1.05 * g) > 0
    assert T.second_order_rate(a, 0.95 * g) < 0
    sym = a + a.T                                         # undirected: any gamma works
    assert T.critical_gamma(sym) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_critical_gamma_random_digraphs(seed):
    rng = np.random.default_rng(100 + seed)
    a = random_digraph(rng, 6, 0.25)
    g = T.critical_gamma(a)
    if g > 1e-6:
        assert _max_re_nonzero(a, 0.9 * g) > -1e-9
    assert _max_re_nonzero(a, 1.1 * g + 1e-3) < 0


GRAPHS = {
    "path": np.diag(np.ones(3), 1) + np.diag(np.ones(3), -1),
    "complete": np.ones((4, 4)) - np.eye(4),
    "directed_ring": np.roll(np.eye(4), 1, axis=0),
    "star_out": np.array([[0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0.0]]),
}


@pytest.mark.parametrize("name", GRAPHS)
def test_first_order_rate_matches_simulation(name):
    a = GRAPHS[name]
    rho = T.first_order_rate(a)
    x0 = np.array([1.0, -2.0, 0.5, 3.0])
    h = 0.01
    xs = C.first_order(a, x0, h, 1500)[:, :, 0]
    dis = np.ptp(xs, axis=1)
    t = np.arange(len(dis)) * h
    sel = (dis < 0.3 * dis[0]) & (dis > 1e-9)
    measured = -np.polyfit(t[sel], np.log(dis[sel]), 1)[0]
    assert measured == pytest.approx(rho, rel=0.1)


def test_no_spanning_tree_rate_zero():
    a = np.zeros((4, 4))
    a[1, 0] = a[3, 2] = 1.0
    assert T.first_order_rate(a) == 0.0
    assert T.second_order_rate(a, 1.0) == 0.0


def reach_bfs(a, leaders):
    """Brute force: the vehicles reached from the leaders by following i-hears-j links."""
    seen = {i for i, v in enumerate(leaders) if v}
    frontier = list(seen)
    while frontier:
        j = frontier.pop()
        for i in range(len(a)):
            if a[i, j] and i not in seen:
                seen.add(i)
                frontier.append(i)
    return len(seen) == len(a)


@pytest.mark.parametrize("seed", range(30))
def test_leaders_reach_all_matches_bfs(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    a = (rng.random((n, n)) < 0.25).astype(float)
    np.fill_diagonal(a, 0)
    leaders = rng.random(n) < 0.3
    assert T.leaders_reach_all(a, leaders) == reach_bfs(a, leaders)
    # the algebraic form: L + E nonsingular exactly when every vehicle is reached
    nonsingular = abs(np.linalg.det(lap(a) + np.diag(leaders.astype(float)))) > 1e-9
    assert nonsingular == reach_bfs(a, leaders)


def test_union_spanning_tree_over_windows():
    g1, g2 = np.zeros((3, 3)), np.zeros((3, 3))
    g1[1, 0] = 1.0
    g2[2, 1] = 1.0
    sched = C.switching([g1, g2], 1.0, 0.1, 40)
    assert T.union_spanning_tree(sched, 20)         # every 2 s window has both graphs
    assert not T.union_spanning_tree(sched, 10)     # a 1 s window may hold only one
    assert T.union_leaders_reach_all(sched, np.array([1.0, 0, 0]), 20)
    assert not T.union_leaders_reach_all(sched, np.array([0, 0, 1.0]), 20)


@pytest.mark.parametrize("order", [1, 2])
def test_tracking_rate_matches_block_eigenvalues(order):
    rng = np.random.default_rng(7)
    a = random_digraph(rng, 5, 0.3)
    alpha, k, c = 0.7, 1.3, 2.5
    m = alpha * np.eye(5) + k * lap(a)
    if order == 1:
        ref = np.linalg.eigvals(m).real.min()
    else:
        big = np.block([[np.zeros((5, 5)), np.eye(5)], [-c * m, -c * np.eye(5)]])
        ref = -np.linalg.eigvals(big).real.max()
    assert T.tracking_rate(a, alpha, k, order, c) == pytest.approx(ref, rel=1e-4)
