"""Randomised differential test of the MILP planner (issue 13, "done when").

Small random missions (a double integrator in a 10 m box, random goal boxes, maybe an
obstacle, random F / G / U requirements) are planned with SCIP and with HiGHS, and
every verdict is re-checked by code written here, independent of the encoder:

- a plan: the dynamics x_{k+1} = A x_k + B u_k re-simulated from the start, state and
  input bounds, the workspace, obstacles kept clear at the samples and along the
  segments between them (shapely), and the robustness recomputed by a naive
  evaluator of the formula (signed distances by shapely); it must be positive, equal
  to the monitor's, and at least the MILP's certified (polyhedral) robustness;
- "infeasible": for pure reach missions (conjunctions of ``F[a,b] in(box)`` and
  ``F[a,b] x >= c``, no obstacle) an exact brute force: one LP (scipy) per choice of
  witness samples; otherwise the other solver must agree, and a re-solve with a
  relaxed margin and no inter-sample rows must find no plan the checks here accept.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linprog
from shapely.geometry import LineString, Point, box

from stlplan.backends import plan
from stlplan.mission.loader import loads_mission

DT, AMAX, VMAX, MARGIN = 1.0, 1.0, 1.5, 1e-3
SEEDS = range(8)          # x 2 solvers; each mission is tiny (horizon 5..7)


def _random_mission(seed: int):
    """(mission text, formula as tuples, goals {name: box}, obstacle box or None, N)."""
    rng = np.random.default_rng(seed)
    N = int(rng.integers(5, 8))
    goals = {}
    for i in range(int(rng.integers(1, 3))):
        x0, y0 = rng.uniform(0, 8, 2)
        w, h = rng.uniform(1, 2, 2)
        goals[f"G{i}"] = (round(x0, 2), round(min(x0 + w, 10), 2), round(y0, 2),
                          round(min(y0 + h, 10), 2))
    reach_only = seed % 2 == 0
    obstacle = None
    if not reach_only:
        x0, y0 = rng.uniform(3, 7, 2)
        obstacle = (round(x0, 2), round(x0 + 1.5, 2), round(y0, 2), round(y0 + 1.5, 2))
    start = (1.0, 1.0)
    reqs = []
    for name in goals:
        a = int(rng.integers(0, 3))
        b = int(rng.integers(a, N + 1))
        kind = "F" if reach_only else rng.choice(["F", "FG", "U"])
        if kind == "F":
            reqs.append(("F", a, b, ("in", name)))
        elif kind == "FG":
            b = min(b, N - 1)
            reqs.append(("F", min(a, b), b, ("G", 0, 1, ("in", name))))
        else:
            reqs.append(("U", a, b, ("notin", "O"), ("in", name)))
    c = round(float(rng.uniform(2, 9)), 2)
    reqs.append(("F", 0, N, ("lin", 0, 1.0, c)))              # r.x >= c sometime
    if obstacle is not None:
        reqs.append(("G", 0, N, ("notin", "O")))
        reqs.append(("G", 0, N, ("lin", 2, -1.0, 1.0)))      # r.vx <= 1 throughout
    lines = [f"mission diff{seed}", f"time step {DT:g} horizon {N}",
             "workspace box(0, 10, 0, 10)"]
    lines += [f"region {n} = box({g[0]}, {g[1]}, {g[2]}, {g[3]})" for n, g in goals.items()]
    if obstacle is not None:
        lines.append(f"obstacle O = box({obstacle[0]}, {obstacle[1]}, {obstacle[2]}, "
                     f"{obstacle[3]})")
    lines += ["agent r : double_integrator {", f"  start ({start[0]}, {start[1]})",
              f"  input |ax| <= {AMAX:g}, |ay| <= {AMAX:g}",
              f"  state |vx| <= {VMAX:g}, |vy| <= {VMAX:g}", "}"]
    lines += [f"require q{i}: {_text(f)}" for i, f in enumerate(reqs)]
    lines.append("maximize robustness" if seed % 3 == 0 else "minimize effort")
    if seed % 4 == 1:
        lines.append("option avoidance = eager")
    shapes = {n: box(g[0], g[2], g[1], g[3]) for n, g in goals.items()}
    if obstacle is not None:
        shapes["O"] = box(obstacle[0], obstacle[2], obstacle[1], obstacle[3])
    return "\n".join(lines) + "\n", reqs, shapes, N, reach_only


def _text(f) -> str:
    match f:
        case ("in", n):
            return f"in({n})"
        case ("notin", n):
            return f"!in({n})"
        case ("lin", i, sign, c):
            return f"r.{['x', 'y', 'vx', 'vy'][i]} {'>=' if sign > 0 else '<='} {c:g}"
        case ("F" | "G" as op, a, b, c):
            return f"{op}[{a},{b}] ({_text(c)})"
        case ("U", a, b, p, q):
            return f"({_text(p)}) U[{a},{b}] ({_text(q)})"
    raise AssertionError(f)


def _signed(shape, p) -> float:
    """Signed distance of point p to the boundary of shape, positive inside."""
    d = shape.exterior.distance(Point(p))
    return d if shape.contains(Point(p)) else -d


def _rho(f, x: np.ndarray, t: int, shapes) -> float:
    """Naive robustness (docs/design.md, "Robustness") at sample t of states x (N+1, 4)."""
    match f:
        case ("in", n):
            return _signed(shapes[n], x[t, :2])
        case ("notin", n):
            return -_signed(shapes[n], x[t, :2])
        case ("lin", i, sign, c):
            return sign * (x[t, i] - c)
        case ("F", a, b, c):
            return max(_rho(c, x, k, shapes) for k in range(t + a, t + b + 1))
        case ("G", a, b, c):
            return min(_rho(c, x, k, shapes) for k in range(t + a, t + b + 1))
        case ("U", a, b, p, q):
            return max(min([_rho(q, x, k, shapes)]
                           + [_rho(p, x, j, shapes) for j in range(t, k)])
                       for k in range(t + a, t + b + 1))
    raise AssertionError(f)


def _simulate(x0: np.ndarray, us: np.ndarray) -> np.ndarray:
    """The double integrator, exactly: p += v dt + a dt^2 / 2, v += a dt."""
    xs = [x0]
    for u in us:
        p, v = xs[-1][:2], xs[-1][2:]
        xs.append(np.concatenate([p + v * DT + u * DT**2 / 2, v + u * DT]))
    return np.array(xs)


def _accept(p, reqs, shapes, segments: bool = True) -> float:
    """Every promise of plan p checked here; returns the naive robustness."""
    tr = p.trajectories[0]
    x, u = np.asarray(tr.states), np.asarray(tr.inputs)
    np.testing.assert_allclose(x, _simulate(np.array([1.0, 1.0, 0.0, 0.0]), u), atol=1e-6)
    assert np.all(np.abs(u) <= AMAX + 1e-6) and np.all(np.abs(x[:, 2:]) <= VMAX + 1e-6)
    assert np.all((x[:, :2] >= -1e-6) & (x[:, :2] <= 10 + 1e-6))
    if "O" in shapes:
        inner = shapes["O"].buffer(-1e-6)
        for k in range(len(x)):
            assert not inner.contains(Point(x[k, :2])), k
            if segments and k + 1 < len(x):
                assert not inner.intersects(LineString([x[k, :2], x[k + 1, :2]])), k
    return min(_rho(f, x, 0, shapes) for f in reqs)


def _reach_brute_force(reqs, shapes, N: int) -> bool:
    """Exact for conjunctions of F[a,b] in(box) / F[a,b] x >= c: some choice of one
    witness sample per requirement admits inputs (an LP) meeting each with margin."""
    n_u = 2 * N
    # position at sample k as a linear map of the inputs: p_k = p_0 + sum_j (k-j-1/2) a_j
    def pos_rows(k: int, axis: int) -> np.ndarray:
        row = np.zeros(n_u)
        for j in range(k):
            row[2 * j + axis] = (k - j - 0.5) * DT**2
        return row

    def vel_rows(k: int, axis: int) -> np.ndarray:
        row = np.zeros(n_u)
        row[[2 * j + axis for j in range(k)]] = DT
        return row

    base_a, base_b = [], []
    for k in range(1, N + 1):                 # workspace and velocity bounds
        for axis in range(2):
            for row, lo, hi in ((pos_rows(k, axis), -1.0, 9.0), (vel_rows(k, axis), -VMAX, VMAX)):
                base_a += [row, -row]
                base_b += [hi, -lo]
    windows = [range(f[1], f[2] + 1) for f in reqs]
    for choice in itertools.product(*windows):
        A, b = list(base_a), list(base_b)
        for f, k in zip(reqs, choice, strict=True):
            match f[3]:
                case ("in", n):
                    xmin, ymin, xmax, ymax = shapes[n].bounds
                    for axis, lo, hi in ((0, xmin - 1, xmax - 1), (1, ymin - 1, ymax - 1)):
                        A += [pos_rows(k, axis), -pos_rows(k, axis)]
                        b += [hi - MARGIN, -(lo + MARGIN)]
                case ("lin", 0, 1.0, c):
                    A.append(-pos_rows(k, 0))
                    b.append(-(c - 1 + MARGIN))
        res = linprog(np.zeros(n_u), A_ub=np.array(A), b_ub=np.array(b),
                      bounds=[(-AMAX, AMAX)] * n_u, method="highs")
        if res.status == 0:
            return True
    return False


@pytest.mark.parametrize("solver", ["scip", "highs"])
@pytest.mark.parametrize("seed", SEEDS)
def test_random_missions_agree_with_the_independent_checks(seed, solver):
    text, reqs, shapes, N, reach_only = _random_mission(seed)
    m = loads_mission(text)
    p = plan(m, solver=solver, margin=MARGIN)
    if p.trajectories:
        assert p.status == "optimal"
        rho = _accept(p, reqs, shapes)
        assert rho > 0 and rho == pytest.approx(p.robustness, abs=1e-6)
        assert p.milp_robustness <= rho + 1e-6          # a certified lower bound
        if reach_only:
            assert _reach_brute_force(reqs, shapes, N)
        return
    assert p.status == "infeasible", p.status
    if reach_only:
        assert not _reach_brute_force(reqs, shapes, N)
        return
    other = plan(m, solver="highs" if solver == "scip" else "scip", margin=MARGIN)
    assert other.status == "infeasible"
    relaxed = plan(m, solver=solver, margin=MARGIN / 10, intersample=False)
    if relaxed.trajectories:      # a plan of the relaxed model must fail a check here
        assert _accept(relaxed, reqs, shapes, segments=False) < MARGIN + 1e-6


def test_the_random_missions_cover_both_verdicts_and_every_operator():
    """The generator is not degenerate: the seeds give plans and infeasible missions,
    reach-only and obstacle missions, and F, F G, U and G requirements."""
    kinds, verdicts = set(), set()
    for seed in SEEDS:
        text, reqs, shapes, N, reach_only = _random_mission(seed)
        kinds |= {f[0] + (f[3][0] if f[0] == "F" else "") for f in reqs}
        verdicts.add((reach_only, _reach_brute_force(reqs, shapes, N) if reach_only else None))
    assert {"Fin", "Flin", "FG", "U", "G"} <= kinds
    assert {(True, True), (True, False)} <= verdicts
