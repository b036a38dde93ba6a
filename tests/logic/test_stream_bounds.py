"""The streaming monitor's pending bounds and its generated program: after every
sample (and every chunk) ``pending()`` gives, for each time not yet final, exactly the
STRONG and WEAK offline evaluation of the prefix seen; the generated per-node code
equals the offline signal with regions and distances too; the work per sample is flat
from 1e3 to 1e5 samples."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from stlplan import TraceError, parse_formula
from stlplan.logic.robustness import Policy, robustness_signal
from stlplan.logic.streaming import StreamMonitor
from stlplan.logic.trace import Trace
from tests.logic.reference import horizon
from tests.logic.strategies import DTS, examples, formulas, signal_columns

P = parse_formula


def _prefix(trace: Trace, k: int) -> Trace:
    return Trace(trace.times[:k], {n: v[:k] for n, v in trace.signals.items()}, trace.dt)


@st.composite
def bounded_cases(draw):
    """A formula without unbounded operators and a trace of any length from 1 to
    horizon + 8 samples (so prefixes shorter than the horizon occur)."""
    dt = draw(st.sampled_from(DTS))
    f = draw(formulas(dt, 3, False, unbounded=False))
    n = draw(st.integers(1, horizon(f, dt) + 8))
    return f, Trace.from_arrays(dt=dt, **draw(signal_columns(n))), dt


def _check_pending(m: StreamMonitor, f, trace: Trace, k: int) -> None:
    pre = _prefix(trace, k)
    got = m.pending()
    first = max(0, k - m.horizon)                    # the first time not yet final
    lo = robustness_signal(f, pre, policy=Policy.STRONG)[first:]
    hi = robustness_signal(f, pre, policy=Policy.WEAK)[first:]
    assert got.lower.tolist() == lo.tolist(), k
    assert got.upper.tolist() == hi.tolist(), k
    assert got.times.tolist() == pytest.approx(pre.times[first:].tolist())


@examples(120)
@given(bounded_cases(), st.lists(st.integers(0, 5), min_size=1, max_size=10))
def test_pending_bounds_equal_prefix_evaluation(case, sizes):
    """Fed by update (size 0 in ``sizes``) and update_many chunks in any mix, the
    pending bounds equal the offline STRONG/WEAK signal of the prefix, and every final
    value lies inside the bounds it had while pending."""
    f, trace, dt = case
    m = StreamMonitor(f, dt)
    j, k, n = 0, 0, len(trace)
    seen: dict[int, tuple[float, float]] = {}
    while j < n:
        size = sizes[k % len(sizes)]
        k += 1
        if size == 0:
            m.update({s: float(v[j]) for s, v in trace.signals.items()})
            j += 1
        else:
            m.update_many({s: v[j:j + size] for s, v in trace.signals.items()})
            j = min(n, j + size)
        _check_pending(m, f, trace, j)
        b = m.pending()
        first = max(0, j - m.horizon)
        for i, (lo, hi) in enumerate(zip(b.lower, b.upper, strict=True)):
            seen[first + i] = (lo, hi)
    if n > m.horizon:
        final = robustness_signal(f, trace)
        for t, v in enumerate(final):
            if t in seen:
                assert seen[t][0] <= v <= seen[t][1]


def test_pending_hand_values():
    m = StreamMonitor(P("F[0,2] x >= 1"), 1.0)
    m.update({"x": 0.0})
    b = m.pending()
    assert (b.times.tolist(), b.lower.tolist(), b.upper.tolist()) == ([0.0], [-1.0], [np.inf])
    m.update({"x": 3.0})
    m.update({"x": 2.0})                             # t = 0 final: 2
    b = m.pending()
    assert (b.times.tolist(), b.lower.tolist()) == ([1.0, 2.0], [2.0, 1.0])


def test_pending_needs_bounded_formula():
    m = StreamMonitor(P("G x >= 0"), 1.0)
    m.update({"x": 1.0})
    with pytest.raises(TraceError, match="OnlineMonitor"):
        m.pending()


class _Disc:
    """A disc of radius 1 at the origin that moves right at 0.5 per time unit (a
    RegionLike: signed distance, positive inside)."""

    def signed_distance(self, xy, t, buffer=0.0):
        centre = np.column_stack([0.5 * np.asarray(t), np.zeros(len(t))])
        return 1.0 - buffer - np.linalg.norm(xy - centre, axis=1)


@examples(40)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
                min_size=14, max_size=30))
def test_regions_and_distances_stream_like_offline(rows):
    """The atoms the program calls out to (in(A), dist) give the offline values."""
    f = P("G[0,3] (in(A) | dist(r, s) >= 1.5) & F[1,4] !in(A - 0.25) U[0,2] in(r, A)")
    cols = {"x": [r[0] for r in rows], "y": [r[1] for r in rows],
            "r.x": [r[0] for r in rows], "r.y": [r[2] for r in rows],
            "s.x": [r[1] for r in rows], "s.y": [r[2] for r in rows]}
    trace = Trace.from_arrays(dt=0.5, **cols)
    regions = {"A": _Disc()}
    m = StreamMonitor(f, 0.5, regions)
    got = [v for j in range(len(trace))
           if (v := m.update({k: float(c[j]) for k, c in trace.signals.items()})) is not None]
    assert [v for _, v in got] == robustness_signal(f, trace, regions).tolist()


@pytest.mark.parametrize("text", ["G[0,100] x >= 0.2",
                                  "G[0,1000] (x >= 0.5 -> F[0,50] y <= -0.5)",
                                  "(x >= 0) U[10,200] (y >= 0)"])
def test_work_and_memory_flat_from_1e3_to_1e5_samples(text):
    """The node-step counter per sample past the horizon is the same for 1e3 and 1e5
    samples (no re-evaluation of windows), and the values held stay O(window)."""
    rng = np.random.default_rng(3)

    def run(n: int) -> tuple[float, int]:
        m = StreamMonitor(P(text), 1.0)
        h = m.horizon
        xs, ys = rng.uniform(-1, 1, h + n).tolist(), rng.uniform(-1, 1, h + n).tolist()
        for k in range(h):
            m.update({"x": xs[k], "y": ys[k]})
        w0 = m.work
        for k in range(h, h + n):
            m.update({"x": xs[k], "y": ys[k]})
        return (m.work - w0) / n, m.memory()
    (w3, mem3), (w5, mem5) = run(1000), run(100_000)
    assert w3 == w5
    assert mem5 <= 1.1 * mem3


@pytest.mark.parametrize("feed", ["update", "update_many", "online"])
def test_nan_sample_is_a_trace_error(feed):
    """A NaN sample would pass through min and max unnoticed (a wrong verdict); it is
    rejected as the offline Trace rejects it. Regression: the streaming path took it."""
    from stlplan.logic.online import OnlineMonitor
    f = P("G[0,2] x >= 0")
    m = OnlineMonitor(f, 1.0) if feed == "online" else StreamMonitor(f, 1.0)
    m.update({"x": 1.0})
    with pytest.raises(TraceError, match="'x' is not a number \\(NaN\\) at sample 1"):
        if feed == "update_many":
            m.update_many({"x": np.array([np.nan])})
        else:
            m.update({"x": float("nan")})


@pytest.mark.parametrize("text, weak, strong", [
    ("x >= 0.5 -> F[0,3] y <= -0.5", True, False),     # WEAK: F past the end is +inf
    ("G[0,3] x >= 0", False, True),                    # STRONG: G past the end is -inf
    ("F[0,2] (x >= 0 | G[0,3] y >= 1)", False, False),  # G inside F: WEAK not decided
    ("!(F[0,2] x >= 0) & G[0,1] y >= 0", False, True),
    ("F[0,2] x >= 0 & G[0,2] y >= 0", False, True),
])
def test_saturated_pending_bounds_skip_evaluation_exactly(text, weak, strong):
    """Where the padding decides a side of the pending bounds (``saturated``) it is
    filled without evaluating; both sides still equal the offline prefix evaluation."""
    from stlplan.logic.rewrite import desugar
    from stlplan.logic.streaming import saturated
    f = P(text)
    assert (saturated(desugar(f), 1.0, True), saturated(desugar(f), 1.0, False)) == (weak, strong)
    rng = np.random.default_rng(5)
    trace = Trace.from_arrays(dt=1.0, x=rng.uniform(-1, 1, 12), y=rng.uniform(-1, 1, 12))
    m = StreamMonitor(f, 1.0)
    for k in range(len(trace)):
        m.update({s: float(v[k]) for s, v in trace.signals.items()})
        _check_pending(m, f, trace, k + 1)
