"""Formula and dynamics to MILP rows (Raman et al. 2014; Zhou, Maity, Baras 2015).

One robustness variable rho is shared by the whole formula, as in stlpy; each
subformula phi of the negation normal form gets an activation s_phi[t] in [0, 1] per
sample, meaning "phi holds at t with margin rho". The formula occurs only positively
in NNF, so one-sided rows suffice: ``s_and <= s_child`` needs no binary; an ``|`` of n
children gets n binaries z_i <= s_child_i with s_or <= sum z_i; an atom's rows read
``margin(x_t) >= rho - M (1 - s)``. Subformulas are memoised by structure, so one that
occurs twice is encoded once. Every big-M is sized for its own row and sample from
interval bounds: the reachable interval of each state at that sample (``AgentVars.lo``
/ ``hi``, propagated from the fixed start through the dynamics and the input bounds,
within the workspace and state bounds), so rows near the start get small M. rho is at
least the margin, equal to it unless robustness is maximised, and bounded above by
the robustness bound of the formula itself (a region's half-width,
min over ``&``, max over ``|``), which lets the solver prove optimality where it is
attained.

Operators, at sample t, with W = [t+a, t+b] (unbounded: up to the last sample at
which the operand's horizon fits, as the monitor reads it):

- ``a.x - c``: one row;  ``in(A)``: one row per half-plane of A;  ``!in(A)``: at least
  one half-plane violated (binaries; moving obstacles shift b_j with time, absent doors
  drop the rows, and by default the next sample must lie beyond the same half-plane,
  both by the agent's bulge more: the most its path strays from the straight segment)
- ``dist(a, b) >= d``: one of DIST_FACES faces of a polygon of the norm; by default the
  face also holds at the next sample, so agents do not cross between samples
- ``G``/``F`` over W: as ``&``/``|`` over the window (unbounded: a recursion
  g(t) <= s_c(t), g(t) <= g(t+1) for G, a two-way disjunction for F); a bounded
  ``F`` of a disjunction, and nested ``|``, are one flat disjunction
- ``p U[a,b] q`` = ``G[0,a-1] p & F[a,b] q & U(t+a)`` with U(s) = q(s) | (p(s) &
  U(s+1)): O(T) binaries, not stlpy's O(T^2); ``R`` is its dual.
- a top-level conjunct ``F[a,b] phi`` (needed at t = 0 only): one witness; for a stay
  ``phi = G[c,d] psi`` its indicators are one SOS1 set with aggregated rows
  (``_once``); disjoint regions share a clique row per sample.

With ``lazy`` (lazy avoidance, the planner's constraint generation), a ``!in(A)`` atom
gets rows only at the samples of its mask, and ``violations`` finds where a solution
would break the rows left out.

A disjunction of n parts costs n binaries by default. ``option disjunctions = log``
(every disjunction) or ``log-obstacles`` (only the half-planes of regions to avoid)
uses the logarithmic encoding of Kurtz and Lin (2022, after Vielma and Nemhauser):
continuous choices lambda_i in [0, 1], at most one nonzero (SOS1), enforced by
ceil(log2 n) binaries through a Gray code (n >= 3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.milp.halfplanes import halfplanes
from stlplan.milp.model import ModelBuilder
from stlplan.mission.model import Mission

DISJUNCTIONS = ("binary", "log", "log-obstacles")   #: encodings of a disjunction
DIST_FACES = 8       #: faces of the polygon that approximates the Euclidean norm


@dataclass(frozen=True, eq=False)
class AgentVars:
    states: np.ndarray      # (N+1, n) variable indices
    inputs: np.ndarray      # (N, m)
    lb: np.ndarray          # (n,) bounds of each state
    ub: np.ndarray
    lo: np.ndarray          # (N+1, n) bounds of each state at each sample (reachable)
    hi: np.ndarray
    #: (2,) metres: how far the x, y path between two samples may stray from the straight
    #: segment joining them (zero when it is straight or the model gives no bound)
    bulge: np.ndarray = field(default_factory=lambda: np.zeros(2))


class FormulaEncoder:
    """Encodes NNF formulas of one mission over the agents' state variables, all
    sharing the robustness variable ``rho``."""

    def __init__(self, mission: Mission, mb: ModelBuilder, agents: dict[str, AgentVars],
                 intersample: bool = True, disjunctions: str = "binary",
                 margin: float = 0.0, pinned: bool = False,
                 lazy: dict[ast.Formula, np.ndarray] | None = None):
        """rho >= ``margin``; with ``pinned`` (robustness not maximised) rho = margin, as
        the margin is all that is needed (every row only gets harder as rho grows), and
        each big-M shrinks to margin - (least value). ``lazy`` (lazy avoidance): encode
        each ``!in(R)`` atom only at the samples of its mask (none when absent); None
        encodes every sample."""
        self.m, self.mb, self.agents = mission, mb, agents
        self.margin = margin
        self.lazy = lazy
        self.intersample = intersample
        if disjunctions not in DISJUNCTIONS:
            raise StlplanError(f"disjunctions must be one of {', '.join(DISJUNCTIONS)}, got "
                               f"{disjunctions!r}")
        self.disjunctions = disjunctions
        self.N = mission.steps
        self.dt = mission.dt
        self.times = np.arange(self.N + 1) * mission.dt
        xmin, ymin, xmax, ymax = mission.workspace.bounds()
        self.corners = np.array([[xmin, ymin], [xmin, ymax], [xmax, ymin], [xmax, ymax]])
        self.diameter = float(np.hypot(xmax - xmin, ymax - ymin))
        self.memo: dict[ast.Formula, np.ndarray] = {}
        self.bounds_memo: dict[ast.Formula, tuple[float, float]] = {}
        self.rho_ub = margin if pinned else np.inf
        self.rho = mb.add_vars(1, lb=margin, ub=self.rho_ub)[0]
        #: (indicator variables, time in time units at which each settles an eventuality)
        self.witnesses: list[tuple[np.ndarray, np.ndarray]] = []

    def root(self, f: ast.Formula) -> int:
        """Require ``f`` at t = 0 and bound rho by f's robustness bound: the index of rho.
        Each top-level conjunct ``F[a,b] phi`` is needed at t = 0 only, so it gets the
        tighter encoding of ``_once``; regions that cannot hold together get clique rows."""
        self.bound_rho(f)                  # first: the big-M of every row depends on it
        for part in self._conjuncts(f):
            if (isinstance(part, ast.Eventually) and not isinstance(part.child, ast.Or)
                    and self._once(part)):       # F (p | q) keeps its flat disjunction
                continue
            self.mb.add_rows(np.array([[self.holds(part)[0]]]), 1.0, 1.0, 1.0)
        self._exclusive_regions()
        return self.rho

    def bound_rho(self, f: ast.Formula) -> None:
        _, hi = self.bounds(f)
        self.rho_ub = min(self.rho_ub, hi)
        self.mb.add_rows(np.array([[self.rho]]), 1.0, -np.inf, hi)

    # -- helpers
    def _h(self, f: ast.Formula) -> int:
        return horizon_steps(f, self.dt)

    def _valid(self, f: ast.Formula) -> np.ndarray:
        """The samples at which f's value is needed and defined: 0 .. N - h(f)."""
        return np.arange(self.N - self._h(f) + 1)

    def _act(self) -> np.ndarray:
        return self.mb.add_vars(self.N + 1, lb=0.0, ub=1.0)

    def _le(self, s: np.ndarray, cols: np.ndarray) -> None:
        """Rows s <= cols, elementwise."""
        self.mb.add_rows(np.column_stack([s, cols]), [1.0, -1.0], -np.inf, 0.0)

    def _or(self, s: np.ndarray, parts: list[np.ndarray]) -> np.ndarray:
        """s <= OR of parts, elementwise (each part an array of activations). Returns
        the indicators (len(s), len(parts)): column i is 1 where part i is the one
        relied on (``s`` itself when there is a single part)."""
        if len(parts) == 1:
            self._le(s, parts[0])
            return s[:, None]
        z = self._choice(len(s), len(parts), self.disjunctions == "log")
        # z_i <= part i, all parts in one block (part by part, as a loop would add them)
        self._le(z.T.ravel(), np.stack(parts).ravel())
        self._pick(s, z)
        return z

    def _pick(self, s: np.ndarray, z: np.ndarray) -> None:
        """Rows s <= sum z tying activations s (k,) to their disjuncts' indicators z (k, n)."""
        self.mb.add_rows(np.column_stack([s, z]),
                         np.concatenate([[1.0], -np.ones(z.shape[1])]), -np.inf, 0.0)

    def _choice(self, rows: int, n: int, log: bool) -> np.ndarray:
        """Indicators (rows, n) of which disjunct each row relies on: binaries, or with
        ``log`` continuous lambdas of which at most one per row is nonzero, enforced by
        ceil(log2 n) binaries y (for n >= 3; two parts keep two binaries): for bit j of
        the Gray code g(i) = i ^ (i >> 1), sum of lambda_i with bit 1 <= y_j and sum of
        lambda_i with bit 0 <= 1 - y_j."""
        if not log or n <= 2:
            return self.mb.add_vars((rows, n), binary=True)
        lam = self.mb.add_vars((rows, n), lb=0.0, ub=1.0)
        bits = int(np.ceil(np.log2(n)))
        y = self.mb.add_vars((rows, bits), binary=True)
        gray = np.arange(n) ^ (np.arange(n) >> 1)
        for j in range(bits):
            one = (gray >> j) & 1 == 1
            self.mb.add_rows(np.column_stack([lam[:, one], y[:, j]]),
                             np.concatenate([np.ones(one.sum()), [-1.0]]), -np.inf, 0.0)
            self.mb.add_rows(np.column_stack([lam[:, ~one], y[:, j]]),
                             np.concatenate([np.ones((~one).sum()), [1.0]]), -np.inf, 1.0)
        return lam

    def _witness(self, z: np.ndarray, sample: np.ndarray, operand) -> None:
        """Record that indicator z (an eventuality's choice of witness ``sample``) settles
        it at (sample + horizon of the operand) * dt: what ``minimize time`` minimises."""
        self.witnesses.append((z.ravel(), ((sample + self._h(operand)) * self.dt).ravel()))

    def _position(self, agent: str) -> tuple[np.ndarray, np.ndarray]:
        a = self.agents[agent]
        names = self.m.agent(agent).states
        return a.states[:, names.index("x")], a.states[:, names.index("y")]

    def _margin_rows(self, s: np.ndarray, cols: np.ndarray, coefs: np.ndarray,
                     const: np.ndarray, lo: np.ndarray) -> None:
        """Rows coefs . x[cols] + const >= rho - M (1 - s), M = rho's bound - lo (the
        least value of the left side), one per entry of s."""
        M = np.maximum(self.rho_bound_for_rows - lo, 0.0)
        k = len(s)
        self.mb.add_rows(np.column_stack([cols, np.full(k, self.rho), s]),
                         np.column_stack([np.broadcast_to(coefs, (k, coefs.shape[-1])),
                                          -np.ones(k), -M]), -M - const, np.inf)

    # -- robustness bounds (interval arithmetic on the formula)
    def bounds(self, f: ast.Formula) -> tuple[float, float]:
        if f not in self.bounds_memo:
            self.bounds_memo[f] = self._bounds(f)
        return self.bounds_memo[f]

    def _bounds(self, f: ast.Formula) -> tuple[float, float]:
        match f:
            case ast.Const(v):
                return (self.diameter, self.diameter) if v else (-self.diameter, -self.diameter)
            case ast.LinPred(terms, op, rhs):
                coefs, lbs, ubs, _ = self._linear(terms, op)
                sign = 1.0 if op in (">=", ">") else -1.0
                return (float(np.sum(np.where(coefs > 0, coefs * lbs, coefs * ubs))) - sign * rhs,
                        float(np.sum(np.where(coefs > 0, coefs * ubs, coefs * lbs))) - sign * rhs)
            case ast.InRegion(name, _, buffer):
                sb = self.m.regions[name].shape.bounds()
                return -self.diameter, max(0.0, 0.5 * min(sb[2] - sb[0], sb[3] - sb[1]) + buffer)
            case ast.Not(ast.InRegion(name, _, buffer)):
                sb = self.m.regions[name].shape.bounds()
                return -max(0.0, 0.5 * min(sb[2] - sb[0], sb[3] - sb[1]) + buffer), self.diameter
            case ast.Dist(_, _, op, d):
                if op in (">=", ">"):
                    return -d, self.diameter - d
                return d - self.diameter / np.cos(np.pi / DIST_FACES), d
            case ast.And(args) | ast.Or(args):
                kids = [self.bounds(a) for a in args]
                pick = min if isinstance(f, ast.And) else max
                return pick(k[0] for k in kids), pick(k[1] for k in kids)
        kids = [self.bounds(c) for c in ast.children(f)]
        return min(k[0] for k in kids), max(k[1] for k in kids)

    @property
    def rho_bound_for_rows(self) -> float:
        return self.rho_ub if np.isfinite(self.rho_ub) else self.diameter

    # -- the recursion
    def holds(self, f: ast.Formula) -> np.ndarray:
        """Activations s (N+1,): s[t] = 1 forces f to hold at t with margin rho."""
        if f not in self.memo:
            s = self._act()
            self.memo[f] = s
            self._encode(f, s)
        return self.memo[f]

    def _encode(self, f: ast.Formula, s: np.ndarray) -> None:
        T = self._valid(f)
        match f:
            case ast.Const(True):
                return
            case ast.Const(False):
                self.mb.add_rows(s[:, None], 1.0, -np.inf, 0.0)
            case ast.LinPred() | ast.InRegion() | ast.Not(ast.InRegion()) | ast.Dist():
                self._atom(f, s)
            case ast.And(args):
                for a in args:
                    self._le(s[T], self.holds(a)[T])
            case ast.Or():
                self._or(s[T], [self.holds(a)[T] for a in self._disjuncts(f)])
            case ast.Next(c):
                self._le(s[T], self.holds(c)[T + 1])
            case ast.Eventually(i, c) | ast.Always(i, c):
                self._window(f, i, c, s, T)
            case ast.Until(i, p, q) | ast.Release(i, p, q):
                self._until(f, i, p, q, s, T)
            case _:
                raise StlplanError(f"the milp backend cannot encode {type(f).__name__} here "
                                   "(propositions need a region or signal)")

    @staticmethod
    def _conjuncts(f: ast.Formula) -> list[ast.Formula]:
        """The parts of f as one flat conjunction: the leaves of nested ``&``, else [f]."""
        if isinstance(f, ast.And):
            return [p for a in f.args for p in FormulaEncoder._conjuncts(a)]
        return [f]

    def _once(self, f: ast.Eventually) -> bool:
        """Encode ``F[a,b] phi`` required at t = 0 alone (a top-level conjunct): exactly
        one witness sample w (``_witness_set``). With phi = ``G[c,d] psi``, psi must hold
        at t wherever the chosen window [w+c, w+d] covers t, and as only one window is
        chosen, sum of z_w over the windows covering t <= s_psi(t): one row per sample,
        where z_w <= s_psi(t) per (window, sample) pair lets the LP relaxation spread the
        stay thinly over every window (psi's activation at each sample ~ 1/#windows).
        The aggregated rows make the relaxation pay for a whole stay, and with the
        clique rows of ``_exclusive_regions`` (two disjoint regions are not both
        occupied at one sample) the stays of different regions must share the horizon.
        Returns False (nothing encoded) when no witness fits."""
        a, b = f.interval.steps(self.dt)
        phi = f.child
        last = self.N - self._h(phi)
        W = np.arange(a, last + 1 if b is None else min(b, last) + 1)
        if len(W) == 0:
            return False
        c, d, psi = 0, 0, phi
        if isinstance(phi, ast.Always) and phi.interval.bounded:
            (c, d), psi = phi.interval.steps(self.dt), phi.child
        z = self._witness_set(W, phi)
        t = np.arange(W[0] + c, W[-1] + d + 1)
        self._cover(z, (t[:, None] >= W + c) & (t[:, None] <= W + d), self.holds(psi)[t])
        return True

    def _witness_set(self, W: np.ndarray, operand: ast.Formula) -> np.ndarray:
        """Indicators z_w of which sample of W witnesses an eventuality, sum z_w = 1. For
        a stay (``operand`` a ``G``): z_w in [0, 1], one SOS1 set (at most one nonzero)
        in time order, which SCIP branches on by splitting it (the witness is before or
        after some sample); that balances the tree where branching on a single z_w does
        not (seed Task 1 without obstacle rows: 15-24 s with binaries, 2.5-4 s as a
        set). A plain eventuality keeps binaries, measured faster there (door_puzzle
        T = 30: 0.46 s against 0.83 s as a set; at T = 50 the six scenarios' totals are
        equal within noise). Solvers without SOS1 get binaries; ``option disjunctions =
        log`` gets the Gray-code choice."""
        log = self.disjunctions == "log"
        if log or not isinstance(operand, ast.Always):
            z = self._choice(1, len(W), log)[0]
        else:
            z = self.mb.add_vars(len(W), lb=0.0, ub=1.0)
            self.mb.add_sos1(z)
        self.mb.add_rows(z[None, :], 1.0, 1.0, 1.0)
        self._witness(z, W, operand)
        return z

    def _cover(self, z: np.ndarray, covers: np.ndarray, s: np.ndarray) -> None:
        """Rows sum_j covers[i, j] z_j <= s_i: what holds at row i's sample whenever the
        chosen witness is one of those that need it (``covers`` (len(s), len(z)) bool)."""
        need = covers.any(axis=1)
        covers, s = covers[need], s[need]
        cols = np.where(covers, z[None, :], s[:, None])     # padding: s with coefficient 0
        self.mb.add_rows(np.column_stack([cols, s]),
                         np.column_stack([covers.astype(float), -np.ones(len(s))]),
                         -np.inf, 0.0)

    def _exclusive_regions(self) -> None:
        """Clique rows sum_i s_i(t) <= 1 over regions of one agent that are pairwise
        disjoint (closed sets, with any positive buffer): no sample is in two of them
        with robustness >= margin >= 0 (a negative margin gets none). Valid since every
        activation is only ever an upper bound for what relies on it, so a plan that
        needs at most one of them true at t can set the others to 0."""
        atoms = [f for f in self.memo if isinstance(f, ast.InRegion)
                 and self.m.regions[f.region].velocity is None]
        if self.margin < 0 or len(atoms) < 2:
            return
        import networkx as nx
        g = nx.Graph()
        g.add_nodes_from(range(len(atoms)))
        shapes = [self.m.regions[f.region].shape.polygon.buffer(max(f.buffer, 0.0))
                  for f in atoms]
        for i in range(len(atoms)):
            for j in range(i):
                if atoms[i].agent == atoms[j].agent and shapes[i].disjoint(shapes[j]):
                    g.add_edge(i, j)
        for clique in nx.find_cliques(g):
            if len(clique) >= 2:
                cols = np.column_stack([self.memo[atoms[i]] for i in clique])
                self.mb.add_rows(cols, 1.0, -np.inf, 1.0)

    @staticmethod
    def _disjuncts(f: ast.Formula) -> list[ast.Formula]:
        """The parts of f as one flat disjunction: the leaves of nested ``|``, else [f]."""
        if isinstance(f, ast.Or):
            return [p for a in f.args for p in FormulaEncoder._disjuncts(a)]
        return [f]

    def _window(self, f, interval: ast.Interval, c, s: np.ndarray, T: np.ndarray) -> None:
        """G/F over the window. A bounded F of a disjunction is one flat disjunction over
        (sample, part) pairs: F[a,b] (p | q) holds at t iff p or q holds at some sample
        of the window (its robustness is the max over both, the same value), so it
        needs (b - a + 1) binaries per part instead of that plus one per window sample
        for the inner ``|`` (README, "Nested disjunctions get binaries at each level")."""
        a, b = interval.steps(self.dt)
        always = isinstance(f, ast.Always)
        if b is not None and not always:
            window = T[:, None] + np.arange(a, b + 1)[None, :]
            parts = self._disjuncts(c)
            cols = [self.holds(p)[window[:, j]] for j in range(window.shape[1]) for p in parts]
            self._witness(self._or(s[T], cols), np.repeat(window, len(parts), axis=1), c)
            return
        sc = self.holds(c)
        if b is None:
            end = self.N - self._h(c)          # last sample the operand may be used at
            g = self._act()                    # g(t) for t in [a, end]: op over [t, end]
            S = np.arange(a, end + 1)
            if always:
                self._le(g[S], sc[S])
                self._le(g[S[:-1]], g[S[:-1] + 1])
            else:
                z = self._or(g[S[:-1]], [sc[S[:-1]], g[S[:-1] + 1]])
                self._witness(z[:, 0], S[:-1], c)
                self._le(g[S[-1:]], sc[S[-1:]])
                self._witness(g[S[-1:]], S[-1:], c)
            self._le(s[T], g[T + a])
            return
        window = T[:, None] + np.arange(a, b + 1)[None, :]
        cols = sc[window]                                             # (len T, window)
        for j in range(cols.shape[1]):
            self._le(s[T], cols[:, j])

    def _until(self, f, interval: ast.Interval, p, q, s: np.ndarray, T: np.ndarray) -> None:
        """Until = G[0,a-1] p & F[a,b] q & U(t+a); Release, the dual, swaps & and |, G and F."""
        until = isinstance(f, ast.Until)
        sp, sq = self.holds(p), self.holds(q)
        a, b = interval.steps(self.dt)
        end = self.N - max(self._h(p), self._h(q))
        # U(k) = q(k) | (p(k) & U(k+1)) for until; R(k) = q(k) & (p(k) | R(k+1)).
        u, inner = self._act(), self._act()
        S = np.arange(0, end + 1)
        head, last = S[:-1], S[-1:]
        self._le(u[last], sq[last])
        if until:
            self._le(inner[head], sp[head])
            self._le(inner[head], u[head + 1])
            self._witness(self._or(u[head], [sq[head], inner[head]])[:, 0], head, q)
            self._witness(u[last], last, q)
        else:
            self._or(inner[head], [sp[head], u[head + 1]])
            self._le(u[head], sq[head])
            self._le(u[head], inner[head])
        parts = [u[T + a]] + [sp[T + k] for k in range(a)]
        if b is not None:
            window = [sq[T + k] for k in range(a, b + 1)]
            agg = self._act()                 # F[a,b] q for until, G[a,b] q for release
            if until:
                self._witness(self._or(agg[T], window),
                              T[:, None] + np.arange(a, b + 1)[None, :], q)
            else:
                for w in window:
                    self._le(agg[T], w)
            parts.append(agg[T])
        if until:
            for cols in parts:
                self._le(s[T], cols)
        else:
            self._or(s[T], parts)

    # -- atoms
    def _linear(self, terms, op, per_sample: bool = False):
        """(signed coefficients, lower and upper bounds of the terms' variables, their
        columns); the bounds are the state box, or with ``per_sample`` (N+1, k) arrays
        of the reachable intervals at each sample."""
        sign = 1.0 if op in (">=", ">") else -1.0
        cols, coefs, lbs, ubs = [], [], [], []
        for c, v in terms:
            agent = self.agents[v.agent]
            names = self.m.agent(v.agent).states
            if v.name not in names:
                raise StlplanError(f"the milp backend cannot constrain input {v}")
            j = names.index(v.name)
            cols.append(agent.states[:, j])
            coefs.append(sign * c)
            lbs.append(agent.lo[:, j] if per_sample else agent.lb[j])
            ubs.append(agent.hi[:, j] if per_sample else agent.ub[j])
        axis = -1 if per_sample else 0
        return np.array(coefs), np.stack(lbs, axis), np.stack(ubs, axis), cols

    def _need_finite(self, f: ast.LinPred, lbs: np.ndarray, ubs: np.ndarray) -> None:
        """Refuse a linear predicate on a signal with no finite bound at some sample: its
        big-M would be infinite, and no bound is made up (issue 13). The bounds come
        from the workspace, the state bounds, and the input bounds through the dynamics
        (``AgentVars.lo``/``hi``)."""
        free = ~np.isfinite(lbs).all(axis=0) | ~np.isfinite(ubs).all(axis=0)
        if not free.any():
            return
        names = [str(v) for (_, v), bad in zip(f.terms, free, strict=True) if bad]
        raise StlplanError(
            f"the milp backend needs a bound on {', '.join(names)} to encode this predicate, "
            "and the mission gives none (neither a state bound nor input bounds that limit "
            "it over the horizon)", f.loc,
            hint="add a state bound such as `state |" + names[0].split(".")[-1]
            + "| <= ...`, or bounds on the agent's inputs")

    def _position_box(self, agent: str) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (N+1, 2): the reachable interval of the agent's (x, y) at each
        sample (within the workspace)."""
        a = self.agents[agent]
        names = self.m.agent(agent).states
        j = [names.index("x"), names.index("y")]
        return a.lo[:, j], a.hi[:, j]

    @staticmethod
    def _range(coefs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Least and greatest of coefs . x over the boxes lo <= x <= hi (last axis)."""
        return (np.where(coefs > 0, coefs * lo, coefs * hi).sum(axis=-1),
                np.where(coefs > 0, coefs * hi, coefs * lo).sum(axis=-1))

    def _atom(self, f, s: np.ndarray) -> None:
        match f:
            case ast.LinPred(terms, op, rhs):
                coefs, lbs, ubs, cols = self._linear(terms, op, per_sample=True)
                sign = 1.0 if op in (">=", ">") else -1.0
                self._need_finite(f, lbs, ubs)
                lo = self._range(coefs, lbs, ubs)[0] - sign * rhs
                self._margin_rows(s, np.column_stack(cols), coefs,
                                  np.full(self.N + 1, -sign * rhs), lo)
            case ast.InRegion(name, agent, buffer):
                self._region(self.m.regions[name], agent, buffer, True, s)
            case ast.Not(ast.InRegion(name, agent, buffer)):
                self._region(self.m.regions[name], agent, buffer, False, s, f)
            case ast.Dist(a, b, op, d):
                self._dist(a, b, op, d, s)

    def _shape_rows(self, region, buffer: float, inside: bool
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A (J, 2), b (N+1, J), present (N+1,)): the region's half-planes a_j . p <= b_j(t)
        at each sample (a moving region shifts b_j with time), and whether it exists."""
        A, B = halfplanes(region.shape, buffer, outer=not inside)
        b_t = np.repeat(B[None, :], self.N + 1, axis=0)
        if region.velocity is not None:
            b_t = b_t + (A @ np.asarray(region.velocity))[None, :] * self.times[:, None]
        return A, b_t, region.present(self.times)

    def _between(self, region, agent: str, A: np.ndarray) -> tuple[bool, np.ndarray]:
        """Whether the side of an avoided region chosen at t must also hold at t + 1
        (inter-sample safety, for obstacles), and the margin (J,) each side needs beyond
        rho: the agent's bulge, the most its path strays from the straight segment."""
        between = self.intersample and region.obstacle
        return between, (np.abs(A) @ self._bulge(agent) if between else np.zeros(len(A)))

    def _bulge(self, agent: str) -> np.ndarray:
        """The agent's bulge (``AgentVars.bulge``), refused when infinite: inter-sample
        safety of a double integrator needs its acceleration bounds."""
        bulge = self.agents[agent].bulge
        if not np.all(np.isfinite(bulge)):
            raise StlplanError(
                f"inter-sample safety of agent {agent} needs bounds on its accelerations "
                "(how far its path may bulge between samples); the mission gives none",
                self.m.agent(agent).loc, hint="add `input |ax| <= ..., |ay| <= ...`, or plan "
                "with --no-intersample (`option intersample = off`)")
        return bulge

    def _region(self, region, agent: str, buffer: float, inside: bool, s: np.ndarray,
                atom: ast.Formula | None = None) -> None:
        """Rows of ``in(region)`` (``inside``) or of ``atom`` = ``!in(region)``."""
        A, b_t, present = self._shape_rows(region, buffer, inside)
        px, py = self._position(agent)
        plo, phi = self._position_box(agent)
        lo_ap, hi_ap = self._range(A[None, :, :], plo[:, None, :], phi[:, None, :])  # (N+1, J)
        T = np.arange(self.N + 1)
        if inside:
            on = T[present]
            J = len(A)                     # b_j(t) - a_j . p(t) >= rho - M (1 - s), face by face
            self._margin_rows(np.tile(s[on], J), np.tile(np.column_stack([px[on], py[on]]),
                                                         (J, 1)),
                              np.repeat(-A, len(on), axis=0), b_t[on].T.ravel(),
                              (b_t[on] - hi_ap[on]).T.ravel())
            off = T[~present]
            self.mb.add_rows(s[off][:, None], 1.0, -np.inf, 0.0)
            return
        if self.lazy is not None:          # only the samples found violated so far
            present = present & self.lazy.get(atom, np.zeros(self.N + 1, bool))
        on = T[present]
        if len(on) == 0:
            return
        z = self._choice(len(on), len(A), self.disjunctions != "binary")
        self._pick(s[on], z)
        # Inter-sample safety for obstacles: the half-plane chosen at sample t also holds
        # the next sample, so the straight segment between them (along which a_j.p - b_j
        # is linear, moving obstacles included) stays out of the obstacle.
        between, extra = self._between(region, agent, A)
        seg = np.flatnonzero(on < self.N) if between else np.arange(0)
        blocks = [(j, rows, on[rows] + k) for j in range(len(A))
                  for k, rows in ((0, np.arange(len(on))), (1, seg))]
        # a_j . p(u) - b_j(u) >= rho - M (1 - z_j[t]), all faces in one block, face by face
        u = np.concatenate([b[2] for b in blocks])
        j = np.concatenate([np.full(len(b[1]), b[0]) for b in blocks])
        self._margin_rows(np.concatenate([z[rows, jj] for jj, rows, _ in blocks]),
                          np.column_stack([px[u], py[u]]), A[j], -b_t[u, j] - extra[j],
                          lo_ap[u, j] - b_t[u, j] - extra[j])

    def extend(self, more: dict[ast.Formula, np.ndarray]) -> None:
        """Lazy avoidance's next round, in place: the rows of each ``!in(R)`` atom at the
        samples of its mask in ``more`` that are not encoded yet, appended to the model
        builder (every column and row so far keeps its index, so a solver can add the
        new ones to the model it holds). The same rows a rebuild with the union of the
        masks makes, in another order."""
        assert self.lazy is not None, "extend is for lazy avoidance"
        for f, mask in more.items():
            done = self.lazy.get(f, np.zeros(self.N + 1, bool))
            if not (mask & ~done).any():
                continue
            self.lazy[f] = mask & ~done            # _region encodes the mask's samples
            self._region(self.m.regions[f.child.region], f.child.agent, f.child.buffer,
                         False, self.memo[f], f)
            self.lazy[f] = done | mask

    def avoidance_pairs(self) -> int:
        """(half-plane, sample) pairs of every ``!in(R)`` atom where R is present: the
        binaries eager avoidance gives them (``avoidance = auto`` weighs this)."""
        total = 0
        for f in self.memo:
            if isinstance(f, ast.Not) and isinstance(f.child, ast.InRegion):
                A, _, present = self._shape_rows(self.m.regions[f.child.region],
                                                 f.child.buffer, inside=False)
                total += len(A) * int(present.sum())
        return total

    def violations(self, x: np.ndarray, tol: float = 1e-6) -> dict[ast.Formula, np.ndarray]:
        """For lazy avoidance: each ``!in(R)`` atom the solution ``x`` relies on at some
        sample (activation > 0) where its rows, had they been encoded, would fail: no
        side of R holds there with margin rho (at t and t + 1, with inter-sample safety).
        Maps the atom to a mask of those samples; empty when x satisfies every row the
        eager encoding has, so that x is then feasible, and optimal, for it too."""
        out = {}
        for f, s in self.memo.items():
            if not (isinstance(f, ast.Not) and isinstance(f.child, ast.InRegion)):
                continue
            region = self.m.regions[f.child.region]
            A, b_t, present = self._shape_rows(region, f.child.buffer, inside=False)
            between, extra = self._between(region, f.child.agent, A)
            px, py = self._position(f.child.agent)
            ok = np.column_stack([x[px], x[py]]) @ A.T - b_t - extra >= x[self.rho] - tol
            if between:
                ok[:-1] &= ok[1:]
            bad = (x[s] > tol) & present & ~ok.any(axis=1)
            if bad.any():
                out[f] = bad
        return out

    def _dist(self, a: str, b: str, op: str, d: float, s: np.ndarray) -> None:
        """||p_a - p_b|| by a regular polygon with DIST_FACES unit normals n_k: at least
        max_k n_k . delta (so ``>=`` needs one face: a disjunction) and at most
        max_k n_k . delta / cos(pi / K) (so ``<=`` needs every face: a conjunction)."""
        ax, ay = self._position(a)
        bx, by = self._position(b)
        ang = 2 * np.pi * np.arange(DIST_FACES) / DIST_FACES
        normals = np.column_stack([np.cos(ang), np.sin(ang)])
        cols = np.column_stack([ax, ay, bx, by])
        n1 = self.N + 1
        alo, ahi = self._position_box(a)
        blo, bhi = self._position_box(b)
        dlo, dhi = alo - bhi, ahi - blo                       # (N+1, 2): p_a - p_b
        nd_lo, nd_hi = self._range(normals[None], dlo[:, None], dhi[:, None])   # (N+1, K)
        if op in (">=", ">"):              # n.(pa - pb) - d >= rho for one face
            z = self.mb.add_vars((n1, DIST_FACES), binary=True)
            self._pick(s, z)
            # Inter-sample separation: the face chosen at t also holds at t + 1, so the
            # relative position stays beyond it along the straight segments between.
            later = np.arange(self.N) if self.intersample else np.arange(0)
            bulge = self._bulge(a) + self._bulge(b) if self.intersample else 0.0
            for k, (nx, ny) in enumerate(normals):
                need = d + float(np.abs([nx, ny]) @ bulge) if self.intersample else d
                for rows, u in ((np.arange(n1), np.arange(n1)), (later, later + 1)):
                    self._margin_rows(z[rows, k], cols[u], np.array([nx, ny, -nx, -ny]),
                                      np.full(len(u), -need), nd_lo[u, k] - need)
            return
        scale = 1.0 / np.cos(np.pi / DIST_FACES)
        for k, (nx, ny) in enumerate(normals):   # d - n.(pa - pb) / cos(pi/K) >= rho, all faces
            self._margin_rows(s, cols, scale * np.array([-nx, -ny, nx, ny]), np.full(n1, d),
                              d - scale * nd_hi[:, k])
