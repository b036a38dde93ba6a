"""A deliberately naive robustness evaluator, written straight from docs/design.md
("Conventions: Robustness") and nothing else.

It shares no code with ``stlplan.logic.windows`` or ``stlplan.logic.robustness``:
every operator is a plain loop over the samples of its window. Only the AST node
types are imported (they are the input). Values are memoised per (subformula,
sample), which changes the cost, not the definition.

Semantics, at sample t, on a trace of n samples with period dt:

- ``true``/``false``: +inf/-inf; a proposition p: +inf where p != 0, else -inf
- ``sum c_i x_i >= c`` (and ``>``): lhs - c;  ``<=`` (and ``<``): c - lhs
- ``!``: minus; ``&``: min; ``|``: max; ``a -> b``: max(-a, b);
  ``a <-> b``: min(max(-a, b), max(-b, a))
- ``X p``: p at t+1
- ``F[a,b] p``: max over t' in t+a .. t+b of p(t');  ``G``: min
- ``p U[a,b] q``: max over t' in t+a .. t+b of min(q(t'), min over t'' in t .. t'-1 of p(t''))
  (an empty inner range is +inf, so at t' = t only q counts)
- ``p R[a,b] q``: min over t' in t+a .. t+b of max(q(t'), max over t'' in t .. t'-1 of p(t''))
  (the textbook dual, written out, *not* computed through until)

A subformula phi is defined at the samples t <= n-1-H(phi), H its horizon (see
``horizon``). An unbounded operator ([a, inf)) ranges over t' up to the last sample
where its operands are defined: n-1 when they have horizon 0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from stlplan.logic import ast

INF = math.inf


def steps(i: ast.Interval, dt: float) -> tuple[int, int | None]:
    """An interval in samples; the tests only build intervals on the dt grid."""
    a = round(i.lo / dt)
    assert math.isclose(a * dt, i.lo, rel_tol=1e-9, abs_tol=1e-12), (i, dt)
    if math.isinf(i.hi):
        return a, None
    b = round(i.hi / dt)
    assert math.isclose(b * dt, i.hi, rel_tol=1e-9, abs_tol=1e-12), (i, dt)
    return a, b


def horizon(f: ast.Formula, dt: float) -> int:
    """How many samples after t the value of ``f`` at t reads (unbounded operators
    count their lower bound only; until/release count b plus the larger operand)."""
    if isinstance(f, ast.Next):
        return 1 + horizon(f.child, dt)
    if isinstance(f, (ast.Eventually, ast.Always)):
        a, b = steps(f.interval, dt)
        return (a if b is None else b) + horizon(f.child, dt)
    if isinstance(f, (ast.Until, ast.Release)):
        a, b = steps(f.interval, dt)
        return (a if b is None else b) + max(horizon(f.lhs, dt), horizon(f.rhs, dt))
    if isinstance(f, ast.Not):
        return horizon(f.child, dt)
    if isinstance(f, (ast.And, ast.Or)):
        return max((horizon(g, dt) for g in f.args), default=0)
    if isinstance(f, (ast.Implies, ast.Iff)):
        return max(horizon(f.lhs, dt), horizon(f.rhs, dt))
    return 0


class Reference:
    """rho(f, t) by the definitions above, over ``signals`` (name -> 1-D array)."""

    def __init__(self, signals: Mapping[str, np.ndarray], dt: float):
        self.signals = {k: np.asarray(v, dtype=float) for k, v in signals.items()}
        lengths = {len(v) for v in self.signals.values()}
        assert len(lengths) == 1, "all signals must have the same length"
        self.n = lengths.pop()
        self.dt = dt
        # Keyed by node identity (the nodes outlive the evaluation): hashing a frozen
        # dataclass walks the whole subtree every time.
        self.memo: dict[tuple[int, int], float] = {}
        self.horizons: dict[int, int] = {}

    def horizon(self, f: ast.Formula) -> int:
        if id(f) not in self.horizons:
            self.horizons[id(f)] = horizon(f, self.dt)
        return self.horizons[id(f)]

    def last(self, *operands: ast.Formula) -> int:
        """The last sample where every operand is defined."""
        return self.n - 1 - max(self.horizon(g) for g in operands)

    def rho(self, f: ast.Formula, t: int) -> float:
        key = (id(f), t)
        if key not in self.memo:
            assert 0 <= t <= self.last(f), f"{f} is not defined at sample {t}"
            self.memo[key] = self._rho(f, t)
        return self.memo[key]

    def _rho(self, f: ast.Formula, t: int) -> float:
        if isinstance(f, ast.Const):
            return INF if f.value else -INF
        if isinstance(f, ast.Prop):
            return INF if self.signals[f.name][t] != 0 else -INF
        if isinstance(f, ast.LinPred):
            lhs = 0.0
            for c, v in f.terms:
                lhs = lhs + c * float(self.signals[str(v)][t])
            return lhs - f.rhs if f.op in (">=", ">") else f.rhs - lhs
        if isinstance(f, ast.Not):
            return -self.rho(f.child, t)
        if isinstance(f, ast.And):
            value = INF
            for g in f.args:
                value = min(value, self.rho(g, t))
            return value
        if isinstance(f, ast.Or):
            value = -INF
            for g in f.args:
                value = max(value, self.rho(g, t))
            return value
        if isinstance(f, ast.Implies):
            return max(-self.rho(f.lhs, t), self.rho(f.rhs, t))
        if isinstance(f, ast.Iff):
            a, b = self.rho(f.lhs, t), self.rho(f.rhs, t)
            return min(max(-a, b), max(-b, a))
        if isinstance(f, ast.Next):
            return self.rho(f.child, t + 1)
        if isinstance(f, (ast.Eventually, ast.Always)):
            a, b = steps(f.interval, self.dt)
            end = self.last(f.child) if b is None else t + b
            best = -INF if isinstance(f, ast.Eventually) else INF
            for t1 in range(t + a, end + 1):
                v = self.rho(f.child, t1)
                best = max(best, v) if isinstance(f, ast.Eventually) else min(best, v)
            return best
        if isinstance(f, ast.Until):
            a, b = steps(f.interval, self.dt)
            end = self.last(f.lhs, f.rhs) if b is None else t + b
            best = -INF
            for t1 in range(t + a, end + 1):
                p_all = INF                      # min over the half-open range [t, t1)
                for t2 in range(t, t1):
                    p_all = min(p_all, self.rho(f.lhs, t2))
                best = max(best, min(self.rho(f.rhs, t1), p_all))
            return best
        if isinstance(f, ast.Release):
            a, b = steps(f.interval, self.dt)
            end = self.last(f.lhs, f.rhs) if b is None else t + b
            worst = INF
            for t1 in range(t + a, end + 1):
                p_any = -INF                     # max over the half-open range [t, t1)
                for t2 in range(t, t1):
                    p_any = max(p_any, self.rho(f.lhs, t2))
                worst = min(worst, max(self.rho(f.rhs, t1), p_any))
            return worst
        raise TypeError(f"the reference does not evaluate {type(f).__name__}")


def reference_signal(f: ast.Formula, signals: Mapping[str, np.ndarray], dt: float) -> np.ndarray:
    """rho(f, t) for every sample t where ``f`` is defined (n - H(f) values)."""
    ref = Reference(signals, dt)
    return np.array([ref.rho(f, t) for t in range(ref.last(f) + 1)], dtype=float)
