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
    """The horizon of ``f`` in samples of period ``dt``; raises ``SpecError`` if an
    interval bound is not a multiple of ``dt``."""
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
    """The horizon of ``f`` in time units. A ``X`` counts one step of ``dt``, so a
    formula with ``X`` needs ``dt``."""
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
