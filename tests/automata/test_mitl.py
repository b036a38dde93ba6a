"""The MITL translation against the monitor: every trace of a small alphabet."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from stlplan.automata.mitl import translate
from stlplan.automata.product import Product, accepts
from stlplan.automata.timed import Lit
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.parser import parse_formula
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace

P, Q = ast.Prop("p"), ast.Prop("q")

OPERATORS = [
    "F[0,2] p", "F[1,3] p", "F[2,2] p", "F p", "F[1,inf] p",
    "G[0,2] p", "G[1,2] p", "G p", "G[1,inf] p",
    "p U[0,2] q", "p U[1,3] q", "p U q", "p U[2,inf] q",
    "p R[0,2] q", "p R[1,2] q", "p R q", "p R[1,inf] q",
    "X p", "!(p U[0,1] q)", "p -> F[0,1] q",
]
NESTED = [
    "G F[0,2] p", "F G[0,1] p", "G (p U[0,1] q)", "G (p R[0,1] q)", "(!q U p) & F q",
    "F[1,2] p & F[0,1] q", "G F p", "F G p", "(p U q) | G[0,1] !p", "G (q R p)",
    "F (p U[1,2] q)", "p R (F[0,1] q)", "G[0,2] (p | F[0,1] q)", "F[0,2] (p & F[0,1] q)",
]


def _traces(length: int):
    for bits in itertools.product(range(4), repeat=length):
        p = np.array([b & 1 for b in bits], float)
        q = np.array([b >> 1 for b in bits], float)
        word = [frozenset({Lit(P, bool(b & 1)), Lit(Q, bool(b >> 1))}) for b in bits]
        yield Trace.from_arrays(dt=1, p=p, q=q), word


def _check(text: str, extra: int) -> int:
    f = parse_formula(text, "MTL")
    net = translate(f)
    h = horizon_steps(f, 1)
    n = 0
    for length in range(h + 1, h + 1 + extra):
        prod = Product(net, length - 1)
        for trace, word in _traces(length):
            expected = robustness(f, trace) > 0
            assert accepts(net, word, product=prod) == expected, (text, word)
            n += 1
    return n


@pytest.mark.parametrize("text", OPERATORS)
def test_each_operator_accepts_exactly_what_the_monitor_accepts(text):
    """All traces over {p, q} of the formula's horizon + 1 .. + 3 samples."""
    assert _check(text, 3) > 0


@pytest.mark.parametrize("text", NESTED)
def test_nested_formulas_accept_exactly_what_the_monitor_accepts(text):
    assert _check(text, 2) > 0


@pytest.mark.slow
@pytest.mark.parametrize("text", OPERATORS + NESTED)
def test_longer_traces(text):
    assert _check(text, 5) > 0


@pytest.mark.parametrize("text", ["F[1,3] p", "G[1,2] F[0,1] p", "p U[1,3] q", "p R[1,3] q"])
def test_clock_caps_change_nothing(text):
    """Discrete time, clocks capped at their largest constant + 1: the same language
    as with unbounded clocks (so the product is finite and exact)."""
    f = parse_formula(text, "MTL")
    net = translate(f)
    h = horizon_steps(f, 1)
    for length in (h + 1, h + 3):
        capped, uncapped = Product(net, length - 1), Product(net, length - 1)
        for _, word in _traces(length):
            assert accepts(net, word, product=capped) == accepts(net, word, cap=False,
                                                                 product=uncapped)


def test_product_is_finite_over_a_long_run():
    """With capped clocks the reachable product states stop growing: a run of 200
    steps on a constant letter reaches as many states as one of 20."""
    net = translate(parse_formula("G (F[0,3] p & (p U[0,5] q))", "MTL"))

    def reach(steps):
        prod = Product(net, float("inf"))
        seen = frontier = {prod.initial()}
        letter = frozenset({Lit(P, False), Lit(Q, True)})
        for t in range(steps):
            frontier = {s for q in frontier for lab, s in prod.moves(q, min(t, 1))
                        if lab <= letter}
            seen = seen | frontier
        return seen
    assert len(reach(20)) == len(reach(200))


def test_components_are_explicit_timed_automata():
    net = translate(parse_formula("F[2,4] a & F[0,2] b", "MITL"))
    assert [c.name for c in net.components] == ["phi", "F1", "F2"]
    f1 = net.components[1]
    assert f1.clocks == ("x",) and f1.caps() == {"x": 5}
    assert set(f1.locations) == {"idle", "wait"} and f1.accepting == {"idle"}
    assert str(f1.invariants["wait"][0]) == "x <= 4"
    guards = {str(c) for e in f1.edges for c in e.guard}
    assert {"x >= 2", "x <= 4"} <= guards
    assert any(e.resets == {"x"} for e in f1.edges)
    text = net.text()
    assert "automaton F1: F[2, 4] a" in text and "reset x" in text


def test_unsupported_formulas_are_errors():
    with pytest.raises(StlplanError, match="interval starts at"):
        translate(parse_formula("G F[1,2] p", "MTL"))
    with pytest.raises(StlplanError, match="propositions and regions"):
        translate(parse_formula("F[0,2] x >= 1", "STL"))
