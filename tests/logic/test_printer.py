"""The canonical printer (stlplan.logic.printer): parse(to_text(f)) == f for every tree
the parser can produce, and the fewest-parentheses text for hand-picked trees."""

from __future__ import annotations

import math

import pytest
from hypothesis import given

from stlplan import parse_formula, to_text
from stlplan.logic import ast
from stlplan.logic.printer import number
from tests.logic.strategies import examples, parser_asts

P = parse_formula


@examples(600)
@given(parser_asts())
def test_round_trip(f):
    text = to_text(f)
    assert P(text) == f, text


@examples(150)
@given(parser_asts())
def test_text_is_canonical(f):
    # printing what was parsed from the canonical text gives the same text again
    text = to_text(f)
    assert to_text(P(text)) == text


CANONICAL = [
    ("a & (b | c)", "a & (b | c)"),
    ("(a & b) | c", "a & b | c"),
    ("(a & b) & c", "(a & b) & c"),
    ("a and b and c", "a & b & c"),
    ("a U (b U c)", "a U b U c"),
    ("(a U b) U c", "(a U b) U c"),
    ("(!a) U b", "!a U b"),
    ("!(a U b)", "!(a U b)"),
    ("a U (b & c)", "a U (b & c)"),
    ("(F a) & b", "F a & b"),
    ("F (a & b)", "F (a & b)"),
    ("a -> (b -> c)", "a -> b -> c"),
    ("(a -> b) -> c", "(a -> b) -> c"),
    ("(a <-> b) <-> c", "(a <-> b) <-> c"),
    ("a <-> (b -> c)", "a <-> b -> c"),
    ("always[0,10] (x >= 0.5 implies eventually[0,2] y <= -1)",
     "G[0, 10] (x >= 0.5 -> F[0, 2] y <= -1)"),
    ("F[0, inf] a", "F a"),
    ("F[2, inf] a", "F[2, inf] a"),
    ("a U[0.5, 1.5] b", "a U[0.5, 1.5] b"),
    ("X ¬a", "X !a"),
    ("!(x <= 1)", "!(x <= 1)"),
    ("!dist(a, b) >= 1", "!(dist(a, b) >= 1)"),
    ("x <= y", "x - y <= 0"),
    ("3 <= x", "-x <= -3"),
    ("2*x - y <= 3.5", "2*x - y <= 3.5"),
    ("0.5*x + 2*y[1] >= 1e-7", "0.5*x + 2*y[1] >= 1e-07"),
    ("quad.vx ≤ 1", "quad.vx <= 1"),
    ("x - x <= 1", "0 <= 1"),
    ("in(uav1, A - 0.5)", "in(uav1, A - 0.5)"),
    ("in(A+0.25)", "in(A + 0.25)"),
    ("dist(a,b) >= 0.5", "dist(a, b) >= 0.5"),
    ("true | false", "true | false"),
]


@pytest.mark.parametrize("text, canonical", CANONICAL, ids=[c[0] for c in CANONICAL])
def test_canonical_text(text, canonical):
    assert to_text(P(text)) == canonical
    assert P(canonical) == P(text)


def test_numbers_read_back_exactly():
    for v in (0.0, 1.0, -3.0, 0.1, 1 / 3, 1e-7, 1e16, 1.5e300, -2.5e-300, 5e-324, 123456789.0):
        assert float(number(v)) == v
    assert number(2.0) == "2" and number(0.1) == "0.1" and number(math.inf) == "inf"


def test_empty_and_or_print_as_constants():
    assert to_text(ast.And(())) == "true"
    assert to_text(ast.Or(())) == "false"


def test_not_a_formula():
    with pytest.raises(TypeError):
        to_text("a")  # type: ignore[arg-type]
