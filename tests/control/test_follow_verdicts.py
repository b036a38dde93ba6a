"""Randomized differential tests of ``stlplan follow``'s VERDICT: random teams of REMUS
AUVs on random straight paths, random coordination (none, leader-follower, formation
reference point, decentralised consensus over a random graph) and random
requirements. The oracle is written here: the AUV's equations of motion (Fossen's
planar model as in seed 003) integrated per vehicle by RK4 with the speed coordination
of seed 003 computed by hand, only the per-vehicle backstepping law taken from
``path_following.control`` (called on one vehicle at a time); the path and coordination
errors by exact point-to-segment geometry and the requirements' robustness by hand
(min / max over the sample windows).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stlplan.control.coordinated_paths import U_MAX, U_MIN
from stlplan.control.follow_command import VERDICT_EXIT, follow_mission
from stlplan.control.path_following import FollowGains, control
from stlplan.control.paths import line
from stlplan.dynamics.auv import REMUS, AUVParams
from stlplan.mission.loader import loads_mission

DT, SUB = 0.5, 5            # sample step (s) and RK4 steps per sample (0.1 s)
GAINS = FollowGains()


def num(x) -> str:
    return repr(float(x))


def random_case(rng: np.random.Generator) -> dict:
    n = int(rng.integers(2, 4))
    mode = str(rng.choice(["none", "leader", "reference", "consensus"]))
    heading = rng.uniform(-math.pi, math.pi)
    parallel = rng.random() < 0.6
    paths, starts, speeds = [], [], []
    for i in range(n):
        th = heading if parallel else heading + rng.uniform(-0.6, 0.6)
        a = np.array([0.0, 0.0]) + 12.0 * i * np.array([-math.sin(heading), math.cos(heading)])
        b = a + 150.0 * np.array([math.cos(th), math.sin(th)])
        paths.append((a, b))
        along, across = rng.uniform(0, 10), rng.uniform(-4, 4)
        t = np.array([math.cos(th), math.sin(th)])
        nrm = np.array([-t[1], t[0]])
        p = a + along * t + across * nrm
        starts.append((p[0], p[1], th + rng.uniform(-0.5, 0.5), rng.uniform(0.8, 1.6)))
        speeds.append(rng.uniform(1.0, 1.8))
    edges = [(i, i + 1) for i in range(n - 1) if rng.random() < 0.8]
    horizon = 20.0
    reqs = []
    for _ in range(int(rng.integers(1, 3))):
        kind = int(rng.integers(0, 3 if mode != "none" else 2))
        t1 = float(rng.choice([5.0, 10.0, 15.0]))
        if kind == 0:
            reqs.append(("path", t1, int(rng.integers(0, n)), float(10 ** rng.uniform(-3, 0))))
        elif kind == 1:
            reqs.append(("dist", 0.0, None, float(rng.uniform(2, 12))))
        else:
            reqs.append(("coord", t1, None, float(10 ** rng.uniform(-4, -1))))
    return dict(n=n, mode=mode, paths=paths, starts=starts, speeds=speeds, edges=edges,
                horizon=horizon, reqs=reqs, leader=int(rng.integers(0, n)),
                gain=float(rng.uniform(0.2, 1.0)))


def mission_text(c: dict) -> str:
    n = c["n"]
    lines = [f"time step {DT:g} horizon {c['horizon']:g}", "workspace box(-400, 400, -400, 400)"]
    for i, (a, b) in enumerate(c["paths"]):
        lines.append(f"path P{i + 1} = line(({num(a[0])}, {num(a[1])}), ({num(b[0])}, "
                     f"{num(b[1])}))")
    for i, (x, y, psi, u) in enumerate(c["starts"]):
        lines.append(f"agent a{i + 1} : auv {{ start x = {num(x)}, y = {num(y)}, psi = "
                     f"{num(psi)}, u = {num(u)}  follow P{i + 1} at {num(c['speeds'][i])} }}")
    if c["mode"] == "consensus":
        edges = ", ".join(f"a{i + 1} - a{j + 1}" for i, j in c["edges"])
        lines.append("network undirected { " + (f"edges {edges}" if edges else "") + " }")
        lines.append(f"coordinate paths consensus gain {num(c['gain'])}")
    elif c["mode"] == "leader":
        lines.append(f"coordinate paths leader a{c['leader'] + 1}")
    elif c["mode"] == "reference":
        lines.append("coordinate paths reference")
    for q, (kind, t1, who, v) in enumerate(c["reqs"]):
        if kind == "path":
            f = f"G[{t1:g},{c['horizon']:g}] path_error(a{who + 1}) <= {num(v)}"
        elif kind == "dist":
            f = "G (" + " & ".join(f"dist(a{i + 1}, a{j + 1}) >= {num(v)}" for i in range(n)
                                   for j in range(i + 1, n)) + ")"
        else:
            f = f"G[{t1:g},{c['horizon']:g}] coordination_error <= {num(v)}"
        lines.append(f"require r{q}: {f}")
    return "\n".join(lines) + "\n"


def auv_rhs(x: np.ndarray, tau: np.ndarray, m: dict) -> np.ndarray:
    """Seed 003's planar AUV (surge u, sway v, yaw rate r; no sway actuator), one
    vehicle: [x, y, psi, u, v, r]'."""
    _, _, psi, u, v, r = x
    du = (m["d_u"] + m["d_uu"] * abs(u)) * u
    dv = (m["d_v"] + m["d_vv"] * abs(v)) * v
    dr = (m["d_r"] + m["d_rr"] * abs(r)) * r
    return np.array([u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi),
                     r, (tau[0] + m["m_v"] * v * r - du) / m["m_u"],
                     (-m["m_u"] * u * r - dv) / m["m_v"],
                     (tau[1] + (m["m_u"] - m["m_v"]) * u * v - dr) / m["m_r"]])


def project(p: np.ndarray, seg) -> tuple[float, float]:
    """Arc length of the closest point on segment ``seg`` and the distance to it."""
    a, b = seg
    L = float(np.linalg.norm(b - a))
    s = min(max(float(np.dot(p - a, b - a)) / L, 0.0), L)
    return s, float(np.linalg.norm(p - (a + (b - a) * s / L)))


def oracle(c: dict) -> np.ndarray:
    """The states (K, n, 6) at every sample, vehicle by vehicle."""
    n, h = c["n"], DT / SUB
    L = np.array([float(np.linalg.norm(b - a)) for a, b in c["paths"]])
    speed = np.array(c["speeds"])
    paths = [line(tuple(a), tuple(b)) for a, b in c["paths"]]
    p1 = AUVParams()
    x = [np.array([*st[:3], st[3], 0.0, 0.0]) for st in c["starts"]]
    s = [project(x[i][:2], c["paths"][i])[0] for i in range(n)]
    tau = [s[i] / L[i] for i in range(n)]
    eta0 = sum(tau) / n
    w = float(np.mean(speed / L))
    hears = {i: [] for i in range(n)}
    for i, j in c["edges"]:
        hears[i].append(j)
        hears[j].append(i)
    steps = round(c["horizon"] / DT)
    out = np.empty((steps + 1, n, 6))

    def surge(i, t, s_all, tau_all, tau_dot):
        k_c = GAINS.k_c
        if c["mode"] == "reference":
            ud = L[i] * w + 2 / math.pi * k_c * math.atan(L[i] * (eta0 + w * t) - s_all[i])
        elif c["mode"] == "consensus":
            ud = L[i] * tau_dot[i] + 2 / math.pi * k_c * math.atan(L[i] * tau_all[i] - s_all[i])
        elif c["mode"] == "leader" and i != c["leader"]:
            ld = c["leader"]
            ud = L[i] / L[ld] * speed[ld] + 2 / math.pi * k_c * math.atan(
                L[i] * (s_all[ld] / L[ld] - s_all[i] / L[i]))
        else:
            ud = speed[i]
        return min(max(ud, U_MIN), U_MAX * speed[i])

    def stage(t, xs, ss, taus, tau_dot):
        """Per vehicle: the derivative of (state, s, tau)."""
        d = []
        for i in range(n):
            ud = surge(i, t, ss, taus, tau_dot)
            ctl = control(p1, GAINS, xs[i][None], np.array([ss[i]]), np.array([ud]), [paths[i]])
            d.append((auv_rhs(xs[i], ctl.tau[0], REMUS), float(ctl.frame.s_dot[0]), tau_dot[i]))
        return d

    for k in range(steps + 1):
        out[k] = x
        if k == steps:
            break
        t = k * DT
        tau_dot = [w - c["gain"] * sum(tau[i] - tau[j] for j in hears[i]) for i in range(n)]
        for j in range(SUB):
            tj = t + j * h

            def moved(d, f):
                return ([x[i] + f * d[i][0] for i in range(n)], [s[i] + f * d[i][1]
                                                                  for i in range(n)],
                        [tau[i] + f * d[i][2] for i in range(n)])
            k1 = stage(tj, x, s, tau, tau_dot)
            k2 = stage(tj + h / 2, *moved(k1, h / 2), tau_dot)
            k3 = stage(tj + h / 2, *moved(k2, h / 2), tau_dot)
            k4 = stage(tj + h, *moved(k3, h), tau_dot)
            for i in range(n):
                x[i] = x[i] + h / 6 * (k1[i][0] + 2 * k2[i][0] + 2 * k3[i][0] + k4[i][0])
                s[i] = s[i] + h / 6 * (k1[i][1] + 2 * k2[i][1] + 2 * k3[i][1] + k4[i][1])
                tau[i] = tau[i] + h / 6 * (k1[i][2] + 2 * k2[i][2] + 2 * k3[i][2] + k4[i][2])
    return out


def oracle_robustness(c: dict, states: np.ndarray) -> float:
    t = np.arange(len(states)) * DT
    n = c["n"]
    L = [float(np.linalg.norm(b - a)) for a, b in c["paths"]]
    proj = np.array([[project(states[k, i, :2], c["paths"][i]) for i in range(n)]
                     for k in range(len(states))])          # (K, n, 2): s, distance
    eta = proj[:, :, 0] / np.array(L)
    out = []
    for kind, t1, who, v in c["reqs"]:
        win = t >= t1 - 1e-9
        if kind == "path":
            out.append(np.min(v - proj[win, who, 1]))
        elif kind == "coord":
            out.append(np.min(v - (eta.max(axis=1) - eta.min(axis=1))[win]))
        else:
            out.append(min(np.min(np.linalg.norm(states[:, i, :2] - states[:, j, :2], axis=1)
                                  - v) for i in range(n) for j in range(i + 1, n)))
    return float(min(out))


#: the default run takes two random teams (leader-follower satisfied, consensus violated;
#: the command test a third, reference satisfied); the oracle is slow (one control call
#: per vehicle and RK4 stage), so ``-m slow`` adds the other eight
CASES = [3, 5, *(pytest.param(s, marks=pytest.mark.slow) for s in (0, 1, 2, 4, 6, 7, 8, 9))]


@pytest.mark.parametrize("seed", CASES)
def test_random_follow_verdicts_match_the_oracle(seed):
    c = random_case(np.random.default_rng(500 + seed))
    r = follow_mission(loads_mission(mission_text(c)))
    states = oracle(c)
    assert np.abs(r.run.states - states).max() < 1e-7          # the same trajectories
    rho = oracle_robustness(c, states)
    got = min(rho for _, rho in r.requirements)
    assert got == pytest.approx(rho, abs=1e-6)
    if abs(rho) > 1e-5:
        assert r.verdict == ("satisfied" if rho > 0 else "violated"), (r.verdict, rho)


def test_the_random_cases_cover_every_mode():
    cases = [random_case(np.random.default_rng(500 + seed)) for seed in range(10)]
    assert {c["mode"] for c in cases} == {"none", "leader", "reference", "consensus"}


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_the_command_exit_code_is_the_oracle_verdict(seed, stlplan_cli, tmp_path):
    c = random_case(np.random.default_rng(500 + seed))
    spec = tmp_path / "team.stl"
    spec.write_text(mission_text(c))
    rho = oracle_robustness(c, oracle(c))
    want = "satisfied" if rho > 0 else "violated"
    out = stlplan_cli("follow", spec)
    assert out.returncode == VERDICT_EXIT[want], out.stdout + out.stderr
    assert f"verdict    {want}" in out.stdout
