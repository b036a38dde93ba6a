"""Throughput of stlplan's robustness signal against rtamt's offline discrete-time monitor.

Usage::

    python benchmarks/bench_robustness.py [--sizes 1e3,1e4,1e5,1e6] [--repeat 3]
                                          [--skip-rtamt-above N] [--rtamt-budget 20]
    python benchmarks/bench_robustness.py --check

Both monitors run on the same seeded traces (dt = 1). A timing is the best of
``--repeat`` calls of the evaluation alone: parsing, building the trace and converting
rtamt's input and output lists are left out; a call longer than ``LONG_RUN`` seconds is
not repeated. Throughput is trace samples per second (n / seconds).

stlplan's STRICT signal has a value at t = 0 .. n-1-horizon (the samples whose whole
window lies inside the trace); rtamt gives one at every sample, with truncated windows
near the end, so the two are compared on stlplan's samples only and must agree to
``TOLERANCE``.

rtamt's cost grows with n times the window length (times its square for until), so a
formula's larger sizes are skipped once one size took rtamt more than ``--rtamt-budget``
seconds, and all sizes above ``--skip-rtamt-above``. A skipped size's ratio is then
estimated from rtamt's rate at the largest size it ran (marked ``est.``): rtamt's rate per
sample does not grow with n.

``--check`` only compares the two monitors on short traces (two kinds of signal) and
exits 1 on a disagreement. Either mode exits 2 when rtamt is not installed or on bad
options.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Protocol, TypeVar

import numpy as np

# Measure the checkout this file lives in, whatever stlplan is installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan import Trace, horizon_steps, parse_formula, robustness_signal  # noqa: E402

try:
    import rtamt
except ImportError:  # the stlplan timings still run; --check needs it
    rtamt = None

TOLERANCE = 1e-9     #: largest accepted |stlplan - rtamt| on a robustness value
LONG_RUN = 5.0       #: seconds: a call that took longer is not repeated
CHECK_SIZE = 2000    #: samples per trace in --check
DT = 1.0

T = TypeVar("T")


@dataclass(frozen=True)
class Case:
    """One formula, in stlplan's syntax and in rtamt's."""

    stlplan: str
    rtamt: str
    until: bool = False     #: the speed-up target is 1000x for until, 100x otherwise


CASES: tuple[Case, ...] = (
    Case("G[0,100](x >= 0.2)",
         "always[0,100](x >= 0.2)"),
    Case("G[0,1000]((x >= 0.5) -> F[0,50](y <= -0.5))",
         "always[0,1000]((x >= 0.5) implies eventually[0,50](y <= -0.5))"),
    Case("(x >= 0) U[10,200] (y >= 0)",
         "(x >= 0) until[10,200] (y >= 0)", until=True),
    Case("F[0,20] G[0,30] (x >= 0.1)",
         "eventually[0,20] always[0,30] (x >= 0.1)"),
    Case("G[5,60](F[10,40](x >= 0.3) | !(y >= -0.2))",
         "always[5,60](eventually[10,40](x >= 0.3) or not (y >= -0.2))"),
)


# -- traces

def smooth_signal(rng: np.random.Generator, n: int, width: int = 20) -> np.ndarray:
    """Gaussian noise smoothed by a moving average of ``width`` samples, scaled to [-1, 1]:
    a signal that wanders and crosses the thresholds every few tens of samples."""
    c = np.concatenate([[0.0], np.cumsum(rng.standard_normal(n + width - 1))])
    s = c[width:] - c[:-width]
    return s / np.max(np.abs(s))


def white_signal(rng: np.random.Generator, n: int) -> np.ndarray:
    """Standard normal noise: a new value every sample."""
    return rng.standard_normal(n)


SIGNALS: dict[str, Callable[[np.random.Generator, int], np.ndarray]] = {
    "smooth": smooth_signal,
    "white": white_signal,
}


def make_trace(kind: str, n: int, seed: int) -> Trace:
    """A trace of signals x and y, ``n`` samples, reproducible from (seed, n)."""
    rng = np.random.default_rng((seed, n))
    make = SIGNALS[kind]
    return Trace.from_arrays(dt=DT, x=make(rng, n), y=make(rng, n))


# -- monitors

def best_time(fn: Callable[[], T], repeat: int) -> tuple[float, T]:
    """The best wall time of ``repeat`` calls of ``fn`` (garbage collector off, as timeit
    does; a call longer than ``LONG_RUN`` s is not repeated) and the last call's result."""
    best = float("inf")
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeat):
            start = time.perf_counter()
            result = fn()
            elapsed = time.perf_counter() - start
            best = min(best, elapsed)
            if elapsed > LONG_RUN:
                break
    finally:
        if enabled:
            gc.enable()
    return best, result


class OfflineMonitor(Protocol):
    """What the benchmark uses of an rtamt offline specification."""

    def evaluate(self, dataset: dict[str, list[float]]) -> list[list[float]]:
        """The robustness at every sample, as [time, value] pairs."""
        ...


def rtamt_monitor(spec_text: str) -> OfflineMonitor:
    """rtamt's parsed offline discrete-time monitor of ``spec_text`` over x and y."""
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    spec.declare_var("x", "float")
    spec.declare_var("y", "float")
    spec.spec = spec_text
    spec.parse()
    return spec


def rtamt_dataset(trace: Trace) -> dict[str, list[float]]:
    """The trace in rtamt's offline input format: one list per signal and one of times."""
    return {"time": trace.times.tolist(),
            "x": trace.column("x").tolist(),
            "y": trace.column("y").tolist()}


@dataclass(frozen=True)
class Agreement:
    """The largest |stlplan - rtamt| over the samples both define, and where it is."""

    max_diff: float
    index: int
    ours: float
    theirs: float

    @property
    def ok(self) -> bool:
        return self.max_diff <= TOLERANCE

    def describe(self) -> str:
        if self.max_diff == 0:
            return "identical"
        return (f"max |diff| {self.max_diff:.3g} at t = {self.index}: "
                f"stlplan {self.ours!r}, rtamt {self.theirs!r}")


def compare(ours: np.ndarray, rtamt_out: Sequence[Sequence[float]]) -> Agreement:
    """Compare stlplan's strict signal with rtamt's [time, value] pairs on stlplan's samples
    (rtamt's values past them read truncated windows). Equal infinities agree; a NaN or
    a missing rtamt value counts as an infinite difference."""
    theirs = np.full(len(ours), np.nan)
    m = min(len(ours), len(rtamt_out))
    theirs[:m] = [value for _, value in rtamt_out[:m]]
    with np.errstate(invalid="ignore"):
        diff = np.where(ours == theirs, 0.0, np.abs(ours - theirs))
    diff = np.nan_to_num(diff, nan=np.inf, posinf=np.inf)
    i = int(np.argmax(diff))
    return Agreement(float(diff[i]), i, float(ours[i]), float(theirs[i]))


# -- benchmark

@dataclass(frozen=True)
class Row:
    """One (formula, size) measurement. ``rtamt_rate`` is None when rtamt was skipped;
    ``rtamt_estimate`` then holds rtamt's rate at the largest size it ran, if any."""

    case: Case
    n: int
    rate: float | None                  #: stlplan samples/s (None: trace too short)
    rtamt_rate: float | None = None
    agreement: Agreement | None = None
    rtamt_estimate: float | None = None
    note: str = ""

    @property
    def ratio(self) -> float | None:
        theirs = self.rtamt_rate or self.rtamt_estimate
        return self.rate / theirs if self.rate and theirs else None


COLUMNS = f"{'formula':<46} {'n':>9} {'stlplan/s':>10} {'rtamt/s':>10} {'ratio':>13}  max|diff|"


def format_row(row: Row) -> str:
    rate = f"{row.rate:.2e}" if row.rate else "-"
    theirs = f"{row.rtamt_rate:.2e}" if row.rtamt_rate else "skipped" if row.rate else "-"
    ratio = "-" if row.ratio is None else f"{row.ratio:,.0f}x" + (
        "" if row.rtamt_rate else " est.")
    diff = "-" if row.agreement is None else f"{row.agreement.max_diff:.1e}" + (
        "" if row.agreement.ok else "  DISAGREE")
    line = f"{row.case.stlplan:<46} {row.n:>9,} {rate:>10} {theirs:>10} {ratio:>13}  {diff}"
    return line + (f"  ({row.note})" if row.note else "")


def bench_case(case: Case, sizes: Sequence[int], repeat: int, seed: int,
               rtamt_above: int | None, budget: float) -> list[Row]:
    """Time one formula at every size, printing each row as it is measured."""
    formula = parse_formula(case.stlplan)
    monitor = rtamt_monitor(case.rtamt) if rtamt is not None else None
    h = horizon_steps(formula, DT)
    rows: list[Row] = []
    rtamt_rate: float | None = None     # at the largest size rtamt ran so far
    over_budget = False
    for n in sizes:
        if n <= h:
            row = Row(case, n, None, note=f"needs {h + 1} samples")
        else:
            trace = make_trace("smooth", n, seed)
            seconds, ours = best_time(partial(robustness_signal, formula, trace), repeat)
            rate = n / seconds
            if monitor is None:
                row = Row(case, n, rate, note="rtamt not installed")
            elif over_budget or (rtamt_above is not None and n > rtamt_above):
                row = Row(case, n, rate, rtamt_estimate=rtamt_rate)
            else:
                data = rtamt_dataset(trace)
                theirs_s, theirs = best_time(partial(monitor.evaluate, data), repeat)
                rtamt_rate, over_budget = n / theirs_s, theirs_s > budget
                row = Row(case, n, rate, rtamt_rate, compare(ours, theirs))
        print(format_row(row), flush=True)
        rows.append(row)
    return rows


def report_targets(rows: Sequence[Row], n: int = 10**6) -> None:
    """The issue's targets at n samples: stlplan >= 1e7 samples/s, and >= 100x rtamt
    (1000x on until)."""
    at_n = [r for r in rows if r.n == n and r.rate]
    if not at_n:
        print(f"\ntargets are stated at n = {n:,}: not evaluated")
        return
    print(f"\ntargets at n = {n:,}:")
    for r in at_n:
        want = 1000 if r.case.until else 100
        speed = "met" if r.rate >= 1e7 else "NOT met"
        if r.ratio is None:
            ratio = "no rtamt figure"
        else:
            ratio = ("met" if r.ratio >= want else "NOT met") + (
                "" if r.rtamt_rate else " (estimated)")
        print(f"  {r.case.stlplan:<46} >= 1e7 samples/s: {speed:<8} >= {want}x rtamt: {ratio}")


def run_bench(args: argparse.Namespace) -> int:
    if rtamt is None:
        print("rtamt is not installed (pip install rtamt): timing stlplan alone",
              file=sys.stderr)
    print(f"best of {args.repeat}, dt = 1, smooth random signals, seed {args.seed}; "
          f"rtamt skipped after a size that took it > {args.rtamt_budget:g} s"
          + (f" and above n = {args.skip_rtamt_above:,}" if args.skip_rtamt_above else ""))
    print(COLUMNS)
    rows: list[Row] = []
    for case in CASES:
        rows += bench_case(case, args.sizes, args.repeat, args.seed, args.skip_rtamt_above,
                           args.rtamt_budget)
    report_targets(rows)
    bad = [r for r in rows if r.agreement is not None and not r.agreement.ok]
    for r in bad:
        print(f"DISAGREE {r.case.stlplan} n = {r.n}: {r.agreement.describe()}", file=sys.stderr)
    return 1 if bad else 0


def run_check(args: argparse.Namespace) -> int:
    """Agreement only: every formula on every kind of signal, CHECK_SIZE samples."""
    if rtamt is None:
        print("--check needs rtamt (pip install rtamt)", file=sys.stderr)
        return 2
    failures = 0
    for case in CASES:
        formula, monitor = parse_formula(case.stlplan), rtamt_monitor(case.rtamt)
        for kind in SIGNALS:
            trace = make_trace(kind, CHECK_SIZE, args.seed)
            ours = robustness_signal(formula, trace)
            agreement = compare(ours, monitor.evaluate(rtamt_dataset(trace)))
            failures += not agreement.ok
            print(f"{'ok' if agreement.ok else 'FAIL':<4} {case.stlplan:<46} {kind:<6} "
                  f"{len(ours):>5} samples  {agreement.describe()}", flush=True)
    print(f"{failures} disagreement(s)" if failures else "stlplan and rtamt agree")
    return 1 if failures else 0


def _count(text: str) -> int:
    """A sample count, in any float notation: 1e6, 1000000, 2.5e5."""
    try:
        value = float(text)
    except ValueError:
        value = 0.0
    if not value.is_integer() or value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive whole number")
    return int(value)


def _sizes(text: str) -> list[int]:
    """Comma-separated sample counts, in increasing order (the rtamt budget relies on it)."""
    return sorted({_count(s) for s in text.split(",") if s.strip()})


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=_sizes, default=[10**3, 10**4, 10**5, 10**6],
                        help="trace lengths, comma-separated (default 1e3,1e4,1e5,1e6)")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    parser.add_argument("--skip-rtamt-above", type=_count, metavar="N",
                        help="do not run rtamt on traces longer than N samples")
    parser.add_argument("--rtamt-budget", type=float, default=20.0, metavar="SECONDS",
                        help="skip a formula's larger sizes in rtamt once one took longer")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random traces")
    parser.add_argument("--check", action="store_true",
                        help=f"only check agreement with rtamt (n = {CHECK_SIZE}); exit 1 if "
                             "they disagree")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    return run_check(args) if args.check else run_bench(args)


if __name__ == "__main__":
    sys.exit(main())
