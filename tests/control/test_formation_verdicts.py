"""Randomized differential tests of ``stlplan formation``'s VERDICT (a false verdict is
the worst bug): random graphs (with and without a spanning tree / leaders reaching
everyone), gains, shapes, starts and models. The oracle is written here, independent of
stlplan.control: a naive per-vehicle Euler loop of the same two-level law (Ren and
Sorensen's virtual structure with consensus frame estimation, the damped Jacobi sweep of
``consensus.track_step``), the requirements' robustness computed by hand on its
trajectory (min / max over the sample windows), and networkx for the graph condition.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from stlplan.control.consensus import RELAX
from stlplan.control.formation import simulate_formation
from stlplan.control.formation_command import VERDICT_EXIT
from stlplan.mission.loader import loads_mission

RATE = 20.0         # Hz: the control rate of the random runs (cheap; the law is the same)
DT = 0.1


def random_case(rng: np.random.Generator) -> dict:
    """A random team: model, n agents, a random directed or undirected edge set, leaders
    (none: leaderless), offsets, gains, a line or circle frame, starts, requirements."""
    model = str(rng.choice(["single_integrator", "double_integrator", "unicycle"]))
    n = int(rng.integers(3, 6))
    directed = bool(rng.random() < 0.5)
    pairs = [(i, j) for i in range(n) for j in range(n) if i != j and (directed or i < j)]
    p = rng.uniform(0.15, 0.6)
    edges = [e for e in pairs if rng.random() < p] or [pairs[0]]
    nlead = int(rng.integers(0, 3))
    leaders = sorted(int(i) for i in rng.choice(n, size=nlead, replace=False))
    offsets = rng.uniform(-1.5, 1.5, (n, 2))
    gains = {"alpha": rng.uniform(0.3, 2.0), "k": rng.uniform(0.2, 1.5),
             "gamma": rng.uniform(0.3, 2.0), "damping": rng.uniform(1.0, 4.0)}
    frame = None
    if leaders:
        if rng.random() < 0.5:
            frame = ("line", rng.uniform(-1, 1, 2), rng.uniform(-3, 3), rng.uniform(0, 0.3), 0.0)
        else:
            frame = ("circle", rng.uniform(-1, 1, 2), rng.uniform(-3, 3), rng.uniform(0.05, 0.3),
                     rng.choice([-1, 1]) * rng.uniform(0.05, 0.3))
    starts = rng.uniform(-3, 3, (n, 2))
    headings = rng.uniform(-math.pi, math.pi, n)
    horizon = float(rng.choice([10.0, 15.0]))
    reqs = []
    for _ in range(int(rng.integers(1, 3))):
        eps = float(10 ** rng.uniform(-3.5, 0.3))
        t1 = float(rng.choice([2.0, 5.0, 8.0]))
        kind = int(rng.integers(0, 3))
        if kind == 0:
            reqs.append(("G", t1, horizon, None, eps))
        elif kind == 1:
            reqs.append(("FG", 0.0, horizon - 3.0, 3.0, eps))
        else:
            reqs.append(("Ga", t1, horizon, int(rng.integers(0, n)), eps))
    delay = 0.0 if rng.random() < 0.5 else float(rng.choice([0.1, 0.3, 0.6]))
    return dict(model=model, n=n, directed=directed, edges=edges, leaders=leaders, delay=delay,
                offsets=offsets, gains=gains, frame=frame, starts=starts, headings=headings,
                horizon=horizon, reqs=reqs, lookahead=float(rng.uniform(0.1, 0.3)))


def num(x) -> str:
    """A number as the mission language reads it (full precision)."""
    return repr(float(x))


def mission_text(c: dict) -> str:
    n = c["n"]
    lines = [f"time step {DT:g} horizon {c['horizon']:g}", "workspace box(-50, 50, -50, 50)"]
    for i in range(n):
        x, y = c["starts"][i]
        if c["model"] == "unicycle":
            start = f"start x = {num(x)}, y = {num(y)}, theta = {num(c['headings'][i])}"
        elif c["model"] == "double_integrator":
            start = f"start x = {num(x)}, y = {num(y)}, vx = 0, vy = 0"
        else:
            start = f"start ({num(x)}, {num(y)})"
        lines.append(f"agent a{i + 1} : {c['model']} {{ {start} }}")
    for q, (kind, a, b, extra, eps) in enumerate(c["reqs"]):
        if kind == "G":
            f = f"G[{a:g},{b:g}] formation_error <= {num(eps)}"
        elif kind == "FG":
            f = f"F[{a:g},{b:g}] G[0,{extra:g}] formation_error <= {num(eps)}"
        else:
            f = f"G[{a:g},{b:g}] a{extra + 1}.formation_error <= {num(eps)}"
        lines.append(f"require r{q}: {f}")
    arrow = "->" if c["directed"] else "-"
    edges = ", ".join(f"a{i + 1} {arrow} a{j + 1}" for i, j in c["edges"])
    delay = f" delay {c['delay']:g}" if c["delay"] else ""
    lines.append(f"network {'directed' if c['directed'] else 'undirected'} "
                 f"{{ edges {edges}{delay} }}")
    body = [f"offset a{i + 1} ({num(c['offsets'][i, 0])}, {num(c['offsets'][i, 1])})"
            for i in range(n)]
    if c["leaders"]:
        body.append("leader " + ", ".join(f"a{i + 1}" for i in c["leaders"]))
        kind, s, th, v, w = c["frame"]
        args = f"start = ({num(s[0])}, {num(s[1])}), heading = {num(th)}, speed = {num(v)}"
        body.append(f"frame {kind}({args}" + (f", rate = {num(w)})" if kind == "circle" else ")"))
    g = c["gains"]
    body.append("gains " + ", ".join(f"{k} = {num(v)}" for k, v in g.items()))
    body.append(f"lookahead {num(c['lookahead'])}")
    lines.append("formation offsets { " + " ".join(body) + " }")
    return "\n".join(lines) + "\n"


def frame_ref(c: dict, t: float) -> tuple[np.ndarray, np.ndarray]:
    """xi_d(t), xi_d'(t) = [x, y, theta] of a unicycle-like frame (line: rate 0)."""
    kind, s, th0, v, w = c["frame"]
    th = th0 + w * t
    if kind == "circle":
        x, y = s[0] + v / w * (math.sin(th) - math.sin(th0)), s[1] - v / w * (math.cos(th)
                                                                             - math.cos(th0))
    else:
        x, y = s[0] + v * t * math.cos(th0), s[1] + v * t * math.sin(th0)
    return np.array([x, y, th]), np.array([v * math.cos(th), v * math.sin(th), w])


def oracle(c: dict) -> tuple[np.ndarray, np.ndarray]:
    """The naive per-vehicle Euler loop: controlled points (K, n, 2) and formation
    errors (K, n) at every update. With a delay the couplings sum_j (x_i - x_j) use the
    states (estimates, their derivatives, tracking errors) of ``delay`` ago, the
    initial ones before t = 0 (Olfati-Saber and Murray's model)."""
    n, h = c["n"], 1.0 / RATE
    steps = round(c["horizon"] * RATE)
    hears = {i: [] for i in range(n)}          # i hears j
    for i, j in c["edges"]:
        hears[j].append(i)
        if not c["directed"]:
            hears[i].append(j)
    lead = [i in c["leaders"] for i in range(n)]
    leaderless = not c["leaders"]
    g = c["gains"]
    alpha = 0.0 if leaderless else g["alpha"]
    rf = c["offsets"]
    d = c["lookahead"]
    pos = [c["starts"][i].copy() for i in range(n)]       # axle / position
    th = [float(c["headings"][i]) if c["model"] == "unicycle" else 0.0 for i in range(n)]
    vel = [np.zeros(2) for _ in range(n)]
    ref0 = frame_ref(c, 0.0)[0] if not leaderless else None
    xi = [np.zeros(3) if leaderless else (ref0.copy() if lead[i] else
                                          np.array([pos[i][0], pos[i][1], th[i]]))
          for i in range(n)]
    dxi = [np.zeros(3) for _ in range(n)]
    rd_prev = [None] * n
    pts = np.empty((steps + 1, n, 2))
    err = np.empty((steps + 1, n))
    lag = round(c["delay"] * RATE)
    past = []                          # (xi, xi', e) of every vehicle at every update

    def point(i):
        if c["model"] == "unicycle":
            return pos[i] + d * np.array([math.cos(th[i]), math.sin(th[i])])
        return pos[i].copy()

    for k in range(steps + 1):
        t = k * h
        p = [point(i) for i in range(n)]
        pts[k] = p
        if leaderless:
            q = [p[i] - rf[i] for i in range(n)]
            mean = sum(q) / n
            err[k] = [np.linalg.norm(q[i] - mean) for i in range(n)]
        else:
            r, _ = frame_ref(c, t)
            rot = np.array([[math.cos(r[2]), -math.sin(r[2])], [math.sin(r[2]), math.cos(r[2])]])
            err[k] = [np.linalg.norm(p[i] - (r[:2] + rot @ rf[i])) for i in range(n)]
        if k == steps:
            break
        ref, dref = frame_ref(c, t) if not leaderless else (None, None)
        rot_rf = [np.array([math.cos(xi[i][2]) * rf[i][0] - math.sin(xi[i][2]) * rf[i][1],
                            math.sin(xi[i][2]) * rf[i][0] + math.cos(xi[i][2]) * rf[i][1]])
                  for i in range(n)]
        e = [p[i] - xi[i][:2] - rot_rf[i] for i in range(n)]
        past.append(([x.copy() for x in xi], [x.copy() for x in dxi], e))
        xi_d, dxi_d, e_d = past[max(k - lag, 0)]
        new_dxi = []
        for i in range(n):
            if leaderless:
                di = np.zeros(3)
            else:
                kappa = len(hears[i]) + lead[i]
                if kappa == 0:
                    di = dxi[i]
                else:
                    acc = sum((dxi_d[j] - g["gamma"] * (xi_d[i] - xi_d[j]) for j in hears[i]),
                              np.zeros(3))
                    if lead[i]:
                        acc = acc + dref - g["gamma"] * (xi[i] - ref)
                    di = (1 - RELAX) * dxi[i] + RELAX * acc / kappa
            new_dxi.append(di)
            rd_dot = di[:2] + di[2] * np.array([-rot_rf[i][1], rot_rf[i][0]])
            u = rd_dot - alpha * e[i] - g["k"] * sum((e_d[i] - e_d[j] for j in hears[i]),
                                                     np.zeros(2))
            if c["model"] == "single_integrator":
                pos[i] = pos[i] + h * u
            elif c["model"] == "double_integrator":
                rdd = np.zeros(2) if rd_prev[i] is None else (rd_dot - rd_prev[i]) / h
                a = rdd + g["damping"] * (u - vel[i])
                pos[i] = pos[i] + h * vel[i] + 0.5 * h * h * a
                vel[i] = vel[i] + h * a
            else:
                v = math.cos(th[i]) * u[0] + math.sin(th[i]) * u[1]
                om = (-math.sin(th[i]) * u[0] + math.cos(th[i]) * u[1]) / d
                if abs(om) > 1e-9:
                    pos[i] = pos[i] + v / om * np.array([math.sin(th[i] + om * h)
                                                         - math.sin(th[i]),
                                                         math.cos(th[i]) - math.cos(th[i]
                                                                                    + om * h)])
                else:
                    pos[i] = pos[i] + v * h * np.array([math.cos(th[i]), math.sin(th[i])])
                th[i] += om * h
            rd_prev[i] = rd_dot
        for i in range(n):
            xi[i] = xi[i] + h * new_dxi[i]
        dxi = new_dxi
    return pts, err


def oracle_robustness(c: dict, err: np.ndarray) -> float:
    """Each requirement's robustness by hand on the sample grid, their minimum."""
    t = np.arange(len(err)) / RATE
    team = err.max(axis=1)
    out = []
    for kind, a, b, extra, eps in c["reqs"]:
        win = (t >= a - 1e-9) & (t <= b + 1e-9)
        if kind == "G":
            out.append(np.min(eps - team[win]))
        elif kind == "Ga":
            out.append(np.min(eps - err[win, extra]))
        else:
            w = round(extra * RATE)
            starts = np.flatnonzero(win)
            out.append(max(np.min(eps - team[s:s + w + 1]) for s in starts))
    return float(min(out))


def oracle_guaranteed(c: dict) -> bool:
    """networkx: leaders reach every vehicle, or (leaderless) a spanning tree exists;
    with a delay only leaderless single integrators on an undirected graph, when the
    delay is below pi / (2 k lambda_max(L)) (Olfati-Saber and Murray 2004)."""
    if c["delay"]:
        if c["leaders"] or c["directed"] or c["model"] != "single_integrator":
            return False
        lap = nx.laplacian_matrix(nx.Graph(c["edges"]), nodelist=range(c["n"])).toarray() \
            if c["edges"] else np.zeros((c["n"], c["n"]))
        lam = max(np.linalg.eigvalsh(lap.astype(float)))
        if not c["delay"] < math.pi / (2 * c["gains"]["k"] * lam):
            return False
    g = nx.DiGraph()
    g.add_nodes_from(range(c["n"]))
    for i, j in c["edges"]:
        g.add_edge(i, j)
        if not c["directed"]:
            g.add_edge(j, i)
    reached = [set(nx.descendants(g, r)) | {r} for r in (c["leaders"] or range(c["n"]))]
    if c["leaders"]:
        return set().union(*reached) == set(range(c["n"]))
    return any(len(s) == c["n"] for s in reached)


def oracle_verdict(rho: float, guaranteed: bool) -> str:
    return "violated" if rho <= 0 else ("satisfied" if guaranteed else "not guaranteed")


#: 16 random teams by default; ``-m slow`` adds 8 more
SEEDS = [*range(16), *(pytest.param(s, marks=pytest.mark.slow) for s in range(16, 24))]


@pytest.mark.parametrize("seed", SEEDS)
def test_random_formation_verdicts_match_the_oracle(seed):
    rng = np.random.default_rng(1000 + seed)
    c = random_case(rng)
    m = loads_mission(mission_text(c))
    r = simulate_formation(m, rate=RATE)
    pts, err = oracle(c)
    scale = max(1.0, float(np.abs(pts).max()))
    assert np.abs(r.points - pts).max() < 1e-8 * scale       # the same trajectories
    rho = oracle_robustness(c, err)
    guaranteed = oracle_guaranteed(c)
    assert r.theory.guaranteed == guaranteed
    assert r.robustness == pytest.approx(rho, abs=1e-7 * scale)
    if abs(rho) > 1e-6 * scale:                # away from the boundary: the exact verdict
        assert r.verdict == oracle_verdict(rho, guaranteed), (r.verdict, rho, guaranteed)


def test_the_random_cases_cover_every_verdict():
    """The random family is not degenerate: all three verdicts occur in it."""
    seen = set()
    for seed in range(24):
        c = random_case(np.random.default_rng(1000 + seed))
        _, err = oracle(c)
        seen.add(oracle_verdict(oracle_robustness(c, err), oracle_guaranteed(c)))
    assert seen == {"satisfied", "violated", "not guaranteed"}, seen


@pytest.mark.parametrize("seed", [6, 11])    # not guaranteed; satisfied
def test_the_command_exit_code_is_the_oracle_verdict(seed, stlplan_cli, tmp_path):
    c = random_case(np.random.default_rng(1000 + seed))
    spec = tmp_path / "team.stl"
    spec.write_text(mission_text(c))
    _, err = oracle(c)
    want = oracle_verdict(oracle_robustness(c, err), oracle_guaranteed(c))
    out = stlplan_cli("formation", spec, "--rate", f"{RATE:g}")
    assert out.returncode == VERDICT_EXIT[want], out.stdout + out.stderr
    assert f"verdict    {want if want == 'satisfied' else want.upper()}" in out.stdout
