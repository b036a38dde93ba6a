"""Solver adapters over ``MilpModel``: HiGHS (highspy) and SCIP (pyscipopt).

HiGHS is fed its own model object, filled from the CSC arrays in one call. SCIP reads
an MPS file that ``mps_text`` formats with numpy array operations: pyscipopt's own
per-row ``addCons`` costs about 40 us a row (2-3x the whole MPS round trip on
specs/task2.stl, 5478 rows), and its matrix API loops over the same calls. Neither
path makes a Python call per coefficient, and the SCIP path does not need highspy.

Each adapter maps its solver's status to ``stlplan.status.Status`` once
(``highs_status``, ``scip_status``). While a solve runs, Ctrl-C (SIGINT) asks the
solver to stop (``StopOnSigint``): the solve returns ``Status.INTERRUPTED`` with the
best solution found so far, so the caller can still report and write it.

A solution is trusted only after its integrality is checked (solvers have been seen
to call fractional binaries "optimal").
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from types import FrameType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from stlplan.errors import StlplanError
from stlplan.milp.model import MilpModel
from stlplan.milp.registry import SOLVERS
from stlplan.status import Status

if TYPE_CHECKING:                 # the solvers are imported where they are used
    import highspy
    from highspy.highs import HighsCallbackEvent
    from pyscipopt import Eventhdlr, Model, Variable
    from pyscipopt.scip import Event


@dataclass(frozen=True)
class SolveResult:
    """What a solve returned: its status mapped onto ``Status``, the solution and its bounds.

    ``x`` is the solution (num_vars,) or None; ``objective`` its objective and ``bound``
    the solver's dual bound (None when it has none); ``gap`` the relative gap; ``seconds``
    the solve's wall time (s); ``solver`` its name (``SOLVERS`` key).
    """

    status: Status
    x: np.ndarray | None
    objective: float | None
    bound: float | None
    gap: float | None
    seconds: float
    solver: str
    #: what the solver did (``SOLVE_STATS``: nodes, LP iterations, root bound, ...)
    stats: Mapping[str, float | None] = field(default_factory=dict)
    version: str = ""           #: the solver's version, e.g. "SCIP 10.0.0 (PySCIPOpt 6.3.0)"
    #: the solver's other solutions (objective, x), best first, when the solve stopped
    #: before it settled (Ctrl-C, a time limit): lazy avoidance keeps the best of them
    #: that enters no avoided region when the best one does (SCIP's stored solutions;
    #: HiGHS's earlier incumbents)
    pool: tuple[tuple[float, np.ndarray], ...] = ()
    #: what the adapter had to do that the plan should say (a retry after a solver fault)
    notes: tuple[str, ...] = ()


#: called during the solve with (elapsed seconds, incumbent or None, bound, gap or None)
Progress = Callable[[float, float | None, float, float | None], None]
PROGRESS_EVERY = 0.5     #: seconds between two progress reports


@dataclass(frozen=True)
class SolveOptions:
    """What one solve may use: limits, threads, verbosity, progress reports and seed.

    ``time_limit`` in seconds and ``gap`` relative (None: none, solve to optimality);
    ``threads`` None: the solver's default; ``verbose`` shows the solver's log (on
    stderr); ``progress`` is called during the solve (``Progress``).
    """

    time_limit: float | None = None
    gap: float | None = None
    threads: int | None = None
    verbose: bool = False
    progress: Progress | None = None
    seed: int | None = None      #: solver's random seed (benchmarks: spread of run times)
    #: stop after this many branch-and-bound nodes (None: no limit); a solve it stops
    #: ends FEASIBLE with its incumbent, or TIME_LIMIT without one
    node_limit: int | None = None


class _Throttle:
    """Passes at most one progress report per PROGRESS_EVERY seconds."""

    def __init__(self, progress: Progress):
        self.progress, self.last = progress, -np.inf

    def __call__(self, elapsed: float, incumbent: float | None, bound: float,
                 gap: float | None) -> None:
        if elapsed - self.last >= PROGRESS_EVERY:
            self.last = elapsed
            self.progress(elapsed, incumbent, bound, gap)


class StopOnSigint:
    """While active, Ctrl-C (SIGINT) sets ``requested`` instead of raising KeyboardInterrupt.

    The adapters' solver callbacks read it and ask the solver to stop, so the solve
    returns with its best solution instead of losing it.

    Python runs a signal handler only in the main thread, between two bytecodes. SCIP
    solves in the main thread, so the handler runs at SCIP's next call into Python
    (its event handler: each presolve round, LP and node); HiGHS solves in a worker
    thread while the main thread waits (``_run_abandonable``), so it runs at once. Off
    the main thread (where no handler can be installed) it does nothing.
    """

    def __init__(self) -> None:
        self.requested = False
        #: the SIGINT handler to restore (as ``signal.signal`` returns it)
        self._saved: Callable[[int, FrameType | None], Any] | int | None = None

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True

    def __enter__(self) -> StopOnSigint:
        # a process that ignores SIGINT (started in the background by a shell script,
        # nohup) keeps ignoring it
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN):
            self._saved = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None:
            signal.signal(signal.SIGINT, self._saved)
            self._saved = None


def new_highs() -> highspy.Highs:
    """Make a silent ``highspy.Highs``.

    Its licence banner (printed by the C++ library to file descriptor 1 on the first
    construction) must not mix into our output.

    Returns
    -------
    highspy.Highs
        A solver object with ``output_flag`` off.
    """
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


def _highs_model(model: MilpModel) -> highspy.Highs:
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
    """Write the model as MPS or LP (by the file's suffix) for another solver.

    Each SOS1 set is written as binaries (MPS readers differ in their SOS sections). MPS
    is written here; LP needs highspy. The file is written atomically.

    Parameters
    ----------
    model : MilpModel
        The model.
    path : str
        The file to write, ending in .mps or .lp.

    Raises
    ------
    StlplanError
        When the suffix is neither, or an .lp file is asked for without highspy.
    """
    from stlplan.io import write_atomic
    if not path.endswith((".mps", ".lp")):
        raise StlplanError(f"--write-model takes a .mps or .lp file, got {path}")
    plain = model.sos_as_binaries()
    if path.endswith(".mps"):
        write_atomic(path, mps_text(plain))
        return
    if not SOLVERS["highs"].available():
        raise StlplanError(f"--write-model {path}: writing LP files needs highspy "
                           "(pip install highspy); a .mps file does not")
    with tempfile.TemporaryDirectory() as tmp:
        lp = os.path.join(tmp, "model.lp")
        _highs_model(plain).writeModel(lp)
        with open(lp, encoding="utf-8") as fh:
            write_atomic(path, fh.read())


#: SCIP's infinity: a bound at or beyond it is no bound
SCIP_INF = 1e20


def _lines(fmt: str, *columns: np.ndarray | list) -> str:
    """Format one line ``fmt % (column values)`` per element, by a single ``%`` over all.

    C-level; 2x faster than numpy's string ufuncs here. Float columns are clipped to
    +-SCIP_INF (what every MPS reader takes as infinite) and written by ``%r``: the
    shortest decimal that reads back to the same double.
    """
    cols = [np.clip(c, -SCIP_INF, SCIP_INF).tolist() if c.dtype.kind == "f" else c.tolist()
            for c in map(np.asarray, columns)]
    k = len(cols[0])
    flat: list = [None] * (k * len(cols))
    for i, c in enumerate(cols):
        flat[i::len(cols)] = c
    return (fmt * k) % tuple(flat)


def mps_text(model: MilpModel) -> str:
    """Format the model in free MPS.

    Columns c0.., rows r0.., objective row obj, the quadratic objective in QUADOBJ
    (objective c.x + 1/2 x'Hx, H = diag(2 q), as HiGHS and SCIP read it). SOS1 sets and
    branching priorities are not written (MPS readers differ on them; ``scip_model`` adds
    them). No Python step per coefficient.

    Bounds: binaries (integer, [0, 1]) BV; other integers LI then UI; continuous columns
    FX when fixed, else UP (when finite), then LO or MI. The orders are the ones SCIP and
    HiGHS both read back exactly for every sign of either bound (SCIP takes a negative UP
    with the default lower bound 0 as "lower bound -inf", and a UI before LI loses the
    UI); a column with lb > ub must not reach this writer (``ScipSolver`` answers
    infeasible without it).

    Parameters
    ----------
    model : MilpModel
        The model.

    Returns
    -------
    str
        The MPS text.
    """
    n, m = model.num_vars, model.num_rows
    lo, hi = model.row_lo, model.row_hi
    equal, below = lo == hi, np.isneginf(lo)
    kind = np.where(equal, "E", np.where(below, "L", "G"))
    rows = np.arange(m)
    ranged = np.flatnonzero(~equal & ~below & np.isfinite(hi))
    A = model.A.tocsc(copy=True)
    A.eliminate_zeros()
    counts = np.diff(A.indptr)
    objective = np.flatnonzero((model.c != 0) | (counts == 0))   # every column appears
    col = np.concatenate([objective, np.repeat(np.arange(n), counts)])
    order = np.argsort(col, kind="stable")
    col = col[order]
    label = np.array(["obj"] + [f"r{i}" for i in range(m)], dtype=object)
    row = label[np.concatenate([np.zeros(len(objective), int), A.indices + 1])[order]]
    val = np.concatenate([model.c[objective], A.data])[order]
    # integer columns between INTORG/INTEND markers, one pair per run of them (as
    # HiGHS writes them: SCIP then builds the same problem, in the same variable order)
    integer = np.concatenate([[False], model.integer, [False]]).astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(integer) == 1), np.flatnonzero(np.diff(integer) == -1)
    first = np.r_[True, col[1:] != col[:-1]]
    last = np.r_[col[1:] != col[:-1], True]
    before = np.full(len(col), "", dtype=object)
    after = np.full(len(col), "", dtype=object)
    before[first & np.isin(col, starts)] = " M 'MARKER' 'INTORG'\n"
    after[last & np.isin(col, ends - 1)] = " M 'MARKER' 'INTEND'\n"
    out = ["NAME stlplan\nROWS\n N obj\n", _lines(" %s r%d\n", kind, rows) if m else "",
           "COLUMNS\n", _lines("%s c%d %s %r\n%s", before, col, row, val, after),
           "RHS\n", _lines(" rhs r%d %r\n", rows, np.where(below, hi, lo)) if m else ""]
    if len(ranged):
        out += ["RANGES\n", _lines(" rng r%d %r\n", ranged, hi[ranged] - lo[ranged])]
    out.append("BOUNDS\n")
    lb, ub, integer = model.lb, model.ub, model.integer
    binary = integer & (lb == 0) & (ub == 1)
    other = integer & ~binary
    fixed = ~integer & (lb == ub)
    free = ~integer & ~fixed
    up = free & np.isfinite(ub)
    low, minus = free & np.isfinite(lb), free & np.isneginf(lb)
    for fmt, mask, values in ((" BV bnd c%d\n", binary, None), (" FX bnd c%d %r\n", fixed, lb),
                              (" LI bnd c%d %r\n", other, lb), (" UI bnd c%d %r\n", other, ub),
                              (" UP bnd c%d %r\n", up, ub), (" LO bnd c%d %r\n", low, lb),
                              (" MI bnd c%d\n", minus, None)):
        if mask.any():
            j = np.flatnonzero(mask)
            out.append(_lines(fmt, j) if values is None else _lines(fmt, j, values[j]))
    quad = np.flatnonzero(model.q)
    if len(quad):
        out += ["QUADOBJ\n", _lines(" c%d c%d %r\n", quad, quad, 2.0 * model.q[quad])]
    out.append("ENDATA\n")
    return "".join(out)


def _integral(model: MilpModel, x: np.ndarray) -> bool:
    """Integer variables integral and each SOS1 set with at most one nonzero."""
    xi = x[model.integer]
    return bool(np.all(np.abs(xi - np.round(xi)) <= 1e-6)) and all(
        np.count_nonzero(np.abs(x[g]) > 1e-6) <= 1 for g in model.sos1)


class MilpSolver(Protocol):
    """A solver adapter: a name and ``solve``.

    ``name`` is a key of ``stlplan.milp.registry.SOLVERS``, which says what it needs and
    can do; ``solve(model, options) -> SolveResult`` maps the status onto
    ``stlplan.status.Status``.
    """

    name: str

    def solve(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        """Solve ``model`` under ``opts``.

        Parameters
        ----------
        model : MilpModel
            The model.
        opts : SolveOptions
            Limits and settings of the solve.

        Returns
        -------
        SolveResult
            The result, its status one of ``stlplan.status.Status``.
        """
        ...


class HighsSolver:
    """The HiGHS adapter (highspy): SOS1 sets as binaries, no mixed-integer quadratics."""

    name = "highs"

    def solve(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        """Solve ``model`` with HiGHS (in a worker thread, so Ctrl-C is seen at once).

        Parameters
        ----------
        model : MilpModel
            The model (its SOS1 sets become binaries).
        opts : SolveOptions
            Limits and settings of the solve.

        Returns
        -------
        SolveResult
            The result; after Ctrl-C the last incumbent seen, with Status.INTERRUPTED.

        Raises
        ------
        StlplanError
            For a mixed-integer model with a quadratic objective (HiGHS cannot solve it).
        """
        import highspy
        model = model.sos_as_binaries()          # HiGHS has no SOS constraints
        if model.num_binaries and np.any(model.q):
            raise StlplanError("HiGHS cannot solve mixed-integer quadratic problems "
                               "(quadratic effort); use --solver scip")
        h = _highs_model(model)
        default_gap = float(h.getOptionValue("mip_rel_gap")[1])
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
        if opts.node_limit is not None:
            h.setOptionValue("mip_max_nodes", int(opts.node_limit))
        with StopOnSigint() as stop, _stdout_to_stderr(opts.verbose):
            best = _highs_callbacks(h, opts.progress if model.num_binaries else None, stop)
            t0 = time.perf_counter()
            ended = _run_abandonable(h, stop)
            seconds = time.perf_counter() - t0
        pool = tuple(reversed(best["pool"][:-1]))        # the earlier incumbents, best first
        if not ended:        # still running after Ctrl-C: report the last incumbent seen
            x = best.get("x")
            return SolveResult(Status.INTERRUPTED, x, best.get("objective"),
                               best.get("bound"), best.get("gap"), seconds, "highs",
                               pool=pool)
        info = h.getInfo()
        has_x = info.primal_solution_status == 2
        x = np.array(h.getSolution().col_value) if has_x else None
        # HiGHS calls a solve that a gap limit stopped "optimal": only a gap within its
        # default optimality tolerance counts as proved
        stopped_at_gap = (opts.gap is not None and model.num_binaries > 0
                          and info.mip_gap > default_gap)
        status = highs_status(h.getModelStatus(), has_x, stopped_at_gap, stop.requested)
        bound = info.mip_dual_bound if model.num_binaries else info.objective_function_value
        stats = {"nodes": int(info.mip_node_count), "lp_iterations": int(
            info.simplex_iteration_count)}
        return SolveResult(status, x, info.objective_function_value if has_x else None,
                           bound, info.mip_gap if model.num_binaries else 0.0, seconds, "highs",
                           stats, f"HiGHS {h.version()}",
                           pool if status in (Status.INTERRUPTED, Status.TIME_LIMIT) else ())


#: seconds HiGHS gets to stop by itself after Ctrl-C: it honours an interrupt only at
#: its interrupt callbacks, which in a MIP come from once a few milliseconds to once
#: in several seconds (root cut rounds, heuristics)
HIGHS_GRACE = 1.0


def _run_abandonable(h: highspy.Highs, stop: StopOnSigint) -> bool:
    """Run ``h.run()`` in a worker thread, the main thread waiting on it.

    highspy releases the GIL while HiGHS runs, so Ctrl-C is seen at once. True when the
    run ended; False when it was still running HIGHS_GRACE seconds after Ctrl-C: the
    daemon thread is left to stop at its next interrupt callback (or with the process).
    """
    done = threading.Event()
    failed: list[BaseException] = []

    def work() -> None:
        try:
            h.run()
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
            failed.append(exc)
        finally:
            done.set()
    threading.Thread(target=work, name="highs", daemon=True).start()
    deadline: float | None = None
    while not done.wait(0.05):
        if stop.requested and deadline is None:
            deadline = time.monotonic() + HIGHS_GRACE
        if deadline is not None and time.monotonic() > deadline:
            return False
    if failed:
        raise failed[0]
    return True


def highs_status(ms: highspy.HighsModelStatus, has_x: bool, stopped_at_gap: bool = False,
                 interrupted: bool = False) -> Status:
    """Map the end of a HiGHS solve onto ``Status``.

    Parameters
    ----------
    ms : highspy.HighsModelStatus
        The model status it ended with.
    has_x : bool
        It has a feasible solution.
    stopped_at_gap : bool
        A user's gap limit, not optimality, ended it.
    interrupted : bool
        Ctrl-C was pressed during it (interrupted even if the solver finished meanwhile:
        the user asked to stop, and a caller that solves again must not).

    Returns
    -------
    Status
        The status.
    """
    import highspy
    S = highspy.HighsModelStatus
    if interrupted or ms == S.kInterrupt:
        return Status.INTERRUPTED
    if ms == S.kOptimal:
        return Status.FEASIBLE if stopped_at_gap else Status.OPTIMAL
    if ms == S.kInfeasible:
        return Status.INFEASIBLE
    if ms in (S.kTimeLimit, S.kIterationLimit, S.kSolutionLimit):
        return Status.FEASIBLE if has_x else Status.TIME_LIMIT
    return Status.ERROR      # unbounded (not possible here), infeasible-or-unbounded, failures


def _highs_callbacks(h: highspy.Highs, progress: Progress | None,
                     stop: StopOnSigint) -> dict[str, Any]:
    """Subscribe the callbacks that stop ``h``, report progress and keep the incumbents.

    They stop ``h`` once ``stop.requested`` (each of HiGHS's interrupt points: simplex,
    interior point, MIP), report MIP progress, and keep the last incumbent: the returned
    dict gets its x, objective, bound and gap, and under "pool" the last ``POOL_SIZE``
    incumbents (objective, x), oldest first.
    """
    import highspy
    report = _Throttle(progress) if progress else None
    seen: list[tuple[float, np.ndarray]] = []          # the incumbents, oldest first
    best: dict[str, Any] = {"pool": seen}

    def on_lp(event: HighsCallbackEvent) -> None:
        if stop.requested:
            event.interrupt()

    def on_mip(event: HighsCallbackEvent) -> None:
        if stop.requested:
            event.interrupt()
        if report:
            d = event.data_out
            found = abs(d.mip_primal_bound) < highspy.kHighsInf
            report(d.running_time, d.mip_primal_bound if found else None,
                   d.mip_dual_bound, d.mip_gap if found else None)

    n = h.getNumCol()

    def on_incumbent(event: HighsCallbackEvent) -> None:
        d = event.data_out
        x = np.array(d.mip_solution, dtype=float)
        if len(x) == n:
            best.update(x=x, objective=d.objective_function_value, bound=d.mip_dual_bound,
                        gap=d.mip_gap)
            seen.append((d.objective_function_value, x))
            del seen[:-POOL_SIZE]
    h.cbSimplexInterrupt.subscribe(on_lp)
    h.cbIpmInterrupt.subscribe(on_lp)
    h.cbMipInterrupt.subscribe(on_mip)
    h.cbMipImprovingSolution.subscribe(on_incumbent)
    return best


#: SCIP's parameter presets (``SCIP_PARAMSETTING`` names: default, aggressive, fast,
#: off) for separating, heuristics and presolving. Separation off was measured best on
#: the stlpy scenarios (benchmarks/README.md, "Update 3"; 3.7x less solve time at their
#: horizons): the big-M rows of STL formulas give cutting planes little to tighten, so
#: SCIP's default root separation rounds cost more time than they gain in bound.
SCIP_PRESETS = {"separating": "off"}
#: single SCIP parameters set beside the presets. Probing in presolving gives up after
#: 100 successive probes that find nothing (SCIP's default: 1,000): on the stlpy
#: scenarios it took 0.8-3 s of presolving (door_puzzle T = 30: 0.79 of 1.71 s) for a
#: few fixings; measured in benchmarks/README.md, "Update 9" (-22 % CPU over the six at
#: both horizons, no scenario slower beyond the seeds' spread, Task 1's tree unchanged).
SCIP_PARAMS = {"propagating/probing/maxuseless": 100}


def scip_settings(m: Model) -> None:
    """Apply stlplan's SCIP settings (``SCIP_PRESETS`` and ``SCIP_PARAMS``) to a model.

    Parameters
    ----------
    m : pyscipopt.Model
        The model.
    """
    scip_presets(m, SCIP_PRESETS)
    for name, value in SCIP_PARAMS.items():
        m.setParam(name, value)


def scip_presets(m: Model, presets: dict[str, str]) -> None:
    """Apply SCIP parameter presets to a ``pyscipopt.Model``.

    Parameters
    ----------
    m : pyscipopt.Model
        The model.
    presets : dict of str to str
        {"separating" | "heuristics" | "presolving": level}, the level a
        ``SCIP_PARAMSETTING`` name in lower case ("default" leaves it alone).
    """
    from pyscipopt import SCIP_PARAMSETTING
    setters = {"separating": m.setSeparating, "heuristics": m.setHeuristics,
               "presolving": m.setPresolve}
    for what, level in presets.items():
        if level != "default":
            setters[what](getattr(SCIP_PARAMSETTING, level.upper()))


class ScipSolver:
    """The SCIP adapter (pyscipopt): reads the model as MPS, adds SOS1 sets and priorities."""

    name = "scip"

    def solve(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        """Solve ``model`` with SCIP.

        A column whose lower bound exceeds its upper bound makes the model infeasible,
        answered without calling SCIP.

        Parameters
        ----------
        model : MilpModel
            The model.
        opts : SolveOptions
            Limits and settings of the solve.

        Returns
        -------
        SolveResult
            The result; after Ctrl-C the best solution found, with Status.INTERRUPTED.
        """
        if np.any(model.lb > model.ub):        # an empty domain: infeasible, proved
            return SolveResult(Status.INFEASIBLE, None, None, None, None, 0.0, "scip")
        return _scip_fresh(model, opts)[0]


class ScipFault(Exception):
    """SCIP stopped with an internal error (pyscipopt raises ``Exception("SCIP: ...")``).

    Seen with SOS1 sets in SCIP's conflict-diving heuristic ("error in input data",
    "cannot set solution value for variable fixed to 1"). The model it leaves behind is
    not trusted again: a retry on the same object after ``freeTransform`` claimed a
    wrong "optimal" (2.4x the optimum); ``_scip_fresh`` builds a new one.
    """


#: what a retry after a ``ScipFault`` turns off (the heuristic the faults came from)
SCIP_FAULT_RETRY = {"heuristics/conflictdiving/freq": -1}


def _scip_fresh(model: MilpModel, opts: SolveOptions) -> tuple[SolveResult, Model, list,
                                                                  _Watch]:
    """Solve ``model`` on a new SCIP model; after a ``ScipFault``, once more on another.

    The second model has ``SCIP_FAULT_RETRY`` set and the result a note saying so; a
    second fault gives Status.ERROR (no solution, no claim) with both messages. Returns
    the result and the SCIP model, columns and watch it came from (``ScipSession``
    extends them).
    """
    m, cols = scip_model(model, opts.verbose)
    watch = _scip_setup(m)
    try:
        return _scip_run(m, cols, watch, opts), m, cols, watch
    except ScipFault as first:
        m, cols = scip_model(model, opts.verbose)
        watch = _scip_setup(m)
        for name, value in SCIP_FAULT_RETRY.items():
            m.setParam(name, value)
        note = (f"SCIP failed ({first}); solved again on a new model without its "
                "conflict-diving heuristic")
        try:
            result = _scip_run(m, cols, watch, opts)
        except ScipFault as second:
            return SolveResult(Status.ERROR, None, None, None, None, 0.0, "scip",
                               version=scip_version(m),
                               notes=(f"SCIP failed twice ({first}; then {second}): no "
                                      "plan; try another --solver-seed or --solver highs",)
                               ), m, cols, watch
        return replace(result, notes=result.notes + (note,)), m, cols, watch


class _Watch:
    """What SCIP's event handler reads during the current solve (``_scip_events``).

    The Ctrl-C flag and the progress reporter, replaced at each solve of one model.
    """

    def __init__(self) -> None:
        self.stop: StopOnSigint | None = None
        self.report: _Throttle | None = None


def _scip_setup(m: Model) -> _Watch:
    """Apply stlplan's settings to a new ``pyscipopt.Model`` and add its event handler."""
    scip_settings(m)
    # SCIP's own Ctrl-C handler prints "pressed CTRL-C" on stdout and exits the
    # process at the fifth press; StopOnSigint takes over instead
    m.setParam("misc/catchctrlc", False)
    watch = _Watch()
    m.includeEventhdlr(_scip_events(watch), "stlplan-events",
                       "stops on Ctrl-C; reports time, incumbent, bound and gap")
    return watch


#: at most this many solutions in ``SolveResult.pool`` (the best included)
POOL_SIZE = 20


def _scip_run(m: Model, cols: list[Variable], watch: _Watch,
              opts: SolveOptions) -> SolveResult:
    """Solve the set-up model ``m`` under ``opts`` (its limits replace earlier ones)."""
    m.setParam("limits/time", SCIP_INF if opts.time_limit is None else float(opts.time_limit))
    m.setParam("limits/gap", float(opts.gap) if opts.gap is not None else 0.0)
    m.setParam("limits/nodes", -1 if opts.node_limit is None else int(opts.node_limit))
    if opts.threads:
        m.setParam("parallel/maxnthreads", int(opts.threads))
    if opts.seed is not None:
        m.setParam("randomization/randomseedshift", int(opts.seed))
    with StopOnSigint() as stop, _stdout_to_stderr(opts.verbose):
        watch.stop, watch.report = stop, _Throttle(opts.progress) if opts.progress else None
        t0 = time.perf_counter()
        try:
            m.optimize()
        except Exception as exc:           # pyscipopt's bare Exception("SCIP: ...")
            if str(exc).startswith("SCIP"):
                raise ScipFault(str(exc)) from exc
            raise
        seconds = time.perf_counter() - t0
    has_x = m.getNSols() > 0
    x = None
    if has_x:
        sol = m.getBestSol()
        x = np.array([m.getSolVal(sol, v) for v in cols])
    status = scip_status(m.getStatus(), has_x, stop.requested)
    objective = m.getObjVal() if has_x else None
    gap = m.getGap() if has_x and m.getGap() < SCIP_INF else None
    pool: tuple[tuple[float, np.ndarray], ...] = ()
    if status in (Status.INTERRUPTED, Status.TIME_LIMIT):
        pool = tuple((m.getSolObjVal(s), np.array([m.getSolVal(s, v) for v in cols]))
                     for s in m.getSols()[1:POOL_SIZE])
    return SolveResult(status, x, objective, m.getDualbound(), gap, seconds, "scip",
                       scip_stats(m), scip_version(m), pool)


class ScipSession:
    """One SCIP model kept across the rounds of lazy avoidance.

    ``solve`` solves the first model; ``extend`` takes a later model that only appends
    columns and rows to the one solved last (every earlier index kept:
    ``FormulaEncoder.extend``), adds them to SCIP's original problem (``freeTransform``
    first) and solves again. No rebuild and no MPS round trip per round; SCIP presolves
    again either way (what a round costs: benchmarks/README.md, "Update 7").
    """

    def __init__(self) -> None:
        self.m: Model | None = None
        self.cols: list[Variable] = []
        self.rows = self.sos = 0
        self.watch = _Watch()

    def solve(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        """Solve the first model (``extend`` for each later one).

        Parameters
        ----------
        model : MilpModel
            The first model of the session.
        opts : SolveOptions
            Limits and settings of the solve.

        Returns
        -------
        SolveResult
            The result, checked for integrality (``_checked``).
        """
        if np.any(model.lb > model.ub):        # as ScipSolver: nothing to extend after it
            return ScipSolver().solve(model, opts)
        result, self.m, self.cols, self.watch = _scip_fresh(model, opts)
        self.rows, self.sos = model.num_rows, len(model.sos1)
        return _checked(model, result)

    def extend(self, model: MilpModel, opts: SolveOptions) -> SolveResult:
        """Add ``model``'s columns and rows beyond the last model's, then solve.

        Parameters
        ----------
        model : MilpModel
            A model that only appends columns and rows (no quadratic cost, SOS1 set or
            branching priority) to the one solved last.
        opts : SolveOptions
            Limits and settings of the solve.

        Returns
        -------
        SolveResult
            The result, checked for integrality (``_checked``).

        Raises
        ------
        ValueError
            When no model was solved before, or ``model`` does not extend it (a bug of the
            caller, not a user's error).
        """
        from pyscipopt import quicksum
        from pyscipopt.scip import ExprCons
        m, n = self.m, len(self.cols)
        if m is None:
            raise ValueError("ScipSession.extend: no model was solved before")
        if (model.num_vars < n or model.num_rows < self.rows or np.any(model.q[n:])
                or len(model.sos1) != self.sos or model.priority is not None
                and np.any(model.priority[n:])):
            raise ValueError("ScipSession.extend: the model does not extend the last one")
        m.freeTransform()
        for j in range(n, model.num_vars):
            lb, ub = model.lb[j], model.ub[j]
            kind = ("B" if lb == 0 and ub == 1 else "I") if model.integer[j] else "C"
            self.cols.append(m.addVar(f"c{j}", kind, None if np.isneginf(lb) else lb,
                                      None if np.isposinf(ub) else ub, float(model.c[j])))
        A = model.A.tocsr()[self.rows:]
        for i in range(A.shape[0]):
            lo, hi = model.row_lo[self.rows + i], model.row_hi[self.rows + i]
            a, b = A.indptr[i], A.indptr[i + 1]
            expr = quicksum(v * self.cols[k] for k, v in zip(A.indices[a:b].tolist(),
                                                                A.data[a:b].tolist(),
                                                                strict=True))
            m.addCons(ExprCons(expr, lhs=None if np.isneginf(lo) else lo,
                               rhs=None if np.isposinf(hi) else hi), f"r{self.rows + i}")
        self.rows = model.num_rows
        try:
            return _checked(model, _scip_run(m, self.cols, self.watch, opts))
        except ScipFault as fault:         # the whole model again, on a new SCIP model
            result = self.solve(model, opts)
            return replace(result, notes=(f"SCIP failed in this lazy round ({fault}); the "
                                          "round was solved again on a new model",)
                           + result.notes)


def scip_stats(m: Model) -> dict[str, float | None]:
    """Report what a finished SCIP solve did.

    Parameters
    ----------
    m : pyscipopt.Model
        The solved model.

    Returns
    -------
    dict of str to float or None
        "nodes" (branch-and-bound nodes), "lp_iterations", "root_bound" (the root node's
        dual bound, where the search started from; None when infinite) and
        "presolve_seconds" (s).
    """
    root = m.getDualboundRoot()
    return {"nodes": int(m.getNNodes()), "lp_iterations": int(m.getNLPIterations()),
            "root_bound": float(root) if abs(root) < SCIP_INF else None,
            "presolve_seconds": float(m.getPresolvingTime())}


def scip_version(m: Model) -> str:
    """Return SCIP's and PySCIPOpt's versions: what a plan records to be reproduced.

    Parameters
    ----------
    m : pyscipopt.Model
        A model of the SCIP library in use.

    Returns
    -------
    str
        e.g. "SCIP 10.0.0 (PySCIPOpt 6.3.0)".
    """
    import pyscipopt
    return (f"SCIP {m.getMajorVersion()}.{m.getMinorVersion()}.{m.getTechVersion()} "
            f"(PySCIPOpt {pyscipopt.__version__})")


def scip_model(model: MilpModel, verbose: bool = False) -> tuple[Model, list[Variable]]:
    """Make a ``pyscipopt.Model`` of ``model`` and its variables in column order.

    Read from ``mps_text`` (a temporary file: SCIP reads problems from files only), then
    the SOS1 sets (weights 1, 2, .. in each set's order) and the branching priorities
    added.

    Parameters
    ----------
    model : MilpModel
        The model.
    verbose : bool
        Show SCIP's log (on stderr).

    Returns
    -------
    m : pyscipopt.Model
        SCIP's model.
    cols : list of pyscipopt.Variable
        Its variable of each column j (named c<j>), in column order.
    """
    from pyscipopt import Model
    m = Model()
    if not verbose:
        m.hideOutput()
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "model.mps")
        with open(path, "w", encoding="ascii") as fh:
            fh.write(mps_text(model))
        with _stdout_to_stderr(verbose):
            m.readProblem(path)
    named: dict[int, Variable] = {}
    for v in m.getVars():        # SCIP lists them by type (binaries first); column j is c<j>
        name = v.name            # (a quadratic objective adds SCIP's own epigraph variable)
        if name[0] == "c" and name[1:].isdigit():
            named[int(name[1:])] = v
    cols = [named[j] for j in range(model.num_vars)]   # mps_text writes every column
    for g in model.sos1:
        m.addConsSOS1([cols[i] for i in g], weights=list(range(1, len(g) + 1)))
    if model.priority is not None:
        for i in np.flatnonzero(model.priority):
            m.chgVarBranchPriority(cols[i], int(model.priority[i]))
    return m, cols


def scip_status(st: str, has_x: bool, interrupted: bool = False) -> Status:
    """Map the end of a SCIP solve onto ``Status``.

    Parameters
    ----------
    st : str
        The status it ended with (``Model.getStatus``).
    has_x : bool
        It has a feasible solution.
    interrupted : bool
        Ctrl-C was pressed during it (see ``highs_status``).

    Returns
    -------
    Status
        The status; a gap or other limit with a solution is FEASIBLE, not OPTIMAL.
    """
    if interrupted or st == "userinterrupt":
        return Status.INTERRUPTED
    if st == "optimal":
        return Status.OPTIMAL
    if st == "infeasible":
        return Status.INFEASIBLE
    if st in ("timelimit", "gaplimit", "nodelimit", "totalnodelimit", "stallnodelimit",
              "sollimit", "bestsollimit", "restartlimit", "primallimit", "duallimit"):
        # a gap limit is not a proof of optimality: the plan is feasible, with its gap
        return Status.FEASIBLE if has_x else Status.TIME_LIMIT
    return Status.ERROR     # unbounded, inforunbd (not possible here), memlimit, unknown


class _stdout_to_stderr:
    """While active (and ``on``), what C code writes to file descriptor 1 goes to 2.

    The solver's log (``--verbose``) must not mix into the report on stdout.
    """

    def __init__(self, on: bool):
        self.on = on
        self.saved: int | None = None     #: the saved file descriptor 1, while active

    def __enter__(self) -> _stdout_to_stderr:
        if self.on:
            sys.stdout.flush()
            self.saved = os.dup(1)
            os.dup2(2, 1)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.saved is not None:
            os.dup2(self.saved, 1)
            os.close(self.saved)
            self.saved = None


def _scip_events(watch: _Watch) -> Eventhdlr:
    """Make SCIP's event handler, which stops the solve on Ctrl-C and reports progress.

    On each solved LP and node, and each new incumbent, it stops the solve once Ctrl-C
    was pressed (``Model.interruptSolve``) and reports progress (both as ``watch`` says
    for the solve under way). These callbacks are also where Python gets to run the
    SIGINT handler.
    """
    from pyscipopt import SCIP_EVENTTYPE, Eventhdlr
    events = (SCIP_EVENTTYPE.NODESOLVED | SCIP_EVENTTYPE.BESTSOLFOUND
              | SCIP_EVENTTYPE.LPSOLVED | SCIP_EVENTTYPE.PRESOLVEROUND)

    def finite(v: float) -> float | None:
        return v if abs(v) < SCIP_INF else None

    class ScipEvents(Eventhdlr):
        def eventinit(self) -> None:
            self.model.catchEvent(events, self)

        def eventexit(self) -> None:
            self.model.dropEvent(events, self)

        def eventexec(self, event: Event) -> None:
            m = self.model
            if watch.stop is not None and watch.stop.requested:
                m.interruptSolve()
            elif watch.report:
                watch.report(m.getSolvingTime(), finite(m.getPrimalbound()),
                             m.getDualbound(), finite(m.getGap()))
    return ScipEvents()


#: the adapters, by name: one per ``stlplan.milp.registry.SOLVERS`` entry
ADAPTERS: dict[str, type[MilpSolver]] = {c.name: c for c in (ScipSolver, HighsSolver)}


def solve(model: MilpModel, solver: str, opts: SolveOptions) -> SolveResult:
    """Solve with the named solver; a result whose binaries are fractional is an error.

    Parameters
    ----------
    model : MilpModel
        The model.
    solver : str
        A ``SOLVERS`` name ("scip", "highs").
    opts : SolveOptions
        Limits and settings of the solve.

    Returns
    -------
    SolveResult
        The result, with Status.ERROR when its solution has a fractional binary or
        breaks an SOS1 set (``_checked``).

    Raises
    ------
    StlplanError
        When the solver is unknown or not installed.
    """
    info, cls = SOLVERS.get(solver), ADAPTERS.get(solver)
    if info is None or cls is None:
        raise StlplanError(f"unknown solver {solver!r}; expected one of {', '.join(SOLVERS)}")
    if not info.available():
        raise StlplanError(f"solver {solver} is not installed (pip install "
                           f"{info.distribution}; see `stlplan doctor`)")
    return _checked(model, cls().solve(model, opts))


def _checked(model: MilpModel, result: SolveResult) -> SolveResult:
    """Return ``result``, an error when its solution is not integral (``_integral``).

    That is, when it has a fractional binary or breaks an SOS1 set; its pool keeps only
    the solutions that do neither.
    """
    if result.x is not None and not _integral(model, result.x):
        return replace(result, status=Status.ERROR)
    return replace(result, pool=tuple(p for p in result.pool if _integral(model, p[1])))
