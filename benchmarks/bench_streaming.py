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
  formula (``historically[0:w]``, ``once[0:w]``, ``since``), one ``update`` per sample.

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


def stlplan_update(text: str, xs, ys) -> tuple[float, list[float]]:
    m = StreamMonitor(parse_formula(text), 1.0)
    out = []
    t = time.perf_counter()
    for x, y in zip(xs, ys, strict=True):
        r = m.update({"x": x, "y": y})
        if r is not None:
            out.append(r[1])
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000, help="samples per trace")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1, 1, args.n).tolist()
    ys = rng.uniform(-1, 1, args.n).tolist()
    offline_trace = Trace.from_arrays(dt=1.0, x=xs, y=ys)
    cols = ("stlplan update", "stlplan many", "rtamt", "mstlo", "mstlo batch", "reelay")
    print(f"{'formula (us per sample)':44s}" + "".join(f"{c:>15s}" for c in cols))
    for ours, rt, ms, ree in ANCHORS:
        want = robustness_signal(parse_formula(ours), offline_trace).tolist()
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
                                      for v in res))
    print("stlplan outputs: equal to the offline robustness signal (checked)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
