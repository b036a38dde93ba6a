"""The formula parser (grammars/formula.lark + stlplan.logic.parser): precedence and
associativity, every operator spelling, atoms, error locations and messages,
dialects, and robustness against arbitrary input."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import SpecError, SpecSyntaxError, StlplanError, Trace, parse_formula, robustness
from stlplan.logic.ast import (
    Always,
    And,
    Const,
    Dist,
    Eventually,
    Iff,
    Implies,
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
from tests.logic.strategies import examples

P = parse_formula
a, b, c, d = Prop("a"), Prop("b"), Prop("c"), Prop("d")
ALL = Interval()


def F(x, i=ALL):
    return Eventually(i, x)


def G(x, i=ALL):
    return Always(i, x)


def U(x, y, i=ALL):
    return Until(i, x, y)


def R(x, y, i=ALL):
    return Release(i, x, y)


def lin(*terms, op, rhs):
    return LinPred(tuple((float(k), Var(v) if isinstance(v, str) else v) for k, v in terms),
                   op, float(rhs))


# ====================================================================== precedence

PRECEDENCE = [
    # prefix operators bind tightest
    ("F a & b", And((F(a), b))),
    ("G a | b", Or((G(a), b))),
    ("!a & b", And((Not(a), b))),
    ("X a & b", And((Next(a), b))),
    ("!a U b", U(Not(a), b)),
    ("F a U b", U(F(a), b)),
    ("X a U b", U(Next(a), b)),
    ("G F a", G(F(a))),
    ("!F a", Not(F(a))),
    ("F !a", F(Not(a))),
    ("!!a", Not(Not(a))),
    # until/release bind tighter than and
    ("a & b U c", And((a, U(b, c)))),
    ("a U b & c", And((U(a, b), c))),
    ("a U b | c", Or((U(a, b), c))),
    ("a R b & c", And((R(a, b), c))),
    # until/release are right-associative
    ("a U b U c", U(a, U(b, c))),
    ("a R b R c", R(a, R(b, c))),
    ("a U b R c", U(a, R(b, c))),
    ("a U[0,2] b U c", U(a, U(b, c), Interval(0, 2))),
    ("(a U b) U c", U(U(a, b), c)),
    # and binds tighter than or; both are n-ary
    ("a | b & c", Or((a, And((b, c))))),
    ("a & b | c", Or((And((a, b)), c))),
    ("a & b & c", And((a, b, c))),
    ("a | b | c", Or((a, b, c))),
    ("a & b & c | d", Or((And((a, b, c)), d))),
    ("(a & b) & c", And((And((a, b)), c))),
    ("a & (b & c)", And((a, And((b, c))))),
    # or binds tighter than implies; implies is right-associative
    ("a | b -> c", Implies(Or((a, b)), c)),
    ("a -> b | c", Implies(a, Or((b, c)))),
    ("a -> b -> c", Implies(a, Implies(b, c))),
    ("(a -> b) -> c", Implies(Implies(a, b), c)),
    ("a & b -> c & d", Implies(And((a, b)), And((c, d)))),
    # iff is the loosest
    ("a <-> b -> c", Iff(a, Implies(b, c))),
    ("a -> b <-> c", Iff(Implies(a, b), c)),
    ("a | b <-> c & d", Iff(Or((a, b)), And((c, d)))),
    ("(a <-> b) <-> c", Iff(Iff(a, b), c)),
    # comparisons are atoms
    ("F x >= 1 & y < 2", And((F(lin((1, "x"), op=">=", rhs=1)), lin((1, "y"), op="<", rhs=2)))),
    ("!x <= 1", Not(lin((1, "x"), op="<=", rhs=1))),
    ("x <= 1 U y > 2", U(lin((1, "x"), op="<=", rhs=1), lin((1, "y"), op=">", rhs=2))),
    # comments and line breaks are whitespace
    ("a & # a comment\n  b", And((a, b))),
    ("((a))", a),
]


@pytest.mark.parametrize("text, tree", PRECEDENCE, ids=[p[0] for p in PRECEDENCE])
def test_precedence_and_associativity(text, tree):
    assert P(text) == tree


def test_iff_is_not_associative():
    with pytest.raises(SpecSyntaxError) as e:
        P("a <-> b <-> c")
    assert (e.value.loc.line, e.value.loc.column) == (1, 9)


# ====================================================================== spellings

SPELLINGS = [
    (Not(a), ["!a", "not a", "¬a", "! a", "¬ a"]),
    (And((a, b)), ["a & b", "a and b", "a && b", "a ∧ b", "a&b"]),
    (Or((a, b)), ["a | b", "a or b", "a || b", "a ∨ b", "a|b"]),
    (Implies(a, b), ["a -> b", "a implies b", "a → b", "a->b"]),
    (Iff(a, b), ["a <-> b", "a iff b", "a ↔ b", "a<->b"]),
    (Next(a), ["X a", "next a"]),
    (F(a), ["F a", "eventually a", "◇ a", "◇a", "F[0, inf] a"]),
    (G(a), ["G a", "always a", "□ a", "□a", "G[0, inf] a"]),
    (F(a, Interval(0, 2)), ["F[0,2] a", "eventually[0, 2] a", "◇[0,2] a", "F [0 , 2] a",
                            "F[0.0, 2.0] a", "F[0, 2e0] a"]),
    (G(a, Interval(1, 3)), ["G[1,3] a", "always[1,3] a", "□[1,3] a"]),
    (U(a, b), ["a U b", "a until b"]),
    (U(a, b, Interval(1, 2)), ["a U[1,2] b", "a until[1,2] b"]),
    (R(a, b), ["a R b", "a release b"]),
    (R(a, b, Interval(0, 5)), ["a R[0,5] b", "a release[0,5] b"]),
    (lin((1, "x"), op="<=", rhs=1), ["x <= 1", "x ≤ 1"]),
    (lin((1, "x"), op=">=", rhs=1), ["x >= 1", "x ≥ 1"]),
    (Const(True), ["true"]),
    (Const(False), ["false"]),
]


@pytest.mark.parametrize("tree, texts", SPELLINGS, ids=[s[1][0] for s in SPELLINGS])
def test_every_spelling_gives_the_same_tree(tree, texts):
    for text in texts:
        assert P(text) == tree, text


def test_names_that_start_like_keywords_are_names():
    assert P("Fx & Gy | X1 U R2") == Or((And((Prop("Fx"), Prop("Gy"))),
                                         U(Prop("X1"), Prop("R2"))))
    assert P("inA & distance & nota & trueish & info") == And(
        tuple(Prop(n) for n in ("inA", "distance", "nota", "trueish", "info")))


def test_keywords_are_not_names():
    # (U, R and inf: see test_reserved_words_are_not_names at the end)
    for word in ("F", "G", "X", "in", "dist", "next", "always", "eventually", "not"):
        with pytest.raises(SpecSyntaxError):
            P(f"{word} & a")
        with pytest.raises(SpecSyntaxError):
            P(f"a & {word}")
    assert P("true & false") == And((Const(True), Const(False)))


# ====================================================================== atoms

ATOMS = [
    ("2*x - y <= 3.5", lin((2, "x"), (-1, "y"), op="<=", rhs=3.5)),
    ("x <= y", lin((1, "x"), (-1, "y"), op="<=", rhs=0)),
    ("3 <= x", lin((-1, "x"), op="<=", rhs=-3)),
    ("x + 1 <= 2 - y", lin((1, "x"), (1, "y"), op="<=", rhs=1)),
    ("-x > -1", lin((-1, "x"), op=">", rhs=-1)),
    ("x - 2*x + 0.5*y >= 1", lin((-1, "x"), (0.5, "y"), op=">=", rhs=1)),
    ("x - x <= 1", LinPred((), "<=", 1.0)),
    ("2 * x < 1e3", lin((2, "x"), op="<", rhs=1000)),
    ("x[1] > 0", lin((1, Var("x", None, 1)), op=">", rhs=0)),
    ("quad.vx <= 1", lin((1, Var("vx", "quad")), op="<=", rhs=1)),
    ("quad.x[2] >= 0", lin((1, Var("x", "quad", 2)), op=">=", rhs=0)),
    ("uav1.x - uav2.x >= 0.5", lin((1, Var("x", "uav1")), (-1, Var("x", "uav2")),
                                   op=">=", rhs=0.5)),
    ("in(A)", InRegion("A")),
    ("in(uav1, A)", InRegion("A", "uav1")),
    ("in(A - 0.5)", InRegion("A", None, -0.5)),
    ("in(A-0.5)", InRegion("A", None, -0.5)),
    ("in(A + 0.25)", InRegion("A", None, 0.25)),
    ("in(uav1, A - 0.5)", InRegion("A", "uav1", -0.5)),
    ("in(A -\t0.5)", InRegion("A", None, -0.5)),
    ("dist(a, b) >= 0.5", Dist("a", "b", ">=", 0.5)),
    ("dist(uav1,uav2) < 2", Dist("uav1", "uav2", "<", 2.0)),
    ("dist(a, b) >= -1", Dist("a", "b", ">=", -1.0)),
]


@pytest.mark.parametrize("text, tree", ATOMS, ids=[t[0] for t in ATOMS])
def test_atoms(text, tree):
    assert P(text) == tree


def test_var_text_is_its_trace_column():
    assert [str(t[1]) for t in P("x[1] + quad.vx + quad.x[2] + y >= 0").terms] == \
        ["x[1]", "quad.vx", "quad.x[2]", "y"]


def test_dist_compared_with_a_signal_is_a_spec_error():
    with pytest.raises(SpecError, match="compared with a number"):
        P("dist(a, b) >= x")


def test_nodes_keep_their_location_but_compare_without_it():
    f = P("a &\n  F[0, 2] b")
    ev = f.args[1]
    assert (ev.loc.line, ev.loc.column) == (2, 3)
    assert (ev.interval.loc.line, ev.interval.loc.column) == (2, 4)
    assert ev == F(b, Interval(0, 2)) and hash(ev) == hash(F(b, Interval(0, 2)))


def test_interval_bounds_are_in_time_units():
    assert P("F[0.5, 1.5] a").interval == Interval(0.5, 1.5)
    assert P("F[2, inf] a").interval == Interval(2.0, math.inf)


# ====================================================================== errors

def syntax_error(text, **kw) -> SpecSyntaxError:
    with pytest.raises(SpecSyntaxError) as e:
        P(text, **kw)
    return e.value


def test_missing_bound():
    e = syntax_error("F[2] a")
    assert (e.loc.line, e.loc.column) == (1, 4)           # the ']'
    assert "unexpected ']'" in e.message and "','" in e.message
    assert "two bounds" in e.hint and "F[a, b]" in e.hint


def test_missing_paren():
    e = syntax_error("(a & b")
    assert e.loc.line == 1 and e.loc.column in (6, 7)   # at the last token or just after it
    assert "end of input" in e.message and "')'" in e.message
    assert e.hint == "missing ')'"


def test_equality_is_not_a_comparison():
    for text in ("x = 1", "x == 1"):
        e = syntax_error(text)
        assert (e.loc.line, e.loc.column) == (1, 3)
        assert "'='" in e.message
        assert "no equality" in e.hint and "<=" in e.hint


def test_unknown_operator():
    e = syntax_error("a ~ b")
    assert (e.loc.line, e.loc.column) == (1, 3)
    assert "unexpected character '~'" in e.message
    assert "expected" in e.message and "'&'" in e.message and "'U'" in e.message


def test_missing_operand():
    e = syntax_error("a &")
    assert "end of input" in e.message
    assert "operand on each side" in e.hint


def test_error_on_a_later_line():
    e = syntax_error("a &\n b ~ c", file="task.stl")
    assert (e.loc.line, e.loc.column) == (2, 4)
    text = str(e)
    assert text.startswith("task.stl:2:4: error: unexpected character '~'")
    assert "\n     b ~ c\n       ^" in text            # the line, and a caret under '~'


def test_str_of_an_error_has_a_caret():
    assert str(syntax_error("F[2] a")).splitlines()[1:3] == ["    F[2] a", "       ^"]


def test_empty_interval_is_a_spec_error():
    with pytest.raises(SpecError, match=r"empty interval \[3, 1\]") as e:
        P("F[3,1] a")
    assert not isinstance(e.value, SpecSyntaxError)
    assert (e.value.loc.line, e.value.loc.column) == (1, 2)


def test_infinite_lower_bound_is_a_spec_error():
    with pytest.raises(SpecError, match="lower bound must be finite"):
        P("F[inf, inf] a")


# ====================================================================== dialects

def test_mitl_refuses_punctual_intervals():
    for text in ("F[2,2] A", "G[0,1] F[3,3] A", "A U[1,1] B", "A R[0,0] B"):
        with pytest.raises(SpecError, match="punctual") as e:
            P(text, "MITL")
        assert "MITL" in str(e.value)
    with pytest.raises(SpecError) as e:
        P("G[0,1] F[3,3] A", "MITL")
    assert e.value.loc.column == 9                       # at the punctual interval


def test_mitl_accepts_non_punctual_and_unbounded():
    assert P("F[0,2] A & G B & (A U[1,3] B)", "MITL") == P("F[0,2] A & G B & (A U[1,3] B)")
    assert P("F[2,2] A", "MTL") == F(Prop("A"), Interval(2, 2))


def test_mtl_refuses_real_predicates():
    for text in ("x >= 1", "F (a & x <= 0)", "dist(a, b) >= 1"):
        with pytest.raises(SpecError, match="STL"):
            P(text, "MTL")
        with pytest.raises(SpecError, match="STL"):
            P(text, "MITL")
    assert P("in(A) & F[2,2] B", "MTL") == And((InRegion("A"), F(Prop("B"), Interval(2, 2))))


def test_stl_accepts_everything():
    assert P("F[2,2] x >= 1 & dist(a, b) >= 1", "STL") == P("F[2,2] x >= 1 & dist(a, b) >= 1")


def test_dialect_names():
    assert P("F[2,2] A", "stl") == F(Prop("A"), Interval(2, 2))
    with pytest.raises(SpecError, match="punctual"):
        P("F[2,2] A", "mitl")
    with pytest.raises(SpecError, match="unknown dialect 'LTL'"):
        P("a", "LTL")


# ====================================================================== arbitrary input

def _never_crashes(text):
    try:
        P(text)
    except StlplanError:
        pass


@examples(300)
@given(st.text(max_size=40))
def test_random_text_only_raises_stlplan_errors(text):
    _never_crashes(text)


@examples(200)
@given(st.binary(max_size=40))
def test_random_bytes_only_raise_stlplan_errors(data):
    _never_crashes(data.decode("latin-1"))


def test_line_breaks_inside_a_region_buffer():
    # BUFFER is /[+-]\s*/ NUMBER: any whitespace after the sign, line breaks included
    assert P("in(A -\n0.5)") == InRegion("A", None, -0.5)
    assert P("in(uav1, A +\r\n 2)") == InRegion("A", "uav1", 2.0)


@pytest.mark.parametrize("text", ["F[0, 1e400] a", "F[1e400, inf] a", "1e400*x <= 1",
                                  "x <= 1e400", "in(A - 1e400)", "dist(a, b) >= -1e309"])
def test_numbers_too_large_for_a_float_are_refused(text):
    # not silently inf: F[0, 1e400] would otherwise become the unbounded F
    with pytest.raises(SpecError, match="too large"):
        P(text)


TOKENS = ["a", "x", "A", "uav1", "1", "0.5", "2", "-", "+", "*", "<=", ">", "=", "(", ")", "[",
          "]", ",", ".", "!", "&", "|", "->", "<->", "F", "G", "X", "U", "R", "in", "dist",
          "true", "false", "inf", "¬", "∧", "◇", " ", "  ", "\t", "#", "1e400", "~"]


@examples(400)
@given(st.lists(st.sampled_from(TOKENS), max_size=16))
def test_token_soup_only_raises_stlplan_errors(tokens):
    # Near-miss formulas reach deeper into the parser than random characters do.
    # (Line breaks are left out here; see test_line_break_inside_a_region_buffer.)
    _never_crashes(" ".join(tokens))
    _never_crashes("".join(tokens))


# ====================================================================== former bugs

@pytest.mark.parametrize("text", ["!" * 1000 + "a", "F " * 1000 + "a", "a U " * 1000 + "b"])
def test_deep_nesting_is_parsed_or_refused(text):
    _never_crashes(text)
    with pytest.raises(SpecSyntaxError, match="nested more than"):
        parse_formula(text)


def test_moderate_nesting_parses_and_evaluates():
    f = parse_formula("!" * 150 + "x >= 1")
    assert robustness(f, Trace.from_arrays(dt=1, x=[3.0])) == 2.0


@pytest.mark.parametrize("text", ["U & a", "R <= 1", "a U inf", "in(U)"])
def test_reserved_words_are_not_names(text):
    with pytest.raises(StlplanError):
        P(text)


@pytest.mark.parametrize("text", ["a & F[2] b", "G (F[1] a)"])
def test_missing_bound_hint_inside_a_formula(text):
    assert "two bounds" in (syntax_error(text).hint or "")
