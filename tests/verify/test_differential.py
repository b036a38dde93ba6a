"""Randomised differential test of ``verify_plan`` against simulation (issue 13).

Random missions (a double integrator and a unicycle, a box, a circle and a
non-convex L near their paths), random plans with inputs often at their bounds, random
uncertainty. The oracle, written here independently of stlplan.verify: the closed
loop as the verifier defines it (u = clip(u_ref - K (x + noise - x_ref), bounds) + d,
the unicycle tracking its undisturbed closed-loop nominal), integrated in closed form
between samples, with initial error, disturbance and noise at vertices of their
boxes. Every simulated state must lie in the reported tubes (at the samples, and its
position in the occupancy cells between them), no simulated run may come closer to
anything than the reported minimum clearance, and a "safe" verdict must mean that no
simulated vehicle disc meets an obstacle or another vehicle (shapely).
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.linalg import expm

from stlplan.mission.fingerprint import fingerprint
from stlplan.mission.loader import loads_mission
from stlplan.results import Plan, Trajectory
from stlplan.verify.tubes import UncertaintySpec, agent_model, verify_plan

DT, N, FINE, RUNS = 0.5, 10, 8, 150
LO = {"a": np.array([-1.0, -1.0]), "b": np.array([0.0, -1.0])}
HI = {"a": np.array([1.0, 1.0]), "b": np.array([1.5, 1.0])}


def _unicycle_exact(x: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
    """The unicycle's state after holding u = (v, omega) for t, in closed form."""
    v, w = u[..., 0], u[..., 1]
    th = x[..., 2]
    small = np.abs(w) < 1e-9
    ws = np.where(small, 1.0, w)
    dx = np.where(small, v * t * np.cos(th), v / ws * (np.sin(th + w * t) - np.sin(th)))
    dy = np.where(small, v * t * np.sin(th), -v / ws * (np.cos(th + w * t) - np.cos(th)))
    return np.stack([x[..., 0] + dx, x[..., 1] + dy, th + w * t], axis=-1)


def _linear_flow(A: np.ndarray, B: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x(t) = Phi x(0) + Gamma u for x' = A x + B u, u held."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * t)
    return E[:n, :n], E[:n, n:]


def _ell(x: float, y: float, s: float) -> str:
    """An L of arm length 1.5 s and width 0.5 s with its corner at (x, y)."""
    pts = [(x, y), (x + 1.5 * s, y), (x + 1.5 * s, y + 0.5 * s), (x + 0.5 * s, y + 0.5 * s),
           (x + 0.5 * s, y + 1.5 * s), (x, y + 1.5 * s)]
    return ", ".join(f"({px:.4f}, {py:.4f})" for px, py in pts)


def _mission(rng: np.random.Generator, pa: np.ndarray, pb: np.ndarray, far: bool):
    """A mission text with obstacles placed near random samples of the two paths
    (0.3 to 1.2 m off them, or 1.2 to 2.5 m when ``far``)."""
    def near(path):
        p = path[rng.integers(2, N), :2]
        return p + rng.uniform(*((1.2, 2.5) if far else (0.3, 1.2))) * rng.choice([-1.0, 1.0], 2)
    bx, by = near(pa)
    cx, cy = near(pb)
    lx, ly = near(pa if rng.random() < 0.5 else pb)
    s = rng.uniform(0.4, 1.0)
    text = f"""mission diff
dialect STL
time step {DT} horizon {N * DT}
workspace box(-30, 30, -30, 30)
obstacle wall = box({bx:.4f}, {bx + s:.4f}, {by:.4f}, {by + s:.4f})
obstacle rock = circle(({cx:.4f}, {cy:.4f}), {0.5 * s:.4f})
obstacle ell = polygon({_ell(lx, ly, s)})
agent a : double_integrator {{
  start x = {pa[0, 0]:.6f}, y = {pa[0, 1]:.6f}, vx = 0, vy = 0
  input |ax| <= 1, |ay| <= 1
  size 0.1
}}
agent b : unicycle {{
  start x = {pb[0, 0]:.6f}, y = {pb[0, 1]:.6f}, theta = {pb[0, 2]:.6f}
  input 0 <= v <= 1.5, |omega| <= 1
  size 0.15
}}
require safe: G !in(a, wall)
"""
    return loads_mission(text, "<differential>")


def _case(seed: int):
    """(mission, plan, uncertainty) for one seed."""
    rng = np.random.default_rng(seed)
    # double integrator: inputs saturate often (clipped normals), exact ZOH samples
    ua = np.clip(rng.normal(scale=0.9, size=(N, 2)), -1, 1)
    xa = [np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), 0.0, 0.0])]
    Phi, Gam = _linear_flow(np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]]),
                            np.vstack([np.zeros((2, 2)), np.eye(2)]), DT)
    for u in ua:
        xa.append(Phi @ xa[-1] + Gam @ u)
    xa = np.array(xa)
    # unicycle: speed and turn rate at or inside their bounds; samples perturbed, so the
    # nominal must correct (as for the MILP's linearised headings)
    ub = np.column_stack([np.clip(rng.uniform(-0.3, 1.8, N), 0, 1.5),
                          np.clip(rng.uniform(-1.3, 1.3, N), -1, 1)])
    xb = [np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)])]
    for u in ub:
        xb.append(_unicycle_exact(xb[-1], u, DT))
    xb = np.array(xb)
    xb[1:] += rng.normal(scale=0.03, size=xb[1:].shape)
    mission = _mission(rng, xa[:, :2], xb, far=seed % 2 == 1)
    times = np.arange(N + 1) * DT
    plan = Plan("diff", "test", "optimal", (
        Trajectory("a", times, ("x", "y", "vx", "vy"), xa, ("ax", "ay"), ua),
        Trajectory("b", times, ("x", "y", "theta"), xb, ("v", "omega"), ub)),
        fingerprint=fingerprint(mission) if seed % 2 else None)
    scale = (0.2, 1.0, 3.0)[seed % 3]
    unc = UncertaintySpec(x0=float(scale * rng.uniform(0, 0.03)),
                          disturbance={"ax": float(scale * rng.uniform(0.0, 0.08)),
                                       "ay": float(scale * rng.uniform(0.0, 0.08)),
                                       "b.v": float(scale * rng.uniform(0.0, 0.05)),
                                       "b.omega": float(scale * rng.uniform(0.0, 0.05))},
                          noise=float(scale * rng.uniform(0, 0.005)))
    return mission, plan, unc


def _vertices(rng, half: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    return rng.choice([-1.0, 1.0], shape + half.shape) * half


def _simulate(mission, plan, v, rng) -> dict[str, np.ndarray]:
    """Fine states (N * FINE + 1, RUNS, n) of each agent's disturbed closed loop."""
    out = {}
    for t, tr in zip(v.tubes, plan.trajectories, strict=True):
        unc = t.uncertainty
        x = tr.states[0] + _vertices(rng, unc.x0, (RUNS,))
        lo, hi = LO[t.agent], HI[t.agent]
        if t.loop is None:                    # linear: track the plan itself
            A, B, _ = agent_model(mission.agent(t.agent), DT)[0]
            flows = [_linear_flow(A, B, DT * j / FINE) for j in range(1, FINE + 1)]
            xr, ur, gain = tr.states, tr.inputs, lambda k, t=t: t.gain
        else:                                 # unicycle: its own undisturbed nominal
            xr, ur = np.empty_like(tr.states), np.empty_like(tr.inputs)
            xr[0] = tr.states[0]
            for k in range(N):
                ur[k] = np.clip(tr.inputs[k] - t.gain[k] @ (xr[k] - tr.states[k]), lo, hi)
                xr[k + 1] = _unicycle_exact(xr[k], ur[k], DT)
            gain = lambda k, t=t: t.gain[k]   # noqa: E731
        X = [x]
        for k in range(N):
            noise = _vertices(rng, unc.noise, (RUNS,))
            u = np.clip(ur[k] - (x + noise - xr[k]) @ gain(k).T, lo, hi) \
                + _vertices(rng, unc.disturbance, (RUNS,))
            for j in range(1, FINE + 1):
                if t.loop is None:
                    P, G = flows[j - 1]
                    X.append(x @ P.T + u @ G.T)
                else:
                    X.append(_unicycle_exact(x, u, DT * j / FINE))
            x = X[-1]
        out[t.agent] = np.array(X)
    return out


def _signed(shape, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) of points to an obstacle's exact shape."""
    if shape.kind == "circle":
        cx, cy, r = shape.data
        return np.hypot(px - cx, py - cy) - r
    poly = shape.polygon
    d = shapely.distance(poly.boundary, shapely.points(px, py))
    return np.where(shapely.contains_xy(poly, px, py), -d, d)


SEEDS = [*range(4), *(pytest.param(s, marks=pytest.mark.slow) for s in range(4, 24))]


@pytest.mark.parametrize("seed", SEEDS)
def test_tubes_hold_the_simulated_runs_and_safe_means_no_collision(seed):
    mission, plan, unc = _case(seed)
    v = verify_plan(mission, plan, unc)
    rng = np.random.default_rng(100 + seed)
    sims = _simulate(mission, plan, v, rng)
    fine_t = np.arange(N * FINE + 1) * DT / FINE
    L = np.vstack([np.eye(4), -np.eye(4), rng.normal(size=(40, 4))])
    low = np.inf                              # the smallest clearance simulated
    for t in v.tubes:
        X = sims[t.agent]
        n = X.shape[2]
        S = X[::FINE]                          # the samples
        sup = t.tube.support(L[:, :n])
        assert np.all(np.einsum("krn,dn->krd", S, L[:, :n]).max(axis=1) <= sup + 1e-7), \
            f"{t.agent}: a simulated sample leaves the tube"
        occ = t.occupancy
        polys = shapely.buffer(occ.polygons(), 1e-7)
        for i, tt in enumerate(fine_t):
            cover = (occ.t0 <= tt + 1e-12) & (occ.t1 >= tt - 1e-12)
            assert cover.any()
            inside = shapely.contains_xy(shapely.union_all(polys[cover]), X[i, :, 0], X[i, :, 1])
            assert inside.all(), f"{t.agent}: a run leaves the occupancy at t = {tt:g}"
        size = mission.agent(t.agent).size
        for obs in mission.obstacles:
            low = min(low, float(_signed(obs.shape, X[:, :, 0], X[:, :, 1]).min()) - size)
    a, b = sims["a"], sims["b"]
    gap = np.hypot(a[:, :, 0] - b[:, :, 0], a[:, :, 1] - b[:, :, 1]) - 0.25
    low = min(low, float(gap.min()))
    assert v.report.min_clearance <= low + 1e-7
    if v.report.safe:
        for t in v.tubes:
            X = sims[t.agent]
            discs = shapely.buffer(shapely.points(X[:, :, 0].ravel(), X[:, :, 1].ravel()),
                                   mission.agent(t.agent).size)
            for obs in mission.obstacles:
                assert not shapely.intersects(discs, obs.shape.polygon).any()
        assert gap.min() > 0


def test_the_random_cases_cover_safe_unsafe_and_saturation():
    """The cases above are not vacuous: both verdicts occur, and so does saturation of
    each agent's inputs."""
    verdicts, saturated = set(), set()
    for seed in range(4):
        v = verify_plan(*_case(seed))
        verdicts.add(v.report.safe)
        saturated |= {t.agent for t in v.tubes if t.saturated}
    assert verdicts == {True, False}
    assert saturated == {"a", "b"}
