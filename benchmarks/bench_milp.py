"""MILP planning: stlplan's encoder against stlpy's, both solved by the same SCIP.

Usage::

    python benchmarks/bench_milp.py [--horizons stlpy,30] [--scenarios all]
                                    [--time-limit 120] [--solver scip|highs]
                                    [--write-specs DIR] [--seeds 3] [--stlplan-only]
    python benchmarks/bench_milp.py --horizons 50        # the long run
    python benchmarks/bench_milp.py --stlplan-only --horizons stlpy   # stlplan alone

``--horizons stlpy`` is each scenario's horizon in stlpy's example script. Each side
is solved once per solver seed 0 .. ``--seeds``-1 and its solve of median time is
reported (the issue's targets are medians of three seeds).

The six double-integrator scenarios of ``stlpy.benchmarks`` (ReachAvoid, EitherOr,
NarrowPassage, RandomMultitarget, DoorPuzzle, SteppingStones) are posed to both tools
as exactly the same problem, to stlplan in two forms (``FORMS``):

- the natural form (the primary one, whose figures the READMEs quote): as a user
  writes it, each rectangle a ``region`` or an ``obstacle``, ``in(A)`` and ``!in(O)``
  in the windows of stlpy's ``GetSpecification`` (``natural_parts``), every option at
  its default (``avoidance = auto``) except ``intersample = off``: stlpy keeps
  obstacles out at the samples only, and stlplan's default also keeps the segments
  between samples out, a different (smaller) optimum;
- the raw form, stlpy's formula tree predicate by predicate (below).

- stlpy builds its mixed-integer model with ``GurobiMICPSolver(spec, sys, x0, T,
  robustness_cost=True)`` plus the state and input bounds of its examples. The model is
  never optimised by Gurobi: it is written to MPS (which the size-limited pip gurobipy
  allows above its size limit) and that file is solved by SCIP (or HiGHS).
- stlplan gets a mission file generated from the same scenario object: the stlpy
  formula tree is translated operator by operator (``and``/``or`` over time steps
  become ``G``/``F``/``U`` over the same steps, each linear predicate ``a.y >= b``
  the same inequality over ``x`` and ``y``), the dynamics are stlpy's own discrete
  matrices as ``lti(A = ..., B = ..., discrete = 1)`` with dt = 1, and the objective is
  ``maximize robustness`` with robustness >= 0 (``margin=0.0``), as stlpy's.

stlpy's horizon T means samples 0..T, stlplan's ``horizon T`` with ``time step 1`` the
same. Both solvers run with the same time limit, one thread (SCIP's
``parallel/maxnthreads`` is set to 1 on both sides: its default is 8 in SCIP 10) and
otherwise the settings of stlplan's SCIP adapter (``scip_settings``: separation off,
probing stopped after 100 useless probes) on
both sides. Timings: stlpy's build is its model construction (solver object, bounds,
objective, ``model.update()``); stlplan's is ``plan.report.build_seconds`` (formula and
dynamics to sparse rows). Solve time is the solver's optimisation call alone on both
sides (reading the MPS file is not counted).

Checks, for every row: when both sides prove optimality their optimal robustness must
agree to ``TOLERANCE``; and both monitors (stlpy's ``spec.robustness`` and stlplan's)
must give the same robustness on both plans, which shows the two formulas are the same.
The exit code is 1 on any disagreement, 2 for bad options or a missing package.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

# Measure the checkout this file lives in, whatever stlplan is installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan import Trace, robustness  # noqa: E402
from stlplan.backends import plan as stlplan_plan  # noqa: E402
from stlplan.mission.loader import loads_mission  # noqa: E402
from stlplan.mission.model import Mission  # noqa: E402

# Imported up front, as a long-running planner has them: their import time (networkx
# ~0.2 s, for the clique rows) is not the first scenario's model building.
import networkx  # noqa: E402,F401

TOLERANCE = 1e-5          #: largest accepted difference between two robustness values
AGENT = "r"               #: the agent's name in the generated missions
STATUS_OPTIMAL = "optimal"
FINISHED = (STATUS_OPTIMAL, "infeasible")    #: the statuses that are proofs
TARGET_FAST_TOTAL = 2.0   #: s: stlplan's SCIP total over the six scenarios at stlpy's horizons
TARGET_T50_TOTAL = 15.0   #: s: the same at T = 50 ...
TARGET_T50_EACH = 5.0     #: s: ... none of them over this
TARGET_SPEEDUP = 5.0      #: stlplan at most a fifth of stlpy's time ...
TARGET_SLOW_STLPY = 1.0   #: ... wherever stlpy's solve takes longer than this (s)
TARGET_BUILD = 0.05       #: s: stlplan's model building per scenario
FORMS = ("natural", "raw")   #: how the scenarios are posed to stlplan (``mission_text``)
#: the natural form's one option: stlpy keeps obstacles out at the samples only, so the
#: same problem needs stlplan's inter-sample (segment) safety off; everything else is
#: at its default (avoidance = auto, disjunctions, margin 0 as stlpy's rho >= 0)
NATURAL_OPTIONS = ("intersample = off",)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence stdout, Python's and the C libraries' (Gurobi's licence banner, stlpy's
    warning that pydrake is missing), so that only the tables reach the terminal."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


try:
    with quiet():
        import gurobipy
        from stlpy import benchmarks as stlpy_benchmarks
        from stlpy.solvers import GurobiMICPSolver
        from stlpy.STL import LinearPredicate, STLTree
        gurobipy.Model().dispose()      # creates the default environment: prints the banner
except ImportError as exc:
    print(f"bench_milp needs stlpy and gurobipy (pip install stlpy gurobipy): {exc}",
          file=sys.stderr)
    sys.exit(2)


# -- the scenarios, with the parameters, horizons, initial states and bounds of stlpy's
# example scripts (examples/*.py in its repository): |u| <= 0.5, |v| <= 1, the position in
# [0, 10] x [0, 10] ([0, 15] x [0, 10] for the door puzzle).

@dataclass(frozen=True)
class Scenario:
    """One stlpy benchmark scenario with the setting its example script solves it in."""

    name: str
    horizon: int                            #: T of stlpy's example
    make: Callable[[int], Any]              #: T -> stlpy BenchmarkScenario
    description: str                        #: the constructor call, for the mission header
    x0: tuple[float, float, float, float]   #: px, py, vx, vy
    x_max: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    x_min: tuple[float, float, float, float] = (0.0, 0.0, -1.0, -1.0)
    u_max: float = 0.5                      #: |u| <= u_max on both inputs


SCENARIOS: tuple[Scenario, ...] = (
    Scenario("reach_avoid", 15,
             lambda T: stlpy_benchmarks.ReachAvoid((7, 8, 8, 9), (3, 5, 4, 6), T),
             "ReachAvoid(goal=(7, 8, 8, 9), obstacle=(3, 5, 4, 6), T)", (1.0, 2.0, 0.0, 0.0)),
    Scenario("either_or", 20,
             lambda T: stlpy_benchmarks.EitherOr((7, 8, 8, 9), (1, 2, 6, 7), (7, 8, 4.5, 5.5),
                                                 (3, 5, 4, 6), T, 5),
             "EitherOr(goal=(7, 8, 8, 9), targets (1, 2, 6, 7) and (7, 8, 4.5, 5.5), "
             "obstacle=(3, 5, 4, 6), T, dwell=5)", (2.0, 2.0, 0.0, 0.0)),
    Scenario("narrow_passage", 25, lambda T: stlpy_benchmarks.NarrowPassage(T),
             "NarrowPassage(T)", (3.0, 3.6, 0.0, 0.0)),
    Scenario("multitarget", 15,
             lambda T: stlpy_benchmarks.RandomMultitarget(1, 5, 2, T, seed=0),
             "RandomMultitarget(obstacles=1, groups=5, targets_per_group=2, T, seed=0)",
             (5.0, 2.0, 0.0, 0.0)),
    Scenario("door_puzzle", 30, lambda T: stlpy_benchmarks.DoorPuzzle(T, 2),
             "DoorPuzzle(T, N=2)", (6.0, 1.0, 0.0, 0.0), x_max=(15.0, 10.0, 1.0, 1.0)),
    Scenario("stepping_stones", 15,
             lambda T: stlpy_benchmarks.SteppingStones(15, T, seed=1),
             "SteppingStones(stones=15, T, seed=1)", (2.0, 1.3, 0.0, 0.0)),
)


# -- stlpy formula tree -> stlplan formula text

def _num(v: float) -> str:
    """A number as the mission grammar reads it back to the same float."""
    v = float(v)
    return repr(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def _predicate(p: LinearPredicate) -> str:
    """``a.y - b >= 0`` over stlpy's output y = (px, py, vx, vy, ux, uy), as the same
    inequality over x and y (robustness a.y - b on both sides)."""
    a, b = p.a.ravel(), float(p.b[0])
    if np.any(a[2:] != 0):
        raise ValueError(f"predicate {p} constrains more than the position")
    terms = [(float(c), v) for c, v in zip(a[:2], ("x", "y"), strict=True) if c != 0]
    if len(terms) == 1 and abs(terms[0][0]) == 1:
        c, v = terms[0]
        return f"{v} >= {_num(b)}" if c > 0 else f"{v} <= {_num(-b)}"
    text = ""
    for i, (c, v) in enumerate(terms):
        sign = "-" if c < 0 else ("+" if i else "")
        text += f"{' ' if i else ''}{sign}{' ' if i else ''}{_num(abs(c))}*{v}"
    return f"{text} >= {_num(b)}"


def _paren(node: Any, text: str) -> str:
    return text if isinstance(node, LinearPredicate) else f"({text})"


def _until(f: STLTree) -> tuple[Any, Any, int, int] | None:
    """(p, q, t1, t2) if ``f`` is stlpy's expansion of ``p.until(q, t1, t2)``: the
    disjunction over t' = t1..t2 of (p at t1..t'-1 and q at t')."""
    if f.combination_type != "or" or any(t != 0 for t in f.timesteps):
        return None
    kids = f.subformula_list
    if not all(isinstance(k, STLTree) and k.combination_type == "and" for k in kids):
        return None
    q, t1 = kids[0].subformula_list[-1], kids[0].timesteps[0]
    p = kids[1].subformula_list[0] if len(kids) > 1 else None
    for k, kid in enumerate(kids):
        if (kid.subformula_list[-1] is not q or kid.timesteps != list(range(t1, t1 + k + 1))
                or any(s is not p for s in kid.subformula_list[:-1])):
            return None
    return (p, q, t1, t1 + len(kids) - 1) if p is not None else None


def _flatten(f: STLTree) -> list[Any]:
    """The operands of a boolean node (all time steps 0), nested nodes of the same kind
    merged: ``(a | b) | c`` -> [a, b, c]."""
    out = []
    for kid in f.subformula_list:
        if (isinstance(kid, STLTree) and kid.combination_type == f.combination_type
                and all(t == 0 for t in kid.timesteps)):
            out.extend(_flatten(kid))
        else:
            out.append(kid)
    return out


def to_stlplan(f: Any) -> str:
    """stlplan formula text with the same robustness as stlpy formula ``f`` at every
    time step (dt = 1)."""
    if isinstance(f, LinearPredicate):
        return _predicate(f)
    if not isinstance(f, STLTree):
        raise ValueError(f"stlplan's MILP cannot express {type(f).__name__}")
    until = _until(f)
    if until is not None:
        p, q, t1, t2 = until
        text = f"{_paren(p, to_stlplan(p))} U[0,{t2 - t1}] {_paren(q, to_stlplan(q))}"
        return text if t1 == 0 else f"F[{t1},{t1}] ({text})"
    op = "&" if f.combination_type == "and" else "|"
    kids, steps = f.subformula_list, f.timesteps
    if all(t == 0 for t in steps):
        parts = [_paren(k, to_stlplan(k)) for k in _flatten(f)]
        return parts[0] if len(parts) == 1 else f" {op} ".join(parts)
    if all(k is kids[0] for k in kids) and steps == list(range(steps[0], steps[-1] + 1)):
        temporal = "G" if op == "&" else "F"
        return f"{temporal}[{steps[0]},{steps[-1]}] {_paren(kids[0], to_stlplan(kids[0]))}"
    # Any other tree: each operand shifted to its own step (G[t,t] p is p at t+t).
    parts = [_paren(k, to_stlplan(k)) if t == 0 else f"G[{t},{t}] {_paren(k, to_stlplan(k))}"
             for k, t in zip(kids, steps, strict=True)]
    return f" {op} ".join(parts)


def _conjuncts(f: Any) -> list[Any]:
    """The top-level conjuncts of ``f`` (each becomes one ``require`` line)."""
    if isinstance(f, STLTree) and f.combination_type == "and" and all(
            t == 0 for t in f.timesteps):
        return _flatten(f)
    return [f]


def _matrix(M: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(_num(v) for v in row) + "]" for row in M) + "]"


def _mission(sc: Scenario, T: int, system: Any, decls: Sequence[str],
             req: Sequence[str], options: Sequence[str], form: str) -> str:
    """The mission file: stlpy's dynamics, bounds, start and objective, with the
    declarations ``decls`` and one ``require`` per formula of ``req``."""
    (x0, y0, vx0, vy0), lo, hi, um = sc.x0, sc.x_min, sc.x_max, _num(sc.u_max)
    requires = "\n".join(f"require c{i}: {r}" for i, r in enumerate(req, start=1))
    declared = "".join(f"{d}\n" for d in decls)
    return f"""\
# Generated by benchmarks/bench_milp.py from stlpy's {sc.description}, T = {T}
# ({form} form): the same formula, dynamics, bounds, start and objective as stlpy's
# MILP. Do not edit.
mission {sc.name}_T{T}
dialect STL
time step 1 horizon {T}

workspace box({_num(lo[0])}, {_num(hi[0])}, {_num(lo[1])}, {_num(hi[1])})
{declared}
agent {AGENT} : lti(A = {_matrix(system.A)}, B = {_matrix(system.B)}, discrete = 1) {{
  start x = {_num(x0)}, y = {_num(y0)}, s2 = {_num(vx0)}, s3 = {_num(vy0)}
  input -{um} <= u0 <= {um}, -{um} <= u1 <= {um}
  state {_num(lo[2])} <= s2 <= {_num(hi[2])}, {_num(lo[3])} <= s3 <= {_num(hi[3])}
}}

{requires}
maximize robustness
""" + "".join(f"option {o}\n" for o in options)


# -- the natural form: regions, obstacles, in(A), !in(O), default options

def _box(b: Sequence[float]) -> str:
    """stlpy's rectangle (xmin, xmax, ymin, ymax) as the mission's ``box()`` (same order)."""
    return "box(" + ", ".join(_num(v) for v in b) + ")"


def _any(names: Sequence[str]) -> str:
    return " | ".join(f"in({n})" for n in names)


def natural_parts(name: str, sc: Any, T: int) -> tuple[list[str], list[str]]:
    """(declarations, requirements) of stlpy scenario object ``sc`` as a user writes it:
    each rectangle a ``region`` (targets, doors) or an ``obstacle`` (what must be
    avoided throughout), ``in(A)`` and ``!in(O)``, the time windows of stlpy's
    ``GetSpecification``. The robustness is stlpy's wherever the MILP is concerned (a
    box's in/out margin is the min/max of its four half-plane margins, stlpy's
    predicates); the monitor's signed distance outside an obstacle can only be larger."""
    regions: list[str] = []
    obstacles: list[str] = []
    req: list[str] = []

    def region(label: str, b) -> str:
        regions.append(f"region {label} = {_box(b)}")
        return label

    def obstacle(label: str, b) -> str:
        obstacles.append(f"obstacle {label} = {_box(b)}")
        req.append(f"G[0,{T}] !in({label})")
        return label
    if name == "reach_avoid":
        obstacle("O", sc.obstacle_bounds)
        req.append(f"F[0,{T}] in({region('Goal', sc.goal_bounds)})")
    elif name == "either_or":
        d = sc.T_dwell
        t1, t2 = region("T1", sc.target_one), region("T2", sc.target_two)
        req.append(f"F[0,{T - d}] (G[0,{d}] in({t1}) | G[0,{d}] in({t2}))")
        obstacle("O", sc.obstacle)
        req.append(f"F[0,{T}] in({region('Goal', sc.goal)})")
    elif name == "narrow_passage":
        goals = [region(f"G{i}", g) for i, g in enumerate(sc.goals, 1)]
        req.append(f"F[0,{T}] ({_any(goals)})")
        for i, o in enumerate(sc.obstacles, 1):
            obstacle(f"O{i}", o)
    elif name == "multitarget":
        for i, o in enumerate(sc.obstacles, 1):
            obstacle(f"O{i}", o)
        for i, group in enumerate(sc.targets, 1):
            names = [region(f"T{i}_{j}", t) for j, t in enumerate(group, 1)]
            req.append(f"F[0,{T}] ({_any(names)})")
    elif name == "door_puzzle":
        for i in range(1, 6):
            obstacle(f"Wall{i}", getattr(sc, f"obs{i}_bounds"))
        for i in range(1, sc.N + 1):
            door = region(f"Door{i}", getattr(sc, f"door{i}_bounds"))
            key = region(f"Key{i}", getattr(sc, f"key{i}_bounds"))
            req.append(f"!in({door}) U[0,{T}] in({key})")
        req.append(f"F[0,{T}] in({region('Goal', sc.goal_bounds)})")
    elif name == "stepping_stones":
        stones = [region(f"S{i}", b) for i, b in enumerate(sc.stones, 1)]
        req.append(f"G[0,{T}] ({_any(stones)})")
        req.append(f"F[0,{T}] in(S{len(stones)})")       # stlpy's target: the last stone
    else:
        raise ValueError(f"no natural form for scenario {name}")
    return regions + obstacles, req


def mission_text(sc: Scenario, T: int, spec: Any, system: Any,
                 options: Sequence[str] = (), form: str = "natural",
                 scenario: Any = None) -> str:
    """The stlplan mission that poses scenario ``sc`` at horizon ``T`` as stlpy does:
    ``form`` "natural" (regions and obstacles, what a user writes; needs the stlpy
    ``scenario`` object) or "raw" (stlpy's formula tree, predicate by predicate), with
    ``options`` ("name = value", e.g. "avoidance = lazy") added."""
    if form == "raw":
        decls, req = [], [to_stlplan(c) for c in _conjuncts(spec)]
    else:
        decls, req = natural_parts(sc.name, scenario, T)
        given = {o.split("=")[0].strip() for o in options}
        options = [o for o in NATURAL_OPTIONS if o.split("=")[0].strip() not in given] + [
            *options]
    return _mission(sc, T, system, decls, req, options, form)


# -- the two sides

@dataclass(frozen=True)
class Side:
    """What one tool did on one scenario and horizon."""

    binaries: int
    rows: int
    build_s: float
    solve_s: float
    status: str
    robustness: float | None          #: the solver's optimal (or best) robustness
    positions: np.ndarray | None      #: (T+1, 2) planned x, y


@dataclass(frozen=True)
class MpsSolve:
    status: str
    seconds: float
    values: dict[str, float]          #: variable name -> value (empty without a solution)


def solve_mps_scip(path: str, time_limit: float, seed: int = 0) -> MpsSolve:
    """Solve an MPS file with SCIP as stlplan's adapter does: one thread, time limit,
    the adapter's settings (``stlplan.milp.solvers.scip_settings``: separation off,
    probing stopped after 100 useless probes), every other parameter at its default; so
    both sides get the same settings."""
    from pyscipopt import Model
    from stlplan.milp.solvers import scip_settings
    m = Model()
    m.hideOutput()
    m.readProblem(path)
    scip_settings(m)
    m.setParam("limits/time", float(time_limit))
    m.setParam("parallel/maxnthreads", 1)
    m.setParam("randomization/randomseedshift", int(seed))
    t0 = time.perf_counter()
    m.optimize()
    seconds = time.perf_counter() - t0
    st, has_x = m.getStatus(), m.getNSols() > 0
    status = {"optimal": STATUS_OPTIMAL, "infeasible": "infeasible"}.get(
        st, ("feasible-at-time-limit" if has_x else "time-limit-without-solution")
        if st == "timelimit" else "error")
    values = {}
    if has_x:
        sol = m.getBestSol()
        values = {v.name: m.getSolVal(sol, v) for v in m.getVars()
                  if v.name.startswith(("x[", "rho["))}
    return MpsSolve(status, seconds, values)


def solve_mps_highs(path: str, time_limit: float, seed: int = 0) -> MpsSolve:
    """Solve an MPS file with HiGHS as stlplan's adapter does (one thread, time limit)."""
    import highspy
    from stlplan.milp.solvers import new_highs
    h = new_highs()
    h.readModel(path)
    h.setOptionValue("time_limit", float(time_limit))
    h.setOptionValue("threads", 1)
    h.setOptionValue("random_seed", int(seed))
    t0 = time.perf_counter()
    h.run()
    seconds = time.perf_counter() - t0
    ms, info = h.getModelStatus(), h.getInfo()
    has_x = info.primal_solution_status == 2
    S = highspy.HighsModelStatus
    status = (STATUS_OPTIMAL if ms == S.kOptimal else "infeasible" if ms == S.kInfeasible
              else ("feasible-at-time-limit" if has_x else "time-limit-without-solution")
              if ms == S.kTimeLimit else "error")
    values = {}
    if has_x:
        names = h.getLp().col_names_
        values = {n: v for n, v in zip(names, h.getSolution().col_value, strict=True)
                  if n.startswith(("x[", "rho["))}
    return MpsSolve(status, seconds, values)


MPS_SOLVERS: dict[str, Callable[[str, float, int], MpsSolve]] = {
    "scip": solve_mps_scip, "highs": solve_mps_highs}


def _median_run(runs: Sequence[Any], seconds: Callable[[Any], float]) -> Any:
    """The run of median time (the upper median of an even count)."""
    return sorted(runs, key=seconds)[len(runs) // 2]


def run_stlpy(sc: Scenario, spec: Any, system: Any, T: int, solver: str,
              time_limit: float, seeds: int = 1) -> Side:
    """Build stlpy's MILP (not solved by Gurobi), write it to MPS and solve that, once per
    solver seed 0 .. seeds-1; the solve of median time is reported."""
    t0 = time.perf_counter()
    micp = GurobiMICPSolver(spec, system, np.array(sc.x0), T, robustness_cost=True,
                            verbose=False)
    micp.AddControlBounds(np.full(2, -sc.u_max), np.full(2, sc.u_max))
    micp.AddStateBounds(np.array(sc.x_min), np.array(sc.x_max))
    micp.model.setObjective(micp.cost, gurobipy.GRB.MINIMIZE)    # as its Solve() does
    micp.model.update()
    build_s = time.perf_counter() - t0
    binaries, rows = micp.model.NumBinVars, micp.model.NumConstrs
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "stlpy.mps")
        micp.model.write(path)
        micp.model.dispose()
        result = _median_run([MPS_SOLVERS[solver](path, time_limit, seed)
                              for seed in range(seeds)], lambda r: r.seconds)
    rho, positions = None, None
    if result.values:
        rho = result.values["rho[0]"]
        positions = np.array([[result.values[f"x[{i},{t}]"] for i in (0, 1)]
                              for t in range(T + 1)])
    return Side(binaries, rows, build_s, result.seconds, result.status, rho, positions)


def run_stlplan(mission: Mission, solver: str, time_limit: float, seeds: int = 1) -> Side:
    """Plan with stlplan's MILP backend: robustness >= 0, maximised, one thread; once per
    solver seed 0 .. seeds-1, the plan of median solve time reported."""
    p = _median_run([stlplan_plan(mission, solver=solver, margin=0.0, time_limit=time_limit,
                                  threads=1, solver_seed=seed) for seed in range(seeds)],
                    lambda p: p.report.solve_seconds)
    r = p.report
    positions = None
    if p.trajectories:
        tr = p.trajectories[0]
        positions = tr.states[:, [tr.state_names.index("x"), tr.state_names.index("y")]]
    return Side(r.binaries, r.rows, r.build_seconds, r.solve_seconds, p.status,
                p.milp_robustness, positions)


# -- one row: both sides, the checks

def stlpy_monitor(spec: Any, positions: np.ndarray) -> float:
    """stlpy's own robustness of a planned x, y (its predicates read nothing else)."""
    y = np.zeros((6, len(positions)))
    y[:2] = positions.T
    return float(np.ravel(spec.robustness(y, 0))[0])


def stlplan_monitor(mission: Mission, positions: np.ndarray) -> float:
    trace = Trace.from_arrays(dt=1.0, **{f"{AGENT}.x": positions[:, 0],
                                         f"{AGENT}.y": positions[:, 1]})
    return robustness(mission.formula, trace, mission.regions)


@dataclass(frozen=True)
class Row:
    scenario: str
    T: int
    default_horizon: bool
    ours: Side                   #: stlplan, the natural form (regions, obstacles)
    raw: Side                    #: stlplan, stlpy's predicates one by one
    theirs: Side
    #: largest |stlpy monitor - stlplan monitor of the raw form| on the three plans
    monitor_gap: float | None
    #: how far the natural plan's own monitor falls below its MILP robustness (> 0: bad)
    natural_shortfall: float | None = None

    @property
    def disagreement(self) -> float | None:
        """|optimal robustness difference| when both proved optimality."""
        if self.ours.status != STATUS_OPTIMAL or self.theirs.status != STATUS_OPTIMAL:
            return None
        return abs(self.ours.robustness - self.theirs.robustness)

    def conflicts(self) -> list[str]:
        """Results that cannot both be right: different optima, a proof of infeasibility
        beside a plan, a plan better than the other side's proven optimum, or two
        monitors that read the same plan differently."""
        out = []
        d = self.disagreement
        if d is not None and d > TOLERANCE:
            out.append(f"optimal robustness differs by {d:.2e}")
        sides = (("stlplan", self.ours), ("stlplan raw", self.raw), ("stlpy", self.theirs))
        for who, a in sides:
            for other, b in sides:
                if a is b:
                    continue
                if a.status == "infeasible" and b.robustness is not None:
                    out.append(f"{who} proved infeasibility, {other} has a plan")
                if (a.status == STATUS_OPTIMAL and b.robustness is not None
                        and b.robustness > a.robustness + TOLERANCE):
                    out.append(f"{who}'s proven optimum {a.robustness:.6f} is beaten by "
                               f"{other}'s {b.robustness:.6f}")
        if self.monitor_gap is not None and self.monitor_gap > TOLERANCE:
            out.append(f"the two monitors differ by {self.monitor_gap:.2e}")
        if self.natural_shortfall is not None and self.natural_shortfall > TOLERANCE:
            out.append(f"the natural plan's monitor is {self.natural_shortfall:.2e} below "
                       "its MILP robustness")
        return out


def missions(sc: Scenario, T: int, options: Sequence[str], write_specs: Path | None
             ) -> tuple[Any, dict[str, Mission]]:
    """(stlpy's specification, {form: stlplan mission}) of scenario ``sc`` at ``T``; with
    ``write_specs`` each mission is saved as DIR/<scenario>_T<T>[_raw].stl."""
    scenario = sc.make(T)
    spec, system = scenario.GetSpecification(), scenario.GetSystem()
    out = {}
    for form in FORMS:
        text = mission_text(sc, T, spec, system, options, form, scenario)
        if write_specs is not None:
            write_specs.mkdir(parents=True, exist_ok=True)
            suffix = "" if form == "natural" else f"_{form}"
            (write_specs / f"{sc.name}_T{T}{suffix}.stl").write_text(text)
        out[form] = loads_mission(text, f"<{sc.name}_T{T} {form}>")
    return spec, out


def run_row(sc: Scenario, T: int, solver: str, time_limit: float,
            write_specs: Path | None, options: Sequence[str] = (), seeds: int = 1) -> Row:
    spec, ms = missions(sc, T, options, write_specs)
    ours = run_stlplan(ms["natural"], solver, time_limit, seeds)
    raw = run_stlplan(ms["raw"], solver, time_limit, seeds)
    theirs = run_stlpy(sc, spec, sc.make(T).GetSystem(), T, solver, time_limit, seeds)
    gaps = [abs(stlpy_monitor(spec, side.positions) - stlplan_monitor(ms["raw"], side.positions))
            for side in (ours, raw, theirs) if side.positions is not None]
    short = None
    if ours.positions is not None:
        short = ours.robustness - stlplan_monitor(ms["natural"], ours.positions)
    return Row(sc.name, T, T == sc.horizon, ours, raw, theirs, max(gaps) if gaps else None,
               short)


# -- output

def _s(v: float) -> str:
    return f"{v:.3f}" if v < 10 else f"{v:.1f}"


def _rho(v: float | None) -> str:
    return "-" if v is None else f"{v:.6f}"


def _ratio(row: Row) -> str:
    """stlpy's solve time over stlplan's: '>=' when only stlplan finished, '<=' when only
    stlpy did, '-' when neither did."""
    ours, theirs = row.ours.status in FINISHED, row.theirs.status in FINISHED
    if not (ours or theirs):
        return "-"
    r = row.theirs.solve_s / max(row.ours.solve_s, 1e-6)
    text = f"{r:.0f}x" if r >= 10 else f"{r:.1f}x" if r >= 1 else f"{r:.2f}x"
    return text if ours == theirs else (">=" if ours else "<=") + text


def print_table(rows: Sequence[Row], solver: str, seeds: int) -> None:
    print(f"stlplan natural form (regions, obstacles, default options but "
          f"{', '.join(NATURAL_OPTIONS)}) / raw predicates / stlpy, {solver}, one thread; "
          f"each side's solve of median time over solver seeds 0..{seeds - 1}:\n")
    print(f"| scenario | T | binaries | rows | build s | {solver} solve s | stlpy / natural "
          f"| status | robustness |")
    print("|---|---:|---:|---:|---:|---:|---:|---|---|")
    for r in rows:
        a, w, b = r.ours, r.raw, r.theirs
        print(f"| {r.scenario} | {r.T} | {a.binaries:,} / {w.binaries:,} / {b.binaries:,} "
              f"| {a.rows:,} / {w.rows:,} / {b.rows:,} "
              f"| {a.build_s:.4f} / {w.build_s:.4f} / {_s(b.build_s)} "
              f"| {_s(a.solve_s)} / {_s(w.solve_s)} / {_s(b.solve_s)} | {_ratio(r)} "
              f"| {a.status} / {w.status} / {b.status} "
              f"| {_rho(a.robustness)} / {_rho(w.robustness)} / {_rho(b.robustness)} |")


def print_checks(rows: Sequence[Row]) -> None:
    print(f"\nChecks (tolerance {TOLERANCE:g}):")
    for r in rows:
        d = r.disagreement
        opt = ("not both optimal" if d is None else f"optimal robustness differs by {d:.2e}")
        mon = ("no plan" if r.monitor_gap is None
               else f"monitors differ by at most {r.monitor_gap:.2e}")
        bad = r.conflicts()
        print(f"  {r.scenario} T={r.T}: {opt}; {mon}"
              + ("".join(f"  <-- DISAGREEMENT: {c}" for c in bad)))


def print_targets(rows: Sequence[Row]) -> None:
    """The targets of benchmarks/README.md, judged on the rows that were run."""
    def verdict(ok: bool) -> str:
        return "met" if ok else "NOT met"

    print("\nTargets:")
    for label, chosen, limit in (("stlpy's horizons", [r for r in rows if r.default_horizon],
                                  TARGET_FAST_TOTAL),
                                 ("T = 50", [r for r in rows if r.T == 50], TARGET_T50_TOTAL)):
        if len(chosen) < len(SCENARIOS):
            print(f"  {label}: not all six scenarios were run")
            continue
        total = sum(r.ours.solve_s for r in chosen)
        with_build = sum(r.ours.solve_s + r.ours.build_s for r in chosen)
        optimal = sum(r.ours.status == STATUS_OPTIMAL for r in chosen)
        worst = max(chosen, key=lambda r: r.ours.solve_s)
        each = "" if label != "T = 50" else (
            f"; none over {TARGET_T50_EACH:g} s: {verdict(worst.ours.solve_s < TARGET_T50_EACH)}"
            f" (slowest {worst.scenario} {worst.ours.solve_s:.2f} s)")
        print(f"  {label}: stlplan (natural form) proved {optimal} of {len(chosen)} optimal; "
              f"solve total {total:.2f} s ({with_build:.2f} s with building; raw form "
              f"{sum(r.raw.solve_s for r in chosen):.2f} s, stlpy "
              f"{sum(r.theirs.solve_s for r in chosen):.2f} s), target: all in < {limit:g} s: "
              f"{verdict(optimal == len(chosen) and total < limit)}{each}")
    fewer = [r for r in rows if r.ours.binaries >= r.theirs.binaries]
    print(f"  fewer binaries than stlpy on every row: {verdict(not fewer)}"
          + "".join(f"; not on {r.scenario} T={r.T}" for r in fewer))
    slow = [r for r in rows if r.theirs.solve_s > TARGET_SLOW_STLPY]
    missed = [r for r in slow if r.ours.status not in FINISHED
              or r.ours.solve_s * TARGET_SPEEDUP > r.theirs.solve_s]
    print(f"  at most 1/{TARGET_SPEEDUP:g} of stlpy's time where stlpy takes "
          f"> {TARGET_SLOW_STLPY:g} s ({len(slow)} rows): {verdict(not missed)}"
          + "".join(f"; not on {r.scenario} T={r.T} ({_ratio(r)})" for r in missed))
    worst = max(rows, key=lambda r: r.ours.build_s)
    print(f"  stlplan build < {TARGET_BUILD:g} s per scenario: "
          f"{verdict(worst.ours.build_s < TARGET_BUILD)} "
          f"(slowest {worst.ours.build_s:.4f} s, {worst.scenario} T={worst.T})")


# -- command line

def _horizons(text: str) -> list[str | int]:
    out: list[str | int] = []
    for item in text.split(","):
        item = item.strip()
        if item == "stlpy":
            out.append(item)
        elif item.isdigit() and int(item) > 0:
            out.append(int(item))
        else:
            raise argparse.ArgumentTypeError(
                f"horizons are `stlpy` (each scenario's own) or positive whole numbers, "
                f"got {item!r}")
    return out


def _forms(text: str) -> list[str]:
    forms = [f.strip() for f in text.split(",")]
    unknown = [f for f in forms if f not in FORMS]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"unknown form(s) {', '.join(unknown)}; known: {', '.join(FORMS)}")
    return forms


def _scenarios(text: str) -> list[Scenario]:
    if text == "all":
        return list(SCENARIOS)
    by_name = {s.name: s for s in SCENARIOS}
    unknown = [n for n in text.split(",") if n not in by_name]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"unknown scenario(s) {', '.join(unknown)}; known: {', '.join(by_name)}")
    return [by_name[n] for n in text.split(",")]


def _cpu_timed(call: Callable[[], Any]) -> tuple[Any, float]:
    """(call(), the CPU seconds this process spent in it): on a loaded machine wall times
    grow with the other processes' share of the cores, CPU time of the one-thread solve
    much less (it still suffers from shared caches)."""
    t0 = time.process_time()
    out = call()
    return out, time.process_time() - t0


def stlplan_only(scenarios: Sequence[Scenario], horizons: Sequence[int | str], solver: str,
                 time_limit: float, seeds: int, write_specs: Path | None,
                 options: Sequence[str] = (), forms: Sequence[str] = FORMS) -> int:
    """stlplan's solve times alone, for each form of ``forms``: each mission planned with
    solver seeds 0 .. seeds-1 (run times of branch and bound vary a lot with the seed;
    the median is the figure to compare), with the CPU time of each plan call beside.
    Every plan must be optimal with one robustness across the seeds and forms, and the
    monitor's robustness must not be below the MILP's; exit 1 otherwise."""
    print(f"| scenario | T | form | binaries | rows | build s | avoidance (rounds) "
          f"| {solver} solve s, seeds 0..{seeds - 1} | median s | CPU s, median | status "
          f"| robustness |")
    print("|---|---:|---|---:|---:|---:|---|---|---:|---:|---|---|")
    totals = dict.fromkeys(forms, 0.0)
    worst = dict.fromkeys(forms, 0.0)
    builds = dict.fromkeys(forms, 0.0)
    cpus = dict.fromkeys(forms, 0.0)
    bad = False
    for sc in scenarios:
        for T in dict.fromkeys(sc.horizon if h == "stlpy" else h for h in horizons):
            _, ms = missions(sc, T, options, write_specs)
            optima = []
            for form in forms:
                runs = [_cpu_timed(functools.partial(
                    stlplan_plan, ms[form], solver=solver, margin=0.0, time_limit=time_limit,
                    threads=1, solver_seed=seed)) for seed in range(seeds)]
                plans = [p for p, _ in runs]
                times = [p.report.solve_seconds for p in plans]
                cpu = float(np.median([c for _, c in runs]))
                cpus[form] += cpu
                statuses = {p.status for p in plans}
                rhos = [p.milp_robustness for p in plans if p.milp_robustness is not None]
                optima += rhos
                bad |= statuses != {STATUS_OPTIMAL} or any(
                    p.robustness < p.milp_robustness - TOLERANCE for p in plans)
                median = float(np.median(times))
                totals[form] += median
                worst[form] = max(worst[form], median)
                build = float(np.median([p.report.build_seconds for p in plans]))
                builds[form] = max(builds[form], build)
                r, st = plans[0].report, plans[0].stats
                used = plans[0].settings.get("avoidance_used", "-")
                rounds = f" ({st['lazy_rounds']})" if used == "lazy" else ""
                print(f"| {sc.name} | {T} | {form} | {r.binaries:,} | {r.rows:,} | {build:.4f} "
                      f"| {used}{rounds} | {' / '.join(_s(t) for t in times)} | {_s(median)} | "
                      f"{_s(cpu)} | {' / '.join(sorted(statuses))} | "
                      f"{_rho(rhos[0] if rhos else None)} |",
                      flush=True)
            bad |= bool(optima) and max(optima) - min(optima) > TOLERANCE
    print()
    for form in forms:
        print(f"{form}: total of the medians {totals[form]:.2f} s, slowest median "
              f"{worst[form]:.2f} s, slowest build (median) {builds[form]:.4f} s; CPU s of "
              f"the whole plan call, total of the medians {cpus[form]:.2f}")
    if bad:
        print("NOT every plan optimal with the same robustness")
    return 1 if bad else 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--horizons", type=_horizons, default=_horizons("stlpy,30"),
                    help="comma list: `stlpy` (each scenario's example horizon) and/or "
                         "horizons T (default: stlpy,30; add 50 for the long run)")
    ap.add_argument("--scenarios", type=_scenarios, default=list(SCENARIOS),
                    help="comma list of " + ", ".join(s.name for s in SCENARIOS)
                         + " (default: all)")
    ap.add_argument("--time-limit", type=float, default=120.0,
                    help="seconds per solve, each side (default 120)")
    ap.add_argument("--solver", choices=sorted(MPS_SOLVERS), default="scip",
                    help="the solver of both sides (default scip)")
    ap.add_argument("--write-specs", type=Path, default=None, metavar="DIR",
                    help="also save each generated mission as DIR/<scenario>_T<T>.stl")
    ap.add_argument("--stlplan-only", action="store_true",
                    help="plan with stlplan alone (no stlpy model), once per --seeds seed, "
                         "and print each mission's median solve time and their total")
    ap.add_argument("--seeds", type=int, default=3,
                    help="solver random seeds 0 .. N-1 (default 3): each side's solve of "
                         "median time is reported (with --stlplan-only, every seed's)")
    ap.add_argument("--forms", type=_forms, default=list(FORMS),
                    help="with --stlplan-only: comma list of natural, raw (default both)")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="a mission option for stlplan's side, e.g. avoidance=lazy "
                         "(repeatable)")
    args = ap.parse_args(argv)
    if any("=" not in o for o in args.option):
        ap.error("--option takes NAME=VALUE")
    options = [o.replace("=", " = ", 1) for o in args.option]
    if not args.time_limit > 0 or math.isinf(args.time_limit):
        ap.error("--time-limit takes a positive number of seconds")
    if args.seeds < 1:
        ap.error("--seeds takes a positive whole number")
    if args.stlplan_only:
        return stlplan_only(args.scenarios, args.horizons, args.solver, args.time_limit,
                            args.seeds, args.write_specs, options, args.forms)
    rows = []
    for sc in args.scenarios:
        for h in dict.fromkeys(sc.horizon if h == "stlpy" else h for h in args.horizons):
            rows.append(run_row(sc, h, args.solver, args.time_limit, args.write_specs,
                                options, args.seeds))
            r = rows[-1]
            print(f"# {sc.name} T={h}: stlplan {r.ours.status} in {r.ours.solve_s:.2f} s, "
                  f"stlpy {r.theirs.status} in {r.theirs.solve_s:.2f} s", file=sys.stderr)
    print_table(rows, args.solver, args.seeds)
    print_checks(rows)
    print_targets(rows)
    return 1 if any(r.conflicts() for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
