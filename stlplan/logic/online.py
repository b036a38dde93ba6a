"""The incremental (online) robustness monitor: one sample at a time, bounds after each.

After each sample the monitor gives the interval [lower, upper] of robustness values
at t = 0 that some completion of the trace could still produce: exactly
``evaluate(formula, prefix, policy=STRONG).robustness`` and ``... WEAK`` on the prefix
seen so far (the end-of-trace semantics of ``stlplan.logic.robustness``). ``finish()``
gives the final value, equal (bit for bit: the operators are min and max) to the
offline ``robustness(formula, trace)`` of the whole trace.

How (the structure of online STL monitors with per-operator state, Deshmukh et al.,
"Robust online monitoring of signal temporal logic", FMSD 2017, adapted to the
"within the horizon" reading of unbounded operators that docs/design.md fixes):

The formula is split at its top boolean layer (``!``, ``&``, ``|``) into *leaves*,
whose bounds are combined exactly as the offline semantics combines signals.

- A bounded leaf (no unbounded operator inside, horizon h steps) depends on samples
  0..h only: until they are in, its bounds are the offline WEAK/STRONG values on the
  prefix (at most h+1 samples); then its value is final and costs nothing more.
- An unbounded leaf ``F``/``G``/``U``/``R`` with bounded operands (operand horizon
  h) keeps an accumulator over the operand values that are settled (sample s with
  s + h already seen): a running max (F), a running min (G), or, for until, the
  composition of the clamp maps u -> max(q_s, min(p_s, u)) of the recurrence
  U(s) = max(q_s, min(p_s, U(s+1))), two numbers (release through
  ``p R q = !(!p U !q)``). Each sample settles one more operand value, computed on
  the last h+1 samples only. For F and G that is all: past the end of a prefix the
  operand may be anything, so the bounds are (settled max, +inf) for F and
  (-inf, settled min) for G. For U and R the unsettled tail is bounded by
  evaluating the leaf on the last h+2 samples; one settled sample overlaps the
  accumulator, which is harmless because clamp maps are idempotent.
- Anything else (an unbounded operator under another temporal operator, e.g.
  ``G F p``) falls back to the offline monitor on the whole prefix at each sample:
  exact, but its per-sample cost grows with the trace (``OnlineMonitor.fallback``
  names such leaves).

So the per-sample cost is O(h) numpy work over a ring buffer of the last
max(h)+2 samples, independent of the trace length.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from stlplan.errors import TraceError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import desugar
from stlplan.logic.robustness import Policy, RegionLike, robustness_signal
from stlplan.logic.streaming import (Fold, StreamMonitor, reject_nan, require_fed,
                                     require_signals)
from stlplan.logic.trace import Trace

_INF = math.inf


@dataclass(frozen=True)
class Bounds:
    """Robustness still possible at t = 0 after the samples seen: [lower, upper].

    Parameters
    ----------
    lower, upper : float
        The smallest and largest robustness some completion of the trace could give
        (STRONG and WEAK on the prefix; atom units).
    """

    lower: float
    upper: float

    @property
    def decided(self) -> bool:
        """Whether the verdict is known: lower > 0 (satisfied) or upper <= 0 (violated).

        Returns
        -------
        bool
            True when every continuation of the trace gives the same verdict.
        """
        return self.lower > 0 or self.upper <= 0


def _has_unbounded(f: ast.Formula) -> bool:
    return any(isinstance(n, ast.TEMPORAL) and not n.interval.bounded for n in ast.walk(f))


class _Buffer:
    """The last ``size`` samples (times and columns), indexed by global sample number."""

    def __init__(self, size: int, dt: float, keep_all: bool):
        self.times: deque[float] = deque(maxlen=None if keep_all else size)
        self.rows: deque[np.ndarray] = deque(maxlen=None if keep_all else size)
        self.keep = keep_all or size > 0
        self.names: tuple[str, ...] | None = None
        self.keys: frozenset[str] | None = None
        self.n = 0
        self.dt = dt

    def push(self, t: float, sample: Mapping[str, float]) -> None:
        if self.names is None:
            self.names, self.keys = tuple(sample), frozenset(sample)
        elif sample.keys() != self.keys:
            raise TraceError(f"sample {self.n} has signals {sorted(sample)}, expected "
                             f"{sorted(self.names)}")
        total = sum(sample.values())          # NaN if a value is NaN (one C loop)
        if total != total:
            reject_nan(sample, self.n)
        if self.keep:
            self.times.append(float(t))
            self.rows.append(np.array([float(sample[k]) for k in self.names]))
        self.n += 1

    def window(self, start: int, stop: int) -> Trace:
        """Return samples start..stop-1 (global numbers) as a Trace."""
        first = self.n - len(self.rows)
        if start < first:
            raise AssertionError("window before the ring buffer")   # a monitor bug
        if self.names is None:
            raise AssertionError("window of a buffer never pushed")   # a monitor bug
        i, j = start - first, stop - first
        rows = np.array([self.rows[k] for k in range(i, j)])
        times = np.array([self.times[k] for k in range(i, j)])
        return Trace(times, {name: rows[:, c] for c, name in enumerate(self.names)},
                     self.dt)


class _Leaf:
    def __init__(self, f: ast.Formula, dt: float):
        self.f = f
        self.h = horizon_steps(f, dt)

    def update(self, buf: _Buffer, sample: Mapping[str, float], regions) -> None:
        """Take the sample just pushed onto ``buf`` (also given as ``sample``)."""

    def bounds(self, buf: _Buffer, regions) -> tuple[float, float]:
        raise NotImplementedError

    def final(self, buf: _Buffer, regions) -> float:
        raise NotImplementedError

    @property
    def window(self) -> int:
        return self.h + 2


def _prefix_bounds(f: ast.Formula, trace: Trace, regions) -> tuple[float, float]:
    lo = float(robustness_signal(f, trace, regions, Policy.STRONG)[0])
    hi = float(robustness_signal(f, trace, regions, Policy.WEAK)[0])
    return lo, hi


class _BoundedLeaf(_Leaf):
    """No unbounded operator: final once samples 0..h are in."""

    def __init__(self, f: ast.Formula, dt: float):
        super().__init__(f, dt)
        self.value: float | None = None

    def update(self, buf, sample, regions):
        if self.value is None and buf.n == self.h + 1:
            self.value = float(robustness_signal(self.f, buf.window(0, buf.n), regions)[0])

    def bounds(self, buf, regions):
        if self.value is not None:
            return self.value, self.value
        return _prefix_bounds(self.f, buf.window(0, buf.n), regions)

    def final(self, buf, regions):
        return self.value

    @property
    def window(self) -> int:
        return self.h + 1


class _TemporalLeaf(_Leaf):
    """``F``, ``G``, ``U``, ``R`` on [a, b] (b may be inf) with bounded operands.

    The operands are streamed (``stlplan.logic.streaming``: each operand value is
    final h_c samples after its time, in O(1) amortised), and the settled ones are
    folded into an accumulator: a running max (F), min (G), or for until the
    composition of the clamp maps u -> max(q_s, min(p_s, u)) of the recurrence
    U(s) = max(q_s, min(p_s, U(s+1))) (release through ``p R q = !(!p U !q)``).
    The unsettled rest (operand samples from ``start`` on) is bounded by the leaf on
    the last h_c + 1 samples with the window clamped at the end of the prefix: past
    it every padded operand value is the same, and min, max and clamp maps are
    idempotent, so a longer window changes nothing. Cost per sample: O(h_c) numpy
    work for the bounds, independent of the window and of the trace.
    """

    def __init__(self, f: ast.Temporal, dt: float, regions, t0: float = 0.0):
        super().__init__(f, dt)
        self.dt = dt
        self.a, self.b = f.interval.steps(dt)
        self.ops = ast.children(f)
        self.hc = max(horizon_steps(c, dt) for c in self.ops)      # operand horizon
        self.streams = [StreamMonitor(c, dt, regions, t0) for c in self.ops]   # regions move
        self.pending: list[deque[float]] = [deque() for _ in self.ops]
        self.fold = Fold(f, self.a)
        self.final_value: float | None = None

    @property
    def settled(self) -> int:
        """Operand samples folded in."""
        return self.fold.k + 1

    @property
    def done(self) -> bool:
        """Every operand sample the leaf reads is settled: its value is final."""
        return self.b is not None and self.settled > self.b

    def update(self, buf, sample, regions):
        if self.final_value is not None:
            return                   # final: later samples change nothing
        for j, stream in enumerate(self.streams):
            got = stream.update(sample)
            if got is not None:
                self.pending[j].append(got[1])
        while all(self.pending) and not self.done:
            self.fold.push([q.popleft() for q in self.pending])
        if self.done:
            self.final_value = self.fold.value(self.fold.identity)

    def bounds(self, buf, regions):
        if self.final_value is not None:
            return self.final_value, self.final_value
        existential = isinstance(self.f, (ast.Eventually, ast.Until))
        if self.hc == 0:
            # every operand sample seen is folded in: past them only the padding, where
            # every operand is -inf (STRONG) or +inf (WEAK), and value() is monotone
            lo, hi = self.fold.value(-_INF), self.fold.value(_INF)
        elif self.b is None:
            # unbounded: the lower bound of F/U and the upper of G/R end the windows
            # where the seen trace would (robustness.Evaluator.operand), so only the
            # settled operand values count; the other bound runs over the operands'
            # pending bounds and then the padding (F: +inf, G: -inf whatever they are)
            if existential:
                lo = self.fold.value(-_INF)
                hi = (_INF if isinstance(self.f, ast.Eventually)
                      else self.fold.extended(self._tail(Policy.WEAK, None)).value(_INF))
            else:
                lo = (-_INF if isinstance(self.f, ast.Always)
                      else self.fold.extended(self._tail(Policy.STRONG, None)).value(-_INF))
                hi = self.fold.value(_INF)
        else:
            n = buf.n
            keep = min(n, self.b + 1) - self.settled       # times up to b only
            padded = self.b >= n                           # the window reaches past n
            end = self.fold.identity
            if padded and isinstance(self.f, ast.Always):
                lo = -_INF                                 # G over padding
            else:
                low = self._tail(Policy.STRONG, keep)
                lo = self.fold.extended(low).value(-_INF if padded else end)
            if padded and isinstance(self.f, ast.Eventually):
                hi = _INF                                  # F over padding
            else:
                high = self._tail(Policy.WEAK, keep)
                hi = self.fold.extended(high).value(_INF if padded else end)
        return (lo, hi) if lo <= hi else (hi, lo)

    def _tail(self, policy: Policy, keep: int | None) -> list[np.ndarray]:
        """Return each operand's bounds at the times not yet folded in.

        The lower (STRONG) or upper (WEAK) bounds, for the first ``keep`` of those times
        (None: all, up to the last sample): its final values waiting for the other operand,
        then its pending bounds (``StreamMonitor.pending``: O(h_c) numpy work).
        """
        out = []
        for waiting, stream in zip(self.pending, self.streams, strict=True):
            got = stream.pending_bound(policy)
            out.append(np.concatenate([np.array(waiting, dtype=float), got])[:keep])
        return out

    def final(self, buf, regions):
        return self.fold.value(self.fold.identity)

    @property
    def window(self) -> int:
        return 0                        # the streams keep what they need


class _FallbackLeaf(_Leaf):
    """A leaf with unbounded operators nested under temporal ones: offline on the prefix.

    Exact; its cost per sample grows with the trace.
    """

    def update(self, buf, sample, regions):
        pass

    def bounds(self, buf, regions):
        return _prefix_bounds(self.f, buf.window(0, buf.n), regions)

    def final(self, buf, regions):
        return float(robustness_signal(self.f, buf.window(0, buf.n), regions)[0])


class OnlineMonitor:
    """Monitor ``formula`` on a trace fed one sample at a time, with bounds after each.

    The bounds after each sample equal the offline WEAK/STRONG robustness of the prefix;
    ``finish`` equals the offline STRICT robustness of the whole trace (module
    docstring).

    Parameters
    ----------
    formula : Formula
        The formula.
    dt : float
        Sampling period (time units).
    regions : mapping of str to region, optional
        The regions ``in(...)`` refers to, by name.
    t0 : float, default 0.0
        Time of the first sample (time units).

    Raises
    ------
    SpecError
        If an interval bound is not a multiple of ``dt``.

    References
    ----------
    Deshmukh, Donzé, Ghosh, Jin, Juniwal, Seshia, "Robust online monitoring of signal
    temporal logic", Formal Methods in System Design, 2017.

    Examples
    --------
    >>> from stlplan import parse_formula
    >>> m = OnlineMonitor(parse_formula("G[0,2] x >= 0 & F[0,2] x >= 2"), dt=1.0)
    >>> for v in [1.0, 3.0, 0.5]:
    ...     b = m.update({"x": v})
    >>> (b.lower, b.upper)
    (0.5, 0.5)
    >>> m.finish()
    0.5
    """

    def __init__(self, formula: ast.Formula, dt: float,
                 regions: Mapping[str, RegionLike] | None = None, t0: float = 0.0):
        self.formula = formula
        self.dt, self.t0 = float(dt), float(t0)
        self.regions = regions or {}
        self.horizon = horizon_steps(formula, self.dt)
        self._leaves: dict[ast.Formula, _Leaf] = {}
        self._tree = self._split(desugar(formula))
        self._leaf_list = list(self._leaves.values())
        keep_all = any(isinstance(v, _FallbackLeaf) for v in self._leaves.values())
        size = max((v.window for v in self._leaves.values()), default=1)
        self._buf = _Buffer(size, self.dt, keep_all)
        self.history: list[Bounds] = []

    def _split(self, f: ast.Formula) -> _Tree:
        """Split the top boolean layer into a tree over leaf numbers.

        Built once, so that no formula is hashed per sample.
        """
        match f:
            case ast.Not(c):
                return ("not", self._split(c))
            case ast.And(args) | ast.Or(args) if args:
                return ("and" if isinstance(f, ast.And) else "or",
                        tuple(self._split(a) for a in args))
        if f not in self._leaves:
            if isinstance(f, ast.TEMPORAL) and not any(_has_unbounded(c)
                                                       for c in ast.children(f)):
                leaf: _Leaf = _TemporalLeaf(f, self.dt, self.regions, self.t0)
            elif not _has_unbounded(f):
                leaf = _BoundedLeaf(f, self.dt)
            else:
                leaf = _FallbackLeaf(f, self.dt)
            self._leaves[f] = leaf
        return list(self._leaves).index(f)

    @property
    def fallback(self) -> tuple[ast.Formula, ...]:
        """The leaves monitored by re-evaluating the whole prefix.

        Returns
        -------
        tuple of Formula
            Those leaves, in the order they were registered.
        """
        return tuple(f for f, v in self._leaves.items() if isinstance(v, _FallbackLeaf))

    @property
    def samples(self) -> int:
        """How many samples have been fed (``update``) so far.

        Returns
        -------
        int
            The number of samples in the monitor's buffer.
        """
        return self._buf.n

    def update(self, sample: Mapping[str, float]) -> Bounds:
        """Feed the next sample and return the bounds of the robustness at t = 0.

        Parameters
        ----------
        sample : mapping of str to float
            Signal name -> value (the columns of a Trace).

        Returns
        -------
        Bounds
            [lower, upper] after this sample (also appended to ``history``).

        Raises
        ------
        TraceError
            If the sample has other signals than the first one, a NaN value, or lacks a
        signal the formula names.
        """
        buf = self._buf
        if buf.n == 0:
            require_signals(self.formula, frozenset(sample))
        buf.push(self.t0 + buf.n * self.dt, sample)
        regions = self.regions
        values = []
        for leaf in self._leaf_list:
            leaf.update(buf, sample, regions)
            values.append(leaf.bounds(buf, regions))
        lo, hi = _combine(self._tree, values)
        b = Bounds(lo, hi)
        self.history.append(b)
        return b

    def finish(self) -> float:
        """Return the robustness of the whole trace fed (STRICT, as ``robustness``).

        Returns
        -------
        float
            The final robustness at t = 0.

        Raises
        ------
        TraceError
            If no sample was fed, or fewer than the formula's horizon needs.
        """
        if self._buf.n == 0:
            raise TraceError("the trace has no samples")
        require_fed(self.formula, self._buf.n, self.dt)
        values = [(v, v) for leaf in self._leaf_list
                  for v in [leaf.final(self._buf, self.regions)]]
        return _combine(self._tree, values)[0]


_Tree = int | tuple  # a leaf number, ("not", tree), ("and" | "or", (tree, ...))


def _combine(tree: _Tree, leaves: list[tuple[float, float]]) -> tuple[float, float]:
    """Combine the leaves' bounds through the top boolean layer.

    Negation swaps and negates them; min and max are monotone.
    """
    if isinstance(tree, int):
        return leaves[tree]
    op, arg = tree
    if op == "not":
        lo, hi = _combine(arg, leaves)
        return -hi, -lo
    parts = [_combine(a, leaves) for a in arg]
    pick = min if op == "and" else max
    return pick(p[0] for p in parts), pick(p[1] for p in parts)


def monitor_trace(formula: ast.Formula, trace: Trace,
                  regions: Mapping[str, RegionLike] | None = None
                  ) -> tuple[list[Bounds], float]:
    """Feed ``trace`` to an ``OnlineMonitor`` sample by sample.

    Parameters
    ----------
    formula : Formula
        The formula.
    trace : Trace
        The trace, fed in order from its first time stamp.
    regions : mapping of str to region, optional
        The regions ``in(...)`` refers to, by name.

    Returns
    -------
    list of Bounds
        The bounds after each sample.
    float
        The final (STRICT) robustness.

    Raises
    ------
    TraceError
        If the trace is shorter than the formula's horizon, or lacks a signal.
    """
    m = OnlineMonitor(formula, trace.dt, regions, float(trace.times[0]))
    names = list(trace.signals)
    cols = np.column_stack([trace.signals[k] for k in names])
    for row in cols:
        m.update(dict(zip(names, row, strict=True)))
    return m.history, m.finish()
