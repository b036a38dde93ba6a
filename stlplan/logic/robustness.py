"""Boolean and quantitative (space robustness) semantics on sampled traces.

Definitions (Donzé and Maler 2010, discrete time; docs/design.md "Robustness"), at sample t:

- ``x >= c``, ``x > c``: x - c;  ``x <= c``, ``x < c``: c - x (linear left-hand sides alike)
- ``in(A)``: signed distance from the agent's position to A's boundary, positive inside;
  ``dist(a, b) >= c``: ||p_a - p_b|| - c;  a proposition, ``true``, ``false``: +-inf
- ``!``: minus; ``&``/``|``: min/max; ``X p``: p at t+1
- ``F[a,b] p`` / ``G[a,b] p``: max / min of p over samples t+a .. t+b
- ``p U[a,b] q``: max over t' in [t+a, t+b] of min(q(t'), min over t'' in [t, t') of p(t''))
  (the inner range is half-open: at t' = t only q counts); ``p R[a,b] q`` = ``!(!p U[a,b] !q)``

Every operator costs O(n) numpy work (``windows.py``). Until is computed as
``min(G[0,a-1] p, F[a,b] q, (p U q) shifted by a)``, exact in the max-min lattice.

Unbounded operators (no interval) mean "within the horizon": their witnesses range
up to the last sample at which the operand's own horizon still fits, so
``F G[0,2] A`` needs a whole 2-time-unit stay inside the trace, never a stay cut
short by the end of the trace.

End of trace (``Policy``): STRICT, the default, gives values only at samples whose
whole horizon lies inside the trace, and raises if there is none. WEAK and
STRONG read the trace as a prefix: every sample past its end may be anything,
and they give the largest and smallest robustness still possible (sound bounds:
+-inf at the atoms, pushed through the tree with the polarity of each atom).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace
from typing import Protocol
from collections.abc import Mapping

import numpy as np

from stlplan.errors import SpecError, TraceError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import desugar
from stlplan.logic.trace import Trace
from stlplan.logic.windows import sliding, until_unbounded

_MIN, _MAX = np.minimum, np.maximum


class RegionLike(Protocol):
    """What the semantics needs of a region (``stlplan.mission.geometry.Region``)."""

    def signed_distance(self, xy: np.ndarray, t: np.ndarray, buffer: float = 0.0) -> np.ndarray:
        """Signed distance (metres, positive inside) of points ``xy`` (n, 2) at times ``t``.

        Parameters
        ----------
        xy : numpy.ndarray, shape (n, 2)
            Positions in metres.
        t : numpy.ndarray, shape (n,)
            Their times, in time units (for regions that move).
        buffer : float, default 0.0
            Grow the region by this many metres (negative: shrink it).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The signed distance of each point to the region's boundary, in metres.
        """
        ...


class Policy(enum.Enum):
    """What happens when a formula needs samples past the end of the trace."""

    STRICT = "strict"   #: error if no sample has its whole horizon inside the trace
    WEAK = "weak"       #: optimistic: the largest robustness the missing suffix allows
    STRONG = "strong"   #: pessimistic: the smallest robustness the missing suffix allows

    @classmethod
    def of(cls, value: Policy | str) -> Policy:
        """Return the policy named ``value`` (any case), or ``value`` if it is one.

        Parameters
        ----------
        value : Policy or str
            A policy, or its name: ``"strict"``, ``"weak"`` or ``"strong"``.

        Returns
        -------
        Policy
            The policy.

        Raises
        ------
        SpecError
            If ``value`` names no policy.
        """
        if isinstance(value, Policy):
            return value
        try:
            return cls(value.lower())
        except ValueError:
            raise SpecError(f"unknown end-of-trace policy {value!r}; "
                            "expected strict, weak or strong") from None


class Verdict(enum.Enum):
    """Three-valued verdict at t = 0: satisfied, violated, or unknown (an incomplete trace).

    ``UNKNOWN`` arises only under WEAK/STRONG, when completions of the trace could still
    go either way (``Result.lower <= 0 < Result.upper``).
    """

    SATISFIED = "satisfied"
    VIOLATED = "violated"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Result:
    """The outcome of monitoring a formula at t = 0 (returned by ``evaluate``).

    Parameters
    ----------
    robustness : float
        The exact robustness (STRICT) or, for WEAK/STRONG, the bound that policy asks
        for; in the unit of the atoms' margins (metres for regions and distances).
    lower, upper : float
        Bounds on every robustness a completion of the trace could give (equal under
        STRICT).
    verdict : Verdict
        SATISFIED when ``lower > 0``, VIOLATED when ``upper <= 0``, UNKNOWN otherwise.
    boundary : bool
        True when ``|robustness| <= tolerance``: a verdict that a perturbation of the
        trace could flip.
    """

    robustness: float
    lower: float
    upper: float
    verdict: Verdict
    boundary: bool

    @property
    def satisfied(self) -> bool:
        """Whether the verdict is SATISFIED.

        Returns
        -------
        bool
            True when ``verdict`` is ``Verdict.SATISFIED``.
        """
        return self.verdict is Verdict.SATISFIED


class Evaluator:
    """Robustness signals of the subformulas of one formula over one trace.

    ``pad`` is the value atoms take past the end of the trace (None: STRICT, no
    padding). Signals are memoised by (subformula, polarity), so a subformula that
    occurs twice is computed once.
    """

    def __init__(self, trace: Trace, regions: Mapping[str, RegionLike] | None,
                 pad: float | None, extra: int, boolean: bool = False):
        self.trace, self.regions, self.boolean = trace, regions or {}, boolean
        self.pad, self.extra = pad, extra if pad is not None else 0
        self.memo: dict[tuple[ast.Formula, bool], np.ndarray] = {}

    def signal(self, f: ast.Formula, flipped: bool = False) -> np.ndarray:
        """Return the robustness signal of subformula ``f`` (negated when ``flipped``).

        Parameters
        ----------
        f : Formula
            A subformula of the evaluated (desugared) formula.
        flipped : bool, default False
            Evaluate ``!f`` instead (the signal negated).

        Returns
        -------
        numpy.ndarray, shape (n,)
            Its robustness at every sample (metres for spatial atoms); memoised per
            ``(f, flipped)``, so callers must not modify it.
        """
        key = (f, flipped)
        if key not in self.memo:
            self.memo[key] = self._eval(f, flipped)
        return self.memo[key]

    # -- atoms
    def _padded(self, values: np.ndarray, flipped: bool) -> np.ndarray:
        if self.pad is None or self.extra == 0:
            return values
        fill = -self.pad if flipped else self.pad
        return np.concatenate([values, np.full(self.extra, fill)])

    def _sign(self, margin: np.ndarray, strict: bool) -> np.ndarray:
        """Quantitative: the margin itself; boolean: +-1 (``>=`` holds at 0, ``>`` does not)."""
        if not self.boolean:
            return margin
        return np.where(margin > 0 if strict else margin >= 0, 1.0, -1.0)

    def _position(self, agent: str | None, loc) -> np.ndarray:
        prefix = f"{agent}." if agent else ""
        return np.column_stack([self.trace.column(prefix + "x", loc),
                                self.trace.column(prefix + "y", loc)])

    def _atom(self, f: ast.Formula) -> np.ndarray:
        n = len(self.trace)
        match f:
            case ast.Const(v):
                return np.full(n, np.inf if v else -np.inf)
            case ast.Prop(name):
                return np.where(self.trace.column(name, f.loc) != 0, np.inf, -np.inf)
            case ast.LinPred(terms, op, rhs):
                sign = 1.0 if op in (">=", ">") else -1.0
                margin = np.full(n, -sign * rhs)
                with np.errstate(invalid="ignore"):   # inf - inf: refused just below
                    for c, var in terms:
                        margin += (sign * c) * self.trace.column(str(var), f.loc)
                if np.isnan(margin).any():      # inf - inf: min/max would hide it
                    k = int(np.flatnonzero(np.isnan(margin))[0])
                    raise TraceError(overflow_message(self.trace.times[k]), f.loc)
                return self._sign(margin, op in ("<", ">"))
            case ast.InRegion(region, agent, buffer):
                shape = self.regions.get(region)
                if shape is None:
                    raise SpecError(f"region {region!r} is not defined", f.loc,
                                    hint="regions come from a mission file (--spec)")
                d = shape.signed_distance(self._position(agent, f.loc), self.trace.times, buffer)
                return self._sign(d, True)
            case ast.Dist(a, b, op, rhs):
                gap = np.linalg.norm(self._position(a, f.loc) - self._position(b, f.loc), axis=1)
                margin = gap - rhs if op in (">=", ">") else rhs - gap
                return self._sign(margin, op in ("<", ">"))
        raise TypeError(f"not an atom: {f!r}")

    # -- operators
    def _eval(self, f: ast.Formula, flipped: bool) -> np.ndarray:
        match f:
            case ast.Not(c):
                return -self.signal(c, not flipped)
            case ast.And(args) | ast.Or(args) if args:
                op = _MIN if isinstance(f, ast.And) else _MAX
                out = self.signal(args[0], flipped).copy()
                for a in args[1:]:
                    op(out, self.signal(a, flipped), out=out)
                return out
            case ast.And():
                return self._padded(self._atom(ast.Const(True)), flipped)
            case ast.Or():
                return self._padded(self._atom(ast.Const(False)), flipped)
            case ast.Next(c):
                return sliding(_MIN, self.signal(c, flipped), 1, 1)
            case ast.Eventually(i, c):
                return sliding(_MAX, self.operand(f, c, flipped, -np.inf),
                               *i.steps(self.trace.dt))
            case ast.Always(i, c):
                return sliding(_MIN, self.operand(f, c, flipped, np.inf),
                               *i.steps(self.trace.dt))
            case ast.Until(i, p, q):
                return until(self.operand(f, p, flipped, np.inf),
                             self.operand(f, q, flipped, -np.inf), *i.steps(self.trace.dt))
            case ast.Release(i, p, q):
                return -until(-self.operand(f, p, flipped, -np.inf),
                              -self.operand(f, q, flipped, np.inf), *i.steps(self.trace.dt))
            case ast.Implies() | ast.Iff():
                return self.signal(desugar(f), flipped)
        return self._padded(self._atom(f), flipped)


    def operand(self, f: ast.Temporal, child: ast.Formula, flipped: bool,
                 fill: float) -> np.ndarray:
        """Return the operand's signal, for an unbounded operator cut where horizons end.

        After the last sample at which every operand's horizon fits, the signal is
        ``fill`` (no witness).

        Past the end of a prefix (WEAK/STRONG) that last sample is unknown: the trace
        may stop now or go on. A bound takes the worse case for itself: the lower
        bound of F/U (fewest witnesses) and the upper bound of G/R (fewest samples to
        hold on) end the windows where the seen trace would; the other two let them
        run over the unknown samples.

        Parameters
        ----------
        f : Temporal
            The temporal operator (``F``, ``G``, ``U``, ``R``).
        child : Formula
            The operand of ``f`` whose signal is wanted.
        flipped : bool
            Evaluate the negated operand.
        fill : float
            The value past the cut: the identity of the operator's window (``-inf`` for an
            existential window, ``inf`` for a universal one).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The operand's robustness signal, ``fill`` after the cut (a copy when cut).
        """
        sig = self.signal(child, flipped)
        if f.interval.bounded:
            return sig
        h = max(horizon_steps(c, self.trace.dt) for c in ast.children(f))
        length = len(sig)
        if self.pad is not None:
            lower = (-self.pad if flipped else self.pad) < 0
            existential = isinstance(f, (ast.Eventually, ast.Until))
            if lower == existential:
                length = len(self.trace)
        if length - h >= len(sig):
            return sig
        out = sig.copy()
        out[max(0, length - h):] = fill
        return out


def overflow_message(t: float) -> str:
    """Say that a linear atom's terms overflow at time ``t`` (one message for every monitor).

    Parameters
    ----------
    t : float
        The time stamp of the sample, in time units.

    Returns
    -------
    str
        The message of the TraceError.
    """
    return (f"the left-hand side overflows at t = {t:g}: its terms reach +inf and -inf "
            "(values or coefficients too large for floating point)")


def until(p: np.ndarray, q: np.ndarray, a: int, b: int | None) -> np.ndarray:
    """Compute the robustness of ``p U[a,b] q``, bounds in steps (b None: unbounded).

    From the identity ``min(G[0,a-1] p, F[a,b] q, (p U q)(t+a))``: exact in the max-min
    lattice because a witness of the unbounded until beyond t+b leaves p above the
    value up to the F[a,b] witness.

    Parameters
    ----------
    p, q : numpy.ndarray, shape (n,)
        The robustness signals of the left and right operand.
    a : int
        The lower bound of the window, in steps.
    b : int or None
        The upper bound, in steps; None for unbounded.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The robustness of ``p U[a,b] q`` at every sample.
    """
    out = sliding(_MAX, until_unbounded(p, q), a, a)
    if b is not None:
        out = _MIN(out, sliding(_MAX, q, a, b))
    if a > 0:
        out = _MIN(out, sliding(_MIN, p, 0, a - 1))
    return out


def require_samples(f: ast.Formula, trace: Trace) -> int:
    """Return the horizon of ``f`` in steps; ``TraceError`` if the trace is shorter.

    Parameters
    ----------
    f : Formula
        The formula to evaluate.
    trace : Trace
        The trace it is to be evaluated on.

    Returns
    -------
    int
        The horizon of ``f`` in steps of ``trace.dt``.

    Raises
    ------
    TraceError
        If the trace has fewer than horizon + 1 samples.
    """
    h = horizon_steps(f, trace.dt)
    if h + 1 > len(trace):
        raise TraceError(
            f"the formula needs {h + 1} samples (horizon {h} steps = {h * trace.dt:g} time units "
            f"at dt = {trace.dt:g}) but the trace has {len(trace)}",
            f.loc, hint="use a longer trace, or --policy weak/strong to bound the robustness "
                        "of an incomplete trace")
    return h


def robustness_signal(formula: ast.Formula, trace: Trace,
                      regions: Mapping[str, RegionLike] | None = None,
                      policy: Policy | str = Policy.STRICT, *, boolean: bool = False) -> np.ndarray:
    """Compute the robustness of ``formula`` at every sample of ``trace``.

    Space robustness in discrete time (Donzé and Maler 2010), with the conventions of
    docs/design.md "Robustness" (unbounded operators within the horizon, half-open
    inner range of until).

    Parameters
    ----------
    formula : Formula
        The formula, e.g. from ``parse_formula``.
    trace : Trace
        The sampled signals; every signal the formula names must be a column.
    regions : mapping of str to region, optional
        The regions ``in(...)`` refers to, by name (a mission's ``Mission.regions``).
    policy : Policy or str, default STRICT
        End of trace: STRICT evaluates only samples whose whole horizon is inside the
        trace; WEAK/STRONG give the largest/smallest value any completion allows.
    boolean : bool, default False
        Give the boolean semantics as +-1 instead of robustness.

    Returns
    -------
    numpy.ndarray
        STRICT: ``len(trace) - horizon`` values, one per sample whose horizon fits.
        WEAK/STRONG: ``len(trace)`` values (bounds near the end). Units of the atoms'
        margins (metres for regions and distances); propositions give +-inf.

    Raises
    ------
    TraceError
        Under STRICT if the trace is shorter than the formula's horizon; if a signal
        the formula names is missing.
    SpecError
        If a region the formula names is not in ``regions``.
    """
    policy = Policy.of(policy)
    if policy is Policy.STRICT:
        h = require_samples(formula, trace)
        sig = Evaluator(trace, regions, None, 0, boolean).signal(formula)[: len(trace) - h]
    else:
        h = horizon_steps(formula, trace.dt)
        if h > len(trace) + 1:              # a window wider than the prefix can tell apart
            formula = _clamped(formula, len(trace), trace.dt)
            h = horizon_steps(formula, trace.dt)
        pad = np.inf if policy is Policy.WEAK else -np.inf
        sig = Evaluator(trace, regions, pad, h + 1, boolean).signal(formula)[: len(trace)]
    # boolean atoms are +-1, propositions and constants +-inf: the sign is the verdict
    return np.sign(sig) if boolean else sig


def _clamped(f: ast.Formula, n: int, dt: float) -> ast.Formula:
    """``f`` with each bounded window [a, b] cut to [a', a' + min(b - a, n + 1)].

    Here a' = min(a, n + 1). For WEAK/STRONG on a prefix of n samples, padded past
    its end: on the padding every subformula is one constant (atoms are, and F, G,
    U, R, X of signals constant from sample n on are constant from n on), so a window
    seen from t < n only tells apart the samples it covers before n, whether it
    covers sample n, and whether it covers one after it (until: the min of p over
    [t, t') does not change past n + 1). The cut window covers the same of each, so
    every value at t < n is unchanged, while the padding (the horizon + 1) stays
    O(n x depth): ``G[0, 1e8]`` on five samples padded 1e8 values per subformula
    before. Unbounded windows are kept (their cut, in ``Evaluator.operand``, sees a
    horizon >= n wherever the original's is >= n).
    """
    g = ast.map_children(f, lambda c: _clamped(c, n, dt))
    interval = getattr(g, "interval", None)
    if interval is None or not interval.bounded:
        return g
    a, b = interval.steps(dt)
    lo = min(a, n + 1)
    hi = lo + min(b - a, n + 1)
    if (lo, hi) == (a, b):
        return g
    return replace(g, interval=replace(interval, lo=lo * dt, hi=hi * dt))


def robustness(formula: ast.Formula, trace: Trace,
               regions: Mapping[str, RegionLike] | None = None,
               policy: Policy | str = Policy.STRICT) -> float:
    """Compute the robustness of ``formula`` at t = 0 (first value of ``robustness_signal``).

    Parameters
    ----------
    formula : Formula
        The formula.
    trace : Trace
        The sampled signals.
    regions : mapping of str to region, optional
        The regions ``in(...)`` refers to, by name.
    policy : Policy or str, default STRICT
        End-of-trace policy (see ``Policy``).

    Returns
    -------
    float
        The robustness: positive means satisfied (with that margin), negative violated.

    Raises
    ------
    TraceError
        Under STRICT if the trace is shorter than the formula's horizon.

    Examples
    --------
    >>> from stlplan import parse_formula, Trace
    >>> robustness(parse_formula("F[0,2] x >= 1"), Trace.from_arrays(dt=1, x=[0, 3, 2]))
    2.0
    """
    return float(robustness_signal(formula, trace, regions, policy)[0])


def evaluate(formula: ast.Formula, trace: Trace,
             regions: Mapping[str, RegionLike] | None = None,
             policy: Policy | str = Policy.STRICT, tolerance: float = 1e-9) -> Result:
    """Monitor ``formula`` at t = 0: robustness, its bounds and the three-valued verdict.

    Parameters
    ----------
    formula : Formula
        The formula.
    trace : Trace
        The sampled signals.
    regions : mapping of str to region, optional
        The regions ``in(...)`` refers to, by name.
    policy : Policy or str, default STRICT
        End-of-trace policy; WEAK/STRONG bound the value an incomplete trace can reach.
    tolerance : float, default 1e-9
        Robustness magnitude (atom units) at or below which ``Result.boundary`` is set.

    Returns
    -------
    Result
        Robustness, lower/upper bounds, verdict and the boundary warning.

    Raises
    ------
    TraceError
        Under STRICT if the trace is shorter than the formula's horizon.

    Examples
    --------
    >>> from stlplan import parse_formula, Trace
    >>> r = evaluate(parse_formula("F[0,4] x >= 1"), Trace.from_arrays(dt=1, x=[0, 0]),
    ...              policy="weak")
    >>> r.verdict, r.lower, r.upper
    (<Verdict.UNKNOWN: 'unknown'>, -1.0, inf)
    """
    policy = Policy.of(policy)
    if policy is Policy.STRICT:
        lo = hi = robustness(formula, trace, regions, policy)
    else:
        lo = robustness(formula, trace, regions, Policy.STRONG)
        hi = robustness(formula, trace, regions, Policy.WEAK)
    value = {Policy.STRICT: lo, Policy.WEAK: hi, Policy.STRONG: lo}[policy]
    verdict = (Verdict.SATISFIED if lo > 0 else Verdict.VIOLATED if hi <= 0 else Verdict.UNKNOWN)
    return Result(value, lo, hi, verdict, bool(abs(value) <= tolerance))
