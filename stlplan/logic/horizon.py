"""How far into the future a formula looks.

The horizon of phi is the largest offset (from the current sample) of a sample that
phi's value depends on, counting only the lower bound of an unbounded operator:
that operator uses every sample up to the end of the trace or mission horizon,
whatever its length. ``F[0,2] G[0,3] a`` has horizon 5; ``X a`` one step.
"""

from __future__ import annotations

from stlplan.errors import SpecError
from stlplan.logic import ast


def horizon_steps(f: ast.Formula, dt: float) -> int:
    """Compute the horizon of ``f`` in samples of period ``dt``.

    Parameters
    ----------
    f : Formula
        The formula.
    dt : float
        Sampling period (time units).

    Returns
    -------
    int
        The largest sample offset ``f``'s value at a sample depends on (an unbounded
        operator counts its lower bound only).

    Raises
    ------
    SpecError
        If an interval bound is not a multiple of ``dt``.

    Examples
    --------
    >>> from stlplan import parse_formula
    >>> horizon_steps(parse_formula("F[0,2] G[0,3] a"), 0.5)
    10
    """
    match f:
        case ast.Next(c):
            return 1 + horizon_steps(c, dt)
        case ast.Eventually(i, c) | ast.Always(i, c):
            a, b = i.steps(dt)
            return (a if b is None else b) + horizon_steps(c, dt)
        case ast.Until(i, l, r) | ast.Release(i, l, r):
            a, b = i.steps(dt)
            return (a if b is None else b) + max(horizon_steps(l, dt), horizon_steps(r, dt))
    return max((horizon_steps(c, dt) for c in ast.children(f)), default=0)


def horizon_time(f: ast.Formula, dt: float | None = None) -> float:
    """Compute the horizon of ``f`` in time units.

    Parameters
    ----------
    f : Formula
        The formula.
    dt : float, optional
        Sampling period (time units); needed only if ``f`` contains ``X``, which counts
        one step of ``dt``.

    Returns
    -------
    float
        The horizon (time units).

    Raises
    ------
    SpecError
        If ``f`` contains ``X`` and ``dt`` is not given.

    Examples
    --------
    >>> from stlplan import parse_formula
    >>> horizon_time(parse_formula("F[0,2] G[0,3] a"))
    5.0
    """
    match f:
        case ast.Next(c):
            if dt is None:
                raise SpecError("the horizon of a formula with X (next) depends on the time "
                                "step; give dt", f.loc)
            return dt + horizon_time(c, dt)
        case ast.Eventually(i, c) | ast.Always(i, c):
            return (i.hi if i.bounded else i.lo) + horizon_time(c, dt)
        case ast.Until(i, l, r) | ast.Release(i, l, r):
            return (i.hi if i.bounded else i.lo) + max(horizon_time(l, dt), horizon_time(r, dt))
    return max((horizon_time(c, dt) for c in ast.children(f)), default=0.0)
