"""Audit (h3) of the MILP backend's verdicts and of the plan options' magnitudes.

- a randomized differential test on single integrators (x_{k+1} = x_k + u_k dt, so a
  plan's positions are the LP variables): random formulas (F, G, U, R, !, |, & over
  1-3 boxes and linear predicates, nested, bounded windows) are put in disjunctive
  normal form over half-plane literals here, and each term is one LP (scipy) with
  the input and workspace bounds: the mission is feasible iff some term is, the least
  effort and the largest polyhedral robustness are the best term's. Every verdict of
  SCIP and of HiGHS, and every optimum, must agree with it, and every plan's inputs
  are re-simulated and its robustness recomputed by a naive evaluator (shapely);
- ``--epsilon`` / ``--margin`` / ``option margin`` above 1e9 were passed to the solver
  (SCIP: "error in input data", exit 70; HiGHS: status error, exit 3): now bad input;
- ``option disjunctions = log-obstacles`` could not be written in a mission (option
  values are numbers or names): it is written ``log_obstacles``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog
from shapely.geometry import box

from stlplan.backends import plan
from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission, loads_mission
from tests.conftest import REPO
from tests.random_formulas import random_formula, signed, text as formula_text

UMAX, X0, MARGIN = 1.5, (1.0, 1.0), 1e-3


# ------------------------------------------------------------- formulas, oracle
def _nnf(f, neg: bool = False):
    dual = {"and": "or", "or": "and", "F": "G", "G": "F", "U": "R", "R": "U"}
    match f:
        case ("in", n):
            return ("notin", n) if neg else f
        case ("notin", n):
            return ("in", n) if neg else f
        case ("lin", i, s, c):
            return ("lin", i, -s, c) if neg else f
        case ("not", a):
            return _nnf(a, not neg)
        case ("and" | "or" as op, a, b):
            return (dual[op] if neg else op, _nnf(a, neg), _nnf(b, neg))
        case ("F" | "G" as op, a, b, c):
            return (dual[op] if neg else op, a, b, _nnf(c, neg))
        case ("U" | "R" as op, a, b, p, q):
            return (dual[op] if neg else op, a, b, _nnf(p, neg), _nnf(q, neg))
    raise AssertionError(f)


def _rho(f, x, t, shapes) -> float:
    """Naive robustness (docs/design.md: until's inner range half-open)."""
    match f:
        case ("in", n):
            return signed(shapes[n], x[t])
        case ("notin", n):
            return -signed(shapes[n], x[t])
        case ("lin", i, s, c):
            return s * (x[t, i] - c)
        case ("and", a, b):
            return min(_rho(a, x, t, shapes), _rho(b, x, t, shapes))
        case ("or", a, b):
            return max(_rho(a, x, t, shapes), _rho(b, x, t, shapes))
        case ("not", a):
            return -_rho(a, x, t, shapes)
        case ("F", a, b, c):
            return max(_rho(c, x, k, shapes) for k in range(t + a, t + b + 1))
        case ("G", a, b, c):
            return min(_rho(c, x, k, shapes) for k in range(t + a, t + b + 1))
        case ("U", a, b, p, q):
            return max(min([_rho(q, x, k, shapes)] + [_rho(p, x, j, shapes)
                                                       for j in range(t, k)])
                       for k in range(t + a, t + b + 1))
        case ("R", a, b, p, q):
            return min(max([_rho(q, x, k, shapes)] + [_rho(p, x, j, shapes)
                                                       for j in range(t, k)])
                       for k in range(t + a, t + b + 1))
    raise AssertionError(f)


def _halfplanes(b):
    """(ax, ay, c): ax x + ay y >= c, the four sides of box b = (x0, x1, y0, y1)."""
    return [(1, 0, b[0]), (-1, 0, -b[1]), (0, 1, b[2]), (0, -1, -b[3])]


def _minimal(terms):
    keep: list[frozenset] = []
    for t in sorted(set(terms), key=len):
        if not any(k <= t for k in keep):
            keep.append(t)
    return keep


def _or(parts):
    return _minimal([t for p in parts for t in p])


def _and(parts):
    out = [frozenset()]
    for p in parts:
        out = _minimal([a | b for a in out for b in p])
    return out


def _dnf(f, t, boxes):
    """Terms (sets of literals (k, ax, ay, c): ax x_k + ay y_k >= c + rho) of NNF f at t."""
    match f:
        case ("in", n):
            return [frozenset((t, *h) for h in _halfplanes(boxes[n]))]
        case ("notin", n):
            return [frozenset([(t, -h[0], -h[1], -h[2])]) for h in _halfplanes(boxes[n])]
        case ("lin", i, s, c):
            return [frozenset([(t, s * (i == 0), s * (i == 1), s * c)])]
        case ("and", a, b):
            return _and([_dnf(a, t, boxes), _dnf(b, t, boxes)])
        case ("or", a, b):
            return _or([_dnf(a, t, boxes), _dnf(b, t, boxes)])
        case ("F", a, b, c):
            return _or([_dnf(c, k, boxes) for k in range(t + a, t + b + 1)])
        case ("G", a, b, c):
            return _and([_dnf(c, k, boxes) for k in range(t + a, t + b + 1)])
        case ("U", a, b, p, q):
            return _or([_and([_dnf(q, k, boxes)] + [_dnf(p, j, boxes) for j in range(t, k)])
                        for k in range(t + a, t + b + 1)])
        case ("R", a, b, p, q):
            return _and([_or([_dnf(q, k, boxes)] + [_dnf(p, j, boxes) for j in range(t, k)])
                         for k in range(t + a, t + b + 1)])
    raise AssertionError(f)


def _lp(term, N: int, objective: str):
    """One DNF term as an LP over p_1..p_N, |dp| aux, rho: (feasible, optimum)."""
    nv = 4 * N + 1
    R = nv - 1
    A, b = [], []
    for k in range(1, N + 1):
        for ax in range(2):
            for s in (1, -1):
                row = np.zeros(nv)
                row[2 * (k - 1) + ax] = s
                rhs = 0.0
                if k > 1:
                    row[2 * (k - 2) + ax] = -s
                else:
                    rhs = s * X0[ax]
                A.append(row.copy())
                b.append(rhs + UMAX)                       # |p_k - p_{k-1}| <= umax dt
                row[2 * N + 2 * (k - 1) + ax] = -1         # e_k >= |p_k - p_{k-1}|
                A.append(row)
                b.append(rhs)
    for (k, ax, ay, c) in term:
        row = np.zeros(nv)
        row[R] = 1
        if k == 0:
            A.append(row)
            b.append(ax * X0[0] + ay * X0[1] - c)
        else:
            row[2 * (k - 1)], row[2 * (k - 1) + 1] = -ax, -ay
            A.append(row)
            b.append(-c)
    cost = np.zeros(nv)
    bounds = [(0, 10)] * (2 * N) + [(0, None)] * (2 * N)
    if objective == "robustness":
        cost[R], bounds = -1.0, bounds + [(None, 1e3)]
    else:
        cost[2 * N:4 * N] = 1.0 if objective == "effort" else 0.0
        bounds = bounds + [(MARGIN, MARGIN)]
    res = linprog(cost, A_ub=np.array(A), b_ub=np.array(b), bounds=bounds, method="highs")
    if res.status == 2:
        return False, None
    assert res.status == 0, res.message
    return True, -res.fun if objective == "robustness" else res.fun


def _oracle(f, N, boxes, objective):
    """(feasible, optimum) by enumerating the DNF terms."""
    best = None
    for term in _dnf(_nnf(f), 0, boxes):
        ok, v = _lp(term, N, "feasible")
        if not ok:
            continue
        if objective == "feasible":
            return True, None
        v = _lp(term, N, objective)[1]
        if best is None or (v < best if objective == "effort" else v > best):
            best = v
    return best is not None, best


def _mission(seed: int):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(3, 6))
    boxes = {}
    for i in range(int(rng.integers(1, 4))):
        x0, y0 = rng.uniform(0, 7, 2)
        w, h = rng.uniform(0.8, 3, 2)
        boxes[f"A{i}"] = (round(x0, 1), round(min(x0 + w, 10), 1), round(y0, 1),
                          round(min(y0 + h, 10), 1))
    reqs = [random_formula(rng, list(boxes), N, int(rng.integers(1, 4)))
            for _ in range(int(rng.integers(1, 3)))]
    objective = str(rng.choice(["effort", "robustness", "feasible"]))
    lines = [f"mission audit{seed}", f"time step 1 horizon {N}", "workspace box(0, 10, 0, 10)"]
    lines += [f"region {n} = box({b[0]}, {b[1]}, {b[2]}, {b[3]})" for n, b in boxes.items()]
    lines += ["agent r : single_integrator {", f"  start ({X0[0]}, {X0[1]})",
              f"  input |vx| <= {UMAX}, |vy| <= {UMAX}", "}"]
    lines += [f"require q{i}: {formula_text(f)}" for i, f in enumerate(reqs)]
    lines += {"effort": ["minimize effort"], "robustness": ["maximize robustness"],
              "feasible": []}[objective]
    lines.append(f"option disjunctions = {rng.choice(['binary', 'log', 'flow'])}")
    f = reqs[0]
    for g in reqs[1:]:
        f = ("and", f, g)
    shapes = {n: box(b[0], b[2], b[1], b[3]) for n, b in boxes.items()}
    return "\n".join(lines) + "\n", f, boxes, shapes, N, objective


SEEDS = (*range(12), 23, 57, 110)     # 23, 57, 110: a release


@pytest.mark.parametrize("seed", SEEDS)
def test_verdicts_and_optima_agree_with_the_dnf_brute_force(seed):
    text, f, boxes, shapes, N, objective = _mission(seed)
    m = loads_mission(text, f"audit{seed}.stl")
    feasible, best = _oracle(f, N, boxes, objective)
    for solver in ("scip", "highs"):
        p = plan(m, solver=solver, intersample=False, margin=MARGIN, time_limit=60)
        if not feasible:
            assert p.status.value == "infeasible" and not p.trajectories, (solver, text)
            continue
        assert p.status.value == "optimal", (solver, text, p.status)
        tr = p.trajectories[0]
        x, u = np.asarray(tr.states), np.asarray(tr.inputs)
        sim = np.vstack([X0, X0 + np.cumsum(u, axis=0)])         # dt = 1
        np.testing.assert_allclose(x[:, :2], sim, atol=1e-6)
        assert np.abs(u).max() <= UMAX + 1e-6
        rho = _rho(f, x[:, :2], 0, shapes)
        assert rho > 0 and rho == pytest.approx(p.robustness, abs=1e-6)
        if objective == "effort":
            assert p.report.objective == pytest.approx(best, rel=1e-5, abs=1e-5), text
        elif objective == "robustness":
            assert -p.report.objective == pytest.approx(best, rel=1e-5, abs=1e-5), text


def test_the_random_missions_are_not_degenerate():
    kinds, verdicts = set(), set()
    for seed in SEEDS:
        text, f, boxes, shapes, N, objective = _mission(seed)
        verdicts.add((objective, _oracle(f, N, boxes, "feasible")[0]))
        kinds |= {op for op in ("F[", "G[", "U[", "R[", "|", "!(") if op in text}
    assert {("effort", True), ("robustness", True)} <= verdicts
    assert any(not ok for _, ok in verdicts)
    assert {"F[", "G[", "U[", "R[", "|"} <= kinds


# ------------------------------------------------------------- magnitudes
SPEC = REPO / "specs" / "reach_avoid.stl"


@pytest.mark.parametrize("solver", ["scip", "highs"])
@pytest.mark.parametrize("option", [{"epsilon": 1e30}, {"margin": 1e20}, {"margin": 1e30}])
def test_huge_epsilon_or_margin_is_bad_input_not_a_solver_error(solver, option):
    m = load_mission(SPEC)
    with pytest.raises(StlplanError, match="is above 1e\\+09"):
        plan(m, solver=solver, **option)


def test_huge_option_margin_is_bad_input(capsys):
    from stlplan.cli import main
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        spec = Path(d) / "m.stl"
        spec.write_text(SPEC.read_text() + "option margin = 1e30\n")
        assert main(["plan", str(spec), "--quiet"]) == 2
    assert "option margin of reach_avoid 1e+30 is above 1e+09" in capsys.readouterr().err


def test_a_margin_at_the_limit_still_plans_or_says_why():
    p = plan(load_mission(SPEC), margin=1e9)
    assert p.status.value in ("infeasible", "feasible")
    assert p.status.value == "infeasible" or not p.satisfied or p.notes


def test_option_disjunctions_log_obstacles_is_written_with_an_underscore(tmp_path):
    # `log-obstacles` (the encoding's name) cannot be written: option values are numbers
    # or names; the mission writes log_obstacles, and fmt prints it back so
    m = loads_mission(SPEC.read_text() + "option disjunctions = log_obstacles\n", "m.stl")
    assert m.options["disjunctions"] == "log-obstacles"
    from stlplan.mission.printer import mission_text
    again = loads_mission(mission_text(m), "m2.stl")
    assert again.options["disjunctions"] == "log-obstacles"
    assert plan(m).satisfied
