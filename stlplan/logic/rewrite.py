"""Rewrites of the formula tree that the planners and the monitor rely on."""

from __future__ import annotations

import math
from dataclasses import replace

from stlplan.errors import StlplanError
from stlplan.logic import ast

_FLIP: dict[str, ast.Comparison] = {"<=": ">", "<": ">=", ">=": "<", ">": "<="}


def desugar(f: ast.Formula) -> ast.Formula:
    """Remove ``->`` and ``<->``, keeping every other node.

    ``a -> b`` becomes ``!a | b``, ``a <-> b`` becomes ``(!a | b) & (!b | a)``.

    Parameters
    ----------
    f : Formula
        The formula to rewrite (not modified).

    Returns
    -------
    Formula
        An equivalent formula without ``Implies`` or ``Iff`` nodes; their ``Loc`` is kept
        on the node that replaces them.
    """
    match f:
        case ast.Implies(a, b):
            return ast.Or((ast.Not(desugar(a)), desugar(b)), loc=f.loc)
        case ast.Iff(a, b):
            da, db = desugar(a), desugar(b)
            return ast.And((ast.Or((ast.Not(da), db)), ast.Or((ast.Not(db), da))), loc=f.loc)
    return ast.map_children(f, desugar)


def nnf(f: ast.Formula) -> ast.Formula:
    """Rewrite ``f`` to negation normal form, keeping its robustness at every sample.

    Negation is left only directly above region membership and propositions, and
    ``->``/``<->`` are removed: ``!(x <= c)`` becomes ``x > c``, ``!F[a,b] p`` becomes
    ``G[a,b] !p``, ``!(p U q)`` becomes ``!p R !q``, ``!X p`` becomes ``X !p``.

    Parameters
    ----------
    f : Formula
        The formula.

    Returns
    -------
    Formula
        An equivalent formula (equal robustness at every sample) in negation normal form.

    Examples
    --------
    >>> from stlplan import parse_formula, to_text
    >>> to_text(nnf(parse_formula("!F[0,2] (x <= 1 & p)")))
    'G[0, 2] (x > 1 | !p)'
    """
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
            junction = ast.Or if negate else ast.And
            return junction(tuple(_nnf(a, negate) for a in args), loc=f.loc)
        case ast.Or(args):
            junction = ast.And if negate else ast.Or
            return junction(tuple(_nnf(a, negate) for a in args), loc=f.loc)
        case ast.Next(c):
            return replace(f, child=_nnf(c, negate))
        case ast.Eventually(i, c):
            temporal = ast.Always if negate else ast.Eventually
            return temporal(i, _nnf(c, negate), loc=f.loc)
        case ast.Always(i, c):
            temporal = ast.Eventually if negate else ast.Always
            return temporal(i, _nnf(c, negate), loc=f.loc)
        case ast.Until(i, a, b):
            binary = ast.Release if negate else ast.Until
            return binary(i, _nnf(a, negate), _nnf(b, negate), loc=f.loc)
        case ast.Release(i, a, b):
            binary = ast.Until if negate else ast.Release
            return binary(i, _nnf(a, negate), _nnf(b, negate), loc=f.loc)
    return f


#: the state names that are planar position coordinates (metres): the only signals
#: the epsilon-tube (a disc of radius epsilon about each sample's x, y) bounds
POSITION_STATES = ("x", "y")


def robustify(f: ast.Formula, epsilon: float) -> ast.Formula:
    """Strengthen ``f`` so that every trajectory within ``epsilon`` of a model satisfies ``f``.

    Every region that must be entered is shrunk by
    ``epsilon`` metres, every region that must be avoided is grown by it, every
    ``dist(a, b) >= c`` becomes ``>= c + 2 epsilon`` (``<= c``: ``<= c - 2 epsilon``; both
    agents may be off by epsilon), and every linear predicate on planar positions only,
    ``sum_i c_i p_i >= r`` with each p_i an agent's ``x`` or ``y``, becomes
    ``>= r + epsilon * sum_agents ||(c_x, c_y)||`` (Cauchy-Schwarz: a displacement of at
    most epsilon of each agent's (x, y) moves the left side by at most that much).

    The promise: any trajectory whose planar position (x, y) stays, at every sample,
    within ``epsilon`` (Euclidean) of that of a trajectory satisfying the result, with
    the other signals equal, satisfies ``f`` (the epsilon-tube argument of Maity and
    Baras; Lindemann et al. 2018). It covers ``in``, ``!in``, ``dist`` and linear
    predicates on x, y; a linear predicate on any other signal (velocity, height, angle)
    is kept as written and NOT covered (``uncovered`` lists them). The shapes are
    buffered with shapely when the formula is evaluated (``InRegion.buffer``).

    Parameters
    ----------
    f : Formula
        The formula.
    epsilon : float
        Tube radius (metres), finite and >= 0.

    Returns
    -------
    Formula
        The epsilon-robust formula, in negation normal form.

    Raises
    ------
    StlplanError
        If ``epsilon`` is negative, infinite or NaN.

    References
    ----------
    The epsilon-robust formulas of Maity and Baras, as used by Lindemann, Maity, Baras,
    Dimarogonas (CDC 2018); docs/design.md "Seed missions", item 3.

    Examples
    --------
    >>> from stlplan import parse_formula, to_text
    >>> to_text(robustify(parse_formula("dist(a, b) >= 1"), 0.25))
    'dist(a, b) >= 1.5'
    """
    if not (0 <= epsilon < math.inf):
        raise StlplanError(f"epsilon must be a finite number of metres >= 0, got {epsilon:g}")
    return _robust(nnf(f), epsilon)


def uncovered(f: ast.Formula) -> tuple[ast.LinPred, ...]:
    """List the predicates of ``f`` that the epsilon-robust promise does not cover.

    Those are the linear predicates with a term that is not a planar position
    (``POSITION_STATES``): ``robustify`` keeps them as written.

    Parameters
    ----------
    f : Formula
        The formula to search.

    Returns
    -------
    tuple of LinPred
        Those predicates, in the order they occur (duplicates kept).
    """
    if isinstance(f, ast.LinPred):
        return () if _on_positions(f) else (f,)
    return tuple(p for c in ast.children(f) for p in uncovered(c))


def _on_positions(f: ast.LinPred) -> bool:
    return all(v.name in POSITION_STATES and v.index is None for _, v in f.terms)


def _robust(f: ast.Formula, eps: float) -> ast.Formula:
    match f:
        case ast.InRegion():
            return replace(f, buffer=f.buffer - eps)
        case ast.Not(ast.InRegion() as r):
            return replace(f, child=replace(r, buffer=r.buffer + eps))
        case ast.Dist(op=op):
            return replace(f, rhs=f.rhs + (2 * eps if op in (">=", ">") else -2 * eps))
        case ast.LinPred(terms, op, rhs) if _on_positions(f):
            norms: dict[str | None, list[float]] = {}
            for c, v in terms:                 # per agent: its coefficients of x and y
                per = norms.setdefault(v.agent, [0.0, 0.0])
                per[POSITION_STATES.index(v.name)] += c
            shift = eps * sum(math.hypot(*cs) for cs in norms.values())
            return replace(f, rhs=rhs + (shift if op in (">=", ">") else -shift))
        case ast.Not():
            return f
    return ast.map_children(f, lambda c: _robust(c, eps))


def scale_time(f: ast.Formula, factor: float) -> ast.Formula:
    """Scale every time interval [a, b] of ``f``'s operators to [factor a, factor b].

    That is what "a longer mission" means for a formula whose windows are part of the
    task, e.g. doubling both the horizon and every deadline.

    Parameters
    ----------
    f : Formula
        The formula whose intervals are scaled (not modified).
    factor : float
        The scale factor (dimensionless; > 0 keeps every interval well formed).

    Returns
    -------
    Formula
        A copy of ``f`` with every interval bound multiplied by ``factor`` (unbounded
        ones stay unbounded).
    """
    g = ast.map_children(f, lambda c: scale_time(c, factor))
    interval = getattr(g, "interval", None)
    if interval is None:
        return g
    return replace(g, interval=replace(interval, lo=interval.lo * factor,
                                       hi=interval.hi * factor))


def promise(f: ast.Formula, epsilon: float) -> str:
    """State what planning for ``robustify(f, epsilon)`` guarantees, as one sentence.

    The sentence names the predicates of ``f`` it does not cover (README,
    "Epsilon-robust plans").

    Parameters
    ----------
    f : Formula
        The formula as written (before ``robustify``).
    epsilon : float
        The robustness margin, in metres.

    Returns
    -------
    str
        The guarantee, with the uncovered predicates listed after ``NOT covered``.
    """
    from stlplan.logic.printer import to_text
    text = (f"any trajectory whose x, y stay within {epsilon:g} m of the plan's at every "
            "sample (other signals equal) satisfies the regions, obstacles, distances and "
            "linear predicates on x, y of the formula")
    missed = dict.fromkeys(to_text(p) for p in uncovered(f))
    if missed:
        text += "; NOT covered (kept as written): " + ", ".join(missed)
    return text


def next_as_always(c: ast.Formula, dt: float) -> ast.Formula:
    """Return ``X c`` on a mission's grid: ``G[dt,dt] c``, c one mission step dt later.

    Parameters
    ----------
    c : Formula
        The operand of ``X``.
    dt : float
        The mission's time step (time units).

    Returns
    -------
    Formula
        ``G[dt,dt] c``.
    """
    return ast.Always(ast.Interval(dt, dt), c, loc=getattr(c, "loc", None))


def next_as_shift(f: ast.Formula, dt: float) -> ast.Formula:
    """Replace every ``X c`` in ``f`` by ``G[dt,dt] c``: X's meaning on the mission's grid.

    The mission's time grid has sample k at k dt; made explicit for dense traces (on
    which the monitor's X would step one dense sample instead).

    Parameters
    ----------
    f : Formula
        The formula.
    dt : float
        The mission's time step (time units).

    Returns
    -------
    Formula
        The formula without ``X``.
    """
    f = ast.map_children(f, lambda c: next_as_shift(c, dt))
    return next_as_always(f.child, dt) if isinstance(f, ast.Next) else f
