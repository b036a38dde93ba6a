"""The virtual-structure formation (stlplan.control.formation) against the theory of
consensus_theory, an independent integrator (solve_ivp on the continuous closed loop,
written per vehicle in the test) and the monitor's verdicts recomputed from the run."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlplan.control.formation import frame_motion, simulate_formation
from stlplan.mission.loader import loads_mission
from stlplan.mission.model import FormationFrame


def team(model: str, starts, network: str, formation: str, require: str,
         horizon: float = 30, extra: str = "") -> str:
    agents = "\n".join(f"agent a{i + 1} : {model} {{ start {s} {extra} }}"
                       for i, s in enumerate(starts))
    return (f"time step 0.1 horizon {horizon:g}\nworkspace box(-20, 20, -20, 20)\n{agents}\n"
            f"require {require}\n{network}\n{formation}\n")


STARTS4 = ["(1, -2)", "(-2, 0.5)", "(0.5, 2)", "(3, 1)"]
RATE_GRAPHS = {
    "path": ("undirected", "a1 - a2, a2 - a3, a3 - a4"),
    "ring": ("undirected", "a1 - a2, a2 - a3, a3 - a4, a4 - a1"),
    "complete": ("undirected", "a1 - a2, a1 - a3, a1 - a4, a2 - a3, a2 - a4, a3 - a4"),
    "directed_ring": ("directed", "a1 -> a2, a2 -> a3, a3 -> a4, a4 -> a1"),
}


@pytest.mark.parametrize("graph", RATE_GRAPHS)
def test_leaderless_error_decays_at_predicted_rate(graph):
    direction, edges = RATE_GRAPHS[graph]
    m = loads_mission(team("single_integrator", STARTS4,
                           f"network {direction} {{ edges {edges} }}",
                           "formation offsets { offset a1 (1, 0) offset a2 (0, 1) "
                           "offset a3 (-1, 0) offset a4 (0, -1) gains k = 0.7 }",
                           "F[0,20] formation_error <= 0.01", 20))
    r = simulate_formation(m, rate=50)
    th = r.theory
    assert th.guaranteed
    assert r.measured_rate == pytest.approx(th.predicted_rate, rel=0.1)
    assert r.team_error[-1] < 1e-3 * r.team_error[0]
    assert r.verdict == "satisfied"


def test_no_spanning_tree_no_convergence_and_no_guarantee():
    m = loads_mission(team("single_integrator", STARTS4,
                           "network directed { edges a1 -> a2, a3 -> a4 }",
                           "formation point { }", "F[0,20] formation_error <= 0.01", 20))
    r = simulate_formation(m, rate=50)
    assert not r.theory.guaranteed and r.theory.predicted_rate == 0
    assert r.team_error[-1] > 0.4 * r.team_error[0]
    assert r.verdict == "violated"          # the monitor sees it too


SQUARE = ("formation offsets { agents a1, a2, a3, a4  leader a1 "
          "offset a1 (-0.4243, 0.4243) offset a2 (0.4243, 0.4243) "
          "offset a3 (0.4243, -0.4243) offset a4 (-0.4243, -0.4243) "
          "frame circle(start = (0, 0), heading = 0, speed = 0.0565487, rate = -0.0628319) "
          "lookahead 0.15 }")


def test_estimates_converge_when_only_the_leader_knows_the_frame():
    starts = ["x = -0.9, y = 0.2, theta = 0", "x = 0.3, y = 0.9, theta = 1",
              "x = 0.8, y = -0.3, theta = 2", "x = -0.2, y = -0.8, theta = -1"]
    m = loads_mission(team("unicycle", starts,
                           "network undirected { edges a1 - a2, a2 - a3, a3 - a4 }",
                           SQUARE, "G[10,30] formation_error <= 0.01", 30))
    r = simulate_formation(m, rate=50)
    assert r.estimation_error[0, 1:].min() > 0.1         # followers start off the frame
    # converged to the discretisation floor (first order in the 0.02 s period)
    assert r.estimation_error[-1].max() < 3e-3 * r.estimation_error[0].max()
    assert r.heading_error[-1].max() < 1e-3
    assert r.team_error[-1] < 3e-3
    assert r.theory.guaranteed and r.verdict == "satisfied"
    e4 = r.estimation_error[:, 3]
    sel = (r.times > 1) & (e4 > 30 * e4[-1])          # above the discretisation floor
    est_rate = -np.polyfit(r.times[sel], np.log(e4[sel]), 1)[0]
    assert est_rate == pytest.approx(1.0, rel=0.2)     # gamma = 1 (default)


def test_follower_out_of_reach_never_estimates_the_frame():
    starts = ["x = -0.9, y = 0.2", "x = 0.3, y = 0.9", "x = 0.8, y = -0.3", "x = -0.2, y = -0.8"]
    m = loads_mission(team("unicycle", starts,
                           "network directed { edges a1 -> a2, a3 -> a4 }", SQUARE,
                           "G[10,30] formation_error <= 0.05", 30))
    r = simulate_formation(m, rate=50)
    assert not r.theory.guaranteed
    assert r.estimation_error[-1, :2].max() < 1e-3       # a1, a2: reached
    assert r.estimation_error[-1, 2:].min() > 0.1        # a3 (and a4, who hears a3): not
    assert r.verdict == "violated"


def _rot(th, v):
    c, s = np.cos(th), np.sin(th)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def oracle(mission, t_end, unicycle: bool):
    """The continuous-time closed loop, per vehicle, with exact derivatives: xi' from
    (L + E)(xi' - 1 xi_d' + gamma (xi - 1 xi_d)) = 0 solved by numpy, then the tracking
    law and the plant. Returns times and controlled points (K, n, 2)."""
    f = mission.formation
    names = [a.name for a in mission.agents]
    n = len(names)
    adj = np.zeros((n, n))
    for a, b in mission.network.edges:
        adj[names.index(b), names.index(a)] = 1.0
        if not mission.network.directed:
            adj[names.index(a), names.index(b)] = 1.0
    lap = np.diag(adj.sum(1)) - adj
    lead = np.diag([1.0 if a in f.leaders else 0.0 for a in names])
    rf = [np.array(f.offsets[a]) for a in names]
    g, d = f.gains, f.lookahead

    def rhs(t, z):
        xi = z[:3 * n].reshape(n, 3)
        pos = z[3 * n:].reshape(n, 3 if unicycle else 2)
        ref, dref = (v[0] for v in frame_motion(f.frame, np.array([t])))
        b = -g["gamma"] * (lap @ xi) - g["gamma"] * lead @ (xi - ref) + lead @ np.tile(dref, (n, 1))
        dxi = np.linalg.solve(lap + lead, b)
        pts = [pos[i, :2] + (d * np.array([np.cos(pos[i, 2]), np.sin(pos[i, 2])])
                             if unicycle else 0) for i in range(n)]
        e = [pts[i] - (xi[i, :2] + _rot(xi[i, 2], rf[i])) for i in range(n)]
        out = []
        for i in range(n):
            rd_dot = dxi[i, :2] + dxi[i, 2] * _rot(xi[i, 2] + np.pi / 2, rf[i])
            u = rd_dot - g["alpha"] * e[i] - g["k"] * sum(adj[i, j] * (e[i] - e[j])
                                                         for j in range(n))
            if unicycle:
                th = pos[i, 2]
                v = np.cos(th) * u[0] + np.sin(th) * u[1]
                om = (-np.sin(th) * u[0] + np.cos(th) * u[1]) / d
                out.append([v * np.cos(th), v * np.sin(th), om])
            else:
                out.append(u)
        return np.concatenate([dxi.ravel(), np.ravel(out)])
    xi0, pos0 = [], []
    ref0 = frame_motion(f.frame, np.array([0.0]))[0][0]
    for a in mission.agents:
        th = a.start.get("theta", 0.0)
        xi0.append(ref0 if a.name in f.leaders else [a.start["x"], a.start["y"], th])
        pos0.append([a.start["x"], a.start["y"]] + ([th] if unicycle else []))
    ts = np.linspace(0, t_end, 201)
    sol = solve_ivp(rhs, (0, t_end), np.concatenate([np.ravel(xi0), np.ravel(pos0)]),
                    t_eval=ts, rtol=1e-9, atol=1e-11)
    pos = sol.y[3 * n:].T.reshape(len(ts), n, -1)
    if unicycle:
        pos = pos[:, :, :2] + d * np.stack([np.cos(pos[:, :, 2]), np.sin(pos[:, :, 2])], 2)
    return ts, pos


@pytest.mark.parametrize("model", ["single_integrator",
                                   pytest.param("unicycle", marks=pytest.mark.slow)])
def test_simulation_matches_solve_ivp(model):
    starts = ["x = -0.9, y = 0.2", "x = 0.3, y = 0.9", "x = 0.8, y = -0.3", "x = -0.2, y = -0.8"]
    m = loads_mission(team(model, starts, "network undirected { edges a1 - a2, a2 - a3, "
                           "a3 - a4 }", SQUARE, "G[5,10] formation_error <= 0.05", 10))
    ts, pos = oracle(m, 10.0, model == "unicycle")
    gaps = []
    for rate in (100, 400):
        r = simulate_formation(m, rate=rate)
        k = np.searchsorted(r.times, ts - 1e-9)
        gaps.append(np.abs(r.points[k] - pos).max(axis=(1, 2)))
    # the distributed law uses the neighbours' derivatives of the previous update: a
    # first-order difference from the continuous loop, shrinking with the period
    assert gaps[1].max() < 0.4 * gaps[0].max() and gaps[1].max() < 0.025, gaps
    assert gaps[1][-1] < 5e-4


def test_requirements_are_the_monitor_on_the_run():
    m = loads_mission(team("single_integrator", ["(0, 0.2)", "(-1, -1)", "(0.5, 1.5)"],
                           "network directed { edges a1 -> a2, a2 -> a3 }",
                           "formation line(spacing = 0.5) { leader a1 "
                           "frame line(start = (0, 0), speed = 0.2) }",
                           "all: G[10,30] formation_error <= 0.02\n"
                           "require one: G[5,30] formation_error(a3) <= 0.001\n"
                           "require apart: G dist(a1, a2) >= 0.2", 30,
                           "input |vx| <= 1, |vy| <= 1"))
    r = simulate_formation(m, rate=50)
    req = dict(r.requirements)
    w = (r.times >= 10 - 1e-9) & (r.times <= 30 + 1e-9)
    assert req["all"] == pytest.approx(np.min(0.02 - r.error[w].max(axis=1)), abs=1e-12)
    w5 = (r.times >= 5 - 1e-9) & (r.times <= 30 + 1e-9)
    assert req["one"] == pytest.approx(np.min(0.001 - r.error[w5, 2]), abs=1e-12)
    gap = np.linalg.norm(r.states[:, 0, :2] - r.states[:, 1, :2], axis=1)
    assert req["apart"] == pytest.approx(np.min(gap - 0.2), abs=1e-9)
    assert r.robustness == pytest.approx(min(req.values()), abs=1e-12)
    assert (r.verdict == "satisfied") == (min(req.values()) > 0)
    assert np.abs(r.inputs).max() <= 1 + 1e-12           # the input bounds hold


def test_event_triggered_sends_fewer_messages_and_still_forms():
    text = team("single_integrator", STARTS4, "network undirected { edges a1 - a2, a2 - a3, "
                "a3 - a4 }", "formation square(side = 1) { leader a1 "
                "frame line(start = (0, 0), speed = 0.1) }", "G[15,20] formation_error <= 0.1",
                20)
    m = loads_mission(text)
    periodic = simulate_formation(m, rate=50)
    event = simulate_formation(m, rate=50, trigger=0.01)
    assert event.messages < 0.5 * periodic.messages
    assert periodic.messages == periodic.messages_periodic
    assert event.team_error[-1] < 0.1 and event.verdict == "satisfied"


def test_double_integrator_rate_and_disturbance():
    text = team("double_integrator", STARTS4, "network undirected { edges a1 - a2, a2 - a3, "
                "a3 - a4, a4 - a1 }", "formation point { gains k = 0.5, damping = 3 }",
                "F[0,30] formation_error <= 0.01", 30)
    m = loads_mission(text)
    r = simulate_formation(m, rate=50)
    assert r.measured_rate == pytest.approx(r.theory.predicted_rate, rel=0.15)
    noisy = simulate_formation(m, rate=50, disturbance=0.05, seed=3)
    assert 1e-4 < noisy.team_error[-1] < 0.2


def test_waypoint_frame_moves_along_the_polyline():
    fr = FormationFrame("waypoints", (0.0, 0.0), 0.0, 0.5, 0.0,
                        ((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)))
    t = np.linspace(0, 10, 1001)
    xi, dxi = frame_motion(fr, t)
    step = np.linalg.norm(np.diff(xi[:, :2], axis=0), axis=1)
    assert step.max() <= 0.5 * 0.01 + 1e-12
    assert np.allclose(xi[-1, :2], [2.0, 1.0])
    assert xi[200, 2] == 0 and xi[500, 2] == pytest.approx(np.pi / 2)
    assert np.allclose(dxi[-1], 0)


def test_estimation_stable_on_a_bipartite_ring():
    """Regression: the plain Jacobi sweep of the estimation law (each vehicle using its
    neighbours' last derivatives as they are) diverges on an even ring with one leader
    once 1 + lambda_min(D^-1 A) < gamma h (an 8-ring at 20 Hz reached 1e5 m; the
    20-vehicle benchmark ring at 100 Hz 1e32 m). The damped sweep converges."""
    n = 8
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    starts = [f"({4 * np.cos(a):.3f}, {4 * np.sin(a):.3f})" for a in ang]
    ring = ", ".join(f"a{i + 1} - a{(i + 1) % n + 1}" for i in range(n))
    offs = " ".join(f"offset a{i + 1} ({3 * np.cos(a):.4f}, {3 * np.sin(a):.4f})"
                    for i, a in enumerate(ang))
    m = loads_mission(team("single_integrator", starts, f"network undirected {{ edges {ring} }}",
                           f"formation offsets {{ leader a1 frame circle(start = (0, 0), "
                           f"speed = 0.05, rate = 0.01) {offs} }}",
                           "G[40,60] formation_error <= 0.05", 60))
    r = simulate_formation(m, rate=20)
    assert r.team_error[-1] < 0.01 and r.verdict == "satisfied"
