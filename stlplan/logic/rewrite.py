"""Rewrites of the formula tree that the planners and the monitor rely on."""

from __future__ import annotations

from dataclasses import replace

from stlplan.logic import ast

_FLIP = {"<=": ">", "<": ">=", ">=": "<", ">": "<="}


def desugar(f: ast.Formula) -> ast.Formula:
    """Remove ``->`` and ``<->``: ``a -> b`` is ``!a | b``, ``a <-> b`` is
    ``(!a | b) & (!b | a)``. Every other node is kept."""
    match f:
        case ast.Implies(a, b):
            return ast.Or((ast.Not(desugar(a)), desugar(b)), loc=f.loc)
        case ast.Iff(a, b):
            da, db = desugar(a), desugar(b)
            return ast.And((ast.Or((ast.Not(da), db)), ast.Or((ast.Not(db), da))), loc=f.loc)
    return ast.map_children(f, desugar)


def nnf(f: ast.Formula) -> ast.Formula:
    """Negation normal form: negation only directly above region membership and
    propositions; ``->``/``<->`` removed. Robustness is unchanged at every sample:
    ``!(x <= c)`` becomes ``x > c``, ``!F[a,b] p`` becomes ``G[a,b] !p``,
    ``!(p U q)`` becomes ``!p R !q``, ``!X p`` becomes ``X !p``."""
    return _nnf(desugar(f), negate=False)


def _nnf(f: ast.Formula, negate: bool) -> ast.Formula:
    match f:
        case ast.Not(c):
            return _nnf(c, not negate)
        case ast.Const(v):
            return replace(f, value=v != negate)
        case ast.LinPred(op=op) if negate:
            return replace(f, op=_FLIP[op])
        case ast.Dist(op=op) if negate:
            return replace(f, op=_FLIP[op])
        case ast.Prop() | ast.InRegion():
            return ast.Not(f, loc=f.loc) if negate else f
        case ast.And(args):
            kind = ast.Or if negate else ast.And
            return kind(tuple(_nnf(a, negate) for a in args), loc=f.loc)
        case ast.Or(args):
            kind = ast.And if negate else ast.Or
            return kind(tuple(_nnf(a, negate) for a in args), loc=f.loc)
        case ast.Next(c):
            return replace(f, child=_nnf(c, negate))
        case ast.Eventually(i, c):
            kind = ast.Always if negate else ast.Eventually
            return kind(i, _nnf(c, negate), loc=f.loc)
        case ast.Always(i, c):
            kind = ast.Eventually if negate else ast.Always
            return kind(i, _nnf(c, negate), loc=f.loc)
        case ast.Until(i, a, b):
            kind = ast.Release if negate else ast.Until
            return kind(i, _nnf(a, negate), _nnf(b, negate), loc=f.loc)
        case ast.Release(i, a, b):
            kind = ast.Until if negate else ast.Release
            return kind(i, _nnf(a, negate), _nnf(b, negate), loc=f.loc)
    return f


def robustify(f: ast.Formula, epsilon: float) -> ast.Formula:
    """The epsilon-robust formula: every region that must be entered is shrunk by
    ``epsilon`` metres, every region that must be avoided is grown by it, and every
    ``dist(a, b) >= c`` becomes ``>= c + 2 epsilon`` (both agents may be off by
    epsilon). Any trajectory whose positions stay within ``epsilon`` of one that
    satisfies the result satisfies ``f`` (the epsilon-tube argument of Maity and
    Baras; Lindemann et al. 2018). The shapes are buffered with shapely when the
    formula is evaluated (``InRegion.buffer``). Returned in negation normal form."""
    if epsilon < 0:
        raise ValueError("epsilon must be >= 0")
    return _robust(nnf(f), epsilon)


def _robust(f: ast.Formula, eps: float) -> ast.Formula:
    match f:
        case ast.InRegion():
            return replace(f, buffer=f.buffer - eps)
        case ast.Not(ast.InRegion() as r):
            return replace(f, child=replace(r, buffer=r.buffer + eps))
        case ast.Dist(op=op):
            return replace(f, rhs=f.rhs + (2 * eps if op in (">=", ">") else -2 * eps))
        case ast.Not():
            return f
    return ast.map_children(f, lambda c: _robust(c, eps))
