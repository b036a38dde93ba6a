"""Robustness bounds of a formula by interval arithmetic (part of ``FormulaEncoder``).

The encoder is in stlplan/milp/encode.py. rho is bounded above by the formula's bound
(a region's half-width, min over ``&``, max over ``|``), which lets the solver prove
optimality where it is attained and sizes every big-M.
"""

from __future__ import annotations

import numpy as np

from stlplan.logic import ast
from stlplan.milp.atoms import DIST_FACES, AtomRows


class RobustnessBounds(AtomRows):
    """``bounds(f)``: (least, greatest) robustness f can have over the state box."""

    bounds_memo: dict[ast.Formula, tuple[float, float]]

    def bounds(self, f: ast.Formula) -> tuple[float, float]:
        """Return the least and greatest robustness ``f`` can have over the state box.

        Memoised per formula (``bounds_memo``).

        Parameters
        ----------
        f : Formula
            A subformula of the NNF formula being encoded.

        Returns
        -------
        tuple of float
            (lo, hi) in the formula's robustness units (metres for region and distance
            atoms, signal units for linear predicates): every trajectory within the state
            box has robustness within [lo, hi].
        """
        if f not in self.bounds_memo:
            self.bounds_memo[f] = self._bounds(f)
        return self.bounds_memo[f]

    def _bounds(self, f: ast.Formula) -> tuple[float, float]:
        match f:
            case ast.Const(v):
                return (self.diameter, self.diameter) if v else (-self.diameter, -self.diameter)
            case ast.LinPred(terms, op, rhs):
                coefs, lbs, ubs, _ = self._linear(terms, op)
                sign = 1.0 if op in (">=", ">") else -1.0
                return (float(np.sum(np.where(coefs > 0, coefs * lbs, coefs * ubs))) - sign * rhs,
                        float(np.sum(np.where(coefs > 0, coefs * ubs, coefs * lbs))) - sign * rhs)
            case ast.InRegion(name, _, buffer):
                sb = self.m.regions[name].shape.bounds()
                return -self.diameter, max(0.0, 0.5 * min(sb[2] - sb[0], sb[3] - sb[1]) + buffer)
            case ast.Not(ast.InRegion(name, _, buffer)):
                sb = self.m.regions[name].shape.bounds()
                return -max(0.0, 0.5 * min(sb[2] - sb[0], sb[3] - sb[1]) + buffer), self.diameter
            case ast.Dist(_, _, op, d):
                if op in (">=", ">"):
                    return -d, self.diameter - d
                return d - self.diameter / np.cos(np.pi / DIST_FACES), d
            case ast.And(args) | ast.Or(args):
                kids = [self.bounds(a) for a in args]
                pick = min if isinstance(f, ast.And) else max
                hi = pick(k[1] for k in kids)
                if isinstance(f, ast.And):
                    hi = min(hi, opposed_bound(args))
                return pick(k[0] for k in kids), hi
        kids = [self.bounds(c) for c in ast.children(f)]
        return min(k[0] for k in kids), max(k[1] for k in kids)


def opposed_bound(args: tuple[ast.Formula, ...]) -> float:
    """Bound a conjunction by its opposed linear predicates: a.x + b1 and -a.x + b2.

    The smaller of two robustnesses that sum to b1 + b2 is at most (b1 + b2) / 2, so
    ``x >= 1 & x <= 2`` is at most 0.5 (what ``in(box(1, 2, ...))`` is bounded by; the
    box of a raw predicate form, as stlpy writes it, gets the bound its region would).

    Parameters
    ----------
    args : tuple of Formula
        The conjuncts.

    Returns
    -------
    float
        The least such (b1 + b2) / 2 over the pairs of opposed conjuncts; inf when there
        is none.

    Examples
    --------
    >>> x = ast.Var("x")
    >>> opposed_bound((ast.LinPred(((1.0, x),), ">=", 1.0), ast.LinPred(((1.0, x),), "<=", 2.0)))
    0.5
    """
    seen: dict[tuple, float] = {}
    best = np.inf
    for a in args:
        if not isinstance(a, ast.LinPred):
            continue
        sign = 1.0 if a.op in (">=", ">") else -1.0      # robustness sign (a.x) - sign rhs
        key = tuple(sorted((str(v), sign * c) for c, v in a.terms))
        anti = tuple(sorted((str(v), -sign * c) for c, v in a.terms))
        if anti in seen:
            best = min(best, 0.5 * (seen[anti] - sign * a.rhs))
        seen[key] = min(seen.get(key, np.inf), -sign * a.rhs)
    return float(best)
