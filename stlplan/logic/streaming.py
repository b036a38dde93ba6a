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

import copy
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlplan.errors import TraceError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import desugar
from stlplan.logic.robustness import (Policy, RegionLike, overflow_message, require_samples,
                                      robustness_signal)
from stlplan.logic.trace import Trace

_INF = math.inf


class _Node:
    """A compiled subformula of horizon ``h`` steps, one generated step per sample.

    At local sample n (1-based) its value is the subformula's value at sample n - 1 - h,
    defined once n > h.

    ``code`` writes the Python statements of one step for ``_Program``: ``pre``, run at
    every sample (feeding windows and delay lines; in the warm-up variant guarded by when
    the inputs are defined), and ``body``, which sets ``v{i}`` (in the warm-up variant
    run only once n > h, else ``v{i}`` is None). ``v`` holds the value only where a
    top-layer leaf reads it (``_Program`` exports it).
    """

    __slots__ = ("h", "v")

    def __init__(self, h: int):
        self.h = h
        self.v: float | None = None

    def code(self, g: _Program, i: int, warm: bool) -> tuple[list[str], list[str]]:
        raise NotImplementedError

    def containers(self) -> tuple:
        """Return the windows and delay lines this node holds (for ``memory``)."""
        return ()


def _lit(x: float) -> str:
    """Spell a float as Python source that evaluates to exactly ``x``."""
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(float(x))


class _Lin(_Node):
    __slots__ = ("base", "terms", "loc")

    def __init__(self, f: ast.LinPred, negate: bool = False):
        super().__init__(0)
        self.loc = f.loc
        sign = 1.0 if f.op in (">=", ">") else -1.0
        if negate:          # -(b + c x) == (-b) + (-c) x exactly: rounding is symmetric
            sign = -sign
        self.base = -sign * f.rhs
        self.terms = tuple((sign * c, str(v)) for c, v in f.terms)

    def code(self, g, i, warm):
        # the offline evaluator's order of operations: ((base + c1 x1) + c2 x2) ...
        terms = "".join(f" + {_lit(c)} * sample[{name!r}]" for c, name in self.terms)
        lines = [f"v{i} = {_lit(self.base)}{terms}"]
        # inf - inf (huge values or coefficients) is NaN, which min/max would hide
        lines.append(f"if v{i} != v{i}: {g.bind(f'N{i}', self)}.overflow(t)")
        return [], lines

    def overflow(self, t: float) -> None:
        raise TraceError(overflow_message(t), self.loc)


class _Prop(_Node):
    __slots__ = ("name",)

    def __init__(self, name: str):
        super().__init__(0)
        self.name = name

    def code(self, g, i, warm):
        return [], [f"v{i} = INF if sample[{self.name!r}] != 0 else -INF"]


class _Const(_Node):
    __slots__ = ("value",)

    def __init__(self, value: bool):
        super().__init__(0)
        self.value = _INF if value else -_INF

    def code(self, g, i, warm):
        return [], [f"v{i} = {_lit(self.value)}"]


class _Atom(_Node):
    """An atom computed by a method (``value``), not inlined: regions and distances."""

    __slots__ = ()

    def value(self, sample: Mapping[str, float], t: float) -> float:
        raise NotImplementedError

    def code(self, g, i, warm):
        return [], [f"v{i} = {g.bind(f'N{i}', self)}.value(sample, t)"]


class _Region(_Atom):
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

    def value(self, sample, t):
        xy = np.array([[sample[self.x], sample[self.y]]])
        return float(self.shape.signed_distance(xy, np.array([t]), self.buffer)[0])


class _Dist(_Atom):
    __slots__ = ("a", "b", "rhs", "sign")

    def __init__(self, f: ast.Dist):
        super().__init__(0)
        pa, pb = (f"{f.a}." if f.a else ""), (f"{f.b}." if f.b else "")
        self.a, self.b = (pa + "x", pa + "y"), (pb + "x", pb + "y")
        self.rhs, self.sign = f.rhs, 1.0 if f.op in (">=", ">") else -1.0

    def value(self, sample, t):
        # the offline evaluator's call (norm along axis 1), so the values are ``==``
        d = float(np.linalg.norm(np.array([[sample[self.a[0]] - sample[self.b[0]],
                                            sample[self.a[1]] - sample[self.b[1]]]]),
                                 axis=1)[0])
        return d - self.rhs if self.sign > 0 else self.rhs - d


class _Not(_Node):
    __slots__ = ("c",)

    def __init__(self, c: _Node):
        super().__init__(c.h)
        self.c = c

    def code(self, g, i, warm):
        return [], [f"v{i} = -{g.var(self.c)}"]


class _Next(_Node):
    __slots__ = ("c",)

    def __init__(self, c: _Node):
        super().__init__(c.h + 1)
        self.c = c

    def code(self, g, i, warm):
        return [], [f"v{i} = {g.var(self.c)}"]


def _delay(h: int, child: _Node) -> deque[float] | None:
    """Make the delay line that aligns ``child`` with a parent whose inputs have horizon ``h``.

    Its first entry is the value ``h - child.h`` samples back (None: no delay).
    """
    return deque(maxlen=h - child.h + 1) if h > child.h else None


def _read(g: _Program, line: deque | None, child: _Node, name: str, warm: bool
          ) -> tuple[list[str], str]:
    """Write the statements that push ``child``'s value into its delay ``line``.

    Returns them and the expression of the delayed value (valid once the line is full).
    """
    c = g.var(child)
    if line is None:
        return [], c
    lname = g.bind(name, line)
    push = f"{lname}.append({c})"
    return [f"if n > {child.h}: {push}" if warm else push], f"{lname}[0]"


class _Bool(_Node):
    """``&`` (min) or ``|`` (max) of children aligned by delay lines."""

    __slots__ = ("kids", "lines", "is_and")

    def __init__(self, kids: Sequence[_Node], is_and: bool):
        h = max(k.h for k in kids)
        super().__init__(h)
        self.kids = tuple(kids)
        self.lines = tuple(_delay(h, k) for k in kids)
        self.is_and = is_and

    def code(self, g, i, warm):
        pre, args = [], []
        for j, (k, line) in enumerate(zip(self.kids, self.lines, strict=True)):
            push, expr = _read(g, line, k, f"L{i}_{j}", warm)
            pre += push
            args.append(expr)
        if len(args) == 2:                  # the common case, without a call
            op = "<=" if self.is_and else ">="
            return pre, [f"a = {args[0]}", f"b = {args[1]}", f"v{i} = a if a {op} b else b"]
        return pre, [f"v{i} = {'min' if self.is_and else 'max'}({', '.join(args)})"]

    def containers(self):
        return tuple(line for line in self.lines if line is not None)


def _wedge(q: str, ix: str, x: str, w: int, is_max: bool) -> list[str]:
    """Write the statements that push ``x`` (index n) into a monotone wedge (Lemire 2006).

    The wedge of values ``q`` and indices ``ix`` over the last ``w`` indices: ``q[0]`` is
    then their max (min).
    """
    cmp = "<=" if is_max else ">="
    return [f"while {q} and {q}[-1] {cmp} {x}:",
            f"    {q}.pop(); {ix}.pop()",
            f"{q}.append({x}); {ix}.append(n)",
            f"if {ix}[0] <= n - {w}:",
            f"    {q}.popleft(); {ix}.popleft()"]


class _Window(_Node):
    """``F[a,b]`` (max) or ``G[a,b]`` (min) over the last b - a + 1 operand values.

    A monotone wedge, amortised O(1) per sample, at most b - a + 1 entries.
    """

    __slots__ = ("c", "w", "is_max", "q", "ix")

    def __init__(self, c: _Node, a: int, b: int, is_max: bool):
        super().__init__(c.h + b)
        self.c, self.w, self.is_max = c, b - a + 1, is_max
        self.q: deque[float] = deque()
        self.ix: deque[int] = deque()

    def code(self, g, i, warm):
        q, ix = g.bind(f"Q{i}", self.q), g.bind(f"I{i}", self.ix)
        push = _wedge(q, ix, g.var(self.c), self.w, self.is_max)
        pre = [f"if n > {self.c.h}:", *("    " + s for s in push)] if warm else push
        return pre, [f"v{i} = {q}[0]"]

    def containers(self):
        return (self.q,)


def _compose(f: tuple[float, float], g: tuple[float, float]) -> tuple[float, float]:
    """(f o g) for clamp maps u -> max(A, min(B, u)) given as (A, B)."""
    return (max(f[0], min(f[1], g[0])), min(f[1], g[1]))


_ID = (-_INF, _INF)


def _flip(bq: list[float], bp: list[float], fa: list[float], fb: list[float]) -> None:
    """Move the back stack of clamp maps (q, p) onto the front stack as suffix compositions.

    Back stack newest last, front stack oldest last (the two-stacks queue's amortised
    step).
    """
    A, B = _ID
    for q, p in zip(reversed(bq), reversed(bp), strict=True):
        # (q, p) o (A, B) = (max(q, min(p, A)), min(p, B)), written out
        m = p if p < A else A
        A = q if q > m else m
        B = p if p < B else B
        fa.append(A)
        fb.append(B)
    bq.clear()
    bp.clear()


class _Until(_Node):
    """``p U[a,b] q`` (``negate``: ``p R[a,b] q`` from the negated operands).

    ``min(G[0,a-1] p, (p U[0,b-a] q) at t+a)``: the windowed until is the composition
    of the clamp maps (q_k, p_k) over the last b-a+1 samples, kept by the two-stacks
    queue (front: suffix compositions, back: the newest maps and their composition
    (bA, bB)); the G part is a min wedge over p delayed by b-a+1 samples.
    """

    __slots__ = ("p", "q", "a", "w", "neg", "hp", "lp", "lq", "fa", "fb", "bq", "bp",
                 "plag", "gq", "gix")

    def __init__(self, p: _Node, q: _Node, a: int, b: int, negate: bool):
        hp = max(p.h, q.h)
        super().__init__(hp + b)
        self.p, self.q, self.a, self.w, self.neg, self.hp = p, q, a, b - a + 1, negate, hp
        self.lp, self.lq = _delay(hp, p), _delay(hp, q)
        self.fa: list[float] = []
        self.fb: list[float] = []
        self.bq: list[float] = []
        self.bp: list[float] = []
        self.plag: deque[float] = deque(maxlen=self.w + 1)
        self.gq: deque[float] = deque()
        self.gix: deque[int] = deque()

    def code(self, g, i, warm):
        push_p, p = _read(g, self.lp, self.p, f"LP{i}", warm)
        push_q, q = _read(g, self.lq, self.q, f"LQ{i}", warm)
        fa, fb = g.bind(f"FA{i}", self.fa), g.bind(f"FB{i}", self.fb)
        bq, bp = g.bind(f"BQ{i}", self.bq), g.bind(f"BP{i}", self.bp)
        bA, bB = g.scalar(f"bA{i}", "-INF"), g.scalar(f"bB{i}", "INF")
        neg = "-" if self.neg else ""
        step = []
        if neg or not p.isidentifier():
            step.append(f"p = {neg}{p}")
            p = "p"
        if neg or not q.isidentifier():
            step.append(f"q = {neg}{q}")
            q = "q"
        step += [  # (bA, bB) o (q, p) = (max(bA, min(bB, q)), min(bB, p))
                f"{bq}.append({q}); {bp}.append({p})",
                f"m = {bB} if {bB} < {q} else {q}",
                f"{bA} = {bA} if {bA} > m else m",
                f"{bB} = {bB} if {bB} < {p} else {p}",
                f"if len({fa}) + len({bq}) > {self.w}:",     # drop the oldest map
                f"    if not {fa}:",
                f"        FLIP({bq}, {bp}, {fa}, {fb}); {bA} = -INF; {bB} = INF",
                f"    {fa}.pop(); {fb}.pop()",
                f"if {fa}:",
                f"    fa = {fa}[-1]; fb = {fb}[-1]",
                f"    m = fb if fb < {bA} else {bA}",
                f"    u{i} = fa if fa > m else m",
                "else:",
                f"    u{i} = {bA}"]
        if self.a:
            # G[0,a-1] p at t = k - b reads p at t .. t+a-1: the values w samples back
            pl, gq, gix = (g.bind(f"PL{i}", self.plag), g.bind(f"GQ{i}", self.gq),
                           g.bind(f"GI{i}", self.gix))
            full = [f"x = {pl}[0]", *_wedge(gq, gix, "x", self.a, False),
                    f"m = {gq}[0]",
                    f"u{i} = m if m < u{i} else u{i}"]
            step += [f"{pl}.append({p})"]
            step += ([f"if len({pl}) == {self.w + 1}:", *("    " + s for s in full)]
                     if warm else full)
        pre = push_p + push_q + ([f"if n > {self.hp}:", *("    " + s for s in step)]
                                 if warm else step)
        return pre, [f"v{i} = {neg}u{i}"]

    def containers(self):
        return tuple(c for c in (self.lp, self.lq, self.fa, self.fb, self.bq, self.plag,
                                 self.gq) if c is not None)


class _Program:
    """The node program as two generated Python functions, ``warm`` and ``fast``.

    ``warm(sample, n, t)`` and ``fast(sample, n, t)`` (for n > every node's horizon: no
    None checks), each one straight-line step per node in topological order with the
    states bound as closure variables: no per-node call, attribute look-up or tuple per
    sample. The functions return the root's value (None when there is no root or it is
    not yet defined) and store the values of ``exports`` in their ``v``.
    """

    def __init__(self, order: Sequence[_Node], root: _Node | None, exports: Sequence[_Node]):
        self.index = {id(node): i for i, node in enumerate(order)}
        self.env: dict[str, object] = {"INF": _INF, "FLIP": _flip}
        self.scalars: dict[str, str] = {}
        self.hot = max((node.h for node in order), default=0)
        bodies = {}
        for warm in (True, False):
            lines = []
            for i, node in enumerate(order):
                pre, body = node.code(self, i, warm)
                lines += pre
                if warm and node.h > 0:
                    lines += [f"if n > {node.h}:", *("    " + s for s in body),
                              "else:", f"    v{i} = None"]
                else:
                    lines += body
            lines += [f"{self.bind(f'E{self.var(e)}', e)}.v = {self.var(e)}" for e in exports]
            lines.append(f"return {self.var(root) if root is not None else 'None'}")
            bodies[warm] = lines
        names = ", ".join(self.env)
        nonlocal_ = [f"        nonlocal {', '.join(self.scalars)}"] if self.scalars else []
        src = [f"def factory({names}):"]
        src += [f"    {k} = {v}" for k, v in self.scalars.items()]
        for name, warm in (("warm", True), ("fast", False)):
            src.append(f"    def {name}(sample, n, t):")
            src += nonlocal_
            src += ["        " + s for s in bodies[warm]]
        src.append("    return warm, fast")
        self.source = "\n".join(src) + "\n"
        scope: dict[str, Any] = {}
        exec(compile(self.source, "<stlplan.streaming program>", "exec"), scope)
        self.warm, self.fast = scope["factory"](**self.env)

    def var(self, node: _Node) -> str:
        return f"v{self.index[id(node)]}"

    def bind(self, name: str, obj: object) -> str:
        """Make ``obj`` a closure variable ``name`` of the generated functions."""
        self.env[name] = obj
        return name

    def scalar(self, name: str, init: str) -> str:
        """Declare a float state variable (nonlocal) starting at the expression ``init``."""
        self.scalars[name] = init
        return name


class Fold:
    """The accumulator of a top-level ``F``/``G``/``U``/``R`` from step ``a`` on.

    Fed its operand values in time order (``push``): a running max (F), min (G), or for
    until the min of p over [0, a) and the composition of the clamp maps
    u -> max(q_s, min(p_s, u)) of the recurrence U(s) = max(q_s, min(p_s, U(s+1))) from
    a on (release through ``p R q = !(!p U !q)``). ``value(u)`` is the operator's value
    at t = 0 when its value from the first operand sample not pushed is ``u``;
    ``value(identity)`` when there is none left. Shared by the streaming monitor and
    ``OnlineMonitor``.
    """

    def __init__(self, f: ast.Formula, a: int):
        self.f, self.a = f, a
        self.neg = isinstance(f, ast.Release)
        self.k = -1                      # index of the last value pushed
        self.acc = -_INF if isinstance(f, ast.Eventually) else _INF
        self.g = _INF                    # until: min of p over [0, a)
        self.map = _ID                   # until: composed clamp map from a on

    @property
    def identity(self) -> float:
        """The tail value with no operand sample left: -inf for F and U, +inf for G, R.

        Returns
        -------
        float
            ``inf`` for ``G``/``R``, ``-inf`` for ``F``/``U``.
        """
        return _INF if isinstance(self.f, (ast.Always, ast.Release)) else -_INF

    def push(self, vals: Sequence[float]) -> None:
        """Fold in the operand values of the next step.

        ``(v,)`` for F and G, ``(p, q)`` (left, right operand) for U and R.

        Parameters
        ----------
        vals : Sequence of float
            The operand robustness values at the next step.
        """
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

    def extended(self, cols: Sequence[np.ndarray]) -> Fold:
        """Return a copy with the operand values ``cols`` pushed (vectorised for F and G).

        ``cols``: one array per operand, in time order, e.g. bounds of values not yet final.

        Parameters
        ----------
        cols : Sequence of numpy.ndarray, shape (m,)
            One array per operand (one for F and G, left then right for U and R), the values
            of the next m steps.

        Returns
        -------
        Fold
            The new accumulator; ``self`` is unchanged.
        """
        out = copy.copy(self)
        m = len(cols[0])
        skip = min(m, max(0, self.a - (self.k + 1)))       # values before step a
        out.k = self.k + m
        match self.f:
            case ast.Eventually():
                if m > skip:
                    out.acc = max(self.acc, float(np.max(cols[0][skip:])))
            case ast.Always():
                if m > skip:
                    out.acc = min(self.acc, float(np.min(cols[0][skip:])))
            case _:
                p, q = cols
                if self.neg:
                    p, q = -p, -q
                if skip:
                    out.g = min(self.g, float(np.min(p[:skip])))
                A, B = self.map
                for qk, pk in zip(q[skip:].tolist(), p[skip:].tolist(), strict=True):
                    # (A, B) o (q, p) = (max(A, min(B, q)), min(B, p))
                    A, B = max(A, min(B, qk)), min(B, pk)
                out.map = (A, B)
        return out

    def value(self, u: float) -> float:
        """Return the operator's robustness at t = 0, given its value ``u`` after the pushes.

        ``u`` is its value from the first operand sample not yet pushed on (``identity``: no
        sample left).

        Parameters
        ----------
        u : float
            The operator's value from the first sample not pushed on.

        Returns
        -------
        float
            The operator's robustness at t = 0.
        """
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
    """A top-level ``F``/``G``/``U``/``R`` on [a, inf) over compiled operands.

    A ``Fold`` over the operand values that fit in the trace (docs/design.md, "Unbounded
    operators").
    """

    def __init__(self, f: ast.Formula, kids: Sequence[_Node], a: int):
        self.hmax = hmax = max(k.h for k in kids)
        self.kids = tuple(kids)
        self.lines = tuple(_delay(hmax, k) for k in kids)
        self.fold = Fold(f, a)
        self.n = 0

    def step(self) -> None:
        self.n = n = self.n + 1
        vals: list[float] = []
        for k, line in zip(self.kids, self.lines, strict=True):
            if n <= k.h:        # not defined yet (and without a line k.h == hmax)
                continue
            v = _value(k)
            if line is None:
                vals.append(v)
            else:
                line.append(v)
                vals.append(line[0])
        if n > self.hmax:
            self.fold.push(vals)

    def reads(self) -> tuple[_Node, ...]:
        return self.kids

    def final(self) -> float:
        return self.fold.value(self.fold.identity)


class _First:
    """A bounded leaf of the top layer: its value at t = 0."""

    def __init__(self, node: _Node):
        self.node = node
        self.value: float | None = None

    def step(self) -> None:
        if self.value is None:
            self.value = self.node.v

    def reads(self) -> tuple[_Node, ...]:
        return (self.node,)

    def final(self) -> float:
        if self.value is None:
            raise AssertionError("final value read before it was defined")   # a monitor bug
        return self.value


@dataclass(frozen=True)
class Pending:
    """The robustness still possible at the times not yet final.

    ``times[i]`` has a value in [``lower[i]``, ``upper[i]``] whatever samples come next
    (the STRONG and WEAK evaluation of the prefix seen,
    ``stlplan.logic.robustness.Policy``).
    """

    times: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class StreamMonitor:
    """Stream ``formula`` over samples of period ``dt`` (first at ``t0``).

    Each value of the robustness signal is returned as soon as it is final (``horizon``
    samples later); ``pending`` bounds the values not yet final, ``finish`` gives the
    STRICT robustness at t = 0 of the whole trace.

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
        self._keys: frozenset[str] | None = None
        self._value0: float | None = None  # the root's value at t = 0, once final
        self._saturated: dict[bool, bool] = {}   # saturated(self._f, dt, weak), once known
        self._work = 0                     # node steps of the programs before this one
        self._local = 0                    # samples fed to this program
        self._compile()
        # update's fast path: a streaming formula fed one sample at a time
        self._slow = not self.streaming or self.deferred

    @property
    def work(self) -> int:
        """Node steps done so far (the cost counter: wall time is too noisy).

        Returns
        -------
        int
            The number of node evaluations so far.
        """
        return self._work + self._local * self._cost

    @property
    def _emitted(self) -> int:
        """Count the root values returned so far (streaming: one per sample past the horizon)."""
        return max(0, self.n - self.horizon) if self.streaming else 0

    # ------------------------------------------------------------------ compile
    def _compile(self) -> None:
        self._memo: dict[ast.Formula, _Node] = {}
        self._order: list[_Node] = []
        self._leaves: dict[ast.Formula, _Unbounded | _First] = {}
        self._work += self._local * getattr(self, "_cost", 0)   # the program replaced
        self._local = 0
        self._root = None
        if self.streaming and not self.deferred:
            self._root = self._node(self._f)
        elif not self.deferred:
            self._top(self._f)
        exports = {id(n): n for leaf in self._leaves.values() for n in leaf.reads()}
        self._program = _Program(self._order, self._root, list(exports.values()))
        self._leaf_steps = [leaf.step for leaf in self._leaves.values()]
        self._cost: int = len(self._order) + len(self._leaf_steps)

    def _top(self, f: ast.Formula) -> None:
        """Split the top boolean layer: unbounded leaves get accumulators."""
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
                a, b = _bounded_steps(i, self.dt)
                node = _Window(self._node(c), a, b, isinstance(f, ast.Eventually))
            case ast.Until(i, p, q) | ast.Release(i, p, q):
                a, b = _bounded_steps(i, self.dt)
                node = _Until(self._node(p), self._node(q), a, b, isinstance(f, ast.Release))
            case _:
                raise TypeError(f"cannot compile {f!r}")
        self._memo[f] = node
        self._order.append(node)
        return node

    # ------------------------------------------------------------------ feeding
    def _check(self, sample: Mapping[str, float]) -> None:
        if self._names is None:
            require_signals(self._f, frozenset(sample))
            self._names = tuple(sample)
            self._keys = frozenset(sample)
        elif sample.keys() != self._keys:
            raise TraceError(f"sample {self.n} has signals {sorted(sample)}, expected "
                             f"{sorted(self._names)}")

    def _feed(self, sample: Mapping[str, float], t: float) -> float | None:
        """One step of the program (and the top-layer leaves); the root's value."""
        self._local = n = self._local + 1
        prog = self._program
        v = (prog.fast if n > prog.hot else prog.warm)(sample, n, t)
        for leaf in self._leaf_steps:
            leaf()
        return v

    def update(self, sample: Mapping[str, float]) -> tuple[float, float] | None:
        """Feed the next sample; return the (time, robustness) that has just become final.

        Parameters
        ----------
        sample : mapping of str to float
            Signal name -> value.

        Returns
        -------
        (float, float) or None
            None for the first ``horizon`` samples, and for formulas with unbounded
            operators, whose value is final at ``finish``.

        Raises
        ------
        TraceError
            If the sample has other signals than the first one, or a NaN value.
        """
        if sample.keys() != self._keys:
            self._check(sample)
        total = sum(sample.values())               # NaN if a value is NaN (one C loop)
        if total != total:
            reject_nan(sample, self.n)
        if self._slow:
            return self._update_slow(sample)
        n = self.n                                 # _feed, inlined on the hot path
        self.n = n + 1
        t = self.t0 + n * self.dt
        self._rows.append((t, sample))
        self._local = local = self._local + 1
        prog = self._program
        v = (prog.fast if local > prog.hot else prog.warm)(sample, local, t)
        if v is None:
            return None
        k = n - self.horizon                       # values returned before this one
        if k == 0:
            self._value0 = v
        return self.t0 + k * self.dt, v

    def _update_slow(self, sample: Mapping[str, float]) -> tuple[float, float] | None:
        """Run ``update`` after ``update_many`` or for formulas with unbounded operators.

        After ``update_many`` the program is rebuilt first; formulas with unbounded operators
        are final only at ``finish``.
        """
        if self._tail is not None:
            self._resync(self._tail)
            return self.update(sample)
        t = self.t0 + self.n * self.dt
        self.n += 1
        self._rows.append((t, sample))
        if not self.deferred:
            self._feed(sample, t)
        return None

    def update_many(self, columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """Feed a chunk of samples; return the robustness values that became final, in time order.

        The same values as feeding the samples one by one through ``update``; their times
        start at ``t0 + dt * (number returned before)``. Vectorised where the formula
        streams: the offline evaluator runs on the last ``horizon`` samples kept plus the
        chunk.

        Parameters
        ----------
        columns : mapping of str to numpy.ndarray
            Signal name -> samples, all of one length.

        Returns
        -------
        numpy.ndarray
            The values that became final.
        """
        cols = {k: np.asarray(v, float) for k, v in columns.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) != 1:
            raise TraceError("update_many: every signal needs the same number of samples")
        m = lengths.pop()
        if m == 0:
            return np.zeros(0)
        self._check(dict.fromkeys(cols, 0.0))
        for name, v in cols.items():
            if np.isnan(v).any():
                k = self.n + int(np.flatnonzero(np.isnan(v))[0])
                raise TraceError(f"signal {name!r} is not a number (NaN) at sample {k}")
        if not self.streaming:
            # accumulators need every operand value in order: fed one by one
            for j in range(m):
                self.update({k: float(v[j]) for k, v in cols.items()})
            return np.zeros(0)
        n0, emitted = self.n, self._emitted
        times = self.t0 + self.dt * np.arange(n0, n0 + m)
        kept_t, kept = self._tail_arrays()
        buf_t = np.concatenate([kept_t, times])
        buf = {k: np.concatenate([kept[k], v]) if len(kept_t) else v for k, v in cols.items()}
        self.n += m
        out = np.zeros(0)
        if len(buf_t) > self.horizon:
            sig = robustness_signal(self.formula, Trace(buf_t, buf, self.dt), self.regions)
            first = n0 - len(kept_t)           # global index of the buffer's first sample
            out = sig[emitted - first:]
            if emitted == 0 and len(out):
                self._value0 = float(out[0])
        keep = self.horizon + 1
        self._tail = (buf_t[-keep:], {k: v[-keep:] for k, v in buf.items()})
        self._rows.clear()
        self._slow = True
        return out

    def _tail_arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Return the last samples kept (at most horizon + 1) as arrays."""
        if self._tail is not None:
            return self._tail
        times = np.array([t for t, _ in self._rows])
        return times, {k: np.array([s[k] for _, s in self._rows]) for k in self._names or ()}

    def _resync(self, tail: tuple[np.ndarray, dict[str, np.ndarray]]) -> None:
        """Rebuild the node states from the kept samples after ``update_many``.

        From ``tail`` (``self._tail``), once per switch to ``update``; the replay's outputs
        were already returned.
        """
        times, cols = tail
        self._tail = None
        self._compile()
        for j, t in enumerate(times.tolist()):
            row = {k: float(v[j]) for k, v in cols.items()}
            self._rows.append((t, row))
            self._feed(row, t)
        self._slow = False

    def pending(self) -> Pending:
        """Bound the robustness at every time not yet final, on request.

        The last min(samples, horizon) times (``update`` does not pay for them): the STRONG
        and WEAK evaluation of the prefix seen, exactly. The value at time t reads samples
        t .. t + horizon only, so the offline evaluator runs on the last horizon + 1 samples
        kept: O(horizon) numpy work. Formulas with unbounded operators have every time
        pending (``OnlineMonitor`` bounds t = 0).

        Returns
        -------
        Pending
            The times and their lower and upper bounds.
        """
        times = self.t0 + self.dt * np.arange(self._emitted, self.n)
        return Pending(times, self.pending_bound(Policy.STRONG),
                       self.pending_bound(Policy.WEAK))

    def pending_bound(self, policy: Policy) -> np.ndarray:
        """One side of ``pending``: the lower (STRONG) or upper (WEAK) bounds.

        Parameters
        ----------
        policy : Policy
            ``Policy.STRONG`` for the lower bounds, ``Policy.WEAK`` for the upper ones.

        Returns
        -------
        numpy.ndarray, shape (pending,)
            The bound at each time fed whose robustness is not final yet, in time order.

        Raises
        ------
        TraceError
            If the formula has an unbounded operator (it does not stream).
        """
        if not self.streaming:
            raise TraceError("pending bounds need a formula without unbounded operators "
                             "(OnlineMonitor gives the bounds at t = 0 of any formula)")
        count = self.n - self._emitted
        if count == 0:
            return np.zeros(0)
        weak = policy is Policy.WEAK
        if weak not in self._saturated:
            self._saturated[weak] = saturated(self._f, self.dt, weak)
        if self._saturated[weak]:                  # decided by the padding: no evaluation
            return np.full(count, _INF if weak else -_INF)
        kept_t, kept = self._tail_arrays()
        trace = Trace(kept_t, kept, self.dt)
        return robustness_signal(self.formula, trace, self.regions, policy)[-count:]

    def finish(self) -> float:
        """Return the robustness at t = 0 of the whole trace fed (STRICT, as ``robustness``).

        Returns
        -------
        float
            The robustness of the formula at t = 0.

        Raises
        ------
        TraceError
            If the trace is shorter than the formula's horizon.
        """
        if self.n == 0:
            raise TraceError("the trace has no samples")
        require_fed(self.formula, self.n, self.dt)
        if self.deferred:
            times, cols = self._tail_arrays()
            return float(robustness_signal(self.formula, Trace(times, cols, self.dt),
                                           self.regions)[0])
        if self.streaming:
            if self._value0 is None:      # set by the sample that completed the horizon
                raise AssertionError("no value at t = 0 past the horizon")   # a monitor bug
            return self._value0
        return _combine(self._f, {f: leaf.final() for f, leaf in self._leaves.items()})

    def memory(self) -> int:
        """Values held by the program's windows and delay lines (O(window) per operator).

        Returns
        -------
        int
            The number of values held (rows, tail, windows, delay lines).
        """
        total = len(self._rows) + (0 if self._tail is None else len(self._tail[0]))
        for node in self._order:
            total += sum(len(c) for c in node.containers())
        for leaf in self._leaves.values():
            total += sum(len(line) for line in getattr(leaf, "lines", ()) if line is not None)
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


def _value(node: _Node) -> float:
    """``node.v`` where it is defined by construction (past the node's horizon)."""
    if node.v is None:
        raise AssertionError("a node's value read before it was defined")  # a monitor bug
    return node.v


def _bounded_steps(i: ast.Interval, dt: float) -> tuple[int, int]:
    """Return (a, b) in samples of an interval compiled into a node (always bounded).

    Bounded, since unbounded operators are top-layer accumulators (``_Unbounded``) or the
    formula is deferred.
    """
    a, b = i.steps(dt)
    if b is None:
        raise AssertionError(f"unbounded interval {i} compiled as a window")  # a monitor bug
    return a, b


def _nested_unbounded(f: ast.Formula) -> bool:
    """Whether an unbounded operator is under a temporal operator (``G F p``, ``F[0,2] G q``)."""
    def under(g: ast.Formula, temporal: bool) -> bool:
        unb = isinstance(g, ast.TEMPORAL) and not g.interval.bounded
        if unb and temporal:
            return True
        inner = temporal or isinstance(g, (*ast.TEMPORAL, ast.Next))
        return any(under(c, inner) for c in ast.children(g))
    return under(f, False)


def saturated(f: ast.Formula, dt: float, weak: bool) -> bool:
    """Whether the WEAK or STRONG value of ``f`` is +inf (-inf) at every pending time.

    ``f`` is bounded and desugared; ``weak`` chooses WEAK. A pending time t has t +
    horizon past the last sample; when saturated, whatever the samples seen,
    ``pending_bound`` needs no evaluation.

    On samples that are all past the end every bounded formula is +inf (WEAK) or -inf
    (STRONG): every literal is, and the operators are monotone. So ``F[a,b] c`` (WEAK;
    ``G`` for STRONG) is saturated when its operand is: at a pending t the window's last
    time t+b is past the end or pending for the operand. A disjunction (WEAK; conjunction
    for STRONG) needs one saturated operand of the full horizon (those are pending
    whenever it is), the dual junction all operands of the full horizon saturated; ``!``
    swaps the policies; anything else is not saturated unless it has no pending time
    (horizon 0).

    Parameters
    ----------
    f : Formula
        A bounded, desugared formula.
    dt : float
        The sampling period, in time units.
    weak : bool
        True for WEAK (saturated at +inf), False for STRONG (at -inf).

    Returns
    -------
    bool
        True when every pending value of ``f`` is that infinity.
    """
    h = horizon_steps(f, dt)
    if h == 0:
        return True                       # no pending time: vacuously
    match f:
        case ast.Not(c):
            return saturated(c, dt, not weak)
        case ast.Next(c):
            return saturated(c, dt, weak)
        case ast.Eventually(_, c) if weak:
            return saturated(c, dt, weak)
        case ast.Always(_, c) if not weak:
            return saturated(c, dt, weak)
        case ast.And(args) | ast.Or(args):
            full = [g for g in args if horizon_steps(g, dt) == h]
            if isinstance(f, ast.Or) == weak:
                return any(saturated(g, dt, weak) for g in full)
            return len(full) == len(args) and all(saturated(g, dt, weak) for g in full)
    return False


def require_signals(formula: ast.Formula, names: frozenset[str]) -> None:
    """Raise TraceError if the formula reads a signal that is not among ``names``.

    The check the offline evaluator makes through ``Trace.column`` (same message, at the
    atom that names the signal), done once, on the first sample of a stream: the
    generated program would otherwise fail with a bare KeyError.

    Parameters
    ----------
    formula : Formula
        The monitored formula.
    names : frozenset of str
        The signals of the first sample.

    Raises
    ------
    TraceError
        Naming the first missing signal and the atom that reads it.
    """
    for g in ast.walk(formula):
        match g:
            case ast.LinPred(terms):
                wanted = [str(v) for _, v in terms]
            case ast.Prop(name):
                wanted = [name]
            case ast.InRegion(_, agent):
                wanted = [f"{agent}.x" if agent else "x", f"{agent}.y" if agent else "y"]
            case ast.Dist(a, b):
                wanted = [f"{c}.{k}" if c else k for c in (a, b) for k in ("x", "y")]
            case _:
                continue
        for name in wanted:
            if name not in names:
                have = ", ".join(sorted(names)) or "none"
                raise TraceError(f"the trace has no signal {name!r} (it has: {have})", g.loc)


def reject_nan(sample: Mapping[str, float], k: int) -> None:
    """Raise TraceError if a value of sample ``k`` is NaN (as ``Trace`` rejects it).

    Min and max would pass it on silently and give a wrong verdict.

    Parameters
    ----------
    sample : Mapping of str to float
        Signal name -> value.
    k : int
        The sample's index, named in the message.

    Raises
    ------
    TraceError
        If a value is NaN.
    """
    for name, v in sample.items():
        if v != v:
            raise TraceError(f"signal {name!r} is not a number (NaN) at sample {k}")


class _Length:
    """Just the length and period of a trace (what ``require_samples`` reads)."""

    def __init__(self, n: int, dt: float):
        self.n, self.dt = n, dt

    def __len__(self) -> int:
        return self.n


def require_fed(formula: ast.Formula, n: int, dt: float) -> int:
    """Check that ``n`` samples at period ``dt`` cover the formula's horizon; return it in steps.

    ``require_samples`` for a monitor, without building a Trace; TraceError when they do
    not. Used by both online monitors' ``finish``.

    Parameters
    ----------
    formula : Formula
        The monitored formula.
    n : int
        The number of samples fed.
    dt : float
        The sampling period, in time units.

    Returns
    -------
    int
        The formula's horizon in steps.

    Raises
    ------
    TraceError
        If n is less than horizon + 1.
    """
    # require_samples reads only len() and dt, which _Length has
    return require_samples(formula, _Length(n, dt))  # type: ignore[arg-type]


def stream_signal(formula: ast.Formula, trace: Trace,
                  regions: Mapping[str, RegionLike] | None = None) -> np.ndarray:
    """Compute the robustness signal of ``trace`` sample by sample (``update``).

    Parameters
    ----------
    formula : Formula
        The formula (bounded: one with an unbounded operator streams no value).
    trace : Trace
        The sampled signals.
    regions : Mapping of str to RegionLike, optional
        The regions the formula names; None when it names none.

    Returns
    -------
    numpy.ndarray, shape (n - horizon,)
        The robustness at each sample whose value became final while feeding the trace,
        in time order (the same as ``robustness_signal`` on those samples).
    """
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
