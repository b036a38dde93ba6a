"""The streaming monitor (stlplan.logic.streaming): its delayed outputs equal the
offline robustness signal exactly, sample by sample and over random chunkings, and
its work per sample does not grow with the trace or the window."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import TraceError, parse_formula
from stlplan.logic.robustness import robustness, robustness_signal
from stlplan.logic.streaming import StreamMonitor, stream_signal
from stlplan.logic.trace import Trace
from tests.logic.strategies import cases, examples

P = parse_formula


def _rows(trace: Trace):
    names = list(trace.signals)
    for j in range(len(trace)):
        yield {k: float(trace.signals[k][j]) for k in names}


@examples(300)
@given(cases(depth=3))
def test_sample_by_sample_equals_offline(case):
    f, trace, dt = case
    m = StreamMonitor(f, dt)
    got = [r for row in _rows(trace) if (r := m.update(row)) is not None]
    final = m.finish()
    assert final == robustness(f, trace)                       # exact, also unbounded
    if m.streaming:
        want = robustness_signal(f, trace)
        assert [v for _, v in got] == want.tolist()
        assert [t for t, _ in got] == pytest.approx(trace.times[: len(want)].tolist())
    else:
        assert got == []                 # unbounded operators: final only at finish


@examples(150)
@given(cases(depth=3), st.lists(st.integers(1, 7), min_size=1, max_size=12),
       st.booleans())
def test_random_chunkings_equal_offline(case, sizes, mix):
    """update_many over any chunking, interleaved with single updates, gives the same
    values as the offline signal."""
    f, trace, dt = case
    m = StreamMonitor(f, dt)
    n, j, out, single = len(trace), 0, [], False
    k = 0
    while j < n:
        size = sizes[k % len(sizes)]
        k += 1
        if mix and single:
            for row in list(_rows(trace))[j:j + size]:
                r = m.update(row)
                if r is not None:
                    out.append(r[1])
        else:
            vals = m.update_many({s: v[j:j + size] for s, v in trace.signals.items()})
            out.extend(vals.tolist())
        single = not single
        j += size
    assert m.finish() == robustness(f, trace)
    if m.streaming:
        assert out == robustness_signal(f, trace).tolist()


def test_shared_subformula_is_one_node():
    f = P("F[0,3] x >= 1 & G[0,2] F[0,3] x >= 1")
    m = StreamMonitor(f, 1.0)
    windows = [n for n in m._order if type(n).__name__ == "_Window"]
    assert len(windows) == 2                                  # F[0,3](x>=1) once


@pytest.mark.parametrize("text", ["G[0,100] x >= 0.2",
                                  "G[0,1000] (x >= 0.5 -> F[0,50] y <= -0.5)",
                                  "(x >= 0) U[10,200] (y >= 0)"])
def test_work_per_sample_is_flat_in_trace_length(text):
    """The node-step counter grows linearly: the same work per sample for 1e3 and
    1e4 samples past the horizon (no re-evaluation of windows)."""
    f = P(text)
    rng = np.random.default_rng(0)

    def work(n: int) -> tuple[int, int]:
        m = StreamMonitor(f, 1.0)
        h = m.horizon
        xs, ys = rng.uniform(-1, 1, h + n), rng.uniform(-1, 1, h + n)
        for k in range(h):
            m.update({"x": xs[k], "y": ys[k]})
        w0 = m.work
        for k in range(h, h + n):
            m.update({"x": xs[k], "y": ys[k]})
        return m.work - w0, m.memory()
    (w1, mem1), (w2, mem2) = work(1000), work(10000)
    assert w2 == 10 * w1
    assert mem2 <= mem1 * 1.1          # memory O(window), not O(trace)


def test_window_length_does_not_change_work_per_sample():
    works = []
    for w in (5, 1000):
        m = StreamMonitor(P(f"G[0,{w}] x >= 0.2"), 1.0)
        for v in np.random.default_rng(1).uniform(-1, 1, 3000):
            m.update({"x": float(v)})
        works.append(m.work)
    assert works[0] == works[1]


def test_missing_signal_is_a_trace_error():
    m = StreamMonitor(P("F[0,2] x >= 1"), 1.0)
    m.update({"x": 0.0, "y": 1.0})
    with pytest.raises(TraceError, match="sample 1"):
        m.update({"x": 0.0, "z": 1.0})


def test_short_trace_finish_is_a_trace_error():
    m = StreamMonitor(P("F[0,5] x >= 1"), 1.0)
    m.update({"x": 0.0})
    with pytest.raises(TraceError, match="needs 6 samples"):
        m.finish()


def test_stream_signal_with_regions():
    from stlplan.mission.loader import load_mission
    m = load_mission("specs/reach_avoid.stl")
    p = __import__("stlplan").plan(m)
    trace = p.trace()
    f = m.formula
    want = robustness_signal(f, trace, m.regions) if StreamMonitor(
        f, trace.dt, m.regions).streaming else None
    got = stream_signal(f, trace, m.regions)
    if want is not None:
        assert got.tolist() == want.tolist()


# ---------------------------------------------------------------- monitor --online

def _csv(tmp_path, xs, dt=0.5):
    path = tmp_path / "trace.csv"
    path.write_text("time,x\n" + "".join(f"{k * dt!r},{x!r}\n" for k, x in enumerate(xs)))
    return path


@examples(25)
@given(st.lists(st.floats(-3, 3, allow_nan=False), min_size=8, max_size=30))
def test_cli_online_verdict_equals_offline(tmp_path_factory, xs):
    from stlplan.cli import main
    import contextlib
    import io
    path = _csv(tmp_path_factory.mktemp("t"), xs)
    f = "G[0,1] (x >= 0 -> F[0,1.5] x <= -1)"
    want = robustness(P(f), Trace.from_arrays(dt=0.5, x=xs))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["monitor", "--online", "--formula", f, str(path)])
    assert code == (0 if want > 0 else 1)
    line = next(ln for ln in out.getvalue().splitlines() if ln.startswith("robustness"))
    assert float(line.split()[1]) == pytest.approx(want, rel=1e-5, abs=1e-12)


def test_cli_online_reads_stdin_and_stops_at_the_first_violation(monkeypatch, capsys):
    import io

    from stlplan.cli import main
    rows = "time,x\n" + "".join(f"{k},{v}\n" for k, v in enumerate([1, 2, -1, 0.5, 3, 3]))
    monkeypatch.setattr("sys.stdin", io.StringIO(rows))
    assert main(["monitor", "--online", "--stop-on-violation", "--formula",
                 "F[0,1] x >= 1.5", "-"]) == 1
    out = capsys.readouterr().out
    assert "violation  first at t = 2 (robustness -1), known at t = 3" in out
    assert "stopped    at the first violation (4 samples read)" in out


@pytest.mark.parametrize("rows, message", [
    ("time,x\n0,1\n1,nan\n", "trace.csv:3: column 'x': expected a finite number, got 'nan'"),
    ("time,x\n0,1\n1,2\n3,1\n", "trace.csv:4: the trace is not uniformly sampled at t = 3"),
    ("time,x\n0,1\n0,2\n", "trace.csv:3: time stamps must increase"),
    ("x\n1\n2\n", "trace.csv:1: the header needs a time column"),
    ("time,x\n0,1\n1\n", "trace.csv:3: 1 values, the header has 2"),
])
def test_cli_online_bad_trace_names_file_and_line(tmp_path, capsys, rows, message):
    from stlplan.cli import main
    path = tmp_path / "trace.csv"
    path.write_text(rows)
    assert main(["monitor", "--online", "--formula", "F[0,1] x >= 1.5", str(path)]) == 2
    assert message in capsys.readouterr().err
