"""The online monitor (stlplan.logic.online): fed one sample at a time, its bounds
after each sample are the offline WEAK/STRONG bounds on the prefix, and its final
value is the offline robustness, exactly, on random formulas and traces."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given

from stlplan import TraceError, parse_formula
from stlplan.logic.online import OnlineMonitor, monitor_trace
from stlplan.logic.robustness import Policy, evaluate, robustness
from stlplan.logic.trace import Trace
from tests.logic.strategies import cases, examples

P = parse_formula


def _prefix(trace: Trace, k: int) -> Trace:
    return Trace(trace.times[:k], {n: v[:k] for n, v in trace.signals.items()}, trace.dt)


def _check(f, trace):
    history, final = monitor_trace(f, trace)
    assert final == robustness(f, trace)            # exact: min, max, negation
    for k, b in enumerate(history, start=1):
        pre = _prefix(trace, k)
        assert b.lower == evaluate(f, pre, policy=Policy.STRONG).robustness, k
        assert b.upper == evaluate(f, pre, policy=Policy.WEAK).robustness, k
        assert b.lower <= final <= b.upper, k       # sound: the final value stays inside


@examples(150)
@given(cases(depth=3))
def test_random_formulas_match_offline(case):
    f, trace, _ = case
    _check(f, trace)


@examples(100)
@given(cases(depth=3, nested=True))
def test_random_nested_unbounded_match_offline(case):
    f, trace, _ = case
    _check(f, trace)


def test_seed_mission_shape_hand_values():
    # F b & (!b U a) & G !c on a hand trace; b, a, c as linear predicates on x, y
    f = P("F x >= 2 & (!(x >= 2) U y >= 1) & G !(y >= 5)")
    x = [0, 1, 1, 3, 0]
    y = [0, 2, 0, 0, 4]
    trace = Trace.from_arrays(dt=1, x=x, y=y)
    history, final = monitor_trace(f, trace)
    assert final == robustness(f, trace) == 1.0
    # before anything is reached, F x >= 2 can still be anything: lower -inf
    assert history[0].lower == -math.inf
    # after one sample the until can still reach at most p(0) = 2 - x(0) = 2; after
    # two its witness y(1) = 2 gives min(q(1), p(0)) = 1 and any later witness is
    # capped by p(1) = 1
    assert history[0].upper == 2.0
    assert history[1].upper == 1.0
    assert [b.upper for b in history] == sorted((b.upper for b in history), reverse=True)


def test_bounds_tighten_and_decide():
    f = P("F[0,3] x >= 1")
    m = OnlineMonitor(f, dt=1.0)
    b0 = m.update({"x": 0.0})
    assert (b0.lower, b0.upper) == (-1.0, math.inf)
    b1 = m.update({"x": 2.0})
    assert b1.lower == 1.0 and b1.decided
    m.update({"x": 0.0})
    b3 = m.update({"x": 0.0})
    assert (b3.lower, b3.upper) == (1.0, 1.0)
    assert m.finish() == 1.0


def test_too_short_trace_raises_like_offline():
    m = OnlineMonitor(P("F[0,3] x >= 1"), dt=1.0)
    m.update({"x": 0.0})
    with pytest.raises(TraceError):
        m.finish()


def test_changing_signals_is_an_error():
    m = OnlineMonitor(P("G x >= 0"), dt=1.0)
    m.update({"x": 1.0})
    with pytest.raises(TraceError, match="signals"):
        m.update({"y": 1.0})


def test_per_sample_cost_does_not_grow():
    f = P("F[0,2] x >= 1 & G (x >= -5 -> F[0,3] y >= 0) & (x <= 4 U[1,inf] y >= 2)")
    rng = np.random.default_rng(0)
    m = OnlineMonitor(f, dt=1.0)
    assert not m.fallback

    def cost(k):
        best = math.inf
        for _ in range(3):
            t = time.perf_counter()
            for _ in range(k):
                m.update({"x": float(rng.normal()), "y": float(rng.normal())})
            best = min(best, (time.perf_counter() - t) / k)
        return best

    cost(50)
    early = cost(100)
    for _ in range(1500):
        m.update({"x": float(rng.normal()), "y": float(rng.normal())})
    late = cost(100)
    assert late < 3 * early, (early, late)


def test_nested_unbounded_falls_back_exactly():
    f = P("G F x >= 1")
    m = OnlineMonitor(f, dt=1.0)
    assert m.fallback == (m.fallback[0],) and len(m.fallback) == 1
    trace = Trace.from_arrays(dt=1, x=[0, 2, 0, 1.5])
    assert monitor_trace(f, trace)[1] == robustness(f, trace)


def test_regions_and_times(tmp_path):
    from stlplan.mission.loader import load_mission
    mission = load_mission("specs/unicycle_tube.stl")
    f = mission.formula
    n = mission.steps + 1
    t = np.linspace(0, 1, n)
    xy = {"uni.x": 0.5 + 6.5 * t, "uni.y": 0.5 + 6.5 * t ** 0.5}
    trace = Trace.from_arrays(dt=mission.dt, **xy)
    history, final = monitor_trace(f, trace, mission.regions)
    assert final == robustness(f, trace, mission.regions)
    # G !in(pi3) is unbounded: until the trace ends any suffix could still violate it
    last = history[-1]
    assert last.lower == -math.inf and last.upper >= final
    assert last.upper == evaluate(f, trace, mission.regions, Policy.WEAK).robustness
