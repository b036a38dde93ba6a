"""Rewrites (stlplan.logic.rewrite): desugaring, negation normal form and
epsilon-robustification. (That nnf keeps the robustness signal is proved on random
traces in test_robustness.py.)"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import nnf, parse_formula, robustify
from stlplan.logic import ast
from stlplan.logic.ast import (
    Always,
    And,
    Const,
    Dist,
    Eventually,
    InRegion,
    Interval,
    LinPred,
    Next,
    Not,
    Or,
    Prop,
    Release,
    Until,
    Var,
)
from stlplan.errors import StlplanError
from stlplan.logic.rewrite import desugar, promise, scale_time, uncovered
from tests.logic.strategies import examples, parser_asts

P = parse_formula
a, b = Prop("a"), Prop("b")
ALL = Interval()


def is_nnf(f: ast.Formula) -> bool:
    """Negation only directly above a proposition or a region; no -> or <->."""
    for node in ast.walk(f):
        if isinstance(node, (ast.Implies, ast.Iff)):
            return False
        if isinstance(node, Not) and not isinstance(node.child, (Prop, InRegion)):
            return False
    return True


# ====================================================================== desugar

def test_desugar():
    assert desugar(P("a -> b")) == Or((Not(a), b))
    assert desugar(P("a <-> b")) == And((Or((Not(a), b)), Or((Not(b), a))))
    assert desugar(P("F[0,2] (a -> X b)")) == Eventually(Interval(0, 2), Or((Not(a), Next(b))))
    assert desugar(P("a U (b -> a)")) == Until(ALL, a, Or((Not(b), a)))


# ====================================================================== nnf

NNF = [
    ("!(x <= 1)", LinPred(((1.0, Var("x")),), ">", 1.0)),
    ("!(x < 1)", LinPred(((1.0, Var("x")),), ">=", 1.0)),
    ("!(x >= 1)", LinPred(((1.0, Var("x")),), "<", 1.0)),
    ("!(x > 1)", LinPred(((1.0, Var("x")),), "<=", 1.0)),
    ("!(dist(u, v) >= 1)", Dist("u", "v", "<", 1.0)),
    ("!true", Const(False)),
    ("!!a", a),
    ("!a", Not(a)),
    ("!in(A)", Not(InRegion("A"))),
    ("!(a & b)", Or((Not(a), Not(b)))),
    ("!(a | b)", And((Not(a), Not(b)))),
    ("!X a", Next(Not(a))),
    ("!F[0,2] a", Always(Interval(0, 2), Not(a))),
    ("!G a", Eventually(ALL, Not(a))),
    ("!(a U[1,2] b)", Release(Interval(1, 2), Not(a), Not(b))),
    ("!(a R b)", Until(ALL, Not(a), Not(b))),
    ("!(a -> b)", And((a, Not(b)))),
    ("a -> b", Or((Not(a), b))),
    ("!(a <-> b)", Or((And((a, Not(b))), And((b, Not(a)))))),
    ("G (a -> F[0,1] !b)", Always(ALL, Or((Not(a), Eventually(Interval(0, 1), Not(b)))))),
]


@pytest.mark.parametrize("text, tree", NNF, ids=[n[0] for n in NNF])
def test_nnf(text, tree):
    assert nnf(P(text)) == tree


@examples(200)
@given(parser_asts())
def test_nnf_is_nnf_and_idempotent(f):
    g = nnf(f)
    assert is_nnf(g)
    assert nnf(g) == g


# ====================================================================== robustify

def test_robustify_shrinks_regions_to_enter():
    assert robustify(P("in(A)"), 0.25) == InRegion("A", None, -0.25)
    assert robustify(P("in(uav1, A)"), 0.25) == InRegion("A", "uav1", -0.25)
    assert robustify(P("in(A - 0.5)"), 0.25) == InRegion("A", None, -0.75)
    assert robustify(P("in(A + 1)"), 0.25) == InRegion("A", None, 0.75)


def test_robustify_grows_regions_to_avoid():
    assert robustify(P("!in(O)"), 0.25) == Not(InRegion("O", None, 0.25))
    assert robustify(P("G !in(uav1, O)"), 0.1) == Always(ALL, Not(InRegion("O", "uav1", 0.1)))
    assert robustify(P("!in(O - 0.5)"), 0.25) == Not(InRegion("O", None, -0.25))


def test_robustify_through_negations():
    # the polarity an atom ends up with after NNF is what counts
    assert robustify(P("F G[0,2] in(A) & G !in(O)"), 0.1) == And((
        Eventually(ALL, Always(Interval(0, 2), InRegion("A", None, -0.1))),
        Always(ALL, Not(InRegion("O", None, 0.1)))))
    assert robustify(P("!(in(A) | F in(B))"), 0.2) == And((
        Not(InRegion("A", None, 0.2)), Always(ALL, Not(InRegion("B", None, 0.2)))))
    assert robustify(P("!!in(A)"), 0.2) == InRegion("A", None, -0.2)
    assert robustify(P("in(A) -> in(B)"), 0.1) == Or((Not(InRegion("A", None, 0.1)),
                                                      InRegion("B", None, -0.1)))
    assert robustify(P("!in(O) U in(A)"), 0.1) == Until(ALL, Not(InRegion("O", None, 0.1)),
                                                        InRegion("A", None, -0.1))
    assert robustify(P("!(!in(O) U in(A))"), 0.1) == Release(
        ALL, InRegion("O", None, -0.1), Not(InRegion("A", None, 0.1)))


def test_robustify_iff_uses_each_polarity():
    assert robustify(P("in(A) <-> in(B)"), 0.1) == And((
        Or((Not(InRegion("A", None, 0.1)), InRegion("B", None, -0.1))),
        Or((Not(InRegion("B", None, 0.1)), InRegion("A", None, -0.1)))))


def test_robustify_separation():
    assert robustify(P("dist(u, v) >= 0.5"), 0.1) == Dist("u", "v", ">=", pytest.approx(0.7))
    assert robustify(P("dist(u, v) > 0.5"), 0.1).rhs == pytest.approx(0.7)
    assert robustify(P("dist(u, v) <= 2"), 0.1) == Dist("u", "v", "<=", pytest.approx(1.8))
    assert robustify(P("!(dist(u, v) < 1)"), 0.1) == Dist("u", "v", ">=", pytest.approx(1.2))


def test_robustify_leaves_the_rest():
    f = P("F[0,2] (vx >= 1 & p) U !q")
    assert robustify(f, 0.3) == nnf(f)
    assert robustify(P("in(A) & !in(O)"), 0.0) == nnf(P("in(A) & !in(O)"))
    assert uncovered(f) == (nnf(P("vx >= 1")),)


def test_robustify_tightens_linear_predicates_on_positions():
    """Issue 13: `quad.x >= 2` is tightened with the region, by eps times the norm of
    each agent's (x, y) coefficients; a predicate on a velocity is not (and is named)."""
    f = P("G[0,2] (quad.x >= 2 & in(quad, A))")
    assert robustify(f, 0.5) == Always(Interval(0, 2), And((
        LinPred(((1.0, Var("x", "quad")),), ">=", 2.5), InRegion("A", "quad", -0.5))))
    assert robustify(P("3 * a.x + 4 * a.y <= 1"), 0.5).rhs == pytest.approx(-1.5)
    assert robustify(P("!(a.x - b.x > 1)"), 0.1).rhs == pytest.approx(1 - 0.2)
    g = P("a.x >= 1 & a.vx <= 2 & a.x + a.vx >= 0")
    assert [str(p.terms[-1][1]) for p in uncovered(g)] == ["a.vx", "a.vx"]
    assert "NOT covered (kept as written): a.vx <= 2, a.x + a.vx >= 0" in promise(g, 0.1)
    assert "NOT covered" not in promise(f, 0.1)


@examples(100)
@given(st.floats(0.05, 2), st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
                                    min_size=1, max_size=2),
       st.floats(-5, 5), st.sampled_from([">=", "<="]), st.integers(0, 2**31))
def test_robustified_position_predicate_holds_for_every_trajectory_within_eps(
        eps, coefs, rhs, op, seed):
    """The promise on random data: where the robust predicate holds, it still holds
    after moving each agent's (x, y) by at most eps (the worst case included)."""
    terms = tuple((c, Var(ax, ag)) for ag, (cx, cy) in zip("ab", coefs, strict=False)
                  for c, ax in ((cx, "x"), (cy, "y")))
    rob = robustify(LinPred(terms, op, rhs), eps)
    rng = np.random.default_rng(seed)
    sign = 1 if op == ">=" else -1
    for _ in range(20):
        pos = {(ag, ax): rng.uniform(-10, 10) for ag in "ab" for ax in "xy"}
        lhs = sum(c * pos[v.agent, v.name] for c, v in terms)
        if sign * (lhs - rob.rhs) < 0:
            continue
        for ag, (cx, cy) in zip("ab", coefs, strict=False):   # the worst displacement (norm eps)
            n = np.hypot(cx, cy)
            if n > 0:
                pos[ag, "x"] -= sign * eps * cx / n
                pos[ag, "y"] -= sign * eps * cy / n
        moved = sum(c * pos[v.agent, v.name] for c, v in terms)
        assert sign * (moved - rhs) >= -1e-9


@pytest.mark.parametrize("eps", [-0.1, float("inf"), float("nan")])
def test_robustify_refuses_a_bad_epsilon_as_a_user_error(eps):
    with pytest.raises(StlplanError, match="epsilon"):
        robustify(P("in(A)"), eps)


def test_scale_time_scales_every_window_and_nothing_else():
    f = P("F[0,5] G[1,2] in(A) & (p U[0,3] q) & G !in(O)")
    assert scale_time(f, 2.0) == P("F[0,10] G[2,4] in(A) & (p U[0,6] q) & G !in(O)")


def _regions(f):
    return [(n.region, n.buffer, pol) for n, pol in _polar(f, True)]


def _polar(f, pos):
    if isinstance(f, InRegion):
        yield f, pos
    elif isinstance(f, Not):
        yield from _polar(f.child, not pos)
    else:
        for c in ast.children(f):
            yield from _polar(c, pos)


@examples(200)
@given(parser_asts(), st.floats(0, 10, allow_nan=False))
def test_robustify_moves_every_region_by_epsilon_with_its_polarity(f, eps):
    base, rob = nnf(f), robustify(f, eps)
    assert is_nnf(rob)
    before, after = _regions(base), _regions(rob)
    assert [(r, pol) for r, _, pol in after] == [(r, pol) for r, _, pol in before]
    for (_, b0, pol), (_, b1, _) in zip(before, after, strict=True):
        assert b1 == (b0 - eps if pol else b0 + eps)
