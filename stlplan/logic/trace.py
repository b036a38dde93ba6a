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
    """Find the first time stamp that breaks uniform, strictly increasing sampling.

    The first step is the reference; relative tolerance 1e-6. Returns its index k, or
    None when the stamps are uniform.

    Parameters
    ----------
    times : numpy.ndarray, shape (n,)
        The time stamps, in time units.

    Returns
    -------
    int or None
        The index of the first stamp whose step from its predecessor differs from the first
        step (or 1 when the first step is not positive); None when all steps agree.
    """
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
    of one unnamed agent, metres); a proposition is a column of 0/1 values.

    Parameters
    ----------
    times : numpy.ndarray
        Time stamps (time units), finite, strictly increasing with a constant step.
    signals : dict of str to numpy.ndarray
        One array per signal, each as long as ``times``, without NaN.
    period : float, optional
        The sampling period (time units); needed only for a trace of one sample.

    Raises
    ------
    TraceError
        On an empty trace, signals of the wrong length, NaN values, or time stamps that
        are not finite and uniformly spaced.

    Examples
    --------
    >>> tr = Trace.from_arrays(dt=0.5, x=[0.0, 1.0, 2.0])
    >>> tr.dt, len(tr), tr.times.tolist()
    (0.5, 3, [0.0, 0.5, 1.0])
    """

    times: np.ndarray
    signals: dict[str, np.ndarray] = field(repr=False)
    period: float | None = None     #: the sampling period, needed when there is one sample

    def __post_init__(self) -> None:
        n = len(self.times)
        if n == 0:
            raise TraceError("the trace has no samples")
        if self.period is not None and not 0 < self.period < np.inf:
            raise TraceError(f"the sampling period must be a positive number of time units, "
                             f"got {self.period!r}")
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
        """The sampling period in time units.

        Returns
        -------
        float
            The mean step of the time stamps; ``period`` for a trace of one sample.

        Raises
        ------
        TraceError
            If the trace has one sample and no ``period``.
        """
        n = len(self.times)
        if n > 1:
            return float((self.times[-1] - self.times[0]) / (n - 1))
        if self.period is None:
            raise TraceError("a trace of one sample has no sampling period: give dt")
        return self.period

    def __len__(self) -> int:
        return len(self.times)

    def column(self, name: str, loc: Loc | None = None) -> np.ndarray:
        """Return the samples of signal ``name``.

        Parameters
        ----------
        name : str
            The signal's column name, e.g. ``"x"`` or ``"quad.vx"``.
        loc : Loc, optional
            Where the formula names the signal, for the error message.

        Returns
        -------
        numpy.ndarray
            The samples, one per time stamp.

        Raises
        ------
        TraceError
            If the trace has no such signal (the message lists those it has).
        """
        try:
            return self.signals[name]
        except KeyError:
            have = ", ".join(sorted(self.signals)) or "none"
            raise TraceError(f"the trace has no signal {name!r} (it has: {have})", loc) from None

    @classmethod
    def from_arrays(cls, dt: float = 1.0, t0: float = 0.0, **signals) -> Trace:
        """Build a trace from equal-length arrays sampled every ``dt`` from ``t0``.

        Parameters
        ----------
        dt : float, default 1.0
            Sampling period (time units).
        t0 : float, default 0.0
            Time of the first sample (time units).
        **signals : array_like
            One sequence of numbers per signal, by name.

        Returns
        -------
        Trace
            The trace.

        Raises
        ------
        TraceError
            If the arrays differ in length, are empty or contain NaN.
        """
        cols = {k: np.asarray(v, dtype=float) for k, v in signals.items()}
        n = len(next(iter(cols.values()))) if cols else 0
        return cls(t0 + dt * np.arange(n), cols, dt)

    @classmethod
    def from_csv(cls, path: str | Path, dt: float | None = None) -> Trace:
        """Read a CSV trace with a header row, a ``time`` (or ``t``) column and one per signal.

        Every value must be a finite number: ``nan`` and ``inf`` are refused, naming the
        file, line and column (a trace records what was measured; an infinite
        measurement is an error, not a robustness of +-inf). Time stamps must increase
        with a constant step; the first line that breaks it is named.

        Parameters
        ----------
        path : str or Path
            The CSV file (UTF-8).
        dt : float, optional
            Sampling period (time units), used when the file has no time column.

        Returns
        -------
        Trace
            The trace.

        Raises
        ------
        TraceError
            If the file cannot be read or is not a well-formed, uniformly sampled trace.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")     # a spreadsheet's BOM is not data
        except UnicodeDecodeError:
            raise TraceError(f"cannot read trace {path}: not UTF-8 text (binary?)") from None
        except OSError as exc:
            raise TraceError(f"cannot read trace {path}: {exc.strerror or exc}") from None
        return cls.from_csv_text(text, str(path), dt)

    @classmethod
    def from_csv_text(cls, text: str, file: str = "<trace>", dt: float | None = None) -> Trace:
        r"""Parse a CSV trace from ``text`` (the rules of ``from_csv``).

        Parameters
        ----------
        text : str
            The CSV text.
        file : str, default "<trace>"
            The name errors give for the text (a path, or ``-`` for stdin).
        dt : float, optional
            Sampling period (time units), used when there is no time column.

        Returns
        -------
        Trace
            The trace.

        Raises
        ------
        TraceError
            With file:line on malformed CSV, non-finite values or irregular time stamps.

        Examples
        --------
        >>> Trace.from_csv_text("time,x\n0,1\n2,3\n").dt
        2.0
        """
        text = text.removeprefix("\ufeff")
        plain = _plain_table(text)
        if plain is not None:               # numpy's C reader: 5x faster on 1e6 rows
            header, data = plain
            lines = list(range(1, len(data) + 2))
        else:                               # the general reader, which names any problem
            header, data, lines = _table(text, file)
        if len(data) == 1 and dt is None:
            raise TraceError(f"{file}: a trace of one sample has no sampling period: it needs "
                             "at least two samples (to know its step)")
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
        """Return the trace as CSV text: a ``time`` column, then the signals, exact floats.

        Returns
        -------
        str
            The CSV text, which ``from_csv_text`` reads back to an equal trace.
        """
        names = list(self.signals)
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(["time", *names])
        cols = np.column_stack([self.times] + [self.signals[k] for k in names])
        w.writerows([[repr(float(v)) for v in row] for row in cols])
        return out.getvalue()


def _plain_table(text: str) -> tuple[list[str], np.ndarray] | None:
    """Return the header and the numbers of a plain CSV, or None for any other.

    Plain: no quotes, no carriage return, no blank line, every row as wide as the header,
    every cell a finite number (numpy's C reader, ``float``'s syntax). Anything else,
    including every error, is left to ``_table``, which reads it with file:line.
    """
    head, _, body = text.partition("\n")
    if not head.strip() or '"' in text or "\r" in text or "\n\n" in body.rstrip("\n"):
        return None
    header = [h.strip() for h in head.split(",")]
    if len(set(header)) != len(header):
        return None
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2,
                          comments=None)
    except ValueError:
        return None
    if data.shape[0] == 0 or data.shape[1] != len(header) or not np.isfinite(data).all():
        return None
    return header, data


def _table(text: str, file: str) -> tuple[list[str], np.ndarray, list[int]]:
    """Read a CSV trace's header, numbers and the line of each row (header first)."""
    reader = csv.reader(io.StringIO(text))
    try:
        numbered = [(reader.line_num, r) for r in reader if r and "".join(r).strip()]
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
    return header, _numbers(rows[1:], header, lines[1:], file, text), lines


def _numbers(rows: list[list[str]], header: list[str], lines: list[int], file: str,
             text: str) -> np.ndarray:
    """Read the cells of ``rows`` as finite numbers (numpy's parse is Python's ``float``).

    Vectorised; on a bad cell the row-major scan of ``_finite`` names the first one.
    """
    try:
        data = np.array(rows, dtype=float)
    except ValueError:
        data = None
    if data is not None and data.ndim == 2 and np.isfinite(data).all():
        return data
    for i, row in zip(lines, rows, strict=True):
        for j, c in enumerate(row):
            _finite(c, header[j], i, file, text)
    raise AssertionError("a cell numpy refused was read")     # unreachable: a bug


def _finite(cell: str, column: str, line: int, file: str, text: str) -> float:
    """Read the finite number in a CSV ``cell``; else a TraceError naming file, line, column."""
    try:
        v = float(cell)
    except ValueError:
        raise TraceError(f"{cell.strip()!r} in column {column!r} is not a number",
                         Loc(line, 1, file=file, text=text)) from None
    if not np.isfinite(v):
        raise TraceError(f"{cell.strip()!r} in column {column!r}: expected a finite number",
                         Loc(line, 1, file=file, text=text))
    return v
