"""The streaming robustness monitor: delayed exact outputs in O(1) amortised per sample.

``StreamMonitor(formula, dt)`` is fed one sample at a time (``update``) or a chunk at a
time (``update_many``) and returns the robustness values that have just become final:
the value at sample t is final once sample t + h has arrived (h the formula's horizon,
``stlplan.logic.horizon``), as rtamt's and mstlo's online monitors give it. The values
equal (``==``) the offline ``robustness_signal`` (STRICT): the same atom arithmetic, then
only min, max and negation, which round nothing (a zero's sign may differ).

How (Lemire 2006; Donze, Ferrere and Maler, "Efficient robust monitoring for STL",
CAV 2013): the formula is compiled once into a flat program of nodes in topological
order; shared subformulas are one node. Every node emits exactly one value per sample
once its horizon has passed (node of horizon h: at sample n it emits its value at
n - 1 - h), so a boolean node reads its children through fixed-length delay lines.

- ``F[a,b]`` / ``G[a,b]``: a monotone wedge (Lemire's deque) over the last b-a+1
  operand values: amortised O(1), memory O(b-a).
- ``p U[a,b] q`` = ``min(G[0,a-1] p, (p U[0,b-a] q) at t+a)`` (exact in the max-min
  lattice, the half-open inner range of docs/design.md). The windowed until is the
  composition f_s o ... o f_{s+b-a} of the clamp maps f_k(u) = max(q_k, min(p_k, u))
  applied to -inf; compositions of clamp maps are clamp maps, and the composition
  over a sliding window is kept by the two-stacks queue (amortised three compositions
  per sample). ``R`` through ``p R q = !(!p U !q)``.
- Unbounded operators ("within the horizon"): at the top boolean layer, with bounded
  operands, an accumulator over the operand's stream (running max, min, or the
  prefix composition of clamp maps); their value is final only at ``finish()``. An
  unbounded operator under another temporal operator (``G F p``) is evaluated by the
  offline monitor at ``finish()`` (``deferred``), which then keeps the whole trace.

``work`` counts the elementary node steps, so tests can check that the cost per
sample does not grow with the trace or the window (wall time is too noisy).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np

from stlplan.errors import TraceError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import desugar
from stlplan.logic.robustness import RegionLike, require_samples, robustness_signal
from stlplan.logic.trace import Trace

_INF = math.inf


class _Node:
    """A compiled subformula: ``v`` is its value at sample n - 1 - h after ``step``
    (None while n - 1 < h)."""

    __slots__ = ("h", "v")

    def __init__(self, h: int):
        self.h = h
        self.v: float | None = None

    def step(self, n: int, sample: Mapping[str, float], t: float) -> None:
        raise NotImplementedError


class _Lin(_Node):
    __slots__ = ("base", "terms")

    def __init__(self, f: ast.LinPred, negate: bool = False):
        super().__init__(0)
        sign = 1.0 if f.op in (">=", ">") else -1.0
        if negate:          # -(b + c x) == (-b) + (-c) x exactly: rounding is symmetric
            sign = -sign
        self.base = -sign * f.rhs
        self.terms = tuple((sign * c, str(v)) for c, v in f.terms)

    def step(self, n, sample, t):
        terms = self.terms
        if len(terms) == 1:                 # the offline evaluator's order of operations
            c, name = terms[0]
            self.v = self.base + c * sample[name]
            return
        m = self.base
        for c, name in terms:
            m += c * sample[name]
        self.v = m


class _Prop(_Node):
    __slots__ = ("name",)

    def __init__(self, name: str):
        super().__init__(0)
        self.name = name

    def step(self, n, sample, t):
        self.v = _INF if sample[self.name] != 0 else -_INF


class _Const(_Node):
    __slots__ = ()

    def __init__(self, value: bool):
        super().__init__(0)
        self.v = _INF if value else -_INF

    def step(self, n, sample, t):
        pass


class _Region(_Node):
    __slots__ = ("shape", "x", "y", "buffer")

    def __init__(self, f: ast.InRegion, regions: Mapping[str, RegionLike]):
        super().__init__(0)
        if f.region not in regions:
            from stlplan.errors import SpecError
            raise SpecError(f"region {f.region!r} is not defined", f.loc,
                            hint="regions come from a mission file (--spec)")
        self.shape, self.buffer = regions[f.region], f.buffer
        prefix = f"{f.agent}." if f.agent else ""
        self.x, self.y = prefix + "x", prefix + "y"

    def step(self, n, sample, t):
        xy = np.array([[sample[self.x], sample[self.y]]])
        self.v = float(self.shape.signed_distance(xy, np.array([t]), self.buffer)[0])


class _Dist(_Node):
    __slots__ = ("a", "b", "rhs", "sign")

    def __init__(self, f: ast.Dist):
        super().__init__(0)
        pa, pb = (f"{f.a}." if f.a else ""), (f"{f.b}." if f.b else "")
        self.a, self.b = (pa + "x", pa + "y"), (pb + "x", pb + "y")
        self.rhs, self.sign = f.rhs, 1.0 if f.op in (">=", ">") else -1.0

    def step(self, n, sample, t):
        d = float(np.linalg.norm(np.array([sample[self.a[0]] - sample[self.b[0]],
                                           sample[self.a[1]] - sample[self.b[1]]])))
        self.v = d - self.rhs if self.sign > 0 else self.rhs - d


class _Delay:
    """The value a child emitted ``d`` samples ago (d = 0: its current value)."""

    __slots__ = ("child", "line")

    def __init__(self, child: _Node, d: int):
        self.child = child
        self.line: deque[float] | None = deque(maxlen=d + 1) if d else None

    def push(self) -> float | None:
        v = self.child.v
        line = self.line
        if line is None or v is None:
            return v
        line.append(v)
        return line[0] if len(line) == line.maxlen else None


class _Not(_Node):
    __slots__ = ("c",)

    def __init__(self, c: _Node):
        super().__init__(c.h)
        self.c = c

    def step(self, n, sample, t):
        v = self.c.v
        self.v = None if v is None else -v


class _Bool(_Node):
    """``&`` (min) or ``|`` (max) of children aligned by delay lines."""

    __slots__ = ("ins", "is_and")

    def __init__(self, kids: Sequence[_Node], is_and: bool):
        h = max(k.h for k in kids)
        super().__init__(h)
        self.ins = tuple(_Delay(k, h - k.h) for k in kids)
        self.is_and = is_and

    def step(self, n, sample, t):
        ins = self.ins
        if len(ins) == 2:                   # the common case, without a list
            a, b = ins[0].push(), ins[1].push()
            if n - 1 < self.h:
                self.v = None
            elif self.is_and:
                self.v = a if a <= b else b
            else:
                self.v = a if a >= b else b
            return
        vals = [d.push() for d in ins]
        if n - 1 < self.h:
            self.v = None
            return
        self.v = min(vals) if self.is_and else max(vals)


class _Next(_Node):
    __slots__ = ("c",)

    def __init__(self, c: _Node):
        super().__init__(c.h + 1)
        self.c = c

    def step(self, n, sample, t):
        self.v = self.c.v if n - 1 >= self.h else None


class _Wedge:
    """The max (or min) of the last ``w`` values pushed: Lemire's monotone wedge,
    amortised O(1) per value, at most ``w`` entries."""

    __slots__ = ("w", "is_max", "dq", "k")

    def __init__(self, w: int, is_max: bool):
        self.w, self.is_max = w, is_max
        self.dq: deque[tuple[int, float]] = deque()
        self.k = -1                       # index of the last value pushed

    def push(self, v: float) -> float:
        self.k = k = self.k + 1
        dq = self.dq
        if self.is_max:
            while dq and dq[-1][1] <= v:
                dq.pop()
        else:
            while dq and dq[-1][1] >= v:
                dq.pop()
        dq.append((k, v))
        if dq[0][0] <= k - self.w:
            dq.popleft()
        return dq[0][1]


class _Window(_Node):
    """``F[a,b]`` (max) or ``G[a,b]`` (min) over the last b - a + 1 operand values."""

    __slots__ = ("c", "wedge")

    def __init__(self, c: _Node, a: int, b: int, is_max: bool):
        super().__init__(c.h + b)
        self.c, self.wedge = c, _Wedge(b - a + 1, is_max)

    def step(self, n, sample, t):
        v = self.c.v
        if v is None:
            return
        v = self.wedge.push(v)
        self.v = v if n - 1 >= self.h else None


def _compose(f: tuple[float, float], g: tuple[float, float]) -> tuple[float, float]:
    """(f o g) for clamp maps u -> max(A, min(B, u)) given as (A, B)."""
    return (max(f[0], min(f[1], g[0])), min(f[1], g[1]))


_ID = (-_INF, _INF)


class _Until(_Node):
    """``p U[a,b] q`` (``negate``: ``p R[a,b] q`` from the negated operands)."""

    __slots__ = ("p", "q", "a", "w", "neg", "front", "back", "back_agg", "plag", "gmin")

    def __init__(self, p: _Node, q: _Node, a: int, b: int, negate: bool):
        hp = max(p.h, q.h)
        super().__init__(hp + b)
        self.p, self.q = _Delay(p, hp - p.h), _Delay(q, hp - q.h)
        self.a, self.w, self.neg = a, b - a + 1, negate
        self.front: list[tuple[float, float]] = []      # suffix compositions, oldest last
        self.back: list[tuple[float, float]] = []       # newest maps, in order
        self.back_agg = _ID
        self.plag: deque[float] = deque(maxlen=self.w + 1)
        self.gmin = _Wedge(a, False) if a else None

    def step(self, n, sample, t):
        p, q = self.p.push(), self.q.push()
        if p is None or q is None:
            return
        if self.neg:
            p, q = -p, -q
        # the two-stacks queue of clamp maps, compositions written out (hot path):
        # (A1, B1) o (A2, B2) = (max(A1, min(B1, A2)), min(B1, B2))
        back = self.back
        back.append((q, p))
        A, B = self.back_agg
        m = B if B < q else q
        self.back_agg = (A if A > m else m, B if B < p else p)
        front = self.front
        if len(front) + len(back) > self.w:      # drop the oldest map
            if not front:
                agg = _ID
                for g in reversed(back):
                    agg = _compose(g, agg)
                    front.append(agg)
                self.back = []
                self.back_agg = _ID
            front.pop()
        A, B = self.back_agg
        if front:
            FA, FB = front[-1]
            m = FB if FB < A else A
            value = FA if FA > m else m
        else:
            value = A
        if self.gmin is not None:
            # G[0,a-1] p at t = k - b reads p at t .. t+a-1: the values w samples back
            self.plag.append(p)
            if len(self.plag) == self.plag.maxlen:
                value = min(value, self.gmin.push(self.plag[0]))
        if n - 1 < self.h:
            self.v = None
            return
        self.v = -value if self.neg else value


class Fold:
    """The accumulator of a top-level ``F``/``G``/``U``/``R`` from step ``a`` on, fed its
    operand values in time order (``push``): a running max (F), min (G), or for until
    the min of p over [0, a) and the composition of the clamp maps
    u -> max(q_s, min(p_s, u)) of the recurrence U(s) = max(q_s, min(p_s, U(s+1)))
    from a on (release through ``p R q = !(!p U !q)``). ``value(u)`` is the operator's
    value at t = 0 when its value from the first operand sample not pushed is ``u``;
    ``value(identity)`` when there is none left. Shared by the streaming monitor and
    ``OnlineMonitor``."""

    def __init__(self, f: ast.Formula, a: int):
        self.f, self.a = f, a
        self.neg = isinstance(f, ast.Release)
        self.k = -1                      # index of the last value pushed
        self.acc = -_INF if isinstance(f, ast.Eventually) else _INF
        self.g = _INF                    # until: min of p over [0, a)
        self.map = _ID                   # until: composed clamp map from a on

    @property
    def identity(self) -> float:
        """The tail value with no operand sample left: -inf for F and U, +inf for G, R."""
        return _INF if isinstance(self.f, (ast.Always, ast.Release)) else -_INF

    def push(self, vals: Sequence[float]) -> None:
        self.k = k = self.k + 1
        match self.f:
            case ast.Eventually():
                if k >= self.a:
                    self.acc = max(self.acc, vals[0])
            case ast.Always():
                if k >= self.a:
                    self.acc = min(self.acc, vals[0])
            case _:
                p, q = vals
                if self.neg:
                    p, q = -p, -q
                if k < self.a:
                    self.g = min(self.g, p)
                else:
                    self.map = _compose(self.map, (q, p))

    def value(self, u: float) -> float:
        match self.f:
            case ast.Eventually():
                return max(self.acc, u)
            case ast.Always():
                return min(self.acc, u)
        A, B = self.map
        if self.neg:
            return -min(self.g, max(A, min(B, -u)))
        return min(self.g, max(A, min(B, u)))


class _Unbounded:
    """A top-level ``F``/``G``/``U``/``R`` on [a, inf) over compiled operands: a ``Fold``
    over the operand values that fit in the trace (docs/design.md, "Unbounded
    operators")."""

    def __init__(self, f: ast.Formula, kids: Sequence[_Node], a: int):
        hmax = max(k.h for k in kids)
        self.ins = tuple(_Delay(k, hmax - k.h) for k in kids)
        self.fold = Fold(f, a)

    def step(self) -> None:
        vals = [d.push() for d in self.ins]
        if any(v is None for v in vals):
            return
        self.fold.push(vals)

    def final(self) -> float:
        return self.fold.value(self.fold.identity)


class _First:
    """A bounded leaf of the top layer: its value at t = 0."""

    def __init__(self, node: _Node):
        self.node, self.value = node, None

    def step(self) -> None:
        if self.value is None:
            self.value = self.node.v

    def final(self) -> float:
        return self.value


class StreamMonitor:
    """Stream ``formula`` over samples of period ``dt`` (first at ``t0``).

    Examples
    --------
    >>> from stlplan import parse_formula
    >>> m = StreamMonitor(parse_formula("F[0,2] x >= 1"), dt=1.0)
    >>> [m.update({"x": v}) for v in [0.0, 3.0, 2.0, 0.0]]
    [None, None, (0.0, 2.0), (1.0, 2.0)]
    """

    def __init__(self, formula: ast.Formula, dt: float,
                 regions: Mapping[str, RegionLike] | None = None, t0: float = 0.0):
        self.formula, self.dt, self.t0 = formula, float(dt), float(t0)
        self.regions = regions or {}
        self.horizon = horizon_steps(formula, self.dt)
        self.n = 0                         #: samples seen
        self.work = 0                      #: node steps done (the cost counter)
        self._f = desugar(formula)
        self.deferred = _nested_unbounded(self._f)
        self.streaming = not any(isinstance(g, ast.TEMPORAL) and not g.interval.bounded
                                 for g in ast.walk(self._f))
        # the last samples, for update_many and finish: rows while fed by update,
        # arrays after update_many (the node program is then rebuilt on the next update)
        self._rows: deque[tuple[float, Mapping[str, float]]] = deque(
            maxlen=None if self.deferred else self.horizon + 1)
        self._tail: tuple[np.ndarray, dict[str, np.ndarray]] | None = None
        self._names: tuple[str, ...] | None = None
        self._keys: frozenset[str] = frozenset()
        self._emitted = 0                  # root values returned so far
        self._value0: float | None = None  # the root's value at t = 0, once final
        self._compile()

    # ------------------------------------------------------------------ compile
    def _compile(self) -> None:
        self._memo: dict[ast.Formula, _Node] = {}
        self._order: list[_Node] = []
        self._leaves: dict[ast.Formula, _Unbounded | _First] = {}
        self._local = 0                    # samples fed to this program
        self._root = None
        if self.streaming and not self.deferred:
            self._root = self._node(self._f)
        elif not self.deferred:
            self._top(self._f)
        self._steps = [node.step for node in self._order]          # bound once
        self._leaf_steps = [leaf.step for leaf in self._leaves.values()]
        self._cost = len(self._steps) + len(self._leaf_steps)

    def _top(self, f: ast.Formula) -> None:
        """The top boolean layer: unbounded leaves get accumulators."""
        match f:
            case ast.Not(c):
                self._top(c)
                return
            case ast.And(args) | ast.Or(args):
                for g in args:
                    self._top(g)
                return
        if f in self._leaves:
            return
        if isinstance(f, ast.TEMPORAL) and not f.interval.bounded:
            kids = [self._node(c) for c in ast.children(f)]
            self._leaves[f] = _Unbounded(f, kids, f.interval.steps(self.dt)[0])
        else:
            self._leaves[f] = _First(self._node(f))

    def _node(self, f: ast.Formula) -> _Node:
        if f in self._memo:
            return self._memo[f]
        match f:
            case ast.LinPred():
                node: _Node = _Lin(f)
            case ast.Prop(name):
                node = _Prop(name)
            case ast.Const(v):
                node = _Const(v)
            case ast.InRegion():
                node = _Region(f, self.regions)
            case ast.Dist():
                node = _Dist(f)
            case ast.Not(ast.LinPred() as c):
                node = _Lin(c, negate=True)
            case ast.Not(c):
                node = _Not(self._node(c))
            case ast.And(args) | ast.Or(args):
                if not args:
                    node = _Const(isinstance(f, ast.And))
                else:
                    node = _Bool([self._node(g) for g in args], isinstance(f, ast.And))
            case ast.Next(c):
                node = _Next(self._node(c))
            case ast.Eventually(i, c) | ast.Always(i, c):
                a, b = i.steps(self.dt)
                node = _Window(self._node(c), a, b, isinstance(f, ast.Eventually))
            case ast.Until(i, p, q) | ast.Release(i, p, q):
                a, b = i.steps(self.dt)
                node = _Until(self._node(p), self._node(q), a, b, isinstance(f, ast.Release))
            case _:
                raise TypeError(f"cannot compile {f!r}")
        self._memo[f] = node
        self._order.append(node)
        return node

    # ------------------------------------------------------------------ feeding
    def _check(self, sample: Mapping[str, float]) -> None:
        if self._names is None:
            self._names = tuple(sample)
            self._keys = frozenset(sample)
        elif sample.keys() != self._keys:
            raise TraceError(f"sample {self.n} has signals {sorted(sample)}, expected "
                             f"{sorted(self._names)}")

    def _feed(self, sample: Mapping[str, float], t: float) -> None:
        self._local = n = self._local + 1
        for step in self._steps:
            step(n, sample, t)
        for leaf in self._leaf_steps:
            leaf()
        self.work += self._cost

    def update(self, sample: Mapping[str, float]) -> tuple[float, float] | None:
        """Feed the next sample (signal name -> value); return (time, robustness) of
        the value that has just become final, or None (the first ``horizon`` samples,
        and formulas with unbounded operators, whose value is final at ``finish``)."""
        if self._names is None or sample.keys() != self._keys:
            self._check(sample)
        if self._tail is not None:
            self._resync()
        t = self.t0 + self.n * self.dt
        self.n += 1
        self._rows.append((t, sample))
        if self.deferred:
            return None
        self._local = n = self._local + 1          # _feed, inlined on the hot path
        for step in self._steps:
            step(n, sample, t)
        for leaf in self._leaf_steps:
            leaf()
        self.work += self._cost
        root = self._root
        if root is None or root.v is None:
            return None
        k = self._emitted
        if k == 0:
            self._value0 = root.v
        self._emitted = k + 1
        return self.t0 + k * self.dt, root.v

    def update_many(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """Feed a chunk of samples (signal name -> array, all of one length) and return
        the robustness values that became final, in time order (their times start at
        ``t0 + dt * (number returned before)``); the same values as feeding the samples
        one by one through ``update``. Vectorised where the formula streams: the
        offline evaluator runs on the last ``horizon`` samples kept plus the chunk."""
        cols = {k: np.asarray(v, float) for k, v in columns.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) != 1:
            raise TraceError("update_many: every signal needs the same number of samples")
        m = lengths.pop()
        if m == 0:
            return np.zeros(0)
        self._check(dict.fromkeys(cols, 0.0))
        if not self.streaming:
            # accumulators need every operand value in order: fed one by one
            for j in range(m):
                self.update({k: float(v[j]) for k, v in cols.items()})
            return np.zeros(0)
        n0 = self.n
        times = self.t0 + self.dt * np.arange(n0, n0 + m)
        kept_t, kept = self._tail_arrays()
        buf_t = np.concatenate([kept_t, times])
        buf = {k: np.concatenate([kept[k], v]) if len(kept_t) else v for k, v in cols.items()}
        self.n += m
        out = np.zeros(0)
        if len(buf_t) > self.horizon:
            sig = robustness_signal(self.formula, Trace(buf_t, buf, self.dt), self.regions)
            first = n0 - len(kept_t)           # global index of the buffer's first sample
            out = sig[self._emitted - first:]
            if self._emitted == 0 and len(out):
                self._value0 = float(out[0])
            self._emitted += len(out)
        keep = self.horizon + 1
        self._tail = (buf_t[-keep:], {k: v[-keep:] for k, v in buf.items()})
        self._rows.clear()
        return out

    def _tail_arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The last samples kept (at most horizon + 1) as arrays."""
        if self._tail is not None:
            return self._tail
        times = np.array([t for t, _ in self._rows])
        return times, {k: np.array([s[k] for _, s in self._rows]) for k in self._names or ()}

    def _resync(self) -> None:
        """Rebuild the node states from the kept samples after ``update_many`` (once
        per switch to ``update``); the replay's outputs were already returned."""
        times, cols = self._tail
        self._tail = None
        emitted, n = self._emitted, self.n
        self._compile()
        for j, t in enumerate(times.tolist()):
            row = {k: float(v[j]) for k, v in cols.items()}
            self._rows.append((t, row))
            self._feed(row, t)
        self._emitted, self.n = emitted, n

    def finish(self) -> float:
        """The robustness at t = 0 of the whole trace fed (STRICT, as ``robustness``);
        TraceError if the trace is shorter than the formula's horizon."""
        if self.n == 0:
            raise TraceError("the trace has no samples")
        require_samples(self.formula, _Length(self.n, self.dt))
        if self.deferred:
            times, cols = self._tail_arrays()
            return float(robustness_signal(self.formula, Trace(times, cols, self.dt),
                                           self.regions)[0])
        if self.streaming:
            return self._value0
        return _combine(self._f, {f: leaf.final() for f, leaf in self._leaves.items()})

    def memory(self) -> int:
        """Values held by the program's windows and delay lines (O(window) per operator)."""
        total = len(self._rows) + (0 if self._tail is None else len(self._tail[0]))
        for node in self._order:
            for name in ("front", "back", "plag"):
                total += len(getattr(node, name, ()) or ())
            for name in ("wedge", "gmin"):
                if (w := getattr(node, name, None)) is not None:
                    total += len(w.dq)
            for d in getattr(node, "ins", ()) or ():
                total += len(d.line or ())
        return total


def _combine(f: ast.Formula, leaves: Mapping[ast.Formula, float]) -> float:
    if f in leaves:
        return leaves[f]
    match f:
        case ast.Not(c):
            return -_combine(c, leaves)
        case ast.And(args):
            return min((_combine(g, leaves) for g in args), default=_INF)
        case ast.Or(args):
            return max((_combine(g, leaves) for g in args), default=-_INF)
    raise TypeError(f"not a top-level node: {f!r}")    # pragma: no cover


def _nested_unbounded(f: ast.Formula) -> bool:
    """An unbounded operator under a temporal operator (``G F p``, ``F[0,2] G q``)."""
    def under(g: ast.Formula, temporal: bool) -> bool:
        unb = isinstance(g, ast.TEMPORAL) and not g.interval.bounded
        if unb and temporal:
            return True
        inner = temporal or isinstance(g, (*ast.TEMPORAL, ast.Next))
        return any(under(c, inner) for c in ast.children(g))
    return under(f, False)


class _Length:
    """Just the length and period of a trace (what ``require_samples`` reads)."""

    def __init__(self, n: int, dt: float):
        self.n, self.dt = n, dt

    def __len__(self) -> int:
        return self.n


def stream_signal(formula: ast.Formula, trace: Trace,
                  regions: Mapping[str, RegionLike] | None = None) -> np.ndarray:
    """The robustness signal of ``trace`` computed sample by sample (``update``)."""
    m = StreamMonitor(formula, trace.dt, regions, float(trace.times[0]))
    names = list(trace.signals)
    cols = (np.column_stack([trace.signals[k] for k in names]) if names
            else np.zeros((len(trace), 0)))
    out = []
    for row in cols:
        r = m.update(dict(zip(names, row.tolist(), strict=True)))
        if r is not None:
            out.append(r[1])
    return np.array(out)
