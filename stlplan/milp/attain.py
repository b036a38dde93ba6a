"""Solve a robustness-maximising MILP by first asking for rho at its a priori bound.

Before it writes a row, the encoder bounds rho above (``FormulaEncoder.bound_rho``:
interval arithmetic over the reachable boxes, and the corridor bound), and every
big-M is sized by that bound. Where a plan reaches it (a plan that sits at the
centre of the region it must reach, of a stone it must cross, or of a key's room),
the model with rho pinned at the bound is a search for any plan, which presolving
shrinks and which ends at the first plan found: SteppingStones at T = 50 takes one
node instead of 25-73 (benchmarks/README.md, "Update 11"). Where no plan reaches it,
presolving usually proves so at once (0.02-0.1 s on NarrowPassage and
RandomMultitarget), and the model is solved as posed.

Why the pinned model's answer is the model's (P the model, v the pin, P' = P with
rho >= v): every solution of P outside P' has rho < v, so when P' has a solution
x' (rho(x') >= v), P's optimum is P''s; and P''s dual bound b' (>= rho(x')) bounds P
too, since P's other solutions stay below v <= b'. So a solution of P' is returned
with P''s status, bound and gap, each as valid for P. Only when P' has none is P
solved. This holds only when rho is the whole objective: the planner asks for the
pin then alone (``planner.bound_pin``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from stlplan.milp.model import MilpModel
from stlplan.milp.solvers import SolveResult
from stlplan.status import Status

#: the pinned attempt stops after this many branch-and-bound nodes (the plans found in
#: Update 11 took 1-335; an attempt that branches more is not a quick search, and the
#: model is then solved as posed) ...
PIN_NODES = 1000
#: ... or after this share of the time limit
PIN_SHARE = 0.5
#: the pin sits this far below the bound (relative, at least absolute for a bound
#: below 1), so a plan that reaches the bound up to the solvers' tolerances counts
PIN_TOLERANCE = 1e-7

#: runs one solve: (model, time limit s or None, node limit or None, seconds already
#: spent, for the progress reports) -> its result
Run = Callable[[MilpModel, float | None, int | None, float], SolveResult]


def pinned(model: MilpModel, rho: int, bound: float) -> MilpModel:
    """Return ``model`` with rho's lower bound raised to just below ``bound``.

    Parameters
    ----------
    model : MilpModel
        The model.
    rho : int
        The robustness column.
    bound : float
        rho's a priori upper bound (metres / signal units).

    Returns
    -------
    MilpModel
        The same model with rho >= bound - PIN_TOLERANCE max(1, |bound|) (never below
        rho's own lower bound).

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> m = MilpModel(np.array([-1.0]), np.array([0.0]), np.array([np.inf]),
    ...               np.array([False]), sp.csc_matrix((0, 1)), np.zeros(0), np.zeros(0),
    ...               np.zeros(1))
    >>> float(pinned(m, 0, 0.5).lb[0])
    0.4999999
    """
    lb = model.lb.copy()
    lb[rho] = max(lb[rho], pin_value(bound))
    return replace(model, lb=lb)


def pin_value(bound: float) -> float:
    """Return where rho is pinned for ``bound``: PIN_TOLERANCE below it (relative).

    Parameters
    ----------
    bound : float
        rho's a priori upper bound.

    Returns
    -------
    float
        bound - PIN_TOLERANCE max(1, |bound|).

    Examples
    --------
    >>> pin_value(2.0)
    1.9999998
    """
    return bound - PIN_TOLERANCE * max(1.0, abs(bound))


def solve_at_bound(model: MilpModel, rho: int, bound: float, run: Run,
                   time_limit: float | None) -> SolveResult:
    """Solve ``model`` (rho its whole objective) by first asking for rho at ``bound``.

    The pinned model first, for at most PIN_NODES nodes and PIN_SHARE of the time
    limit; its result when it has a solution or the user stopped it (the module
    docstring says why that result is the model's); else the model as posed, in the
    time left. Times, nodes and LP iterations are summed over both solves; the stats
    say how long the attempt took (``pin_seconds``) and whether it reached the bound
    (``pin_attained`` 1 or 0), and a note says what it found.

    Parameters
    ----------
    model : MilpModel
        The model; rho is its whole objective (minimised as -w rho, w > 0).
    rho : int
        The robustness column.
    bound : float
        rho's a priori upper bound, finite, above rho's lower bound.
    run : Run
        Runs one solve (see ``Run``).
    time_limit : float or None
        Seconds for both solves together (None: none).

    Returns
    -------
    SolveResult
        The result for ``model``.
    """
    budget = None if time_limit is None else PIN_SHARE * time_limit
    first = run(pinned(model, rho, bound), budget, PIN_NODES, 0.0)
    spent = first.seconds
    found = first.x is not None and first.status is not Status.ERROR
    if found or first.status is Status.INTERRUPTED:
        what = (f"a plan reaches rho's bound {bound:.6g} (to {PIN_TOLERANCE:g} relative), "
                "the bound rho has before any row, so it is optimal (the model was solved "
                "with rho pinned there)" if found else "no plan was found before Ctrl-C")
        return _with(first, spent, float(found),
                     (f"robustness asked at its bound first: {what}",))
    why = {Status.INFEASIBLE: "no plan reaches it", Status.ERROR: "the solver failed"}.get(
        first.status, f"no plan within {PIN_NODES} nodes or {PIN_SHARE:g} of the time limit")
    left = None if time_limit is None else time_limit - spent
    if left is not None and left <= 0:      # (a solver takes 0 s as no limit at all)
        return _with(replace(first, status=Status.TIME_LIMIT, bound=None, gap=None), spent,
                     0.0, (f"robustness asked at its bound {bound:.6g} first: {why}; the "
                           "time limit came before the model as posed was solved",))
    second = run(model, left, None, spent)
    stats = dict(second.stats)
    for key in ("nodes", "lp_iterations"):
        stats[key] = (first.stats.get(key) or 0.0) + (second.stats.get(key) or 0.0)
    out = replace(second, seconds=spent + second.seconds, stats=stats,
                  notes=first.notes + second.notes)
    return _with(out, spent, 0.0, (f"robustness asked at its bound {bound:.6g} first: {why} "
                                   f"({spent:.2f} s); then solved as posed",))


def _with(result: SolveResult, pin_seconds: float, attained: float,
          notes: tuple[str, ...]) -> SolveResult:
    """Return ``result`` with the attempt's stats and notes added."""
    stats = dict(result.stats)
    stats.update(pin_seconds=pin_seconds, pin_attained=attained)
    return replace(result, stats=stats, notes=result.notes + notes)
