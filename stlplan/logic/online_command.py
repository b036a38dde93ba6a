"""``stlplan monitor --online``: stream a CSV trace through the streaming monitor.

The trace is a file or stdin, monitored by ``stlplan.logic.streaming``; the verdict is
printed as soon as the robustness at the first sample is final, and, with
``--stop-on-violation``, the stream stops at the first sample whose robustness is
final and not positive.

The CSV is the one ``Trace.from_csv`` reads (README, "monitor"): a header row with a
``time`` (or ``t``) column and one column per signal; every value a finite number;
time stamps increasing with a constant step (the first step is the reference).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, TextIO

from stlplan.errors import TraceError
from stlplan.logic import ast
from stlplan.logic.robustness import RegionLike
from stlplan.logic.streaming import StreamMonitor
from stlplan.logic.trace import TIME_COLUMNS


@dataclass(frozen=True)
class StreamResult:
    """What the stream gave: the verdict's robustness, the first violation, the final signal.

    The robustness at the first sample (None: the stream stopped before it was final),
    the first violation (time, robustness) seen, the samples read and the robustness
    signal (time, value) that became final.
    """

    robustness: float | None
    violation: tuple[float, float] | None
    samples: int
    signal: tuple[tuple[float, float], ...]


def monitor_stream(formula: ast.Formula, lines: Iterable[str], source: str,
                   regions: Mapping[str, RegionLike] | None = None, *,
                   stop_on_violation: bool = False, out: TextIO | None = None) -> StreamResult:
    """Monitor the CSV ``lines`` sample by sample, writing progress lines to ``out``.

    Parameters
    ----------
    formula : Formula
        The formula.
    lines : iterable of str
        The CSV lines (a header row first).
    source : str
        The stream's name in errors (a path, or ``-`` for stdin).
    regions : mapping of str to region, optional
        The regions ``in(...)`` refers to, by name.
    stop_on_violation : bool, default False
        Stop at the first sample whose robustness is final and not positive.
    out : text stream, optional
        Where progress lines go (None: nowhere).

    Returns
    -------
    StreamResult
        What the stream gave.

    Raises
    ------
    TraceError
        With file:line on malformed CSV, non-finite values or irregular time stamps.
    """
    rows = csv.reader(lines)
    header = _header(next(_checked(rows, source), None), source)
    # Trace.from_csv's choice: ``time`` before ``t`` (a header may have both, ``t`` a signal)
    tcol = next((header.index(h) for h in TIME_COLUMNS if h in header), None)
    if tcol is None:
        raise TraceError(f"{source}:1: the header needs a time column "
                         f"({' or '.join(TIME_COLUMNS)})")
    names = [(j, h) for j, h in enumerate(header) if j != tcol]
    mon: StreamMonitor | None = None
    t0: float | None = None
    prev = 0.0                              # the previous sample's time stamp
    first: dict[str, float] = {}
    signal: list[tuple[float, float]] = []
    violation = None
    n = 0
    for row in _checked(rows, source):
        line = rows.line_num
        if not row or not any(c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise TraceError(f"{source}:{line}: {len(row)} values, the header has {len(header)}")
        t = _number(row[tcol], header[tcol], line, source)
        sample = {h: _number(row[j], h, line, source) for j, h in names}
        n += 1
        if t0 is None:                      # the step is known at the second sample
            t0, first, prev = t, sample, t
            continue
        if mon is None:
            dt = t - t0
            if not dt > 0:
                raise TraceError(f"{source}:{line}: time stamps must increase (t = {t:g} "
                                 f"after {t0:g})")
            mon = StreamMonitor(formula, dt, regions, t0)
            fed = [first, sample]
        else:
            dt = mon.dt
            # each step against the first, as Trace.from_csv (first_irregular) checks: a
            # tolerance growing with n would let a dropped sample through in a long stream
            if abs((t - prev) - dt) > 1e-6 * dt + 1e-12:
                raise TraceError(f"{source}:{line}: the trace is not uniformly sampled at "
                                 f"t = {t:g} (expected {prev + dt:g}: a constant step "
                                 f"of {dt:g})")
            fed = [sample]
        prev = t
        for s in fed:
            got = mon.update(s)
            if got is None:
                continue
            signal.append(got)
            if len(signal) == 1 and out is not None:
                verdict = "satisfied" if got[1] > 0 else "violated"
                out.write(f"verdict    {verdict} (robustness {got[1]:.6g} at t = {got[0]:g}), "
                          f"final at t = {t:g}\n")
                out.flush()
            if violation is None and got[1] <= 0:
                violation = got
                if out is not None:
                    out.write(f"violation  first at t = {got[0]:g} (robustness {got[1]:.6g}), "
                              f"known at t = {t:g}\n")
                    out.flush()
        if violation is not None and stop_on_violation:
            break
    if mon is None:
        raise TraceError(f"{source}: a trace needs at least two samples (to know its step)")
    value = signal[0][1] if signal else None
    if value is None and violation is None:
        value = mon.finish()               # unbounded operators: final at the end only
    return StreamResult(value, violation, n, tuple(signal))


def _checked(rows: Any, source: str) -> Iterator[list[str]]:
    """Yield the rows of the csv reader ``rows``; its errors become a TraceError at file:line."""
    while True:
        try:
            row = next(rows)
        except StopIteration:
            return
        except csv.Error as exc:
            raise TraceError(f"{source}:{rows.line_num}: not CSV: {exc}") from None
        yield row


def _header(row: list[str] | None, source: str) -> list[str]:
    if not row:
        raise TraceError(f"{source}: empty trace: expected a header row and samples")
    header = [h.strip() for h in row]
    header[0] = header[0].removeprefix("\ufeff").strip()   # a spreadsheet's BOM is not data
    if len(set(header)) != len(header):
        raise TraceError(f"{source}:1: duplicate column names in the header")
    return header


def _number(text: str, column: str, line: int, source: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise TraceError(f"{source}:{line}: column {column!r}: expected a number, got "
                         f"{text.strip()!r}") from None
    if not math.isfinite(v):
        raise TraceError(f"{source}:{line}: column {column!r}: expected a finite number, got "
                         f"{text.strip()!r}")
    return v
