"""The consensus family (stlplan.control.consensus) against an independent integrator
(scipy's solve_ivp on the same ODE written out per vehicle in the test) and against the
known limits: the weighted average of the left eigenvector, no consensus without a
spanning tree, synchronised oscillators, tracking of a leader's reference."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlplan.control import consensus as C
from stlplan.errors import StlplanError


def random_digraph(rng, n: int, p: float = 0.4) -> np.ndarray:
    """A directed graph with a spanning tree: a random chain plus random extra links."""
    a = (rng.random((n, n)) < p).astype(float)
    np.fill_diagonal(a, 0.0)
    order = rng.permutation(n)
    for u, v in zip(order, order[1:], strict=False):
        a[v, u] = 1.0               # v hears u: the chain is a spanning tree
    return a


def per_vehicle_first_order(a: np.ndarray):
    """x_i' = sum_j a_ij (x_j - x_i), written with loops (the oracle's own form)."""
    n = len(a)

    def f(t, x):
        return np.array([sum(a[i, j] * (x[j] - x[i]) for j in range(n)) for i in range(n)])
    return f


@pytest.mark.parametrize("seed", range(4))
def test_first_order_matches_solve_ivp(seed):
    rng = np.random.default_rng(seed)
    n = 6
    a = random_digraph(rng, n)
    x0 = rng.normal(size=n)
    ours = C.first_order(a, x0, 0.01, 300)[:, :, 0]
    ref = solve_ivp(per_vehicle_first_order(a), (0, 3), x0, t_eval=np.arange(301) * 0.01,
                    rtol=1e-10, atol=1e-12).y.T
    assert np.abs(ours - ref).max() < 1e-7


def test_first_order_reaches_left_eigenvector_average():
    rng = np.random.default_rng(5)
    a = random_digraph(rng, 5)
    x0 = rng.normal(size=5)
    final = C.first_order(a, x0, 0.02, 3000)[-1, :, 0]
    lap = np.diag(a.sum(1)) - a
    w, vl = np.linalg.eig(lap.T)
    left = np.real(vl[:, np.argmin(np.abs(w))])
    left /= left.sum()
    assert np.allclose(final, left @ x0, atol=1e-6)


def test_no_spanning_tree_no_consensus():
    a = np.zeros((4, 4))
    a[1, 0] = a[3, 2] = 1.0         # two separate pairs: two roots, no spanning tree
    x0 = np.array([0.0, 1.0, 5.0, 6.0])
    final = C.first_order(a, x0, 0.02, 2000)[-1, :, 0]
    assert final.max() - final.min() > 4.9
    assert abs(final[1] - 0.0) < 1e-6 and abs(final[3] - 5.0) < 1e-6


@pytest.mark.parametrize("relative", [True, False])
def test_second_order_matches_solve_ivp(relative):
    rng = np.random.default_rng(11)
    n, gamma, alpha = 5, 1.5, 0.8
    a = random_digraph(rng, n, 0.3)
    x0, v0 = rng.normal(size=n), rng.normal(size=n)

    def f(t, z):
        x, v = z[:n], z[n:]
        acc = np.zeros(n)
        for i in range(n):
            for j in range(n):
                acc[i] += a[i, j] * (x[j] - x[i])
                if relative:
                    acc[i] += gamma * a[i, j] * (v[j] - v[i])
            if not relative:
                acc[i] -= alpha * v[i]
        return np.concatenate([v, acc])
    xs, vs = C.second_order(a, x0, v0, 0.01, 400, gamma=gamma,
                            alpha=None if relative else alpha)
    ref = solve_ivp(f, (0, 4), np.concatenate([x0, v0]), t_eval=np.arange(401) * 0.01,
                    rtol=1e-10, atol=1e-12).y.T
    assert np.abs(xs[:, :, 0] - ref[:, :n]).max() < 1e-7
    assert np.abs(vs[:, :, 0] - ref[:, n:]).max() < 1e-7


def test_absolute_damping_stops_relative_damping_keeps_moving():
    a = np.ones((3, 3)) - np.eye(3)
    x0, v0 = np.array([0.0, 1.0, 2.0]), np.array([1.0, 1.0, 1.0])
    _, v_abs = C.second_order(a, x0, v0, 0.02, 1500, alpha=1.0)
    x_rel, v_rel = C.second_order(a, x0, v0, 0.02, 1500, gamma=1.0)
    assert np.abs(v_abs[-1]).max() < 1e-6
    assert np.allclose(v_rel[-1], 1.0, atol=1e-6)          # common velocity kept
    assert np.ptp(x_rel[-1]) < 1e-6


def test_harmonic_oscillators_synchronise_at_sqrt_alpha():
    rng = np.random.default_rng(2)
    a = random_digraph(rng, 4, 0.2)
    alpha = 4.0
    x0, v0 = rng.normal(size=4), rng.normal(size=4)
    h, steps = 0.01, 3000
    xs, _ = C.harmonic_oscillators(a, x0, v0, alpha, h, steps)
    x = xs[:, :, 0]
    assert np.ptp(x[-1]) < 1e-6                               # synchronised
    tail = x[-1000:, 0]
    assert np.ptp(tail) > 1e-3                                # still oscillating
    crossings = np.flatnonzero(np.diff(np.sign(tail)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * h
    assert period == pytest.approx(2 * np.pi / np.sqrt(alpha), rel=0.01)
    with pytest.raises(StlplanError):
        C.harmonic_oscillators(a, x0, v0, 0.0, h, 10)


def test_leader_tracking_converges_at_gamma_and_only_where_reached():
    # b hears the leader a, c hears b; d hears nobody (not reached)
    a = np.zeros((4, 4))
    a[1, 0] = a[2, 1] = 1.0
    gamma, h = 0.8, 0.005

    def reference(t):
        return (np.array([np.sin(0.3 * t), 0.5 * t]), np.array([0.3 * np.cos(0.3 * t), 0.5]))
    xi0 = np.array([[1.0, -1.0], [2.0, 0.0], [-1.0, 3.0], [0.5, 0.5]])
    est, ref = C.leader_tracking(a, [True, False, False, False], xi0, reference, gamma, h,
                                 4000)
    err = np.linalg.norm(est - ref[:, None, :], axis=2)
    assert err[-1, :3].max() < 5e-3          # the floor of the one-step-old derivatives, O(h)
    assert err[-1, 3] > 5.0                                   # d dead-reckons: drifts off
    t = np.arange(len(err)) * h
    sel = (t > 2) & (t < 12)
    slope = -np.polyfit(t[sel], np.log(err[sel, 2]), 1)[0]
    assert slope == pytest.approx(gamma, rel=0.15)


def test_switching_union_spanning_tree():
    n = 4
    g1, g2 = np.zeros((n, n)), np.zeros((n, n))
    g1[1, 0] = g1[3, 2] = 1.0
    g2[2, 1] = 1.0
    sched = C.switching([g1, g2], 0.5, 0.05, 2000)
    assert sched.shape == (2000, n, n)
    assert np.array_equal(sched[0], g1) and np.array_equal(sched[10], g2)
    x0 = np.array([0.0, 1.0, 2.0, 3.0])
    final = C.first_order(sched, x0, 0.05, 2000)[-1, :, 0]
    assert np.ptp(final) < 1e-6                               # the union has a tree
    final_g1 = C.first_order(C.switching([g1, g1], 0.5, 0.05, 2000), x0, 0.05, 2000)[-1, :, 0]
    assert np.ptp(final_g1) > 1.0
    with pytest.raises(StlplanError, match="dwell"):
        C.switching([g1, g2], 0.07, 0.05, 10)


def test_rendezvous_and_axial_alignment():
    a = np.ones((3, 3)) - np.eye(3)
    p0 = np.array([[0.0, 0.0], [3.0, 1.0], [1.0, 4.0]])
    meet = C.rendezvous(a, p0, 0.01, 2000)[-1]
    assert np.allclose(meet, p0.mean(axis=0), atol=1e-6)
    angle = 0.4
    line = C.axial_alignment(a, p0, angle, 0.01, 2000)
    axis, normal = np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle),
                                                                       np.cos(angle)])
    assert np.ptp(line[-1] @ normal) < 1e-6                   # on one line
    assert np.allclose(line[-1] @ axis, p0 @ axis)            # along it: unchanged
