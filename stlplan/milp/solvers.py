"""Solver adapters over ``MilpModel``: HiGHS (highspy) and SCIP (pyscipopt).

Both are fed by HiGHS's own model object, filled from the CSC arrays in one call;
SCIP reads the MPS file that HiGHS writes from it, so neither path makes a Python
call per coefficient. A solution is trusted only after its integrality is checked
(solvers have been seen to call fractional binaries "optimal").
"""

from __future__ import annotations

import importlib.util
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stlplan.errors import StlplanError
from stlplan.milp.model import MilpModel
from stlplan.status import Status


@dataclass(frozen=True)
class SolveResult:
    status: Status
    x: np.ndarray | None
    objective: float | None
    bound: float | None
    gap: float | None
    seconds: float
    solver: str


#: called during the solve with (elapsed seconds, incumbent or None, bound, gap or None)
Progress = Callable[[float, float | None, float, float | None], None]
PROGRESS_EVERY = 0.5     #: seconds between two progress reports


@dataclass(frozen=True)
class SolveOptions:
    time_limit: float | None = None
    gap: float | None = None
    threads: int | None = None
    verbose: bool = False
    progress: Progress | None = None
    seed: int | None = None      #: solver's random seed (benchmarks: spread of run times)


class _Throttle:
    """Passes at most one progress report per PROGRESS_EVERY seconds."""

    def __init__(self, progress: Progress):
        self.progress, self.last = progress, -np.inf

    def __call__(self, elapsed: float, incumbent, bound, gap) -> None:
        if elapsed - self.last >= PROGRESS_EVERY:
            self.last = elapsed
            self.progress(elapsed, incumbent, bound, gap)


def new_highs():
    """A silent ``highspy.Highs``: its licence banner (printed by the C++ library to
    file descriptor 1 on the first construction) must not mix into our output."""
    import highspy
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    h.setOptionValue("output_flag", False)
    return h


def _highs_model(model: MilpModel):
    import highspy
    h = new_highs()
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = model.num_vars, model.num_rows
    inf = highspy.kHighsInf
    lp.col_cost_ = model.c
    lp.col_lower_ = np.where(np.isinf(model.lb), -inf, model.lb)
    lp.col_upper_ = np.where(np.isinf(model.ub), inf, model.ub)
    lp.row_lower_ = np.where(np.isinf(model.row_lo), -inf, model.row_lo)
    lp.row_upper_ = np.where(np.isinf(model.row_hi), inf, model.row_hi)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = model.A.indptr
    lp.a_matrix_.index_ = model.A.indices
    lp.a_matrix_.value_ = model.A.data
    if model.num_binaries:
        lp.integrality_ = [highspy.HighsVarType.kInteger if i else highspy.HighsVarType.kContinuous
                           for i in model.integer]
    quad = np.flatnonzero(model.q)
    if len(quad) == 0:
        h.passModel(lp)
        return h
    full = highspy.HighsModel()             # HiGHS's objective is c.x + x'Hx / 2
    full.lp_ = lp
    hs = full.hessian_
    hs.dim_, hs.format_ = model.num_vars, highspy.HessianFormat.kTriangular
    has = np.zeros(model.num_vars + 1, dtype=np.int64)
    has[quad + 1] = 1
    hs.start_, hs.index_, hs.value_ = np.cumsum(has), quad, 2.0 * model.q[quad]
    h.passModel(full)
    return h


def write_model(model: MilpModel, path: str) -> None:
    """Write the model as MPS or LP (by the file's suffix) for another solver."""
    if not path.endswith((".mps", ".lp")):
        raise StlplanError(f"--write-model takes a .mps or .lp file, got {path}")
    h = _highs_model(model.sos_as_binaries())
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=os.path.splitext(path)[1])
    os.close(fd)
    try:
        h.writeModel(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _integral(model: MilpModel, x: np.ndarray) -> bool:
    """Integer variables integral and each SOS1 set with at most one nonzero."""
    xi = x[model.integer]
    return bool(np.all(np.abs(xi - np.round(xi)) <= 1e-6)) and all(
        np.count_nonzero(np.abs(x[g]) > 1e-6) <= 1 for g in model.sos1)


class HighsSolver:
    name = "highs"

    @staticmethod
    def available() -> bool:
        return importlib.util.find_spec("highspy") is not None

    def solve(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        import highspy
        model = model.sos_as_binaries()          # HiGHS has no SOS constraints
        if model.num_binaries and np.any(model.q):
            raise StlplanError("HiGHS cannot solve mixed-integer quadratic problems "
                               "(quadratic effort); use --solver scip")
        h = _highs_model(model)
        h.setOptionValue("output_flag", opts.verbose)
        if opts.time_limit:
            h.setOptionValue("time_limit", float(opts.time_limit))
        if opts.gap is not None:
            h.setOptionValue("mip_rel_gap", float(opts.gap))
        if opts.threads:
            # HiGHS keeps one task scheduler per process, sized by the first run: a later
            # run that asks for another thread count fails unless it is reset first
            highspy.Highs.resetGlobalScheduler(True)
            h.setOptionValue("threads", int(opts.threads))
        if opts.seed is not None:
            h.setOptionValue("random_seed", int(opts.seed))
        if opts.progress and model.num_binaries:
            report = _Throttle(opts.progress)

            def on_tick(event) -> None:
                d = event.data_out
                found = abs(d.mip_primal_bound) < highspy.kHighsInf
                report(d.running_time, d.mip_primal_bound if found else None,
                       d.mip_dual_bound, d.mip_gap if found else None)
            h.cbMipInterrupt.subscribe(on_tick)
        t0 = time.perf_counter()
        h.run()
        seconds = time.perf_counter() - t0
        ms = h.getModelStatus()
        info = h.getInfo()
        has_x = info.primal_solution_status == 2
        x = np.array(h.getSolution().col_value) if has_x else None
        S = highspy.HighsModelStatus
        if ms == S.kOptimal:
            status = Status.OPTIMAL
        elif ms == S.kInfeasible:
            status = Status.INFEASIBLE
        elif ms == S.kInterrupt:
            status = Status.INTERRUPTED
        elif ms in (S.kTimeLimit, S.kIterationLimit, S.kSolutionLimit):
            status = Status.FEASIBLE if has_x else Status.TIME_LIMIT
        else:
            status = Status.ERROR
        bound = info.mip_dual_bound if model.num_binaries else info.objective_function_value
        return SolveResult(status, x, info.objective_function_value if has_x else None,
                           bound, info.mip_gap if model.num_binaries else 0.0, seconds, "highs")


#: SCIP's parameter presets (``SCIP_PARAMSETTING`` names: default, aggressive, fast,
#: off) for separating, heuristics and presolving. Separation off was measured best on
#: the stlpy scenarios (benchmarks/README.md, "Update 3"; 3.7x less solve time at their
#: horizons): the big-M rows of STL formulas give cutting planes little to tighten, so
#: SCIP's default root separation rounds cost more time than they gain in bound.
SCIP_PRESETS = {"separating": "off"}


def scip_presets(m, presets: dict[str, str]) -> None:
    """Apply ``presets`` ({"separating" | "heuristics" | "presolving": level}) to a
    ``pyscipopt.Model``."""
    from pyscipopt import SCIP_PARAMSETTING
    setters = {"separating": m.setSeparating, "heuristics": m.setHeuristics,
               "presolving": m.setPresolve}
    for what, level in presets.items():
        if level != "default":
            setters[what](getattr(SCIP_PARAMSETTING, level.upper()))


class ScipSolver:
    name = "scip"

    @staticmethod
    def available() -> bool:
        return importlib.util.find_spec("pyscipopt") is not None

    def solve(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        from pyscipopt import Model
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "model.mps")
            _highs_model(model).writeModel(path)
            m = Model()
            if not opts.verbose:
                m.hideOutput()
            m.readProblem(path)
        cols = {v.name: v for v in m.getVars()}       # column j is named c<j>
        for g in model.sos1:
            m.addConsSOS1([cols[f"c{i}"] for i in g], weights=list(range(1, len(g) + 1)))
        if model.priority is not None:
            for i in np.flatnonzero(model.priority):
                m.chgVarBranchPriority(cols[f"c{i}"], int(model.priority[i]))
        scip_presets(m, SCIP_PRESETS)
        if opts.time_limit:
            m.setParam("limits/time", float(opts.time_limit))
        if opts.gap is not None:
            m.setParam("limits/gap", float(opts.gap))
        if opts.threads:
            m.setParam("parallel/maxnthreads", int(opts.threads))
        if opts.seed is not None:
            m.setParam("randomization/randomseedshift", int(opts.seed))
        if opts.progress:
            m.includeEventhdlr(_scip_progress(opts.progress), "stlplan-progress",
                               "reports elapsed time, incumbent, bound and gap")
        t0 = time.perf_counter()
        m.optimize()
        seconds = time.perf_counter() - t0
        st = m.getStatus()
        has_x = m.getNSols() > 0
        x = None
        if has_x:
            sol = m.getBestSol()
            x = np.zeros(model.num_vars)
            for v in m.getVars():
                name = v.name
                if name.startswith("c") and name[1:].isdigit():
                    x[int(name[1:])] = m.getSolVal(sol, v)
        if st == "optimal":
            status = Status.OPTIMAL
        elif st == "infeasible":
            status = Status.INFEASIBLE
        elif st == "userinterrupt":
            status = Status.INTERRUPTED
        elif st in ("timelimit", "gaplimit", "nodelimit", "sollimit"):
            # a gap limit is not a proof of optimality: the plan is feasible, with its gap
            status = Status.FEASIBLE if has_x else Status.TIME_LIMIT
        else:
            status = Status.ERROR
        objective = m.getObjVal() if has_x else None
        gap = m.getGap() if has_x and m.getGap() < 1e20 else None     # 1e20: SCIP's infinity
        return SolveResult(status, x, objective, m.getDualbound(), gap, seconds, "scip")


def _scip_progress(progress: Progress):
    from pyscipopt import SCIP_EVENTTYPE, Eventhdlr
    events = SCIP_EVENTTYPE.NODESOLVED | SCIP_EVENTTYPE.BESTSOLFOUND | SCIP_EVENTTYPE.LPSOLVED
    inf = 1e20                           # SCIP's infinity

    def finite(v: float) -> float | None:
        return v if abs(v) < inf else None
    report = _Throttle(progress)

    class ScipProgress(Eventhdlr):
        def eventinit(self):
            self.model.catchEvent(events, self)

        def eventexit(self):
            self.model.dropEvent(events, self)

        def eventexec(self, event):
            m = self.model
            report(m.getSolvingTime(), finite(m.getPrimalbound()), m.getDualbound(),
                   finite(m.getGap()))
    return ScipProgress()


SOLVERS = {"scip": ScipSolver, "highs": HighsSolver}


def solve(model: MilpModel, solver: str, opts: SolveOptions) -> SolveResult:
    """Solve with the named solver; a result whose binaries are fractional is an error."""
    cls = SOLVERS.get(solver)
    if cls is None:
        raise StlplanError(f"unknown solver {solver!r}; expected one of {', '.join(SOLVERS)}")
    if not cls.available():
        raise StlplanError(f"solver {solver} is not installed (see `stlplan doctor`)")
    result = cls().solve(model, opts)
    if result.x is not None and not _integral(model, result.x):
        return SolveResult(Status.ERROR, result.x, result.objective, result.bound, result.gap,
                           result.seconds, result.solver)
    return result
