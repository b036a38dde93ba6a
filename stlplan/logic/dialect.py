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
    """The temporal logic a formula is written in; decides which atoms and intervals it may use.

    ``STL`` allows predicates over real signals and any interval; ``MTL`` propositions
    and region membership only; ``MITL`` as MTL with non-punctual intervals only
    (Alur, Feder, Henzinger 1996). The value is the upper-case name used in mission
    files and by ``--dialect``.

    Examples
    --------
    >>> Dialect.of("mitl")
    <Dialect.MITL: 'MITL'>
    """

    STL = "STL"
    MTL = "MTL"
    MITL = "MITL"

    @classmethod
    def of(cls, value: Dialect | str) -> Dialect:
        """Return the dialect named ``value`` (any case), or ``value`` if it is one.

        Parameters
        ----------
        value : Dialect or str
            A dialect, or its name: ``"STL"``, ``"MTL"`` or ``"MITL"`` in any case.

        Returns
        -------
        Dialect
            The dialect.

        Raises
        ------
        SpecError
            If ``value`` names no dialect.
        """
        if isinstance(value, Dialect):
            return value
        try:
            return cls(value.upper())
        except ValueError:
            raise SpecError(f"unknown dialect {value!r}; expected STL, MTL or MITL") from None


def check_dialect(formula: ast.Formula, dialect: Dialect) -> None:
    """Raise ``SpecError`` at the first node that ``dialect`` does not allow.

    Parameters
    ----------
    formula : Formula
        The parsed formula.
    dialect : Dialect
        The dialect it must belong to.

    Raises
    ------
    SpecError
        At the first predicate over real signals (MTL, MITL) or punctual interval
        (MITL), with its source location.
    """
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
