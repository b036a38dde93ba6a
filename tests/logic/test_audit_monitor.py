"""Audit of the monitor: an oracle of its own, rtamt, and hostile traces.

The oracle below is written from the README's "Semantics (exact, discrete time)" and
docs/design.md "Conventions" only, over formulas it builds as plain tuples and prints
as text for the parser (so it shares neither the AST walk nor the evaluator with
``stlplan.logic``, nor with ``tests/logic/reference.py``):

- atoms: ``lhs >= c`` / ``>`` give lhs - c, ``<=`` / ``<`` give c - lhs; a proposition
  +-inf; ``!`` minus, ``&`` min, ``|`` max, ``a -> b`` max(-a, b), ``<->`` both ways
- ``X p`` is p one sample later; ``F[a,b]`` / ``G[a,b]`` max / min over t+a .. t+b
- ``p U[a,b] q``: max over t' in the window of min(q(t'), min of p over [t, t'));
  ``p R[a,b] q``: min over t' of max(q(t'), max of p over [t, t')) (the dual, written out)
- an unbounded operator's witnesses run up to the last sample at which its operands'
  own horizon still fits.

Every randomized test has a fixed seed and runs in a few seconds.
"""

from __future__ import annotations

import io
import math
import random

import numpy as np
import pytest

from stlplan import Trace, parse_formula
from stlplan.errors import TraceError
from stlplan.logic import ast
from stlplan.logic.explain import explain
from stlplan.logic.online import OnlineMonitor
from stlplan.logic.online_command import monitor_stream
from stlplan.logic.robustness import evaluate, robustness, robustness_signal
from stlplan.logic.streaming import StreamMonitor

INF = math.inf


# ------------------------------------------------------------------ the oracle

def _h(f: tuple) -> int:
    """Horizon in steps (an unbounded operator counts its lower bound)."""
    k = f[0]
    if k in ("lin", "prop", "const"):
        return 0
    if k == "not":
        return _h(f[1])
    if k in ("and", "or", "imp", "iff"):
        return max(_h(f[1]), _h(f[2]))
    if k == "X":
        return 1 + _h(f[1])
    a, b = f[1], f[2]
    return (a if b is None else b) + max(_h(c) for c in f[3:])


def _rho(f: tuple, t: int, sig: dict, n: int, memo: dict) -> float:
    key = (id(f), t)
    if key in memo:
        return memo[key]
    k = f[0]

    def r(g, s):
        return _rho(g, s, sig, n, memo)

    if k == "lin":
        lhs = sum(c * sig[v][t] for c, v in f[1])
        out = lhs - f[3] if f[2] in (">=", ">") else f[3] - lhs
    elif k == "prop":
        out = INF if sig[f[1]][t] != 0 else -INF
    elif k == "const":
        out = INF if f[1] else -INF
    elif k == "not":
        out = -r(f[1], t)
    elif k == "and":
        out = min(r(f[1], t), r(f[2], t))
    elif k == "or":
        out = max(r(f[1], t), r(f[2], t))
    elif k == "imp":
        out = max(-r(f[1], t), r(f[2], t))
    elif k == "iff":
        u, v = r(f[1], t), r(f[2], t)
        out = min(max(-u, v), max(-v, u))
    elif k == "X":
        out = r(f[1], t + 1)
    else:
        a, b = f[1], f[2]
        last = t + b if b is not None else n - 1 - max(_h(c) for c in f[3:])
        window = range(t + a, last + 1)
        if k == "F":
            out = max((r(f[3], s) for s in window), default=-INF)
        elif k == "G":
            out = min((r(f[3], s) for s in window), default=INF)
        elif k == "U":
            out = max((min(r(f[4], s), min((r(f[3], u) for u in range(t, s)), default=INF))
                       for s in window), default=-INF)
        else:
            out = min((max(r(f[4], s), max((r(f[3], u) for u in range(t, s)), default=-INF))
                       for s in window), default=INF)
    memo[key] = out
    return out


def _text(f: tuple, dt: float) -> str:
    k = f[0]
    if k == "lin":
        s = ""
        for j, (c, v) in enumerate(f[1]):
            s += (f"{c!r} * {v}" if j == 0 else
                  f" + {c!r} * {v}" if c >= 0 else f" - {-c!r} * {v}")
        return f"{s} {f[2]} {f[3]!r}"
    if k == "prop":
        return f[1]
    if k == "const":
        return "true" if f[1] else "false"
    if k in ("not", "X"):
        return f"{'!' if k == 'not' else 'X'}({_text(f[1], dt)})"
    if k in ("and", "or", "imp", "iff"):
        op = {"and": "&", "or": "|", "imp": "->", "iff": "<->"}[k]
        return f"({_text(f[1], dt)}) {op} ({_text(f[2], dt)})"
    a, b = f[1], f[2]
    iv = (f"[{a * dt!r},{b * dt!r}]" if b is not None else
          f"[{a * dt!r},inf]" if a else "")
    if k in ("F", "G"):
        return f"{k}{iv}({_text(f[3], dt)})"
    return f"({_text(f[3], dt)}) {k}{iv} ({_text(f[4], dt)})"


def _formula(rng: random.Random, depth: int, props: bool = True, iff: bool = True) -> tuple:
    if depth == 0 or rng.random() < 0.25:
        u = rng.random()
        if u < 0.6 or not props:
            terms = ((rng.choice([1.0, -1.0, 2.0, 0.5]), rng.choice("xyz")),)
            if rng.random() < 0.3:
                terms += ((rng.choice([1.0, -1.0, 3.0]), rng.choice("xyz")),)
            return ("lin", terms, rng.choice([">=", "<=", ">", "<"]),
                    rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0, round(rng.uniform(-2, 2), 3)]))
        if u < 0.9:
            return ("prop", rng.choice("pq"))
        return ("const", rng.random() < 0.5)
    ops = ["not", "and", "or", "imp", "F", "G", "U", "R", "F", "G", "U", "X"]
    k = rng.choice(ops + (["iff"] if iff else []))

    def sub():
        return _formula(rng, depth - 1, props, iff)

    if k in ("not", "X"):
        return (k, sub())
    if k in ("and", "or", "imp", "iff"):
        return (k, sub(), sub())
    a = rng.randint(0, 2)
    b = None if rng.random() < 0.25 else a + rng.choice([0, 0, 1, 2, 3])   # [a,a] often
    return (k, a, b, sub()) if k in ("F", "G") else (k, a, b, sub(), sub())


def _value(rng: random.Random) -> float:
    return rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0, round(rng.uniform(-2, 2), 3)])


def _signals(rng: random.Random, n: int) -> dict[str, list[float]]:
    sig = {v: [_value(rng) for _ in range(n)] for v in "xyz"}
    sig.update({p: [float(rng.random() < 0.5) for _ in range(n)] for p in "pq"})
    return sig


def _close(a: float, b: float) -> bool:
    return a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12)


# ------------------------------------------------------------------ offline

def test_offline_signal_equals_the_oracle_at_every_sample():
    rng = random.Random(20261217)
    for _ in range(300):
        dt = rng.choice([1.0, 0.5, 0.25, 0.1])
        f = _formula(rng, rng.randint(1, 4))
        n = _h(f) + 1 + rng.randint(0, 5)
        sig = _signals(rng, n)
        got = robustness_signal(parse_formula(_text(f, dt)), Trace.from_arrays(dt=dt, **sig))
        memo: dict = {}
        want = [_rho(f, t, sig, n, memo) for t in range(n - _h(f))]
        assert len(got) == len(want), _text(f, dt)
        assert all(_close(g, w) for g, w in zip(got.tolist(), want, strict=True)), \
            (_text(f, dt), got.tolist(), want)


def test_offline_equals_rtamt_where_both_define_the_same():
    """rtamt's discrete-time offline monitor, dt = 1: no release, no iff (rtamt's is
    -|a - b|), propositions or constants; unbounded operators only over atoms-level
    operands and at [0, inf), where rtamt's "to the end of the trace" is ours."""
    rtamt = pytest.importorskip("rtamt")

    def fits(f, under=False):
        if f[0] in ("lin",):
            return True
        if f[0] in ("prop", "const", "iff", "R"):
            return False
        if f[0] in ("F", "G", "U"):
            if f[2] is None and (under or f[1] or any(_h(c) for c in f[3:])):
                return False
            return all(fits(c, True) for c in f[3:])
        return all(fits(c, under or f[0] == "X") for c in f[1:])

    def rt(f):
        k = f[0]
        if k == "lin":
            return _text(f, 1.0)
        if k == "not":
            return f"not({rt(f[1])})"
        if k == "X":
            return f"next({rt(f[1])})"
        if k in ("and", "or", "imp"):
            op = {"and": "and", "or": "or", "imp": "implies"}[k]
            return f"({rt(f[1])}) {op} ({rt(f[2])})"
        iv = f"[{f[1]}:{f[2]}]" if f[2] is not None else ""
        if k == "U":
            return f"({rt(f[3])}) until{iv} ({rt(f[4])})"
        return f"{'eventually' if k == 'F' else 'always'}{iv}({rt(f[3])})"

    rng = random.Random(7)
    done = 0
    while done < 120:
        f = _formula(rng, rng.randint(1, 3), props=False, iff=False)
        if not fits(f):
            continue
        done += 1
        n = _h(f) + 2 + rng.randint(0, 4)
        sig = {v: [_value(rng) for _ in range(n)] for v in "xyz"}
        spec = rtamt.StlDiscreteTimeSpecification()
        for v in "xyz":
            spec.declare_var(v, "float")
        spec.spec = f"({rt(f)})"
        spec.parse()
        theirs = spec.evaluate({"time": list(range(n)), **sig})[0][1]
        ours = robustness(parse_formula(_text(f, 1.0)), Trace.from_arrays(dt=1.0, **sig))
        assert _close(ours, theirs), (_text(f, 1.0), ours, theirs)
        assert _close(ours, _rho(f, 0, sig, n, {}))


def test_explain_ends_at_an_atom_whose_value_is_the_robustness():
    rng = random.Random(3)
    for _ in range(300):
        dt = rng.choice([1.0, 0.5])
        f = _formula(rng, rng.randint(1, 4))
        n = _h(f) + 1 + rng.randint(0, 5)
        sig = _signals(rng, n)
        formula, trace = parse_formula(_text(f, dt)), Trace.from_arrays(dt=dt, **sig)
        rho = robustness(formula, trace)
        path = explain(formula, trace)
        last = path[-1]
        sign = (-1) ** sum(isinstance(s.formula, ast.Not) for s in path)
        assert isinstance(last.formula, (ast.LinPred, ast.Prop, ast.Const)), path
        assert 0 <= last.sample < n and sign * last.value == rho, (_text(f, dt), path)
        if isinstance(last.formula, ast.LinPred):     # the atom's own value there
            lhs = sum(c * sig[str(v)][last.sample] for c, v in last.formula.terms)
            own = lhs - last.formula.rhs if last.formula.op in (">=", ">") else \
                last.formula.rhs - lhs
            assert _close(sign * own, rho)


# ------------------------------------------------------------------ online, streaming

def test_online_bounds_are_the_offline_prefix_bounds_and_contain_every_completion():
    rng = random.Random(11)
    for _ in range(120):
        dt = rng.choice([1.0, 0.5])
        f = _formula(rng, rng.randint(1, 3))
        text, h = _text(f, dt), _h(f)
        n = h + 1 + rng.randint(0, 4)
        sig = _signals(rng, n)
        formula = parse_formula(text)
        full = robustness(formula, Trace.from_arrays(dt=dt, **sig))
        om, sm, outs = OnlineMonitor(formula, dt), StreamMonitor(formula, dt), []
        for k in range(n):
            sample = {v: sig[v][k] for v in sig}
            b = om.update(sample)
            got = sm.update(sample)
            if got is not None:
                outs.append(got[1])
            prefix = {v: sig[v][: k + 1] for v in sig}
            r = evaluate(formula, Trace.from_arrays(dt=dt, **prefix), policy="weak")
            assert (b.lower, b.upper) == (r.lower, r.upper), (text, k)
            assert r.lower <= full <= r.upper, (text, k)
            for _ in range(3):           # other completions, of other lengths
                m = k + 1 + rng.randint(0, h + 3)
                if m < h + 1:
                    continue
                more = _signals(rng, m - k - 1)
                comp = {v: prefix[v] + more[v] for v in sig}
                assert r.lower - 1e-12 <= _rho(f, 0, comp, m, {}) <= r.upper + 1e-12, \
                    (text, k, m)
        assert om.finish() == full and sm.finish() == full, text
        if sm.streaming:
            assert outs == robustness_signal(formula, Trace.from_arrays(dt=dt, **sig)).tolist()


def test_online_monitor_evaluates_moving_regions_at_the_traces_own_times():
    """A trace that starts at t0 = 10: the cart (moving 0.3 m per time unit from
    x in [0, 1]) is at x in [3, 4] then, far from (0.5, 5). OnlineMonitor's temporal
    leaves used to stream their operands from t = 0 (the cart's start, where the point
    is inside it): a false violation."""
    from stlplan.mission.loader import load_mission
    from tests.conftest import REPO
    regions = load_mission(REPO / "specs" / "task1.stl").regions
    f = parse_formula("G[0,2] !in(cart)")
    times = 10.0 + 0.5 * np.arange(5)
    trace = Trace(times, {"x": np.full(5, 0.5), "y": np.full(5, 5.0)}, 0.5)
    want = robustness(f, trace, regions)
    assert want == pytest.approx(2.5)
    m = OnlineMonitor(f, 0.5, regions, t0=float(trace.times[0]))
    for _ in range(5):
        b = m.update({"x": 0.5, "y": 5.0})
        assert b.lower <= want <= b.upper
    assert m.finish() == want


def test_online_with_regions_distances_and_a_late_start_equals_offline():
    from stlplan.logic.horizon import horizon_steps
    from stlplan.mission.loader import load_mission
    from tests.conftest import REPO
    regions = load_mission(REPO / "specs" / "task1.stl").regions
    atoms = ["in(A)", "in(cart)", "in(door)", "in(wall)", "x >= 3", "dist(a, b) >= 1",
             "in(a, cart)", "in(b, door)"]
    rng = random.Random(5)

    def gen(d, dt):
        if d == 0 or rng.random() < 0.3:
            return rng.choice(atoms)
        k = rng.choice(["!", "&", "|", "F", "G", "U", "R", "X"])
        a = rng.randint(0, 2)
        iv = f"[{a * dt},{(a + rng.randint(0, 2)) * dt}]" if rng.random() < 0.8 else ""
        if k in "!X":
            return f"{k}({gen(d - 1, dt)})"
        if k in "&|":
            return f"({gen(d - 1, dt)}) {k} ({gen(d - 1, dt)})"
        if k in "FG":
            return f"{k}{iv} ({gen(d - 1, dt)})"
        return f"({gen(d - 1, dt)}) {k}{iv} ({gen(d - 1, dt)})"

    for _ in range(80):
        dt = rng.choice([0.5, 1.0])
        f = parse_formula(gen(rng.randint(1, 3), dt))
        n = horizon_steps(f, dt) + 1 + rng.randint(0, 4)
        t0 = rng.choice([0.0, dt * rng.randint(1, 30)])
        sig = {k: np.array([rng.uniform(0, 10) for _ in range(n)])
               for k in ["x", "y", "a.x", "a.y", "b.x", "b.y"]}
        trace = Trace(t0 + dt * np.arange(n), sig, dt)
        full = robustness(f, trace, regions)
        om, sm, outs = OnlineMonitor(f, dt, regions, t0), StreamMonitor(f, dt, regions, t0), []
        for k in range(n):
            sample = {v: float(sig[v][k]) for v in sig}
            b = om.update(sample)
            got = sm.update(sample)
            if got is not None:
                outs.append(got[1])
            prefix = Trace(trace.times[: k + 1], {v: sig[v][: k + 1] for v in sig}, dt)
            r = evaluate(f, prefix, regions, policy="weak")
            assert (b.lower, b.upper) == (r.lower, r.upper), (f, t0, k)
        assert om.finish() == full and sm.finish() == full, (f, t0)
        if sm.streaming:
            assert outs == robustness_signal(f, trace, regions).tolist(), (f, t0)


def test_stream_distance_is_the_offline_value_bit_for_bit():
    """dist was computed by another numpy call in the stream (one ulp apart here), so
    `monitor` and `monitor --online` gave opposite verdicts on this threshold."""
    a = (1.2389516442443171, 2.1057650988664642)
    b = (8.00746590354181, 9.369691586445807)
    sample = {"a.x": a[0], "a.y": a[1], "b.x": b[0], "b.y": b[1]}
    f = parse_formula("dist(a, b) >= 9.928615880135068")
    trace = Trace.from_arrays(dt=1.0, **{k: [v, v] for k, v in sample.items()})
    offline = robustness_signal(f, trace).tolist()
    sm = StreamMonitor(f, 1.0)
    assert [sm.update(sample)[1], sm.update(sample)[1]] == offline
    assert offline[0] > 0


@pytest.mark.parametrize("text", ["F[0,1] x >= 1", "G x >= 1", "(z >= 1) U[0,2] (y >= 0)",
                                  "p", "dist(a, b) >= 1", "G[0,1] (z >= 0 -> q)"])
def test_streams_name_a_missing_signal(text):
    f = parse_formula(text)
    for monitor in (OnlineMonitor(f, 1.0), StreamMonitor(f, 1.0)):
        with pytest.raises(TraceError, match="the trace has no signal"):
            for _ in range(3):
                monitor.update({"z": 1.0})
            monitor.finish()


def test_online_command_names_a_missing_signal():
    lines = io.StringIO("time,y\n0,1\n1,2\n")
    with pytest.raises(TraceError, match="the trace has no signal 'x' \\(it has: y\\)"):
        monitor_stream(parse_formula("F[0,1] x >= 1.5"), lines, "m.csv")


def test_overflowing_atoms_are_refused_not_judged():
    """2x - 2y with x = y = 1e308 is inf - inf = NaN: offline printed `robustness nan`,
    verdict `unknown` under the strict policy, the stream `violated`."""
    f = parse_formula("G[0,1] (2 * x - 2 * y >= 0)")
    trace = Trace.from_arrays(dt=1.0, x=[1.0, 1e308], y=[0.0, 1e308])
    with pytest.raises(TraceError, match="overflows at t = 1"):
        robustness(f, trace)
    sm = StreamMonitor(f, 1.0)
    with pytest.raises(TraceError, match="overflows at t = 1"):
        sm.update({"x": 1.0, "y": 0.0})
        sm.update({"x": 1e308, "y": 1e308})


# ------------------------------------------------------------------ CSV traces

def test_csv_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbftime,x\r\n0,1\r\n1,2\r\n2,3\r\n")
    tr = Trace.from_csv(path)
    assert tr.signals["x"].tolist() == [1.0, 2.0, 3.0] and tr.dt == 1.0
    text = path.read_text(encoding="utf-8")          # stdin: the BOM arrives as text
    assert Trace.from_csv_text(text, "-").signals["x"].tolist() == [1.0, 2.0, 3.0]
    r = monitor_stream(parse_formula("F[0,1] x >= 1.5"), io.StringIO(text), "bom.csv")
    assert r.robustness == 0.5


def test_csv_of_one_sample_names_the_file():
    with pytest.raises(TraceError, match="one.csv: a trace of one sample"):
        Trace.from_csv_text("time,x\n0,1\n", "one.csv")
    assert Trace.from_csv_text("x\n1\n", "one.csv", dt=0.5).dt == 0.5


@pytest.mark.parametrize("rows, line, message", [
    ("time,x\n0,1\n1,2\n2,inf\n", 4, "'inf' in column 'x': expected a finite number"),
    ("time,x\n0,1\n\n1,nan\n", 4, "'nan' in column 'x': expected a finite number"),
    ("time,x\n0,abc\n1,inf\n", 2, "'abc' in column 'x' is not a number"),
    ("time,x\n0,1\n1,1e999\n", 3, "'1e999' in column 'x': expected a finite number"),
    ("time,x\n0,1\n1,\n", 3, "'' in column 'x' is not a number"),
])
def test_csv_bad_cells_are_named_by_line(rows, line, message):
    with pytest.raises(TraceError) as err:
        Trace.from_csv_text(rows, "bad.csv")
    assert f"bad.csv:{line}:1" in str(err.value) and message in str(err.value)


def test_csv_reads_back_what_to_csv_wrote():
    rng = np.random.default_rng(0)
    tr = Trace.from_arrays(dt=0.1, t0=3.0, x=rng.normal(size=500), y=rng.normal(size=500))
    back = Trace.from_csv_text(tr.to_csv())
    assert back.times.tolist() == tr.times.tolist()
    assert all(back.signals[k].tolist() == tr.signals[k].tolist() for k in "xy")


def test_online_takes_the_same_time_column_as_offline():
    """A header with both `t` and `time`: Trace.from_csv takes `time` (``t`` a signal);
    the stream took the first column of either name."""
    text = "t,time,x\n10,0,1\n11,1,2\n12,2,3\n"
    f = parse_formula("F[0,1] t >= 11.5")
    want = robustness(f, Trace.from_csv_text(text))
    r = monitor_stream(f, io.StringIO(text), "tt.csv")
    assert r.robustness == want == -0.5


def test_online_refuses_the_time_stamps_offline_refuses():
    """One stamp 1 % of a step off the grid at sample 25000: offline refuses it, and so
    must the stream, whose tolerance used to grow with the number of samples (1e-6 per
    sample: a whole dropped sample passed after a million)."""
    n = 30000
    times = [k * 0.5 for k in range(n)]
    times[25000] += 0.005
    text = "time,x\n" + "".join(f"{t!r},1\n" for t in times)
    with pytest.raises(TraceError, match="not uniformly sampled"):
        Trace.from_csv_text(text, "j.csv")
    with pytest.raises(TraceError, match="j.csv:25002: the trace is not uniformly sampled"):
        monitor_stream(parse_formula("x >= 0"), io.StringIO(text), "j.csv")


def test_online_csv_errors_name_the_file_and_line():
    text = 'time,x\n0,1\n1,"' + "1" * 200000 + '"\n'
    with pytest.raises(TraceError, match="big.csv:3: not CSV: field larger"):
        monitor_stream(parse_formula("x >= 0"), io.StringIO(text), "big.csv")


# ------------------------------------------------------------------ end-of-trace policies

def test_weak_and_strong_bounds_of_long_windows_pad_only_what_the_prefix_can_see():
    """`G[0, 3e6] ...` on five samples under --policy weak padded 3e6 samples per
    subformula (G[0, 1e9]: an 8 GB allocation, exit 70 or the OOM killer). Windows wider
    than the prefix + 1 see nothing more, so the values are those of [0, 6]."""
    import tracemalloc
    trace = Trace.from_arrays(dt=1.0, x=[1.0, 2.0, -1.0, 2.0, 2.0])
    long = parse_formula("G[0,3000000] (x >= 0 | F[2,3000000] x <= -5) & F[4000000,4000001] x >= 1")
    short = parse_formula("G[0,6] (x >= 0 | F[2,8] x <= -5) & F[6,7] x >= 1")
    for policy in ("weak", "strong"):
        tracemalloc.start()
        try:
            got = robustness_signal(long, trace, policy=policy)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 5e6, peak
        assert got.tolist() == robustness_signal(short, trace, policy=policy).tolist()


@pytest.mark.filterwarnings("ignore:invalid value encountered in multiply:RuntimeWarning")
@pytest.mark.parametrize("dt", [0.0, -1.0, math.nan, math.inf])
def test_a_trace_of_one_sample_needs_a_positive_period(dt):
    """dt = 0 gave ZeroDivisionError at the first interval; dt = -1 turned F[0,1] into
    an empty window and a value."""
    with pytest.raises(TraceError, match="sampling period must be a positive number"):
        robustness(parse_formula("F[0,1] x >= 0"), Trace.from_arrays(dt=dt, x=[1.0]))
