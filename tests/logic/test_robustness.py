"""Quantitative and boolean semantics (stlplan.logic.robustness).

Three kinds of evidence: values computed by hand for every operator; agreement with
the naive evaluator in reference.py on thousands of random formulas and traces
(until hardest); and metamorphic properties (equivalent formulas, same signal).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import SpecError, TraceError, parse_formula
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import nnf
from stlplan.logic.robustness import robustness, robustness_signal, until
from stlplan.logic.trace import Trace
from tests.logic.reference import horizon, reference_signal
from tests.logic.strategies import (
    DTS,
    cases,
    examples,
    formulas,
    intervals,
    ints,
    real_lists,
    sampled,
    signal_columns,
)

INF = math.inf
P = parse_formula


def rs(text_or_formula, **signals):
    """Robustness signal of a formula (text or AST) on a trace; dt from ``dt=``."""
    dt = signals.pop("dt", 1.0)
    f = P(text_or_formula) if isinstance(text_or_formula, str) else text_or_formula
    return robustness_signal(f, Trace.from_arrays(dt=dt, **signals))


def same(a, b):
    """Exactly equal (min, max and negation are exact in floating point)."""
    np.testing.assert_array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))


def close(a, b):
    """Equal up to the rounding of a linear predicate's sum (whose order of additions
    is the implementation's business); infinities must match exactly."""
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                               rtol=1e-12, atol=1e-9)


# ====================================================================== by hand
# x = [3, -1, 2, 0, 5];  x >= 1 has robustness x - 1 = [2, -2, 1, -1, 4].
X = [3, -1, 2, 0, 5]
# u >= 0 and v >= 0 have robustness u and v.
U = [4, 3, -1, 5, 2]
V = [-3, 1, 6, 0, 7]

HAND = [
    # atoms
    ("x >= 1", dict(x=X), [2, -2, 1, -1, 4]),
    ("x > 1", dict(x=X), [2, -2, 1, -1, 4]),                 # strictness does not change rho
    ("x <= 1", dict(x=X), [-2, 2, -1, 1, -4]),               # c - x
    ("x < 1", dict(x=X), [-2, 2, -1, 1, -4]),
    ("1 <= x", dict(x=X), [2, -2, 1, -1, 4]),                # terms moved left: -x <= -1
    # lhs = 2x - y = [5, -3, 3, -1, 9]; 3.5 - lhs
    ("2*x - y <= 3.5", dict(x=X, y=[1] * 5), [-1.5, 6.5, 0.5, 4.5, -5.5]),
    ("x[1] >= 0", {"x[1]": [1, -2, 0]}, [1, -2, 0]),
    ("quad.vx <= 1", {"quad.vx": [0, 3, 1]}, [1, -2, 0]),
    ("true", dict(x=[0, 0]), [INF, INF]),
    ("false", dict(x=[0, 0]), [-INF, -INF]),
    ("p", dict(p=[1, 0, 1]), [INF, -INF, INF]),             # a proposition is +-inf
    ("p", dict(p=[2, 0, -1]), [INF, -INF, INF]),            # any non-zero value is true
    # boolean connectives
    ("!(x >= 1)", dict(x=X), [-2, 2, -1, 1, -4]),
    ("!p", dict(p=[1, 0, 1]), [-INF, INF, -INF]),
    # x <= 4 is [1, 5, 2, 4, -1]; min with x - 1
    ("x >= 1 & x <= 4", dict(x=X), [1, -2, 1, -1, -1]),
    # x <= -0.5 is [-3.5, 0.5, -2.5, -0.5, -5.5]; max with x - 1
    ("x >= 1 | x <= -0.5", dict(x=X), [2, 0.5, 1, -0.5, 4]),
    ("p & x >= 1", dict(p=[1, 0, 1], x=[3, 3, 3]), [2, -INF, 2]),
    ("p | x >= 1", dict(p=[1, 0, 1], x=[3, 3, 3]), [INF, 2, INF]),
    # a = x - 1 = [2, -2, 1, -1, 4], b = x - 2 = [1, -3, 0, -2, 3]; max(-a, b)
    ("x >= 1 -> x >= 2", dict(x=X), [1, 2, 0, 1, 3]),
    # min(max(-a, b) = [1, 2, 0, 1, 3], max(-b, a) = [2, 3, 1, 2, 4])
    ("x >= 1 <-> x >= 2", dict(x=X), [1, 2, 0, 1, 3]),
    # next: horizon 1, four values, a[t+1]
    ("X x >= 1", dict(x=X), [-2, 1, -1, 4]),
    ("X X x >= 1", dict(x=X), [1, -1, 4]),
    # F[1,2]: t0 max(a1, a2) = max(-2, 1); t1 max(1, -1); t2 max(-1, 4)
    ("F[1,2] x >= 1", dict(x=X), [1, 1, 4]),
    # G[0,2]: t0 min(2, -2, 1); t1 min(-2, 1, -1); t2 min(1, -1, 4)
    ("G[0,2] x >= 1", dict(x=X), [-2, -2, -1]),
    ("F[0,0] x >= 1", dict(x=X), [2, -2, 1, -1, 4]),
    ("G[3,3] x >= 1", dict(x=X), [-1, 4]),
    # same windows in time units at dt = 0.5: [0.5, 1] is steps [1, 2]
    ("F[0.5, 1] x >= 1", dict(x=X, dt=0.5), [1, 1, 4]),
    # unbounded: to the last sample
    ("F x >= 1", dict(x=X), [4, 4, 4, 4, 4]),
    ("G x >= 1", dict(x=X), [-2, -2, -1, -1, 4]),
    # F[2, inf]: horizon 2; t0 max(a2, a3, a4) = 4; t1 max(a3, a4) = 4; t2 a4 = 4
    ("F[2, inf] x >= 1", dict(x=X), [4, 4, 4]),
    # G[1, inf]: t0 min(a1..a4) = -2; t1 min(a2..a4) = -1; t2 min(a3, a4) = -1; t3 a4 = 4
    ("G[1, inf] x >= 1", dict(x=X), [-2, -1, -1, 4]),
    ("F p", dict(p=[1, 0, 0]), [INF, -INF, -INF]),
    ("G p", dict(p=[0, 1, 1]), [-INF, INF, INF]),
    # until, u = [4, 3, -1, 5, 2], v = [-3, 1, 6, 0, 7], unbounded:
    #  t0: t'=0 -3 | t'=1 min(1, 4)=1 | t'=2 min(6, 3)=3 | t'=3 min(0,-1) | t'=4 min(7,-1) -> 3
    #  t1: t'=1 1 | t'=2 min(6, 3)=3 | t'=3 min(0, -1) | t'=4 min(7, -1)              -> 3
    #  t2: t'=2 6 (only q counts at t' = t, u2 = -1 is not read) | ...                -> 6
    #  t3: t'=3 0 | t'=4 min(7, u3=5)=5                                                -> 5
    #  t4: 7
    ("u >= 0 U v >= 0", dict(u=U, v=V), [3, 3, 6, 5, 7]),
    # U[1,2]: t0 max(min(1, 4), min(6, 3)) = 3; t1 max(min(6, 3), min(0, -1)) = 3;
    #         t2 max(min(0, -1), min(7, -1)) = -1
    ("u >= 0 U[1,2] v >= 0", dict(u=U, v=V), [3, 3, -1]),
    # U[0,0] is q itself
    ("u >= 0 U[0,0] v >= 0", dict(u=U, v=V), V),
    # U[2,2]: t0 min(v2=6, u0, u1) = 3; t1 min(v3=0, 3, -1) = -1; t2 min(v4=7, -1, 5) = -1
    ("u >= 0 U[2,2] v >= 0", dict(u=U, v=V), [3, -1, -1]),
    # U[1, inf]: t0 max over t'>=1 = 3 (t'=2); t1 t'=2.. max(min(6,3), -1, -1) = 3;
    #            t2 t'=3 min(0, -1), t'=4 min(7, -1) = -1; t3 t'=4 min(7, 5) = 5
    ("u >= 0 U[1, inf] v >= 0", dict(u=U, v=V), [3, 3, -1, 5]),
    # release, unbounded: min over t' >= t of max(v(t'), max u[t, t'))
    #  t0: t'=0 max(-3, -inf) = -3 -> -3
    #  t1: t'=1 1 | t'=2 max(6, 3) | t'=3 max(0, 3) = 3 | t'=4 7               -> 1
    #  t2: t'=2 6 | t'=3 max(0, -1) = 0 | t'=4 max(7, 5) = 7                   -> 0
    #  t3: t'=3 0 | t'=4 max(7, 5)                                             -> 0
    #  t4: 7
    ("u >= 0 R v >= 0", dict(u=U, v=V), [-3, 1, 0, 0, 7]),
    # R[1,2]: t0 min(max(1, 4), max(6, 4)) = 4; t1 min(max(6, 3), max(0, 3)) = 3;
    #         t2 min(max(0, -1), max(7, 5)) = 0
    ("u >= 0 R[1,2] v >= 0", dict(u=U, v=V), [4, 3, 0]),
    # propositions in until: p = [1, 0, 1], q = [0, 0, 1]
    #  t0: q0, q1 false; t'=2 needs p0, p1 and p1 is false -> -inf;  t1 same; t2: q2 -> inf
    ("p U q", dict(p=[1, 0, 1], q=[0, 0, 1]), [-INF, -INF, INF]),
    ("p U q", dict(p=[1, 1, 0], q=[0, 0, 1]), [INF, INF, INF]),   # p at t'=2 not needed
    ("false U q", dict(q=[0, 1, 1]), [-INF, INF, INF]),           # at t' = t only q counts
    ("false U[0,2] v >= 0", dict(v=V), [-3, 1, 6]),
    ("true U[1,2] v >= 0", dict(v=V), [6, 6, 7]),                  # == F[1,2]
    # nesting: F[0,2] G[0,1] x >= 1; G[0,1] = [-2, -2, -1, -1]; F[0,2] over it
    ("F[0,2] G[0,1] x >= 1", dict(x=X), [-1, -1]),
]


@pytest.mark.parametrize("text, signals, expected", HAND, ids=[h[0] for h in HAND])
def test_hand_computed(text, signals, expected):
    same(rs(text, **dict(signals)), expected)


@pytest.mark.parametrize("text, signals, expected", HAND, ids=[h[0] for h in HAND])
def test_reference_agrees_with_hand_values(text, signals, expected):
    # The oracle itself is checked against the same hand values.
    signals = dict(signals)
    dt = signals.pop("dt", 1.0)
    cols = {k: np.asarray(v, dtype=float) for k, v in signals.items()}
    same(reference_signal(P(text), cols, dt), expected)


NESTED = [
    # An unbounded operator takes witnesses only where its operand is defined: up to
    # sample n-1-H(operand). (Before the fix in robustness.Evaluator.operand, stlplan
    # read truncated windows there: `F X x >= 1` was +inf on every trace, `G F[1,2] phi`
    # -inf on every trace.)
    # x never reaches 1: X x >= 1 is -1 at t = 0, 1 (the only samples where it exists)
    ("F X x >= 1", dict(x=[0, 0, 0]), [-1, -1]),
    # x >= -100 holds with margin 100; F[1,2] of it is 100 at t = 0, 1
    ("G F[1,2] x >= -100", dict(x=[0, 0, 0, 0]), [100, 100]),
    # F[0,2] p exists only at t = 0 (samples 0..2), where it is +inf: no guess from a
    # window cut short at samples 1, 2
    ("G F[0,2] p", dict(p=[1, 0, 0]), [INF]),
    # F G[0,2] x >= 0 needs a whole stay of 3 samples: x = [-1, 1, 1, 1, -1, 1, 1]
    #   G[0,2] exists at t = 0..4: [-1, 1, -1, -1, -1]; F from t: max over t..4
    ("F G[0,2] x >= 0", dict(x=[-1, 1, 1, 1, -1, 1, 1]), [1, 1, -1, -1, -1]),
    # the stay at the end (samples 5, 6) is too short to count
    ("F G[0,2] x >= 0", dict(x=[-1, 1, -1, -1, -1, 1, 1]), [-1, -1, -1, -1, -1]),
    # until: q = X v >= 0 exists at t = 0..3 (v = [-3, 1, 6, 0, 7] shifted: [1, 6, 0, 7]);
    # u >= 0 U X v >= 0 with u = [4, 3, -1, 5, 2], witnesses t' <= 3:
    #   t0: max(1, min(6, 4), min(0, 3), min(7, -1)) = 4;  t1: max(6, min(0, 3), -1) = 6;
    #   t2: max(0, min(7, -1)) = 0;  t3: 7
    ("u >= 0 U X v >= 0", dict(u=U, v=V), [4, 6, 0, 7]),
    # release, its dual: -(!u U !X v) with the same ranges
    ("u >= 0 R X v >= 0", dict(u=U, v=V), [1, 3, 0, 7]),
]


@pytest.mark.parametrize("text, signals, expected", NESTED, ids=[n[0] for n in NESTED])
def test_unbounded_over_an_operand_with_a_horizon(text, signals, expected):
    same(rs(text, **dict(signals)), expected)
    cols = {k: np.asarray(v, dtype=float) for k, v in signals.items()}
    same(reference_signal(P(text), cols, 1.0), expected)


def test_until_inner_range_is_half_open():
    # p is false exactly at t, q is true at t: p U[0,2] q holds at t (t' = t, no p read),
    # and a closed inner range [t, t'] would give -inf here.
    same(rs("p U[0,2] q", p=[0, 0, 0, 0], q=[1, 0, 0, 0]), [INF, -INF])
    # and p must hold on every t'' in [t, t'), not at t' itself
    same(rs("p U[2,2] q", p=[1, 1, 0], q=[0, 0, 1]), [INF])
    same(rs("p U[2,2] q", p=[1, 0, 1], q=[0, 0, 1]), [-INF])


def test_boolean_semantics_by_hand():
    # >= holds at equality, > does not; robustness is 0 for both
    same(rs("x >= 1", x=[1, 2, 0]), [0, 1, -1])

    def b(text, **s):
        return robustness_signal(P(text), Trace.from_arrays(**s), boolean=True)

    same(b("x >= 1", x=[1, 2, 0]), [1, 1, -1])
    same(b("x > 1", x=[1, 2, 0]), [-1, 1, -1])
    same(b("x <= 1", x=[1, 2, 0]), [1, -1, 1])
    same(b("x < 1", x=[1, 2, 0]), [-1, -1, 1])
    same(b("!(x >= 1)", x=[1, 2, 0]), [-1, -1, 1])
    same(b("F[0,1] x > 1", x=[1, 1, 2]), [-1, 1])
    same(b("x >= 1 U[0,2] x > 1", x=[1, 1, 2, 0]), [1, 1])


def test_robustness_at_zero_and_signal_length():
    f = P("F[0,2] x >= 1")
    trace = Trace.from_arrays(dt=1, x=[0, 3, 2, -1, 7])
    sig = robustness_signal(f, trace)
    assert len(sig) == len(trace) - horizon_steps(f, trace.dt) == 3
    same(sig, [2, 2, 6])
    assert robustness(f, trace) == 2.0
    assert isinstance(robustness(f, trace), float)


# ====================================================================== vs the reference

@examples(600)
@given(cases())
def test_matches_reference(case):
    f, trace, dt = case
    expected = reference_signal(f, trace.signals, dt)
    got = robustness_signal(f, trace)
    assert len(got) == len(trace) - horizon(f, dt)
    close(got, expected)


@examples(300)
@given(cases(nested=True))
def test_matches_reference_with_any_nesting_under_unbounded_operators(case):
    f, trace, dt = case
    close(robustness_signal(f, trace), reference_signal(f, trace.signals, dt))


UNTIL_OPS = (ast.Until, ast.Release, ast.Until, ast.Release, ast.Not, ast.And, ast.Eventually)


@examples(400)
@given(cases(depth=3, ops=UNTIL_OPS, max_extra=6, max_lo=6, max_width=12, dts=(1.0, 0.5)))
def test_until_release_match_reference_with_long_windows(case):
    f, trace, dt = case
    close(robustness_signal(f, trace), reference_signal(f, trace.signals, dt))


@st.composite
def until_cases(draw):
    """One until (or release) over numeric operands, any a, b including a = 0, a = b,
    b unbounded, windows much longer than the trace is past the horizon."""
    a = draw(ints(0, 10))
    b = draw(st.one_of(st.none(), st.just(a), ints(a, a + 25)))
    n = (a if b is None else b) + 1 + draw(ints(0, 6))
    cols = {k: np.array(draw(real_lists(n))) for k in ("u", "v")}
    kind = draw(sampled((ast.Until, ast.Release)))
    iv = ast.Interval(float(a)) if b is None else ast.Interval(float(a), float(b))
    f = kind(iv, ast.LinPred(((1.0, ast.Var("u")),), ">=", 0.0),
             ast.LinPred(((1.0, ast.Var("v")),), ">", 0.0))
    return f, cols


@examples(500)
@given(until_cases())
def test_single_until_matches_reference(case):
    f, cols = case
    close(robustness_signal(f, Trace.from_arrays(dt=1.0, **cols)), reference_signal(f, cols, 1.0))


@st.composite
def kernel_cases(draw):
    n = draw(ints(0, 60))
    p, q = np.array(draw(real_lists(n))), np.array(draw(real_lists(n)))
    a = draw(ints(0, n + 3))
    b = draw(st.one_of(st.none(), st.just(a), ints(a, a + n + 5)))
    return p, q, a, b


@examples(300)
@given(kernel_cases())
def test_until_kernel_with_truncated_windows(case):
    # robustness.until on whole arrays: windows are cut at the last sample (empty -> -inf).
    p, q, a, b = case
    n = len(p)
    expected = []
    for t in range(n):
        best, p_all = -INF, INF              # p_all = min of p over [t, t1)
        last = n - 1 if b is None else min(t + b, n - 1)
        for t1 in range(t, last + 1):
            if t1 >= t + a:
                best = max(best, min(q[t1], p_all))
            p_all = min(p_all, p[t1])
        expected.append(best)
    same(until(p, q, a, b), expected)


# ====================================================================== properties

@examples(200)
@given(cases())
def test_negation_flips_sign(case):
    f, trace, _ = case
    same(robustness_signal(ast.Not(f), trace), -robustness_signal(f, trace))


@examples(300)
@given(cases())
def test_sign_agrees_with_boolean_semantics(case):
    f, trace, _ = case
    rho = robustness_signal(f, trace)
    sat = robustness_signal(f, trace, boolean=True)
    assert set(np.sign(sat)) <= {-1.0, 1.0}
    nz = rho != 0
    same(np.sign(rho[nz]), np.sign(sat[nz]))


@st.composite
def phi_psi(draw, depth: int = 2):
    """(dt, interval I, phi, psi, trace): phi and psi are flat when I is unbounded."""
    dt = draw(sampled(DTS))
    iv = draw(intervals(dt, flat=False, max_lo=3, max_width=5))
    flat = not iv.bounded
    phi = draw(formulas(dt, depth, flat))
    psi = draw(formulas(dt, depth, flat))
    lo, hi = round(iv.lo / dt), (round(iv.hi / dt) if iv.bounded else None)
    h = (lo if hi is None else hi) + max(horizon(phi, dt), horizon(psi, dt))
    n = h + 1 + draw(ints(0, 6))
    return dt, iv, phi, psi, Trace.from_arrays(dt=dt, **draw(signal_columns(n)))


def sig(f, trace):
    return robustness_signal(f, trace)


def n_common(*arrays):
    return min(len(a) for a in arrays)


@examples(200)
@given(phi_psi())
def test_always_below_child_and_eventually_above(case):
    dt, iv, phi, _, trace = case
    iv0 = replace(iv, lo=0.0)                      # the window must contain t itself
    g, f = sig(ast.Always(iv0, phi), trace), sig(ast.Eventually(iv0, phi), trace)
    p = sig(phi, trace)
    k = n_common(g, f, p)
    assert np.all(g[:k] <= p[:k])
    assert np.all(p[:k] <= f[:k])


@examples(200)
@given(phi_psi())
def test_eventually_is_true_until(case):
    dt, iv, phi, _, trace = case
    same(sig(ast.Eventually(iv, phi), trace), sig(ast.Until(iv, ast.Const(True), phi), trace))


@examples(200)
@given(phi_psi())
def test_always_is_not_eventually_not(case):
    dt, iv, phi, _, trace = case
    same(sig(ast.Always(iv, phi), trace), sig(ast.Not(ast.Eventually(iv, ast.Not(phi))), trace))


@examples(200)
@given(phi_psi())
def test_release_is_dual_of_until(case):
    dt, iv, phi, psi, trace = case
    same(sig(ast.Release(iv, phi, psi), trace),
         sig(ast.Not(ast.Until(iv, ast.Not(phi), ast.Not(psi))), trace))


@examples(200)
@given(phi_psi())
def test_until_with_false_lhs_is_rhs_at_t(case):
    # nothing of [t, t') can hold, so only t' = t counts: false U[0,b] psi == psi
    dt, iv, _, psi, trace = case
    iv0 = replace(iv, lo=0.0)
    u, q = sig(ast.Until(iv0, ast.Const(False), psi), trace), sig(psi, trace)
    same(u, q[: len(u)])


@examples(200)
@given(phi_psi())
def test_de_morgan(case):
    _, _, phi, psi, trace = case
    n, a, o = ast.Not, ast.And, ast.Or
    same(sig(n(a((phi, psi))), trace), sig(o((n(phi), n(psi))), trace))
    same(sig(n(o((phi, psi))), trace), sig(a((n(phi), n(psi))), trace))
    same(sig(ast.Implies(phi, psi), trace), sig(o((n(phi), psi)), trace))


@examples(300)
@given(cases())
def test_nnf_keeps_the_signal(case):
    f, trace, _ = case
    g = nnf(f)
    same(robustness_signal(g, trace), robustness_signal(f, trace))
    same(robustness_signal(g, trace, boolean=True), robustness_signal(f, trace, boolean=True))


def scaled(f: ast.Formula, k: float) -> ast.Formula:
    """Every interval bound multiplied by k."""
    match f:
        case ast.Eventually(i, c) | ast.Always(i, c):
            return type(f)(ast.Interval(i.lo * k, i.hi * k), scaled(c, k))
        case ast.Until(i, a, b) | ast.Release(i, a, b):
            return type(f)(ast.Interval(i.lo * k, i.hi * k), scaled(a, k), scaled(b, k))
        case ast.Not(c) | ast.Next(c):
            return type(f)(scaled(c, k))
        case ast.And(args) | ast.Or(args):
            return type(f)(tuple(scaled(a, k) for a in args))
        case ast.Implies(a, b) | ast.Iff(a, b):
            return type(f)(scaled(a, k), scaled(b, k))
    return f


@examples(250)
@given(cases(), st.sampled_from((2.0, 3.0, 0.5, 10.0, 0.1)))
def test_scaling_time_changes_nothing(case, k):
    f, trace, dt = case
    slow = Trace.from_arrays(dt=dt * k, **trace.signals)
    same(robustness_signal(scaled(f, k), slow), robustness_signal(f, trace))


def test_scaling_time_in_text():
    x = [0.5, -1, 2, 3, -0.5, 1, 4, 0, 2, 1]
    base = rs("F[0,2] G[1,3] x >= 0 & (x <= 3 U[1,2] x >= 2)", x=x, dt=1.0)
    assert len(base) == 10 - 5
    same(rs("F[0,4] G[2,6] x >= 0 & (x <= 3 U[2,4] x >= 2)", x=x, dt=2.0), base)
    same(rs("F[0,0.2] G[0.1,0.3] x >= 0 & (x <= 3 U[0.1,0.2] x >= 2)", x=x, dt=0.1), base)


# ====================================================================== errors

def test_missing_signal_is_a_trace_error_naming_it():
    with pytest.raises(TraceError, match="'y'"):
        rs("x >= 0 & y >= 0", x=[1, 2])


def test_undefined_region_is_a_spec_error():
    with pytest.raises(SpecError, match="'A'"):
        rs("in(A)", x=[0, 1], y=[0, 1])


# ====================================================================== known bugs

def test_boolean_signal_is_plus_minus_one_for_propositions():
    trace = Trace.from_arrays(dt=1, p=[1, 0], x=[0.5, -3])
    got = robustness_signal(P("p | true & x >= 0"), trace, boolean=True)
    same(got, [1, -1])
