"""The three dialects and what each one allows.

- STL: predicates over real signals (linear inequalities, region membership,
  inter-agent distance), propositions, any interval (punctual ones included).
- MTL: propositions and region membership only; punctual intervals allowed.
- MITL: as MTL, but every interval must be non-punctual (a < b): MITL's
  decidability rests on it (Alur, Feder, Henzinger 1996), so ``F[2,2] A`` is refused.
"""

from __future__ import annotations

import enum

from stlplan.errors import SpecError
from stlplan.logic import ast


class Dialect(enum.Enum):
    STL = "STL"
    MTL = "MTL"
    MITL = "MITL"

    @classmethod
    def of(cls, value: Dialect | str) -> Dialect:
        if isinstance(value, Dialect):
            return value
        try:
            return cls(value.upper())
        except ValueError:
            raise SpecError(f"unknown dialect {value!r}; expected STL, MTL or MITL") from None


def check_dialect(formula: ast.Formula, dialect: Dialect) -> None:
    """Raise ``SpecError`` at the first node that ``dialect`` does not allow."""
    if dialect is Dialect.STL:
        return
    for node in ast.walk(formula):
        if isinstance(node, (ast.LinPred, ast.Dist)):
            raise SpecError(f"{dialect.value} formulas are over propositions; a predicate over "
                            "real signals needs dialect STL", node.loc)
        interval = getattr(node, "interval", None)
        if dialect is Dialect.MITL and interval is not None and interval.punctual:
            raise SpecError(
                f"punctual interval [{interval.lo:g}, {interval.hi:g}] is not allowed in MITL",
                interval.loc or node.loc,
                hint="MITL requires non-singular intervals (a < b) to stay decidable; "
                     "widen the interval or use dialect MTL")
