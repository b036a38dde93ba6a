"""Hypothesis strategies shared by the logic tests: formulas built as ASTs (not
text), traces of real signals x, y, z and propositions p, q, and ASTs of the
shapes the parser can produce (for the printer round trip)."""

from __future__ import annotations

import functools
import os

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from stlplan.logic import ast
from stlplan.logic.trace import Trace
from tests.logic.reference import horizon

SIGNALS = ("x", "y", "z")
PROPS = ("p", "q")
VARS = tuple(ast.Var(s) for s in SIGNALS)
DTS = (1.0, 0.5, 0.25, 0.1)

# Every test with hypothesis uses these; examples counts are set per test, sized so
# that the whole logic suite runs in well under a minute on two cores. For a long
# hunt: STLPLAN_EXAMPLES_SCALE=20 pytest tests/logic
COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])
SCALE = float(os.environ.get("STLPLAN_EXAMPLES_SCALE", "1"))


def examples(n: int):
    """Hypothesis settings: ``n`` examples (times STLPLAN_EXAMPLES_SCALE), no deadline."""
    return settings(max_examples=max(1, round(n * SCALE)), **COMMON)


# ------------------------------------------------------------------ values

# A small grid makes ties (equal values, equal to a threshold) frequent.
GRID = (-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0)
values = st.one_of(st.sampled_from(GRID),
                   st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False))
coefficients = st.sampled_from((1.0, -1.0, 2.0, -0.5, 3.0))
thresholds = st.one_of(st.sampled_from(GRID), st.floats(-10, 10, allow_nan=False))


# ------------------------------------------------------------------ formulas

@functools.cache
def atoms() -> st.SearchStrategy[ast.Formula]:
    const = st.booleans().map(ast.Const)
    prop = st.sampled_from(PROPS).map(ast.Prop)
    lin = st.builds(
        lambda vs, cs, op, rhs: ast.LinPred(tuple(zip(cs, vs, strict=False)), op, rhs),
        st.lists(st.sampled_from(VARS), min_size=1, max_size=2, unique=True),
        st.lists(coefficients, min_size=2, max_size=2),
        st.sampled_from(("<=", "<", ">=", ">")),
        thresholds)
    return st.one_of(lin, lin, prop, const)


@functools.cache
def intervals(dt: float, flat: bool, max_lo: int = 3, max_width: int = 5,
              unbounded: bool = True) -> st.SearchStrategy[ast.Interval]:
    """Intervals on the dt grid. ``flat``: only [0, 0] and [0, inf) (horizon 0)."""
    if flat:
        return st.sampled_from((ast.Interval(0.0, 0.0), ast.Interval()))
    bounded = st.builds(lambda a, w: ast.Interval(a * dt, (a + w) * dt),
                        st.integers(0, max_lo), st.integers(0, max_width))
    if not unbounded:
        return bounded
    return st.one_of(bounded, bounded, st.integers(0, max_lo).map(lambda a: ast.Interval(a * dt)))


BOOLEAN_OPS = (ast.Not, ast.And, ast.Or, ast.Implies, ast.Iff)
TEMPORAL_OPS = (ast.Next, ast.Eventually, ast.Always, ast.Until, ast.Release)
ALL_OPS = BOOLEAN_OPS + TEMPORAL_OPS


_STOP = st.integers(0, 4)
_ARITY = st.integers(2, 3)


@functools.cache
def formulas(dt: float = 1.0, depth: int = 3, flat: bool = False, ops: tuple = ALL_OPS,
             max_lo: int = 3, max_width: int = 5, unbounded: bool = True,
             nested: bool = False) -> st.SearchStrategy[ast.Formula]:
    """A random formula over x, y, z, p, q of at most ``depth`` operator levels.

    Unless ``nested``, unbounded operators get operands of horizon 0 ("flat"): the
    simple case, where "ranges to the last sample" needs no further reading. With
    ``nested``, anything goes under them (an unbounded operator then ranges to the
    last sample where its operands are defined, see reference.py). ``flat`` formulas
    have horizon 0; ``unbounded=False`` leaves out [a, inf) intervals. Strategies are
    cached: building them costs far more than drawing from them.
    """
    return _formulas(dt, depth, flat, ops, max_lo, max_width, unbounded, nested)


@functools.cache
def _kinds(ops: tuple):
    return st.sampled_from(ops)


@st.composite
def _formulas(draw, dt, depth, flat, ops, max_lo, max_width, unbounded,
              nested) -> ast.Formula:
    if depth <= 0 or draw(_STOP) == 0:
        return draw(atoms())
    kind = draw(_kinds(ops))
    if flat and kind is ast.Next:
        kind = ast.Not

    def sub(fl: bool = flat):
        return draw(formulas(dt, depth - 1, fl, ops, max_lo, max_width, unbounded, nested))

    if kind is ast.Not:
        return ast.Not(sub())
    if kind is ast.Next:
        return ast.Next(sub())
    if kind in (ast.And, ast.Or):
        return kind(tuple(sub() for _ in range(draw(_ARITY))))
    if kind in (ast.Implies, ast.Iff):
        return kind(sub(), sub())
    interval = draw(intervals(dt, flat, max_lo, max_width, unbounded))
    fl = flat or (not interval.bounded and not nested)
    if kind in (ast.Eventually, ast.Always):
        return kind(interval, sub(fl))
    return kind(interval, sub(fl), sub(fl))


@functools.cache
def real_lists(n: int):
    return st.lists(values, min_size=n, max_size=n)


@functools.cache
def bool_lists(n: int):
    return st.lists(st.sampled_from((0.0, 1.0, 1.0, -2.0)), min_size=n, max_size=n)


@st.composite
def signal_columns(draw, n: int) -> dict[str, np.ndarray]:
    cols = {s: np.array(draw(real_lists(n))) for s in SIGNALS}
    for p in PROPS:
        cols[p] = np.array(draw(bool_lists(n)))
    return cols


@functools.cache
def sampled(xs: tuple):
    return st.sampled_from(xs)


@functools.cache
def ints(lo: int, hi: int):
    return st.integers(lo, hi)


@st.composite
def cases(draw, depth: int = 3, ops: tuple = ALL_OPS, max_extra: int = 8,
          max_lo: int = 3, max_width: int = 5, dts: tuple = DTS, nested: bool = False):
    """(formula, trace, dt) with a trace long enough for the formula (STRICT)."""
    dt = draw(sampled(dts))
    f = draw(formulas(dt, depth, False, ops, max_lo, max_width, True, nested))
    n = horizon(f, dt) + 1 + draw(ints(0, max_extra))
    cols = draw(signal_columns(n))
    return f, Trace.from_arrays(dt=dt, **cols), dt


# ------------------------------------------------------------------ parser-shaped ASTs

KEYWORDS = {"F", "G", "X", "U", "R", "in", "dist", "not", "and", "or", "true", "false", "inf",
            "iff", "implies", "next", "eventually", "always", "until", "release"}
names = st.from_regex(r"\A[A-Za-z_][A-Za-z0-9_]{0,5}\Z").filter(lambda s: s not in KEYWORDS)
# Names that start like keywords must still lex as names.
tricky_names = st.sampled_from(("Fx", "Gx", "X1", "U_", "Rr", "inA", "distance", "nott", "andy",
                                "ore", "trueish", "falsey", "info", "iff2", "nextt", "F_", "_"))
any_name = st.one_of(names, tricky_names)

finite = st.floats(allow_nan=False, allow_infinity=False)
nonneg = st.one_of(st.integers(0, 20).map(float), st.floats(0, 1e6, allow_nan=False))


@st.composite
def parsed_intervals(draw) -> ast.Interval:
    lo = draw(nonneg)
    if draw(st.booleans()):
        return ast.Interval(lo)                      # [lo, inf); [0, inf) prints as nothing
    return ast.Interval(lo, lo + draw(nonneg))


def parser_vars() -> st.SearchStrategy[ast.Var]:
    return st.builds(ast.Var, any_name, st.none() | any_name, st.none() | st.integers(0, 99))


@st.composite
def parser_linpreds(draw) -> ast.LinPred:
    vs = draw(st.lists(parser_vars(), min_size=0, max_size=3, unique=True))
    cs = [draw(finite.filter(lambda c: c != 0.0)) for _ in vs]
    op = draw(st.sampled_from(("<=", "<", ">=", ">")))
    return ast.LinPred(tuple(zip(cs, vs, strict=True)), op, draw(finite))


def parser_atoms() -> st.SearchStrategy[ast.Formula]:
    return st.one_of(
        st.booleans().map(ast.Const),
        any_name.map(ast.Prop),
        parser_linpreds(),
        st.builds(ast.InRegion, any_name, st.none() | any_name,
                  st.one_of(st.just(0.0), finite)),
        st.builds(ast.Dist, any_name, any_name, st.sampled_from(("<=", "<", ">=", ">")), finite),
    )


def parser_asts(max_leaves: int = 12) -> st.SearchStrategy[ast.Formula]:
    """ASTs of every shape the parser can produce (And/Or with >= 2 arguments)."""
    def extend(children):
        two = st.tuples(children, children)
        many = st.lists(children, min_size=2, max_size=4).map(tuple)
        return st.one_of(
            st.builds(ast.Not, children),
            st.builds(ast.Next, children),
            st.builds(ast.Eventually, parsed_intervals(), children),
            st.builds(ast.Always, parsed_intervals(), children),
            st.builds(ast.Until, parsed_intervals(), children, children),
            st.builds(ast.Release, parsed_intervals(), children, children),
            many.map(ast.And), many.map(ast.Or),
            two.map(lambda ab: ast.Implies(*ab)), two.map(lambda ab: ast.Iff(*ab)),
        )
    return st.recursive(parser_atoms(), extend, max_leaves=max_leaves)
