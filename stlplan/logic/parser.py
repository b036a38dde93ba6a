"""Parsing formulas: grammars/formula.lark (LALR) and a lark Transformer to the AST.

``FormulaBuilder`` is also merged into the mission parser (mission.lark imports
the formula grammar), so a formula means the same inside a mission file and on
the command line.
"""

from __future__ import annotations

import math

from lark import Token, Transformer, v_args
from lark.exceptions import VisitError

from stlplan.errors import SpecError, StlplanError
from stlplan.grammars_loader import parser
from stlplan.logic import ast
from stlplan.logic.dialect import Dialect, check_dialect
from stlplan.source import Loc, loc_of
from stlplan.syntax import FORMULA_MISTAKES, parse_or_raise

_CMP = {"≤": "<=", "≥": ">="}

#: Words the formula grammar reserves: they cannot name a signal, region or agent.
KEYWORDS = frozenset({"F", "G", "X", "U", "R", "in", "dist", "not", "and", "or", "true", "false",
                      "inf", "iff", "implies", "next", "eventually", "always", "until",
                      "release"})


def finite(tok, loc: Loc | None) -> float:
    """A number token as a float; a literal too large for a float is an error, not inf."""
    value = float(tok)
    if not math.isfinite(value):
        raise SpecError(f"the number {str(tok)[:20]} is too large", loc,
                        hint="write `inf` for an unbounded interval")
    return value


@v_args(meta=True, inline=True)
class FormulaBuilder(Transformer):
    """Lark parse tree -> ``stlplan.logic.ast`` nodes, each with its source ``Loc``."""

    def __init__(self, file: str, text: str):
        super().__init__()
        self.file, self.text = file, text

    def _loc(self, meta) -> Loc | None:
        return loc_of(meta, self.file, self.text)

    def _name(self, tok: Token, meta) -> str:
        """A user's name; a reserved word in a place where the grammar took it for a
        name (``U``, ``R``, ``inf``) is refused here."""
        name = str(tok)
        if name in KEYWORDS:
            raise SpecError(f"{name!r} is a keyword and cannot be used as a name",
                            loc_of(tok, self.file, self.text) or self._loc(meta))
        return name

    # -- atoms
    def true(self, meta):
        return ast.Const(True, loc=self._loc(meta))

    def false(self, meta):
        return ast.Const(False, loc=self._loc(meta))

    def prop(self, meta, name):
        return ast.Prop(self._name(name, meta), loc=self._loc(meta))

    def signal(self, meta, first, second, index):
        k = None if index is None else int(index)
        if second is None:
            return ast.Var(self._name(first, meta), None, k)
        return ast.Var(self._name(second, meta), self._name(first, meta), k)

    def agent_signal(self, meta, name, agent):
        """``name(agent)``: the agent's derived signal, the same as ``agent.name``."""
        return ast.Var(self._name(name, meta), self._name(agent, meta))

    def scaled(self, meta, number, var):
        return [(finite(number, self._loc(meta)), var)]

    def constant(self, meta, number):
        return [(finite(number, self._loc(meta)), None)]

    def neg(self, meta, term):
        return [(-c, v) for c, v in (term if isinstance(term, list) else [(1.0, term)])]

    def sum(self, meta, *items):
        """A linear expression as ({var: coefficient} in order of appearance, constant)."""
        coefs: dict[ast.Var, float] = {}
        const = 0.0
        sign = 1.0
        for item in items:
            if isinstance(item, Token):  # ADDOP
                sign = -1.0 if item == "-" else 1.0
                continue
            for c, v in item if isinstance(item, list) else [(1.0, item)]:
                if v is None:
                    const += sign * c
                else:
                    coefs[v] = coefs.get(v, 0.0) + sign * c
            sign = 1.0
        return coefs, const

    def comparison(self, meta, lhs, op, rhs):
        (lc, lk), (rc, rk) = lhs, rhs
        coefs = dict(lc)
        for v, c in rc.items():
            coefs[v] = coefs.get(v, 0.0) - c
        terms = tuple((c, v) for v, c in coefs.items() if c != 0.0)
        return ast.LinPred(terms, _CMP.get(str(op), str(op)), rk - lk, loc=self._loc(meta))

    def dist_atom(self, meta, a, b, op, rhs):
        coefs, const = rhs
        if coefs:
            raise SpecError("dist(a, b) is compared with a number, not a signal", self._loc(meta))
        return ast.Dist(self._name(a, meta), self._name(b, meta), _CMP.get(str(op), str(op)),
                        const, loc=self._loc(meta))

    def region_atom(self, meta, first, second, buffer):
        first = self._name(first, meta)
        agent, region = (None, first) if second is None else (first, self._name(second, meta))
        grow = 0.0 if buffer is None else finite("".join(str(buffer).split()), self._loc(meta))
        return ast.InRegion(region, agent, grow, loc=self._loc(meta))

    # -- operators
    def interval(self, meta, lo, hi):
        loc = self._loc(meta)

        def value(tok: Token) -> float:
            return math.inf if tok.type.endswith("INF") else finite(tok, loc)
        a, b = value(lo), value(hi)
        if math.isinf(a):
            raise SpecError("an interval's lower bound must be finite", loc)
        if a > b:
            raise SpecError(f"empty interval [{a:g}, {b:g}]: the lower bound exceeds the upper",
                            loc, hint="write [a, b] with a <= b")
        return ast.Interval(a, b, loc=loc)

    def not_(self, meta, child):
        return ast.Not(child, loc=self._loc(meta))

    def next_(self, meta, child):
        return ast.Next(child, loc=self._loc(meta))

    def eventually(self, meta, interval, child):
        return ast.Eventually(interval or ast.Interval(), child, loc=self._loc(meta))

    def always(self, meta, interval, child):
        return ast.Always(interval or ast.Interval(), child, loc=self._loc(meta))

    def until(self, meta, lhs, interval, rhs):
        return ast.Until(interval or ast.Interval(), lhs, rhs, loc=self._loc(meta))

    def release(self, meta, lhs, interval, rhs):
        return ast.Release(interval or ast.Interval(), lhs, rhs, loc=self._loc(meta))

    def conj(self, meta, *args):
        return ast.And(tuple(args), loc=self._loc(meta))

    def disj(self, meta, *args):
        return ast.Or(tuple(args), loc=self._loc(meta))

    def implies(self, meta, lhs, rhs):
        return ast.Implies(lhs, rhs, loc=self._loc(meta))

    def iff(self, meta, lhs, rhs):
        return ast.Iff(lhs, rhs, loc=self._loc(meta))


def transform(builder: Transformer, tree):
    """Run a transformer, letting our own errors through unwrapped."""
    try:
        return builder.transform(tree)
    except VisitError as exc:
        if isinstance(exc.orig_exc, StlplanError):
            raise exc.orig_exc from None
        raise


def parse_formula(text: str, dialect: Dialect | str = Dialect.STL, *,
                  file: str = "<formula>") -> ast.Formula:
    """Parse a formula and check it against ``dialect``.

    Examples
    --------
    >>> parse_formula("G[0,10] (x >= 0.5 -> F[0,2] y <= -1)")  # doctest: +ELLIPSIS
    Always(interval=Interval(lo=0.0, hi=10.0), child=Implies(...))

    Raises ``SpecSyntaxError`` (with file:line:col) on text outside the grammar and
    ``SpecError`` on a formula the dialect forbids.
    """
    tree = parse_or_raise(parser("formula", "formula"), text, file, FORMULA_MISTAKES)
    formula = transform(FormulaBuilder(file, text), tree)
    check_dialect(formula, Dialect.of(dialect))
    return formula
