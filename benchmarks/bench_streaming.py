"""Per-sample cost of stlplan's streaming monitor beside rtamt, mstlo and reelay, in one run.

Usage::

    nice python benchmarks/bench_streaming.py [--n 10000] [--repeat 3]

Signals x, y uniform on [-1, 1], one sample per time unit. For each anchor formula
(issue 15), the mean cost per sample (microseconds, best of --repeat) of:

- ``stlplan update``: ``StreamMonitor.update`` one sample at a time (delayed exact
  outputs: the value at t once t + horizon has arrived);
- ``stlplan many``: ``StreamMonitor.update_many`` in chunks of 1000 samples;
- ``rtamt``: rtamt's discrete-time online monitor, ``update`` per sample (it pastifies
  the bounded future formula, the same delayed outputs);
- ``mstlo``: mstlo-python's incremental ``DelayedQuantitative`` monitor, ``update``
  per signal and sample (two calls per sample when the formula reads x and y), and
  ``mstlo batch``: ``update_batch`` over chunks of 1000;
- ``reelay``: reelay's discrete robustness monitor on the past-time mirror of the
  formula (``historically[0:w]``, ``once[0:w]``, ``since``), one ``update`` per sample;
- ``memory``: the values stlplan's monitor holds at the end (``StreamMonitor.memory``).

Every stlplan figure is checked: its outputs equal the offline robustness signal
exactly. mstlo and reelay are speed anchors only (their until and past-time
semantics differ from ours on some samples). Peers missing from the environment
(``pip install -e '.[bench]'``) print ``n/a``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan import Trace, parse_formula  # noqa: E402
from stlplan.logic.robustness import robustness_signal  # noqa: E402
from stlplan.logic.streaming import StreamMonitor  # noqa: E402

#: (stlplan, rtamt, mstlo, reelay past-time mirror or None)
ANCHORS = [
    ("G[0,5] x >= 0.2", "always[0,5](x >= 0.2)", "G[0, 5](x > 0.2)",
     "historically[0:5]{x > 0.2}"),
    ("G[0,100] x >= 0.2", "always[0,100](x >= 0.2)", "G[0, 100](x > 0.2)",
     "historically[0:100]{x > 0.2}"),
    ("G[0,1000] x >= 0.2", "always[0,1000](x >= 0.2)", "G[0, 1000](x > 0.2)",
     "historically[0:1000]{x > 0.2}"),
    ("G[0,1000] (x >= 0.5 -> F[0,50] y <= -0.5)",
     "always[0,1000]((x >= 0.5) implies (eventually[0,50](y <= -0.5)))",
     "G[0, 1000]((x > 0.5) -> F[0, 50](y < -0.5))",
     "historically[0:1000]({x > 0.5} -> once[0:50]{y < -0.5})"),
    ("(x >= 0) U[10,200] (y >= 0)", "(x >= 0) until[10,200] (y >= 0)",
     "(x > 0) U[10, 200] (y > 0)", "{x > 0} since[10:200] {y > 0}"),
]


def _best(fn, repeat: int) -> float:
    return min(fn() for _ in range(repeat))


#: values held by the last ``stlplan_update`` monitor (``StreamMonitor.memory``)
MEMORY: dict[str, int] = {}


def stlplan_update(text: str, xs, ys) -> tuple[float, list[float]]:
    m = StreamMonitor(parse_formula(text), 1.0)
    out = []
    update = m.update
    t = time.perf_counter()
    for x, y in zip(xs, ys, strict=True):
        r = update({"x": x, "y": y})
        if r is not None:
            out.append(r[1])
    MEMORY[text] = m.memory()
    return (time.perf_counter() - t) / len(xs), out


def stlplan_many(text: str, xs, ys, chunk: int = 1000) -> tuple[float, list[float]]:
    m = StreamMonitor(parse_formula(text), 1.0)
    X, Y = np.asarray(xs), np.asarray(ys)
    out = []
    t = time.perf_counter()
    for j in range(0, len(X), chunk):
        out.extend(m.update_many({"x": X[j:j + chunk], "y": Y[j:j + chunk]}).tolist())
    return (time.perf_counter() - t) / len(X), out


def rtamt_update(text: str, xs, ys) -> float | None:
    try:
        import rtamt
    except ImportError:
        return None
    spec = rtamt.StlDiscreteTimeSpecification()
    for v in ("x", "y"):
        spec.declare_var(v, "float")
    spec.spec = text
    spec.parse()
    spec.pastify()
    t = time.perf_counter()
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        spec.update(k, [("x", x), ("y", y)])
    return (time.perf_counter() - t) / len(xs)


def _mstlo(text: str):
    try:
        import mstlo_python as M
    except ImportError:
        return None, None
    return M, M.parse_formula(text)


def mstlo_update(text: str, xs, ys) -> float | None:
    M, phi = _mstlo(text)
    if M is None:
        return None
    m = M.Monitor(phi, semantics="DelayedQuantitative")
    uses_y = "y" in text
    t = time.perf_counter()
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        m.update("x", x, float(k))
        if uses_y:
            m.update("y", y, float(k))
    return (time.perf_counter() - t) / len(xs)


def mstlo_batch(text: str, xs, ys, chunk: int = 1000) -> float | None:
    M, phi = _mstlo(text)
    if M is None:
        return None
    m = M.Monitor(phi, semantics="DelayedQuantitative")
    uses_y = "y" in text
    ts = np.arange(len(xs), dtype=float).tolist()
    t = time.perf_counter()
    for j in range(0, len(xs), chunk):
        steps = {"x": list(zip(xs[j:j + chunk], ts[j:j + chunk], strict=True))}
        if uses_y:
            steps["y"] = list(zip(ys[j:j + chunk], ts[j:j + chunk], strict=True))
        m.update_batch(steps)
    return (time.perf_counter() - t) / len(xs)


def reelay_update(pattern: str | None, xs, ys) -> float | None:
    try:
        import reelay
    except ImportError:
        return None
    if pattern is None:
        return None
    m = reelay.discrete_timed_monitor(pattern=pattern, semantics="robustness")
    t = time.perf_counter()
    for x, y in zip(xs, ys, strict=True):
        m.update({"x": x, "y": y})
    return (time.perf_counter() - t) / len(xs)


def _timed(feed, c: int):
    """A generator that, sent a chunk number k, feeds samples k*c .. (k+1)*c - 1
    through ``feed(lo, hi)`` (which keeps its monitor's state) and yields the time
    per sample."""
    k = yield None
    while True:
        t = time.perf_counter()
        feed(k * c, (k + 1) * c)
        k = yield (time.perf_counter() - t) / c


def interleaved(ours: str, rt: str, ms: str, ree: str | None, xs, ys, c: int,
                rtamt_rounds: int) -> tuple[list[float | None], list[float], int]:
    """Every tool keeps one monitor over the whole trace; chunks of ``c`` samples are
    fed round-robin (stlplan, stlplan many, rtamt, mstlo, mstlo batch, reelay, then
    the next chunk), and each tool's figure is its best chunk: on a shared machine the
    load then hits every tool alike. rtamt gets only the first ``rtamt_rounds`` chunks
    (it is up to 1e4 times slower). Returns the figures, stlplan's outputs (checked by
    the caller) and stlplan's memory."""
    feeds: list = []
    out: list[float] = []
    m = StreamMonitor(parse_formula(ours), 1.0)
    update = m.update

    def ours_one(lo, hi):
        for x, y in zip(xs[lo:hi], ys[lo:hi], strict=True):
            r = update({"x": x, "y": y})
            if r is not None:
                out.append(r[1])
    feeds.append(ours_one)
    mm = StreamMonitor(parse_formula(ours), 1.0)
    X, Y = np.asarray(xs), np.asarray(ys)
    many_out: list[float] = []
    feeds.append(lambda lo, hi: many_out.extend(
        mm.update_many({"x": X[lo:hi], "y": Y[lo:hi]}).tolist()))
    try:
        import rtamt
        spec = rtamt.StlDiscreteTimeSpecification()
        for v in ("x", "y"):
            spec.declare_var(v, "float")
        spec.spec = rt
        spec.parse()
        spec.pastify()
        feeds.append(lambda lo, hi: [spec.update(k, [("x", xs[k]), ("y", ys[k])])
                                     for k in range(lo, hi)])
    except ImportError:
        feeds.append(None)
    M, phi = _mstlo(ms)
    if M is not None:
        m1 = M.Monitor(phi, semantics="DelayedQuantitative")
        m2 = M.Monitor(M.parse_formula(ms), semantics="DelayedQuantitative")
        uses_y = "y" in ms

        def mstlo_one(lo, hi):
            for k in range(lo, hi):
                m1.update("x", xs[k], float(k))
                if uses_y:
                    m1.update("y", ys[k], float(k))

        def mstlo_many(lo, hi):
            ts = [float(k) for k in range(lo, hi)]
            steps = {"x": list(zip(xs[lo:hi], ts, strict=True))}
            if uses_y:
                steps["y"] = list(zip(ys[lo:hi], ts, strict=True))
            m2.update_batch(steps)
        feeds += [mstlo_one, mstlo_many]
    else:
        feeds += [None, None]
    try:
        import reelay
        rm = reelay.discrete_timed_monitor(pattern=ree, semantics="robustness") if ree else None
    except ImportError:
        rm = None
    feeds.append(None if rm is None else
                 (lambda lo, hi: [rm.update({"x": x, "y": y})
                                  for x, y in zip(xs[lo:hi], ys[lo:hi], strict=True)]))
    gens = []
    for f in feeds:
        g = None if f is None else _timed(f, c)
        if g is not None:
            next(g)
        gens.append(g)
    best: list[float | None] = [None if g is None else np.inf for g in gens]
    for k in range(len(xs) // c):
        for j, g in enumerate(gens):
            if g is None or (j == 2 and k >= rtamt_rounds):
                continue
            best[j] = min(best[j], g.send(k))
    if many_out != out:
        raise SystemExit(f"MISMATCH: update_many and update differ on {ours}")
    return best, out, m.memory()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="samples per trace")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--interleave", type=int, default=0, metavar="C",
                    help="feed every tool chunks of C samples round-robin and report "
                         "each tool's best chunk (robust on a loaded machine)")
    ap.add_argument("--rtamt-rounds", type=int, default=2)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1, 1, args.n).tolist()
    ys = rng.uniform(-1, 1, args.n).tolist()
    offline_trace = Trace.from_arrays(dt=1.0, x=xs, y=ys)
    cols = ("stlplan update", "stlplan many", "rtamt", "mstlo", "mstlo batch", "reelay")
    print(f"{'formula (us per sample)':44s}" + "".join(f"{c:>15s}" for c in cols)
          + f"{'memory':>8s}")
    for ours, rt, ms, ree in ANCHORS:
        want = robustness_signal(parse_formula(ours), offline_trace).tolist()
        if args.interleave:
            res, out, mem = interleaved(ours, rt, ms, ree, xs, ys, args.interleave,
                                        args.rtamt_rounds)
            if out != want[:len(out)] or len(out) < len(xs) - 1100:
                raise SystemExit(f"MISMATCH: stlplan on {ours} differs from offline")
            print(f"{ours:44s}" + "".join(f"{'n/a':>15s}" if v is None else
                                          f"{v * 1e6:15.2f}" for v in res) + f"{mem:8d}")
            continue
        res = []
        for fn in (stlplan_update, stlplan_many):
            best, out = np.inf, None
            for _ in range(args.repeat):
                s, out = fn(ours, xs, ys)
                best = min(best, s)
            if out != want:
                raise SystemExit(f"MISMATCH: {fn.__name__} on {ours} differs from offline")
            res.append(best)
        for fn, arg in ((rtamt_update, rt), (mstlo_update, ms), (mstlo_batch, ms),
                        (reelay_update, ree)):
            v = fn(arg, xs, ys)
            res.append(None if v is None else min([v] + [fn(arg, xs, ys)
                                                         for _ in range(args.repeat - 1)]))
        print(f"{ours:44s}" + "".join(f"{'n/a':>15s}" if v is None else f"{v * 1e6:15.2f}"
                                      for v in res) + f"{MEMORY[ours]:8d}")
    print("stlplan outputs: equal to the offline robustness signal (checked); memory: "
          "values held by stlplan's program (windows, delay lines, the last horizon + 1 "
          "samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
