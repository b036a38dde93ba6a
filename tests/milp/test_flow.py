"""``option disjunctions = flow`` (stlplan/milp/flow.py, the Logic Network Flow rows).

Randomised differential test: small random missions (one or two single or double
integrators, box regions and maybe an obstacle, requirements nesting F / G / U / | / &)
are planned with the default encoding and with ``flow`` (SCIP); the two must reach the
same verdict and the same optimum (robustness, effort or time), and every plan must be judged
satisfied by the monitor with the plan's robustness. A second test checks, on the shape
the flow rows are for (a stay nested under a ``G``), that the flow LP relaxation is at
least as tight as the default's, and strictly tighter there, by solving both
relaxations here with scipy's LP.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import linprog

import stlplan
from stlplan.backends import plan
from stlplan.errors import StlplanError
from stlplan.milp.planner import build
from stlplan.mission.loader import loads_mission

SEEDS = range(24)
MARGIN = 1e-3


def _formula(rng: np.random.Generator, regions: list[str], depth: int, budget: int) -> str:
    """A random formula text over ``regions`` whose horizon is at most ``budget`` steps."""
    leaf = depth == 0 or budget <= 0 or rng.random() < 0.25
    if leaf:
        name = regions[int(rng.integers(len(regions)))]
        return f"in({name})" if rng.random() < 0.85 else f"!in({name})"
    op = rng.choice(["F", "G", "or", "and", "U", "FG"], p=[0.25, 0.1, 0.2, 0.1, 0.15, 0.2])
    if op in ("or", "and"):
        parts = [_formula(rng, regions, depth - 1, budget) for _ in range(int(rng.integers(2, 4)))]
        return "(" + (" | " if op == "or" else " & ").join(parts) + ")"
    a = int(rng.integers(0, max(1, budget // 2) + 1))
    b = int(rng.integers(a, budget + 1))
    if op == "FG":
        d = int(rng.integers(1, 3))
        if b + d > budget:
            return _formula(rng, regions, 0, budget)
        inner = _formula(rng, regions, depth - 1, budget - b - d)
        return f"F[{a},{b}] G[0,{d}] {inner}"
    inner_budget = budget - b
    if op == "U":
        return (f"({_formula(rng, regions, depth - 1, inner_budget)}) U[{a},{b}] "
                f"({_formula(rng, regions, depth - 1, inner_budget)})")
    return f"{op}[{a},{b}] ({_formula(rng, regions, depth - 1, inner_budget)})"


def _mission(seed: int) -> str:
    """A random small mission text: 1-2 agents, 2-3 box regions, maybe an obstacle."""
    rng = np.random.default_rng(1000 + seed)
    N = int(rng.integers(5, 8))
    agents = ["r"] if seed % 3 else ["r", "q"]
    model = "double_integrator" if seed % 2 else "single_integrator"
    lines = [f"mission flow{seed}", f"time step 1 horizon {N}", "workspace box(0, 6, 0, 6)"]
    names = []
    for i in range(int(rng.integers(2, 4))):
        x0, y0 = rng.uniform(0, 3.5, 2)
        w, h = rng.uniform(1.5, 2.5, 2)
        names.append(f"R{i}")
        lines.append(f"region R{i} = box({x0:.2f}, {x0 + w:.2f}, {y0:.2f}, {y0 + h:.2f})")
    obstacle = seed % 4 == 3
    if obstacle:
        x0, y0 = rng.uniform(2, 3.5, 2)
        lines.append(f"obstacle O = box({x0:.2f}, {x0 + 0.5:.2f}, {y0:.2f}, {y0 + 0.5:.2f})")
    inputs = "|ax| <= 2, |ay| <= 2" if seed % 2 else "|vx| <= 3, |vy| <= 3"
    for a in agents:
        sx, sy = rng.uniform(0.5, 5.5, 2)
        lines += [f"agent {a} : {model} {{", f"  start ({sx:.2f}, {sy:.2f})",
                  f"  input {inputs}", "}"]
    for i in range(int(rng.integers(1, 3))):
        text = _formula(rng, names, 3, N)
        if len(agents) > 1:        # each requirement names one agent's regions
            text = text.replace("in(", f"in({agents[i % len(agents)]}, ")
        lines.append(f"require q{i}: {text}")
    if obstacle:
        lines += [f"require safe_{a}: G !in({a}, O)" for a in agents]
    lines.append(("maximize robustness", "minimize effort", "minimize time")[seed // 3 % 3])
    return "\n".join(lines) + "\n"


def _plan(m, mode: str):
    mm = replace(m, options={**m.options, "disjunctions": mode})
    return mm, plan(mm, solver="scip", margin=MARGIN, threads=1, solver_seed=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_flow_reaches_the_default_optimum_and_the_monitor_agrees(seed):
    m = loads_mission(_mission(seed), f"<flow {seed}>")
    results = {}
    for mode in ("binary", "flow"):
        mm, p = _plan(m, mode)
        results[mode] = p
        assert p.status in ("optimal", "infeasible"), (mode, p.status)
        if p.status == "optimal":
            rho = stlplan.robustness(mm.formula, p.trace(), mm.regions)
            assert rho == pytest.approx(p.robustness, abs=1e-9)
            assert rho >= MARGIN - 1e-6, (mode, rho)
    base, flow = results["binary"], results["flow"]
    assert base.status == flow.status
    if base.status == "optimal":
        assert flow.report.objective == pytest.approx(base.report.objective, rel=1e-5,
                                                      abs=1e-6)


def _relaxation(m, mode: str) -> float:
    """The LP relaxation's optimum of the mission's model (scipy's HiGHS LP)."""
    mm = replace(m, options={**m.options, "disjunctions": mode})
    model = build(mm, MARGIN).model
    A = model.A.tocsr()
    eq = model.row_lo == model.row_hi
    ub_rows = np.isfinite(model.row_hi) & ~eq
    lb_rows = np.isfinite(model.row_lo) & ~eq
    res = linprog(model.c, A_ub=sp.vstack([A[ub_rows], -A[lb_rows]]),
                  b_ub=np.concatenate([model.row_hi[ub_rows], -model.row_lo[lb_rows]]),
                  A_eq=A[eq], b_eq=model.row_lo[eq],
                  bounds=np.column_stack([model.lb, model.ub]), method="highs")
    assert res.status == 0, res.message
    return float(res.fun)


def test_flow_relaxation_is_tighter_on_a_nested_stay():
    """``G[0,3] F[0,4] G[0,2] in(A)`` with robustness maximised: the default relaxation
    lets each of the windows covering a sample hold a fraction of A's activation; the
    flow rows ask A for their sum. Both bound -rho from below; flow's bound is higher."""
    text = """mission nested
time step 1 horizon 12
workspace box(0, 10, 0, 10)
region A = box(6, 9, 6, 9)
agent r : single_integrator {
  start (1, 1)
  input |vx| <= 1, |vy| <= 1
}
require stay: G[0,3] F[0,4] G[0,2] in(A)
maximize robustness
"""
    m = loads_mission(text)
    base, flow = _relaxation(m, "binary"), _relaxation(m, "flow")
    assert flow >= base - 1e-9
    assert flow > base + 1e-3
    _, p = _plan(m, "flow")
    _, q = _plan(m, "binary")
    assert p.report.objective == pytest.approx(q.report.objective, abs=1e-6)


def test_the_mission_option_reaches_the_planner_and_a_bad_value_is_refused():
    m = loads_mission(_mission(2) + "option disjunctions = flow\n")
    p = plan(m, solver="scip", margin=MARGIN, threads=1)
    assert p.settings["disjunctions"] == "flow"
    with pytest.raises(StlplanError, match="binary, log, log_obstacles, flow"):
        loads_mission(_mission(2) + "option disjunctions = flows\n")


def test_flow_without_shared_leaves_is_the_default_model_bit_for_bit():
    """Where no two branches of a disjunction share a leaf (every disjunct an atom, a
    top-level ``F G`` witness set), the flow rows are the default's, in its order."""
    text = """mission same
time step 1 horizon 8
workspace box(0, 10, 0, 10)
region A = box(6, 9, 6, 9)
region B = box(1, 3, 6, 9)
obstacle O = box(4, 5, 1, 5)
agent r : double_integrator {
  start (1, 1)
  input |ax| <= 1, |ay| <= 1
}
require one: F[0,8] (in(A) | in(B)) & G[2,4] (in(A) | in(B) | r.x <= 2)
require stay: F G[0,1] in(B)
require safe: G !in(O)
minimize effort
"""
    m = loads_mission(text)
    models = [build(replace(m, options={**m.options, "disjunctions": mode}), MARGIN).model
              for mode in ("binary", "flow")]
    a, b = (md.A.tocsr() for md in models)
    assert (a != b).nnz == 0
    for field in ("c", "lb", "ub", "integer", "row_lo", "row_hi"):
        np.testing.assert_array_equal(getattr(models[0], field), getattr(models[1], field))
