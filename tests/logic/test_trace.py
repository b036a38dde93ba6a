"""Traces (stlplan.logic.trace) and the end-of-trace policies (STRICT, WEAK, STRONG)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import (
    Policy,
    SpecError,
    Trace,
    TraceError,
    Verdict,
    evaluate,
    parse_formula,
    robustness,
    robustness_signal,
)
from tests.logic.reference import horizon
from tests.logic.strategies import DTS, examples, formulas, ints, sampled, signal_columns

P = parse_formula
INF = math.inf


# ====================================================================== CSV

def test_csv_with_time_column():
    tr = Trace.from_csv_text("time, x, p\n0, 1.5, 0\n0.5, -2, 1\n1.0, 3e2, 1\n")
    assert len(tr) == 3 and tr.dt == 0.5
    np.testing.assert_array_equal(tr.times, [0, 0.5, 1.0])
    np.testing.assert_array_equal(tr.column("x"), [1.5, -2, 300])
    np.testing.assert_array_equal(tr.column("p"), [0, 1, 1])
    assert sorted(tr.signals) == ["p", "x"]                # time is not a signal


def test_csv_with_t_column_and_offset_start():
    tr = Trace.from_csv_text("t,x\n10,1\n12,2\n14,3\n")
    assert tr.dt == 2.0 and tr.times[0] == 10
    # a robustness at "t = 0" is at the first sample, wherever the clock starts
    assert robustness(P("F[0,2] x >= 2"), tr) == 0.0


def test_csv_without_time_column_needs_dt():
    tr = Trace.from_csv_text("x,y\n1,2\n3,4\n", dt=0.25)
    np.testing.assert_array_equal(tr.times, [0, 0.25])
    with pytest.raises(TraceError, match="no 'time' column"):
        Trace.from_csv_text("x,y\n1,2\n3,4\n")


def test_csv_columns_named_like_signals():
    tr = Trace.from_csv_text("time,x[1],quad.vx\n0,1,2\n1,3,-4\n")
    np.testing.assert_array_equal(robustness_signal(P("x[1] + quad.vx >= 0"), tr), [3, -1])


def test_non_uniform_times():
    with pytest.raises(TraceError, match="not uniformly sampled"):
        Trace.from_csv_text("time,x\n0,1\n1,2\n3,3\n")
    with pytest.raises(TraceError, match="not uniformly sampled"):
        Trace.from_csv_text("time,x\n0,1\n-1,2\n-2,3\n")     # decreasing
    with pytest.raises(TraceError, match="not uniformly sampled"):
        Trace(np.array([0.0, 0.0, 0.0]), {"x": np.zeros(3)})


def test_non_number_cell_names_line_and_column():
    with pytest.raises(TraceError) as e:
        Trace.from_csv_text("time,x,y\n0,1,2\n1,abc,3\n", file="run.csv")
    err = e.value
    assert err.loc.line == 3 and err.loc.file == "run.csv"
    assert "'abc'" in err.message and "'x'" in err.message and "not a number" in err.message
    assert str(err).startswith("run.csv:3:1: error:")


def test_empty_cell_is_not_a_number():
    with pytest.raises(TraceError, match="'' in column 'y'") as e:
        Trace.from_csv_text("time,x,y\n0,1,2\n1,2,\n")
    assert e.value.loc.line == 3


def test_row_with_wrong_number_of_cells():
    with pytest.raises(TraceError, match="3 values, the header has 2") as e:
        Trace.from_csv_text("time,x\n0,1\n1,2,3\n")
    assert e.value.loc.line == 3


def test_header_problems():
    with pytest.raises(TraceError, match="duplicate"):
        Trace.from_csv_text("time,x,x\n0,1,2\n")
    with pytest.raises(TraceError, match="header row and at least one sample"):
        Trace.from_csv_text("time,x\n")
    with pytest.raises(TraceError, match="header row and at least one sample"):
        Trace.from_csv_text("")


def test_from_csv_file(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("time,x\n0,1\n0.1,2\n")
    tr = Trace.from_csv(path)
    assert tr.dt == pytest.approx(0.1)
    with pytest.raises(TraceError, match="cannot read trace"):
        Trace.from_csv(tmp_path / "missing.csv")


def test_csv_round_trip():
    tr = Trace.from_arrays(dt=0.1, t0=2.0, x=[1 / 3, -2.5, 1e-300], p=[0, 1, 1])
    back = Trace.from_csv_text(tr.to_csv())
    np.testing.assert_array_equal(back.times, tr.times)
    for k in tr.signals:
        np.testing.assert_array_equal(back.column(k), tr.column(k))


def test_from_arrays_checks_lengths():
    with pytest.raises(TraceError, match="'y' has 2 samples, time has 3"):
        Trace.from_arrays(dt=1, x=[1, 2, 3], y=[1, 2])
    with pytest.raises(TraceError, match="no samples"):
        Trace.from_arrays(dt=1, x=[])


# ====================================================================== evaluation errors

def test_missing_column_names_it():
    tr = Trace.from_arrays(dt=1, x=[1, 2, 3], z=[0, 0, 0])
    with pytest.raises(TraceError) as e:
        robustness(P("x >= 0 &\n F[0,1] y <= 2"), tr)
    assert "'y'" in e.value.message and "x, z" in e.value.message
    assert (e.value.loc.line, e.value.loc.column) == (2, 9)     # at the predicate using it


def test_too_short_under_strict_says_how_many_samples():
    tr = Trace.from_arrays(dt=0.5, x=[1, 2, 3])
    with pytest.raises(TraceError) as e:
        robustness(P("F[0,1] G[0,0.5] x >= 0"), tr)        # horizon 3 steps: 4 samples
    msg = e.value.message
    assert "needs 4 samples" in msg and "has 3" in msg and "dt = 0.5" in msg
    assert "weak/strong" in e.value.hint
    # exactly long enough is fine: one value
    assert len(robustness_signal(P("F[0,1] G[0,0.5] x >= 0"),
                                 Trace.from_arrays(dt=0.5, x=[1, 2, 3, 4]))) == 1


def test_unknown_policy():
    with pytest.raises(SpecError, match="unknown end-of-trace policy"):
        robustness(P("x >= 0"), Trace.from_arrays(x=[1]), policy="lenient")


# ====================================================================== WEAK / STRONG

def test_weak_strong_by_hand():
    f = P("F[0,5] x >= 1")
    tr = Trace.from_arrays(dt=1, x=[0, 0])                # x - 1 = [-1, -1], 4 samples missing
    assert robustness(f, tr, policy="strong") == -1.0     # nothing better seen yet
    assert robustness(f, tr, policy="weak") == INF        # the future may reach it
    r = evaluate(f, tr, policy=Policy.WEAK)
    assert (r.lower, r.upper, r.robustness) == (-1.0, INF, INF)
    assert r.verdict is Verdict.UNKNOWN and not r.satisfied
    # once seen, F is decided whatever follows
    r = evaluate(f, Trace.from_arrays(dt=1, x=[0, 3]), policy="strong")
    assert (r.lower, r.verdict) == (2.0, Verdict.SATISFIED) and r.satisfied
    # and G is decided by a violation
    r = evaluate(P("G[0,5] x >= 1"), Trace.from_arrays(dt=1, x=[3, 0]), policy="weak")
    assert (r.lower, r.upper, r.verdict) == (-INF, -1.0, Verdict.VIOLATED)


def test_weak_strong_signals_have_one_value_per_sample():
    tr = Trace.from_arrays(dt=1, x=[3, -1, 2])
    f = P("G[0,1] x >= 0")                                 # x = [3, -1, 2]
    np.testing.assert_array_equal(robustness_signal(f, tr, policy="strong"), [-1, -1, -INF])
    np.testing.assert_array_equal(robustness_signal(f, tr, policy="weak"), [-1, -1, 2])


def test_strict_evaluate_is_exact():
    r = evaluate(P("F[0,1] x >= 1"), Trace.from_arrays(dt=1, x=[0, 3, 0]))
    assert (r.robustness, r.lower, r.upper, r.verdict) == (2.0, 2.0, 2.0, Verdict.SATISFIED)
    r = evaluate(P("x >= 1"), Trace.from_arrays(dt=1, x=[1]))
    assert r.verdict is Verdict.VIOLATED and r.boundary          # 0 is not > 0; on the boundary


@st.composite
def prefix_cases(draw):
    """A formula, a prefix of m samples and a completion of it.

    The completion is at least H+1 samples longer than the prefix (H the horizon):
    shorter completions fall outside the bounds when an unbounded operator has an
    operand with a horizon (a known bug, at the end of this file). At least two
    samples are seen: a single sample loses dt (another known bug)."""
    dt = draw(sampled(DTS))
    f = draw(formulas(dt, 3, nested=draw(st.booleans())))
    m = draw(ints(2, 8))
    n = m + horizon(f, dt) + 1 + draw(ints(0, 4))
    cols = draw(signal_columns(n))
    full = Trace.from_arrays(dt=dt, **cols)
    seen = Trace(full.times[:m], {k: v[:m] for k, v in cols.items()})
    return f, full, seen


@examples(300)
@given(prefix_cases())
def test_weak_and_strong_bound_every_completion(case):
    f, full, seen = case
    exact = robustness(f, full)
    r_weak = evaluate(f, seen, policy="weak")
    r_strong = evaluate(f, seen, policy="strong")
    assert r_weak.lower <= exact <= r_weak.upper
    assert (r_weak.lower, r_weak.upper) == (r_strong.lower, r_strong.upper)
    assert r_weak.robustness == r_weak.upper and r_strong.robustness == r_strong.lower
    # a decided verdict is the verdict of the completion
    if r_weak.verdict is Verdict.SATISFIED:
        assert exact > 0
    if r_weak.verdict is Verdict.VIOLATED:
        assert exact <= 0
    if r_weak.verdict is Verdict.UNKNOWN:
        assert r_weak.lower <= 0 < r_weak.upper


def test_nan_is_refused():
    with pytest.raises(TraceError, match="^run.csv:3:1: error: 'nan' in column 'x': expected "
                       "a finite number"):
        Trace.from_csv_text("time,x\n0,1\n1,nan\n", "run.csv")
    with pytest.raises(TraceError, match="NaN"):
        Trace.from_arrays(dt=1, x=[0, 1, float("nan")])
    with pytest.raises(TraceError, match="time stamps must be finite"):
        Trace(np.array([0.0, np.inf]), {"x": np.zeros(2)})


@st.composite
def bounded_cases(draw):
    dt = draw(sampled(DTS))
    f = draw(formulas(dt, 3, unbounded=False))
    n = horizon(f, dt) + 1 + draw(ints(0, 6))
    return f, Trace.from_arrays(dt=dt, **draw(signal_columns(n)))


@examples(150)
@given(bounded_cases())
def test_weak_strong_equal_strict_where_the_horizon_fits(case):
    # (bounded operators only: an unbounded one reads to the end, and WEAK/STRONG
    # read the trace as a prefix of a longer one)
    f, full = case
    h = len(full) - len(robustness_signal(f, full))
    strict = robustness_signal(f, full)
    for policy in ("weak", "strong"):
        np.testing.assert_array_equal(robustness_signal(f, full, policy=policy)[: len(full) - h],
                                      strict)


# ====================================================================== known bugs

@pytest.mark.parametrize("x, y, exact", [
    # (F[0,2] x >= 0) U y >= 0 has horizon 2, so on N samples its witnesses are
    # t' <= N-3. Seen: x = [1, 1, 1], y = [-1, -1, 5]; STRONG and WEAK both give 1
    # (witness t' = 2: y = 5 with F[0,2] x >= 0 = 1 at t'' = 0, 1).
    # N = 3, the trace as it is: only t' = 0, y0 = -1
    ([1, 1, 1], [-1, -1, 5], -1.0),
    # N = 4: t' = 0, 1: max(-1, min(y1 = -1, 1)) = -1
    ([1, 1, 1, -1], [-1, -1, 5, -1], -1.0),
])
def test_weak_strong_bound_short_completions(x, y, exact):
    f = P("(F[0,2] x >= 0) U y >= 0")
    assert robustness(f, Trace.from_arrays(dt=1, x=x, y=y)) == exact
    r = evaluate(f, Trace.from_arrays(dt=1, x=[1, 1, 1], y=[-1, -1, 5]), policy="strong")
    assert r.lower <= exact <= r.upper


def test_bad_cell_line_number_counts_blank_lines():
    with pytest.raises(TraceError) as e:
        Trace.from_csv_text("time,x\n0,1\n\n1,abc\n")
    assert e.value.loc.line == 4


def test_single_sample_trace_keeps_its_dt():
    with pytest.raises(TraceError, match="needs 2 samples"):
        robustness(P("F[0,0.5] x >= 0"), Trace.from_arrays(dt=0.5, x=[1.0]))


def test_weak_policy_on_a_single_sample():
    r = evaluate(P("F[0,0.5] x >= 0"), Trace.from_arrays(dt=0.5, x=[1.0]), policy="weak")
    assert (r.lower, r.upper, r.verdict) == (1.0, INF, Verdict.SATISFIED)
