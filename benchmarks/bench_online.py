"""Per-sample cost of stlplan's online monitor against rtamt's online monitor, vs trace length.

Usage::

    nice python benchmarks/bench_online.py [--sizes 1000,10000,50000] [--window 5,50]

The workload: ``G (x >= -3 -> F[0,w] y >= 0)`` fed one sample at a time, for each
window w. stlplan's monitor (``stlplan.logic.online``) gives after each sample the
bounds of the whole formula's robustness at t = 0. rtamt cannot monitor an unbounded
future ``always`` online ("Cannot pastify an unbounded always"), so it runs the
past-time formula that does the same work per sample, ``historically((x >= -3)
implies once[0,w](y >= 0))``: the running minimum, over the samples already settled,
of the windowed operand (rtamt's discrete-time online monitor, ``update`` per
sample). The figure per size is the mean cost of the samples in the last tenth of
the trace (so growth with length shows), best of --repeat runs. At the end stlplan's
final value is checked against the offline monitor (exact equality).

A second table (``--issue``) runs the online monitor on the formulas of issue 15
(signals uniform on [-1, 1]), per sample in the first and the last tenth of
--issue-n samples (the best chunk of 100 samples in each, as the machine is
shared), with the bounds after the last sample checked against the offline
STRONG/WEAK evaluation of the whole prefix.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan import Trace, parse_formula, robustness  # noqa: E402
from stlplan.logic.online import OnlineMonitor  # noqa: E402


def run_stlplan(f, xs, ys) -> tuple[float, float]:
    m = OnlineMonitor(f, dt=1.0)
    n = len(xs)
    tail = n - n // 10
    for k in range(tail):
        m.update({"x": xs[k], "y": ys[k]})
    t = time.perf_counter()
    for k in range(tail, n):
        m.update({"x": xs[k], "y": ys[k]})
    per = (time.perf_counter() - t) / (n - tail)
    return per, m.finish()


def run_rtamt(w: int, xs, ys) -> float | None:
    try:
        import rtamt
    except ImportError:
        return None
    spec = rtamt.StlDiscreteTimeSpecification()
    for v in ("x", "y", "out"):
        spec.declare_var(v, "float")
    spec.spec = f"out = historically((x >= -3) implies (once[0,{w}](y >= 0)))"
    spec.parse()
    n = len(xs)
    tail = n - n // 10
    for k in range(tail):
        spec.update(k, [("x", xs[k]), ("y", ys[k])])
    t = time.perf_counter()
    for k in range(tail, n):
        spec.update(k, [("x", xs[k]), ("y", ys[k])])
    return (time.perf_counter() - t) / (n - tail)


#: the formulas of issue 15, as OnlineMonitor workloads (bounds at t = 0 per sample)
ISSUE = ["G[0,100] x >= 0.2", "G x >= 0.2", "G (x >= 0.5 -> F[0,50] y <= -0.5)",
         "(x >= -3) U (y >= 3.5)", "(x >= 0) U[10,200] (y >= 0)",
         "G[0,1000] (x >= 0.5 -> F[0,50] y <= -0.5)",
         "G[0,3000] (x >= -3 -> F[0,100] y >= 0)"]


def issue_table(n: int) -> None:
    from stlplan.logic.robustness import Policy, evaluate
    rng = np.random.default_rng(1)
    xs, ys = rng.uniform(-1, 1, n).tolist(), rng.uniform(-1, 1, n).tolist()
    tenth = max(1, n // 10)
    print(f"{'formula (OnlineMonitor, us/sample)':44s} {'first 10%':>10s} {'last 10%':>10s}")
    for text in ISSUE:
        f = parse_formula(text)
        m = OnlineMonitor(f, dt=1.0)
        cost = []
        for lo, hi in ((0, tenth), (tenth, n - tenth), (n - tenth, n)):
            best = np.inf                  # the best chunk of 100: robust to the load
            for c in range(lo, hi, 100):
                t = time.perf_counter()
                for k in range(c, min(hi, c + 100)):
                    b = m.update({"x": xs[k], "y": ys[k]})
                best = min(best, (time.perf_counter() - t) / (min(hi, c + 100) - c))
            cost.append(best)
        trace = Trace.from_arrays(dt=1.0, x=xs, y=ys)
        want = (evaluate(f, trace, policy=Policy.STRONG).robustness,
                evaluate(f, trace, policy=Policy.WEAK).robustness)
        ok = "exact" if (b.lower, b.upper) == want else f"MISMATCH {b} != {want}"
        print(f"{text:44s} {cost[0] * 1e6:10.1f} {cost[2] * 1e6:10.1f}   bounds vs offline: {ok}")


def blocks(text: str, size: int, count: int) -> None:
    """Mean cost per sample of ``text`` (OnlineMonitor) over ``count`` consecutive
    blocks of ``size`` samples: growth with the trace shows as a rising row."""
    rng = np.random.default_rng(1)
    n = size * count
    xs, ys = rng.uniform(-1, 1, n).tolist(), rng.uniform(-1, 1, n).tolist()
    m = OnlineMonitor(parse_formula(text), dt=1.0)
    row = []
    for lo in range(0, n, size):
        t = time.perf_counter()
        for k in range(lo, lo + size):
            m.update({"x": xs[k], "y": ys[k]})
        row.append((time.perf_counter() - t) / size * 1e6)
    print(f"{text}: us per sample in blocks of {size}: " + ", ".join(f"{v:.1f}" for v in row))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,50000")
    ap.add_argument("--window", default="5,50")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--issue", action="store_true", help="only the issue-15 table")
    ap.add_argument("--issue-n", type=int, default=5000)
    ap.add_argument("--blocks", metavar="FORMULA",
                    help="only: the mean cost per sample of FORMULA in 3 blocks of 1000")
    args = ap.parse_args(argv)
    if args.blocks:
        blocks(args.blocks, 1000, 3)
        return 0
    if args.issue:
        issue_table(args.issue_n)
        return 0
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    windows = [int(w) for w in args.window.split(",")]
    rng = np.random.default_rng(0)
    print(f"{'formula':40s} {'n':>7s} {'stlplan us/sample':>18s} {'rtamt us/sample':>16s}")
    for w in windows:
        f = parse_formula(f"G (x >= -3 -> F[0,{w}] y >= 0)")
        for n in sizes:
            xs = rng.normal(size=n).tolist()
            ys = rng.normal(size=n).tolist()
            best_s, best_r, final = np.inf, np.inf, None
            for _ in range(args.repeat):
                s, final = run_stlplan(f, xs, ys)
                best_s = min(best_s, s)
                r = run_rtamt(w, xs, ys)
                best_r = min(best_r, r) if r is not None else None
            offline = robustness(f, Trace.from_arrays(dt=1.0, x=xs, y=ys))
            ok = "exact" if final == offline else f"MISMATCH {final} != {offline}"
            rt = f"{best_r * 1e6:16.1f}" if best_r is not None else f"{'n/a':>16s}"
            name = f"G (x>=-3 -> F[0,{w}] y>=0)"
            print(f"{name:40s} {n:7d} {best_s * 1e6:18.1f} {rt}"
                  f"   final vs offline: {ok}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
