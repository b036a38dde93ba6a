"""Formula and dynamics to MILP rows (Raman et al. 2014; Zhou, Maity, Baras 2015).

Each subformula phi of the negation normal form gets one continuous variable
r_phi[t] per sample, constrained to be *at most* phi's robustness at t: the formula
occurs only positively once in NNF, so one-sided rows suffice (an ``&`` needs no
binary at all; an ``|`` of n children needs n binaries). Subformulas are memoised
by structure, so a literal that occurs twice is encoded once. Every big-M is sized
for its own row from interval bounds on both sides (workspace, state and input
bounds), never one global constant.

Operators, at sample t, with W = [t+a, t+b] (unbounded: up to the last sample at
which the operand's horizon fits, as the monitor reads it):

- ``a.x - c``: r <= a.x - c;  ``in(A)``: r <= b_j - a_j.p for each half-plane of A;
  ``!in(A)``: r <= a_j.p - b_j for at least one j (binaries; moving obstacles shift b_j
  with time, absent doors drop the row)
- ``&``: r <= r_i for all i;  ``|``: r <= r_i + M_i (1 - z_i), sum z_i >= 1
- ``G``/``F`` over W: as ``&``/``|`` over the window (unbounded: a recursion
  r(t) <= r_c(t) and r(t) <= r(t+1) for G, two-way disjunction for F)
- ``p U[a,b] q`` = min(G[0,a-1] p, F[a,b] q, U(t+a)) with U(s) = max(q(s), min(p(s),
  U(s+1))): O(T) binaries, not stlpy's O(T^2); ``R`` is its dual.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.milp.halfplanes import halfplanes
from stlplan.milp.model import ModelBuilder
from stlplan.mission.model import Mission

BIG = 1e3            #: default magnitude bound of a state or input with no bound (units)
DIST_FACES = 8       #: faces of the polygon that approximates the Euclidean norm


@dataclass(frozen=True, eq=False)
class AgentVars:
    states: np.ndarray      # (N+1, n) variable indices
    inputs: np.ndarray      # (N, m)
    lb: np.ndarray          # (n,) bounds of each state
    ub: np.ndarray


class FormulaEncoder:
    """Encodes NNF formulas of one mission over the agents' state variables."""

    def __init__(self, mission: Mission, mb: ModelBuilder, agents: dict[str, AgentVars],
                 intersample: bool = True):
        self.m, self.mb, self.agents = mission, mb, agents
        self.intersample = intersample
        self.N = mission.steps
        self.dt = mission.dt
        self.times = np.arange(self.N + 1) * mission.dt
        xmin, ymin, xmax, ymax = mission.workspace.bounds()
        self.corners = np.array([[xmin, ymin], [xmin, ymax], [xmax, ymin], [xmax, ymax]])
        self.diameter = float(np.hypot(xmax - xmin, ymax - ymin))
        self.memo: dict[ast.Formula, tuple[np.ndarray, float, float]] = {}

    # -- helpers
    def _h(self, f: ast.Formula) -> int:
        return horizon_steps(f, self.dt)

    def _valid(self, f: ast.Formula) -> np.ndarray:
        """The samples at which f's value is needed and defined: 0 .. N - h(f)."""
        return np.arange(self.N - self._h(f) + 1)

    def _new(self, lb: float, ub: float) -> np.ndarray:
        return self.mb.add_vars(self.N + 1, lb=lb, ub=ub)

    def _le(self, r: np.ndarray, T: np.ndarray, other: np.ndarray, M: np.ndarray | float = 0.0,
            z: np.ndarray | None = None) -> None:
        """Rows r[T] <= other + M (1 - z) (no z: r[T] <= other), elementwise over T."""
        if z is None:
            self.mb.add_rows(np.column_stack([r[T], other]), [1.0, -1.0], -np.inf, 0.0)
        else:
            M = np.broadcast_to(M, T.shape)
            self.mb.add_rows(np.column_stack([r[T], other, z]),
                             np.column_stack([np.ones(len(T)), -np.ones(len(T)), M]), -np.inf, M)

    def _position(self, agent: str) -> tuple[np.ndarray, np.ndarray]:
        a = self.agents[agent]
        names = self.m.agent(agent).states
        return a.states[:, names.index("x")], a.states[:, names.index("y")]

    # -- the recursion
    def rho(self, f: ast.Formula) -> tuple[np.ndarray, float, float]:
        """(r variables (N+1,), lower bound, upper bound) of f's robustness."""
        if f not in self.memo:
            self.memo[f] = self._encode(f)
        return self.memo[f]

    def _or(self, T: np.ndarray, parts: list[tuple[np.ndarray, float]], ub: float,
            r: np.ndarray) -> None:
        """r[t] <= max_i parts_i[t] for t in T: parts are (variable columns (len T,), lb)."""
        if len(parts) == 1:
            self._le(r, T, parts[0][0])
            return
        z = self.mb.add_vars((len(T), len(parts)), binary=True)
        for i, (cols, lb) in enumerate(parts):
            self._le(r, T, cols, ub - lb, z[:, i])
        self.mb.add_rows(z, 1.0, 1.0, np.inf)

    def _encode(self, f: ast.Formula) -> tuple[np.ndarray, float, float]:
        match f:
            case ast.Const(True):
                return self._new(self.diameter, self.diameter), self.diameter, self.diameter
            case ast.Const(False):
                return self._new(-self.diameter, -self.diameter), -self.diameter, -self.diameter
            case ast.LinPred() | ast.InRegion() | ast.Not(ast.InRegion()) | ast.Dist():
                return self._atom(f)
            case ast.And(args) | ast.Or(args):
                kids = [self.rho(a) for a in args]
                if isinstance(f, ast.And):
                    lb, ub = min(k[1] for k in kids), min(k[2] for k in kids)
                else:
                    lb, ub = max(k[1] for k in kids), max(k[2] for k in kids)
                r, T = self._new(lb, ub), self._valid(f)
                if isinstance(f, ast.And):
                    for k in kids:
                        self._le(r, T, k[0][T])
                else:
                    self._or(T, [(k[0][T], k[1]) for k in kids], ub, r)
                return r, lb, ub
            case ast.Next(c):
                kc, lb, ub = self.rho(c)
                r, T = self._new(lb, ub), self._valid(f)
                self._le(r, T, kc[T + 1])
                return r, lb, ub
            case ast.Eventually(i, c) | ast.Always(i, c):
                return self._window(f, i, c)
            case ast.Until(i, p, q) | ast.Release(i, p, q):
                return self._until(f, i, p, q)
        raise StlplanError(f"the milp backend cannot encode {type(f).__name__} here "
                           "(propositions need a region or signal)")

    def _window(self, f, interval: ast.Interval, c) -> tuple[np.ndarray, float, float]:
        kc, lb, ub = self.rho(c)
        a, b = interval.steps(self.dt)
        r, T = self._new(lb, ub), self._valid(f)
        always = isinstance(f, ast.Always)
        if b is None:
            end = self.N - self._h(c)          # last sample the operand may be used at
            # r(t) <= op(r_c(t'), t' in [t+a, end]) by the recursion s(t) = op(c(t), s(t+1)).
            s = self._new(lb, ub)
            S = np.arange(a, end + 1)
            if always:
                self._le(s, S, kc[S])
                self._le(s, S[:-1], s[S[:-1] + 1])
            else:
                self._or(S[:-1], [(kc[S[:-1]], lb), (s[S[:-1] + 1], lb)], ub, s)
                self._le(s, S[-1:], kc[S[-1:]])
            self._le(r, T, s[T + a])
            return r, lb, ub
        offsets = np.arange(a, b + 1)
        cols = kc[T[:, None] + offsets[None, :]]          # (len T, window)
        if always:
            for j in range(cols.shape[1]):
                self._le(r, T, cols[:, j])
        else:
            self._or(T, [(cols[:, j], lb) for j in range(cols.shape[1])], ub, r)
        return r, lb, ub

    def _until(self, f, interval: ast.Interval, p, q) -> tuple[np.ndarray, float, float]:
        """Until = min(G[0,a-1] p, F[a,b] q, U(t+a)); Release, the dual, swaps min and max,
        G and F."""
        until = isinstance(f, ast.Until)
        (kp, lbp, ubp), (kq, lbq, ubq) = self.rho(p), self.rho(q)
        a, b = interval.steps(self.dt)
        lb, ub = min(lbp, lbq), max(ubp, ubq)
        end = self.N - max(self._h(p), self._h(q))
        # U(s) = max(q(s), min(p(s), U(s+1))) for until; R(s) = min(q(s), max(p(s), R(s+1))).
        u, inner = self._new(lb, ub), self._new(lb, ub)
        S = np.arange(0, end + 1)
        head, last = S[:-1], S[-1:]
        self._le(u, last, kq[last])
        if until:
            self._le(inner, head, kp[head])
            self._le(inner, head, u[head + 1])
            self._or(head, [(kq[head], lbq), (inner[head], lb)], ub, u)
        else:
            self._or(head, [(kp[head], lbp), (u[head + 1], lb)], ub, inner)
            self._le(u, head, kq[head])
            self._le(u, head, inner[head])
        r, T = self._new(lb, ub), self._valid(f)
        parts = [u[T + a]]
        for k in range(a):           # G[0,a-1] p  (F for release)
            parts.append(kp[T + k])
        if b is not None:            # F[a,b] q   (G for release)
            window = [kq[T + k] for k in range(a, b + 1)]
            if until:
                wvar = self._new(lbq, ubq)
                self._or(T, [(w, lbq) for w in window], ubq, wvar)
                parts.append(wvar[T])
            else:
                parts.extend(window)
        if until:
            for cols in parts:
                self._le(r, T, cols)
        else:
            self._or(T, [(cols, lb) for cols in parts], ub, r)
        return r, lb, ub

    # -- atoms
    def _linear_bounds(self, coefs: np.ndarray, lbs: np.ndarray, ubs: np.ndarray,
                       const: float) -> tuple[float, float]:
        lo = float(np.sum(np.where(coefs > 0, coefs * lbs, coefs * ubs))) + const
        hi = float(np.sum(np.where(coefs > 0, coefs * ubs, coefs * lbs))) + const
        return lo, hi

    def _affine_atom(self, cols: np.ndarray, coefs: np.ndarray, consts: np.ndarray,
                     lo: float, hi: float) -> tuple[np.ndarray, float, float]:
        """r[t] <= coefs . x[cols[t]] + consts[t] for all t (cols (N+1, k))."""
        r = self._new(lo, hi)
        self.mb.add_rows(np.column_stack([r, cols]),
                         np.concatenate([[1.0], -coefs])[None, :], -np.inf, consts)
        return r, lo, hi

    def _atom(self, f) -> tuple[np.ndarray, float, float]:
        match f:
            case ast.LinPred(terms, op, rhs):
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
                    lbs.append(agent.lb[j])
                    ubs.append(agent.ub[j])
                coefs = np.array(coefs)
                lo, hi = self._linear_bounds(coefs, np.array(lbs), np.array(ubs), -sign * rhs)
                return self._affine_atom(np.column_stack(cols), coefs,
                                         np.full(self.N + 1, -sign * rhs), lo, hi)
            case ast.InRegion(name, agent, buffer):
                return self._region(self.m.regions[name], agent, buffer, inside=True)
            case ast.Not(ast.InRegion(name, agent, buffer)):
                return self._region(self.m.regions[name], agent, buffer, inside=False)
            case ast.Dist(a, b, op, d):
                return self._dist(a, b, op, d)
        raise StlplanError(f"cannot encode atom {f!r}")

    def _region(self, region, agent: str, buffer: float, inside: bool):
        A, B = halfplanes(region.shape, buffer, outer=not inside)
        px, py = self._position(agent)
        b_t = np.repeat(B[None, :], self.N + 1, axis=0)          # (N+1, J)
        if region.velocity is not None:
            b_t = b_t + (A @ np.asarray(region.velocity))[None, :] * self.times[:, None]
        present = region.present(self.times)
        # a_j . p over the workspace (a box): its range bounds each row's slack
        lo_ap = (self.corners @ A.T).min(axis=0)                  # (J,)
        sb = region.shape.bounds()
        half_width = max(0.0, 0.5 * min(sb[2] - sb[0], sb[3] - sb[1]) + buffer)
        T = np.arange(self.N + 1)
        if inside:
            lo, hi = -self.diameter, half_width
            r = self._new(lo, hi)
            for j in range(len(B)):          # r <= b_j(t) - a_j . p(t)
                on = T[present]
                self.mb.add_rows(np.column_stack([r[on], px[on], py[on]]),
                                 [1.0, A[j, 0], A[j, 1]], -np.inf, b_t[on, j])
            off = T[~present]
            self.mb.add_rows(np.column_stack([r[off]]), [1.0], -np.inf, lo)
            return r, lo, hi
        lo, hi = -half_width, self.diameter
        r = self._new(lo, hi)
        on = T[present]
        if len(on) == 0:
            return r, lo, hi
        z = self.mb.add_vars((len(on), len(B)), binary=True)
        # Inter-sample safety for obstacles: the half-plane chosen at sample t also holds
        # the next sample, so the straight segment between them (along which a_j.p - b_j
        # is linear, moving obstacles included) stays out of the obstacle.
        seg = np.flatnonzero(on < self.N) if (self.intersample and region.obstacle) else []
        for j in range(len(B)):             # r <= a_j . p(s) - b_j(s) + M_j (1 - z_j[t])
            for k, rows in ((0, np.arange(len(on))), (1, seg)):
                s = on[rows] + k
                M = hi - (lo_ap[j] - b_t[s, j])
                self.mb.add_rows(np.column_stack([r[on[rows]], px[s], py[s], z[rows, j]]),
                                 np.column_stack([np.ones(len(s)), -np.full(len(s), A[j, 0]),
                                                  -np.full(len(s), A[j, 1]), M]),
                                 -np.inf, M - b_t[s, j])
        self.mb.add_rows(z, 1.0, 1.0, np.inf)
        return r, lo, hi

    def _dist(self, a: str, b: str, op: str, d: float):
        """||p_a - p_b|| by a regular polygon with DIST_FACES unit normals n_k: at least
        max_k n_k . delta (so ``>=`` needs one face: a disjunction) and at most
        max_k n_k . delta / cos(pi / K) (so ``<=`` needs every face: a conjunction)."""
        ax, ay = self._position(a)
        bx, by = self._position(b)
        ang = 2 * np.pi * np.arange(DIST_FACES) / DIST_FACES
        normals = np.column_stack([np.cos(ang), np.sin(ang)])
        cols = np.column_stack([ax, ay, bx, by])
        if op in (">=", ">"):
            lo, hi = -d, self.diameter - d
            r = self._new(lo, hi)
            z = self.mb.add_vars((self.N + 1, DIST_FACES), binary=True)
            for k, (nx, ny) in enumerate(normals):   # r <= n.(pa - pb) - d + M (1 - z)
                M = hi + self.diameter + d
                self.mb.add_rows(np.column_stack([r, cols, z[:, k]]),
                                 [1.0, -nx, -ny, nx, ny, M], -np.inf, M - d)
            self.mb.add_rows(z, 1.0, 1.0, np.inf)
            return r, lo, hi
        scale = 1.0 / np.cos(np.pi / DIST_FACES)
        lo, hi = d - self.diameter * scale, d
        r = self._new(lo, hi)
        for nx, ny in normals:                        # r <= d - n.(pa - pb) / cos(pi/K)
            self.mb.add_rows(np.column_stack([r, cols]),
                             [1.0, scale * nx, scale * ny, -scale * nx, -scale * ny], -np.inf, d)
        return r, lo, hi
