"""Sampled multi-signal traces: uniform time stamps and one numpy array per signal."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stlplan.errors import TraceError
from stlplan.source import Loc

TIME_COLUMNS = ("time", "t")


def first_irregular(times: np.ndarray) -> int | None:
    """The first index k whose time stamp breaks uniform, strictly increasing sampling
    (the first step is the reference; relative tolerance 1e-6), or None when the stamps
    are uniform."""
    steps = np.diff(times)
    if len(steps) == 0:
        return None
    dt = steps[0]
    if not dt > 0:
        return 1
    off = np.abs(steps - dt) > 1e-6 * dt + 1e-12
    return int(np.flatnonzero(off)[0]) + 1 if off.any() else None


@dataclass(frozen=True)
class Trace:
    """Samples at ``times`` (uniform spacing ``dt``, time units) of named signals.

    Column names are the signals' text in formulas: ``x``, ``x[1]``, ``quad.vx``;
    an agent's position is ``<agent>.x``, ``<agent>.y`` (``x``, ``y`` for a trace
    of one unnamed agent); a proposition is a column of 0/1 values.
    """

    times: np.ndarray
    signals: dict[str, np.ndarray] = field(repr=False)
    period: float | None = None     #: the sampling period, needed when there is one sample

    def __post_init__(self) -> None:
        n = len(self.times)
        if n == 0:
            raise TraceError("the trace has no samples")
        for name, values in self.signals.items():
            if len(values) != n:
                raise TraceError(f"signal {name!r} has {len(values)} samples, time has {n}")
            if np.isnan(values).any():
                k = int(np.flatnonzero(np.isnan(values))[0])
                raise TraceError(f"signal {name!r} is not a number (NaN) at sample {k}")
        if not np.isfinite(self.times).all():
            raise TraceError("the time stamps must be finite numbers")
        bad = first_irregular(self.times)
        if bad is not None:
            raise TraceError(f"the trace is not uniformly sampled at sample {bad} (t = "
                             f"{self.times[bad]:g}): time stamps must be increasing with a "
                             "constant step")

    @property
    def dt(self) -> float:
        """The sampling period in time units."""
        n = len(self.times)
        if n > 1:
            return float((self.times[-1] - self.times[0]) / (n - 1))
        if self.period is None:
            raise TraceError("a trace of one sample has no sampling period: give dt")
        return self.period

    def __len__(self) -> int:
        return len(self.times)

    def column(self, name: str, loc: Loc | None = None) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            have = ", ".join(sorted(self.signals)) or "none"
            raise TraceError(f"the trace has no signal {name!r} (it has: {have})", loc) from None

    @classmethod
    def from_arrays(cls, dt: float = 1.0, t0: float = 0.0, **signals) -> Trace:
        """A trace from equal-length arrays sampled every ``dt`` from ``t0``."""
        cols = {k: np.asarray(v, dtype=float) for k, v in signals.items()}
        n = len(next(iter(cols.values()))) if cols else 0
        return cls(t0 + dt * np.arange(n), cols, dt)

    @classmethod
    def from_csv(cls, path: str | Path, dt: float | None = None) -> Trace:
        """Read a CSV with a header row: a ``time`` (or ``t``) column and one column per
        signal. Without a time column, ``dt`` gives the sampling period.

        Every value must be a finite number: ``nan`` and ``inf`` are refused, naming the
        file, line and column (a trace records what was measured; an infinite
        measurement is an error, not a robustness of +-inf). Time stamps must increase
        with a constant step; the first line that breaks it is named."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise TraceError(f"cannot read trace {path}: not UTF-8 text (binary?)") from None
        except OSError as exc:
            raise TraceError(f"cannot read trace {path}: {exc.strerror or exc}") from None
        return cls.from_csv_text(text, str(path), dt)

    @classmethod
    def from_csv_text(cls, text: str, file: str = "<trace>", dt: float | None = None) -> Trace:
        reader = csv.reader(io.StringIO(text))
        try:
            numbered = [(reader.line_num, r) for r in reader if r and any(c.strip() for c in r)]
        except csv.Error as exc:
            raise TraceError(f"{file}:{reader.line_num}: not CSV: {exc}") from None
        lines = [k for k, _ in numbered]
        rows = [r for _, r in numbered]
        if len(rows) < 2:
            raise TraceError(f"{file}: a trace needs a header row and at least one sample")
        header = [h.strip() for h in rows[0]]
        if len(set(header)) != len(header):
            raise TraceError("duplicate column names in the header",
                             Loc(1, 1, file=file, text=text))
        for i, row in zip(lines[1:], rows[1:], strict=True):
            if len(row) != len(header):
                raise TraceError(f"{len(row)} values, the header has {len(header)}",
                                 Loc(i, 1, file=file, text=text))
        data = np.array([[_finite(c, header[j], i, file, text) for j, c in enumerate(row)]
                         for i, row in zip(lines[1:], rows[1:], strict=True)], dtype=float)
        time_col = next((h for h in TIME_COLUMNS if h in header), None)
        signals = {h: data[:, j] for j, h in enumerate(header) if h != time_col}
        if time_col is not None:
            times = data[:, header.index(time_col)]
            bad = first_irregular(times)
            if bad is not None:
                raise TraceError(f"the trace is not uniformly sampled at time stamp "
                                 f"{times[bad]:g}: time stamps must be increasing with a "
                                 "constant step",
                                 Loc(lines[1 + bad], 1, file=file, text=text))
        elif dt is not None:
            times = dt * np.arange(len(data))
        else:
            raise TraceError(f"{file}: no 'time' column; give one or pass the sampling period")
        return cls(times, signals, dt)

    def to_csv(self) -> str:
        names = list(self.signals)
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(["time", *names])
        cols = np.column_stack([self.times] + [self.signals[k] for k in names])
        w.writerows([[repr(float(v)) for v in row] for row in cols])
        return out.getvalue()


def _finite(cell: str, column: str, line: int, file: str, text: str) -> float:
    """The finite number in a CSV ``cell`` (at ``line`` of ``file``), else a TraceError
    naming the file, line and column."""
    try:
        v = float(cell)
    except ValueError:
        raise TraceError(f"{cell.strip()!r} in column {column!r} is not a number",
                         Loc(line, 1, file=file, text=text)) from None
    if not np.isfinite(v):
        raise TraceError(f"{cell.strip()!r} in column {column!r}: expected a finite number",
                         Loc(line, 1, file=file, text=text))
    return v
