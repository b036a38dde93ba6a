"""Rigid-body attitude consensus (``formation attitude``; stlplan.dynamics.rigid_body):
attitudes align on a connected graph and not across a disconnected one. Independent
checks: scipy's Rotation for the angles between bodies, and scipy's solve_ivp on the
continuous closed loop written here per body (the quaternion products as matrices)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from stlplan.control.formation import simulate_formation
from stlplan.errors import SpecError
from stlplan.mission.loader import loads_mission

RATE = 50.0
INERTIA = [(1.0, 0.63, 0.85), (2.0, 1.5, 1.0), (1.0, 0.63, 0.85), (0.8, 1.2, 1.0)]


def bodies(rng, n=4):
    q = Rotation.random(n, random_state=int(rng.integers(1 << 30))).as_quat()   # x, y, z, w
    w = rng.uniform(-0.3, 0.3, (n, 3))
    return np.column_stack([q[:, 3], q[:, :3]]), w


def mission(q, w, edges, horizon=20.0, k=2.0, damping=2.0, require="F[0,15] G[0,5] "
            "formation_error <= 0.01", directed=False):
    lines = [f"time step 0.1 horizon {horizon:g}", "workspace box(-5, 5, -5, 5)"]
    for i, (qi, wi) in enumerate(zip(q, w, strict=True)):
        jx, jy, jz = INERTIA[i]
        st = ", ".join(f"{n} = {float(v)!r}" for n, v in
                       zip(("q0", "q1", "q2", "q3", "wx", "wy", "wz"), (*qi, *wi), strict=True))
        lines.append(f"agent b{i + 1} : rigid_body(Jx = {jx}, Jy = {jy}, Jz = {jz}) "
                     f"{{ start x = {i}, y = 0, {st} }}")
    lines.append(f"require r: {require}")
    arrow = "->" if directed else "-"
    lines.append(f"network {'directed' if directed else 'undirected'} {{ edges "
                 + ", ".join(f"b{i + 1} {arrow} b{j + 1}" for i, j in edges) + " }")
    lines.append(f"formation attitude {{ gains k = {k}, damping = {damping} }}")
    return loads_mission("\n".join(lines) + "\n")


def scipy_angles(qs: np.ndarray) -> np.ndarray:
    """(n, n) angles between the attitudes [q0, q1, q2, q3] by scipy."""
    rot = Rotation.from_quat(np.column_stack([qs[:, 1:], qs[:, 0]]))
    n = len(qs)
    return np.array([[(rot[j].inv() * rot[i]).magnitude() for j in range(n)]
                     for i in range(n)])


def left(p: np.ndarray) -> np.ndarray:
    """The matrix of p (x) . (Hamilton product from the left), p = [p0, p1, p2, p3]."""
    p0, p1, p2, p3 = p
    return np.array([[p0, -p1, -p2, -p3], [p1, p0, -p3, p2], [p2, p3, p0, -p1],
                     [p3, -p2, p1, p0]])


def closed_loop(q0, w0, edges, k, damping, t_end):
    """The continuous closed loop by solve_ivp, per body, in matrix form: q' = 1/2
    Omega(w) q, J w' = tau - w x J w, tau_i = -k sum_j vec(L(q_j^*) q_i) - K_d w_i."""
    n = len(q0)
    nb = {i: [] for i in range(n)}
    for i, j in edges:
        nb[i].append(j)
        nb[j].append(i)
    J = np.array(INERTIA[:n])
    star = np.array([1.0, -1, -1, -1])

    def rhs(_, z):
        q, w = z[:4 * n].reshape(n, 4), z[4 * n:].reshape(n, 3)
        dq, dw = np.empty_like(q), np.empty_like(w)
        for i in range(n):
            tau = -damping * w[i]
            for j in nb[i]:
                tau = tau - k * (left(q[j] * star) @ q[i])[1:]
            omega = np.zeros((4, 4))
            omega[0, 1:], omega[1:, 0] = -w[i], w[i]
            omega[1:, 1:] = -np.array([[0, -w[i, 2], w[i, 1]], [w[i, 2], 0, -w[i, 0]],
                                       [-w[i, 1], w[i, 0], 0]])
            dq[i] = 0.5 * omega @ q[i]
            dw[i] = (tau - np.cross(w[i], J[i] * w[i])) / J[i]
        return np.concatenate([dq.ravel(), dw.ravel()])
    sol = solve_ivp(rhs, (0, t_end), np.concatenate([np.ravel(q0), np.ravel(w0)]),
                    rtol=1e-9, atol=1e-11, t_eval=[t_end])
    q = sol.y[:4 * n, -1].reshape(n, 4)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_attitudes_align_on_a_connected_graph_and_match_scipy():
    q, w = bodies(np.random.default_rng(1))
    ring = [(0, 1), (1, 2), (2, 3), (3, 0)]
    r = simulate_formation(mission(q, w, ring), rate=RATE)
    quat = r.states[:, :, 2:6]
    assert np.abs(np.linalg.norm(quat, axis=2) - 1).max() < 1e-12        # unit quaternions
    for k in (0, len(r.times) // 4, -1):               # the error is scipy's largest angle
        assert r.error[k] == pytest.approx(scipy_angles(quat[k]).max(axis=1), abs=1e-9)
    assert r.team_error[0] > 0.5 and r.team_error[-1] < 1e-4
    assert r.theory.guaranteed and r.verdict == "satisfied"
    # the same closed loop, continuous, by solve_ivp (Ren's law held over 1/RATE s here:
    # a first-order difference)
    t5 = int(np.searchsorted(r.times, 5.0 - 1e-9))
    ref = closed_loop(q, w, ring, 2.0, 2.0, 5.0)
    gap = np.max([(Rotation.from_quat(np.r_[a[1:], a[0]]).inv()
                   * Rotation.from_quat(np.r_[b[1:], b[0]])).magnitude()
                  for a, b in zip(quat[t5], ref, strict=True)])
    assert gap < 0.01, gap


def test_no_alignment_across_a_disconnected_graph():
    q, w = bodies(np.random.default_rng(2))
    r = simulate_formation(mission(q, w, [(0, 1), (2, 3)]), rate=RATE)
    ang = scipy_angles(r.states[-1, :, 2:6])
    assert ang[0, 1] < 1e-4 and ang[2, 3] < 1e-4           # each component aligns
    assert min(ang[0, 2], ang[0, 3], ang[1, 2], ang[1, 3]) > 0.05       # across: not
    assert not r.theory.guaranteed and r.verdict == "violated"


def test_directed_graph_is_not_guaranteed_and_bad_blocks_are_located():
    q, w = bodies(np.random.default_rng(3))
    r = simulate_formation(mission(q, w, [(0, 1), (1, 2), (2, 3), (3, 0)], horizon=5,
                                   require="G formation_error <= 4", directed=True),
                           rate=RATE)
    assert not r.theory.guaranteed and "directed" in r.theory.reason
    assert r.verdict == "not guaranteed"
    bad = ("time step 0.1 horizon 5\nworkspace box(-5, 5, -5, 5)\n"
           "agent b1 : single_integrator { start (0, 0) }\n"
           "agent b2 : rigid_body { start q0 = 1 }\nnetwork undirected { edges b1 - b2 }\n"
           "formation attitude { }\n")
    with pytest.raises(SpecError, match="formation attitude aligns rigid bodies; b1") as e:
        loads_mission(bad)
    assert e.value.loc.line == 3
