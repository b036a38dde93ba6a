"""Robustness asked at its bound first (stlplan/milp/attain.py).

- random robustness-maximising missions (goals, obstacles, a double integrator),
  planned with ``option bound_first`` on and off by SCIP, and with it on by HiGHS: the
  same status and optimum, every plan's monitor robustness equal to the MILP's, and a
  naive evaluator of the formula in the test agreeing; the seeds reach both branches
  (a plan at the bound; no plan there, then the model as posed);
- the missions it must not touch: an objective other than robustness alone;
- the attempt's own branches (Ctrl-C, no time left, the node limit), with a stand-in
  for the solver that records what it was asked;
- bad values of the option are refused with the file and line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.errors import StlplanError
from stlplan.milp import attain
from stlplan.milp.planner import MilpOptions, bound_pin, build
from stlplan.milp.solvers import SolveResult
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.status import Status

SPECS = Path(__file__).resolve().parents[2] / "specs"


def _mission(seed: int, bound_first: str) -> tuple[str, dict]:
    """A double integrator reaches one of two goals and avoids up to two obstacles."""
    rng = np.random.default_rng(500 + seed)
    boxes = {}
    for name in ("G1", "G2", "O1", "O2"):
        c, h = rng.uniform(2.0, 8.0, 2), rng.uniform(0.3, 1.2, 2)
        boxes[name] = tuple(round(float(v), 3) for v in (c[0] - h[0], c[0] + h[0],
                                                           c[1] - h[1], c[1] + h[1]))
    steps = int(rng.integers(6, 12))
    start = np.round(rng.uniform(0.5, 2.0, 2), 3)
    goals = "in(G1) | in(G2)" if seed % 2 else "in(G1)"
    lines = [f"mission attain{seed}", f"time step 1 horizon {steps}",
             "workspace box(0, 10, 0, 10)"]
    lines += [f"{'obstacle' if n[0] == 'O' else 'region'} {n} = box("
              + ", ".join(f"{v:.3f}" for v in b) + ")" for n, b in boxes.items()]
    lines += ["agent r : double_integrator {", f"  start ({start[0]}, {start[1]})",
              "  input |ax| <= 0.5, |ay| <= 0.5", "  state |vx| <= 1, |vy| <= 1", "}",
              f"require reach: F[0,{steps}] ({goals})",
              "require avoid: G (!in(O1) & !in(O2))",
              "maximize robustness", "option intersample = off", "option avoidance = eager",
              f"option bound_first = {bound_first}"]
    return "\n".join(lines) + "\n", boxes


def _naive(p, boxes: dict, two_goals: bool) -> float:
    """F (in(G1) [| in(G2)]) & G (!in(O1) & !in(O2)) on the plan's samples."""
    tr = p.trace()
    x, y = tr.column("r.x"), tr.column("r.y")

    def inside(name):
        """Signed distance to the box's boundary: positive inside, Euclidean outside."""
        x0, x1, y0, y1 = boxes[name]
        depth = np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y])
        dx, dy = np.maximum.reduce([x0 - x, 0 * x, x - x1]), np.maximum.reduce(
            [y0 - y, 0 * y, y - y1])
        return np.where(depth >= 0, depth, -np.hypot(dx, dy))
    goal = np.maximum(inside("G1"), inside("G2")) if two_goals else inside("G1")
    return min(float(goal.max()), float(np.min(-inside("O1"))), float(np.min(-inside("O2"))))


@pytest.mark.parametrize("seed", range(20))
def test_asking_for_the_bound_first_keeps_the_optimum(seed):
    text_on, boxes = _mission(seed, "on")
    text_off, _ = _mission(seed, "off")
    on, off = loads_mission(text_on), loads_mission(text_off)
    p_on = plan(on, margin=0.0, threads=1, solver_seed=0)
    p_off = plan(off, margin=0.0, threads=1, solver_seed=0)
    p_highs = plan(on, solver="highs", margin=0.0, threads=1)
    assert p_on.status == p_off.status == p_highs.status
    assert p_on.settings["bound_first"] == "on" and p_off.settings["bound_first"] == "off"
    assert "pin_attained" not in p_off.stats
    if p_off.status == "infeasible":
        return
    assert p_off.status == "optimal"
    for p in (p_on, p_highs):
        assert p.milp_robustness == pytest.approx(p_off.milp_robustness, abs=1e-6)
        assert p.stats["pin_attained"] in (0, 1)
    bound = build(on, 0.0, False).rho_bound
    attained = p_on.stats["pin_attained"] == 1
    assert attained == (p_off.milp_robustness >= bound - 2e-7 * max(1.0, bound))
    for p in (p_on, p_off, p_highs):
        assert p.robustness == pytest.approx(p.milp_robustness, abs=1e-6)
        assert _naive(p, boxes, seed % 2 == 1) == pytest.approx(p.robustness, abs=1e-9)


def test_the_seeds_reach_both_branches():
    """Of the missions above, some have a plan at the bound and some do not."""
    seen = set()
    for seed in range(20):
        m = loads_mission(_mission(seed, "on")[0])
        p = plan(m, margin=0.0, threads=1, solver_seed=0)
        if p.status == "optimal":
            seen.add(p.stats["pin_attained"])
    assert seen == {0.0, 1.0}


def test_no_pin_unless_robustness_is_the_whole_objective():
    task1 = load_mission(SPECS / "task1.stl")                 # minimize effort
    assert bound_pin(task1, build(task1, 1e-3, False), MilpOptions()) is None
    text, _ = _mission(1, "on")
    mixed = loads_mission(text.replace("maximize robustness",
                                       "maximize robustness - 0.1 * effort"))
    assert bound_pin(mixed, build(mixed, 0.0, False), MilpOptions()) is None
    m = loads_mission(text)
    built = build(m, 0.0, False)
    assert bound_pin(m, built, MilpOptions()) == built.rho_bound < np.inf
    assert bound_pin(m, built, MilpOptions(bound_first=False)) is None
    # a margin within the pin's tolerance of the bound: the pinned model would be the same
    near = build(m, built.rho_bound - 1e-9, False)
    assert near.rho_bound == built.rho_bound and bound_pin(m, near, MilpOptions()) is None


def test_a_mixed_objective_plan_has_no_attempt():
    text, _ = _mission(1, "on")
    p = plan(loads_mission(text.replace("maximize robustness",
                                        "maximize robustness - 0.1 * effort")),
             margin=0.0, threads=1)
    assert p.status == "optimal" and "pin_attained" not in p.stats


# ---- the attempt's branches, with a stand-in solver that records what it was asked
# (the real solvers are exercised above; this checks the orchestration alone)

def _result(status, x=None, seconds=1.0, nodes=3.0):
    return SolveResult(status, x, None if x is None else -0.5, None if x is None else -0.5,
                       0.0, seconds, "stand-in", {"nodes": nodes, "lp_iterations": 10.0})


def _model():
    m = build(loads_mission(_mission(1, "on")[0]), 0.0, False)
    return m.model, m.rho, m.rho_bound


def test_a_plan_at_the_bound_is_returned_without_a_second_solve():
    model, rho, bound = _model()
    asked = []

    def run(mdl, limit, nodes, offset):
        asked.append((float(mdl.lb[rho]), limit, nodes, offset))
        return _result(Status.OPTIMAL, np.zeros(model.num_vars))
    r = attain.solve_at_bound(model, rho, bound, run, 10.0)
    assert len(asked) == 1 and asked[0][1:] == (5.0, attain.PIN_NODES, 0.0)
    assert asked[0][0] == pytest.approx(bound, abs=1e-6) and asked[0][0] < bound
    assert r.status is Status.OPTIMAL and r.stats["pin_attained"] == 1


def test_no_plan_at_the_bound_solves_the_model_as_posed_in_the_time_left():
    model, rho, bound = _model()
    asked = []

    def run(mdl, limit, nodes, offset):
        asked.append((float(mdl.lb[rho]), limit, nodes, offset))
        return (_result(Status.TIME_LIMIT, seconds=2.0) if len(asked) == 1
                else _result(Status.OPTIMAL, np.zeros(model.num_vars), seconds=3.0))
    r = attain.solve_at_bound(model, rho, bound, run, 10.0)
    assert asked[1] == (float(model.lb[rho]), 8.0, None, 2.0)
    assert r.seconds == 5.0 and r.stats["nodes"] == 6.0 and r.stats["pin_seconds"] == 2.0
    assert r.stats["pin_attained"] == 0 and r.status is Status.OPTIMAL


def test_a_failed_attempt_with_a_solution_is_not_trusted():
    """A pinned solve that ends ERROR (a fractional binary, say) keeps its x: that x
    is not returned; the model is solved as posed."""
    model, rho, bound = _model()
    results = iter([_result(Status.ERROR, np.zeros(model.num_vars)),
                    _result(Status.OPTIMAL, np.ones(model.num_vars))])
    r = attain.solve_at_bound(model, rho, bound, lambda *a: next(results), None)
    assert r.status is Status.OPTIMAL and r.x[0] == 1 and r.stats["pin_attained"] == 0
    assert "the solver failed" in r.notes[-1]


@pytest.mark.parametrize("first", [Status.INFEASIBLE, Status.TIME_LIMIT])
def test_no_time_left_is_a_time_limit_never_a_proof(first):
    """Pinned infeasible says nothing of the model: with no time left there is no
    verdict (and a solver would take a 0 s limit as none)."""
    model, rho, bound = _model()
    r = attain.solve_at_bound(model, rho, bound,
                              lambda *a: _result(first, seconds=10.0), 10.0)
    assert r.status is Status.TIME_LIMIT and r.x is None and r.bound is None


def test_ctrl_c_in_the_attempt_stops_everything():
    model, rho, bound = _model()
    calls = []

    def run(*a):
        calls.append(a)
        return _result(Status.INTERRUPTED)
    r = attain.solve_at_bound(model, rho, bound, run, None)
    assert len(calls) == 1 and calls[0][1] is None and r.status is Status.INTERRUPTED


@pytest.mark.parametrize("value", ["maybe", "1", "yes"])
def test_a_bad_bound_first_value_is_refused_where_it_is_written(value):
    text = _mission(0, "on")[0].replace("option bound_first = on",
                                        f"option bound_first = {value}")
    with pytest.raises(StlplanError) as err:
        loads_mission(text, file="m.stl")
    assert "bound_first" in str(err.value) and "m.stl:" in str(err.value)
