"""How far a formula looks ahead (stlplan.logic.horizon), and the rule that a bound
off the dt grid is an error naming the bound and dt."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import SpecError, Trace, horizon_steps, horizon_time, parse_formula, robustness
from stlplan.logic import ast
from tests.logic.reference import horizon
from tests.logic.strategies import DTS, examples, formulas

P = parse_formula

STEPS = [
    # (formula, dt, horizon in steps)
    ("a", 1.0, 0),
    ("x >= 1 & !p", 1.0, 0),
    ("X a", 1.0, 1),
    ("X X a", 0.5, 2),                        # X is one step whatever dt is
    ("F[0,2] G[0,3] a", 1.0, 5),
    ("F[0,2] G[0,3] a", 0.5, 10),
    ("F[1,2] a", 0.25, 8),
    ("X F[0,1] a", 0.5, 3),
    ("F a", 1.0, 0),                          # unbounded: only the lower bound counts
    ("F[2, inf] a", 1.0, 2),
    ("G[1, inf] F[0,2] a", 1.0, 3),
    ("a U[1,3] F[0,2] b", 1.0, 5),            # b + max(lhs, rhs)
    ("G[0,4] a U[1,3] b", 1.0, 7),
    ("a R[0,2] X b", 1.0, 3),
    ("a U b", 1.0, 0),
    ("a U[2, inf] G[0,1] b", 1.0, 3),
    ("a & F[0,3] b | G[0,1] c", 1.0, 3),      # the largest operand
    ("a -> F[0,4] b", 1.0, 4),
    ("G[0,1] a <-> X b", 1.0, 1),
    ("!F[0,6] a", 1.0, 6),
]


@pytest.mark.parametrize("text, dt, steps", STEPS, ids=[f"{s[0]} dt={s[1]}" for s in STEPS])
def test_horizon_steps(text, dt, steps):
    assert horizon_steps(P(text), dt) == steps


TIMES = [
    ("a", None, 0.0),
    ("F[0,2] G[0,3] a", None, 5.0),
    ("F[0.5,1.5] a U[0.25, 2] b", None, 2.0 + 1.5),
    ("G[1, inf] F[0,2] a", None, 3.0),
    ("X a", 0.5, 0.5),
    ("X F[0,1] a", 0.1, 1.1),
]


@pytest.mark.parametrize("text, dt, time", TIMES, ids=[t[0] for t in TIMES])
def test_horizon_time(text, dt, time):
    assert horizon_time(P(text), dt) == pytest.approx(time)


def test_horizon_time_of_next_needs_dt():
    with pytest.raises(SpecError, match="X .*give dt"):
        horizon_time(P("F[0,1] X a"))


def test_bound_off_the_grid_names_the_bound_and_dt():
    with pytest.raises(SpecError) as e:
        horizon_steps(P("F[0, 0.3] a"), 0.2)
    msg = e.value.message
    assert "0.3" in msg and "dt = 0.2" in msg and "not a multiple" in msg
    assert "rounded" in e.value.hint
    assert (e.value.loc.line, e.value.loc.column) == (1, 2)      # the interval


def test_lower_bound_off_the_grid_inside_a_formula():
    with pytest.raises(SpecError) as e:
        horizon_steps(P("G[0, 1] (a ->\n  F[0.25, 1] b)"), 0.5)
    assert "0.25" in e.value.message and "dt = 0.5" in e.value.message
    assert (e.value.loc.line, e.value.loc.column) == (2, 4)


def test_unbounded_lower_bound_off_the_grid():
    with pytest.raises(SpecError, match="0.7 .* dt = 0.5"):
        horizon_steps(P("F[0.7, inf] a"), 0.5)


def test_robustness_refuses_a_bound_off_the_grid_too():
    with pytest.raises(SpecError, match="0.3 is not a multiple of the time step dt = 0.2"):
        robustness(P("F[0, 0.3] x >= 0"), Trace.from_arrays(dt=0.2, x=[0, 1, 2, 3]))


def test_absurdly_many_steps_are_refused():
    with pytest.raises(SpecError, match="more than 1e\\+09 time steps of dt = 0.001"):
        horizon_steps(P("F[0, 1e7] a"), 0.001)


def test_float_grid_is_not_an_error():
    # 0.3 / 0.1 = 2.9999999999999996 in floating point: still three steps
    assert horizon_steps(P("F[0, 0.3] a"), 0.1) == 3
    assert horizon_steps(P("F[0.7, 1.1] a"), 0.1) == 11


def test_interval_steps():
    assert ast.Interval(0.5, 1.5).steps(0.5) == (1, 3)
    assert ast.Interval(1.0).steps(0.25) == (4, None)
    with pytest.raises(SpecError, match="empty interval|must satisfy"):
        ast.Interval(2.0, 1.0)
    with pytest.raises(SpecError):
        ast.Interval(-1.0, 1.0)
    with pytest.raises(SpecError):
        ast.Interval(math.inf, math.inf)


@examples(200)
@given(st.data())
def test_horizon_matches_reference_definition(data):
    dt = data.draw(st.sampled_from(DTS))
    f = data.draw(formulas(dt, 4))
    steps = horizon_steps(f, dt)
    assert steps == horizon(f, dt)
    has_next = any(isinstance(g, ast.Next) for g in ast.walk(f))
    assert horizon_time(f, dt) == pytest.approx(steps * dt)
    if not has_next:
        assert horizon_time(f) == pytest.approx(steps * dt)
