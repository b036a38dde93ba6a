"""Continuous-time STL for piecewise Bezier plans, as rows of the sparse MILP.

The rows go to ``stlplan.milp.model``: issue 16, item 2.

Each agent's position p(t) (the flat output) is K Bezier segments of degree N, each of
duration T = horizon / K; segment k covers [kT, (k+1)T] and has control points
P[k, 0..N] (variables, within the workspace box, so the curve is too). Joints are C^1
(position and velocity: P[k,N] = P[k+1,0], P[k,N] - P[k,N-1] = P[k+1,1] - P[k+1,0]).
Derivatives are Bernstein polynomials with control points given by the hodograph
matrices (``bernstein.derivative_matrix``), so velocity and acceleration bounds are
bounds on variables H_r = D_r P, and hold in continuous time (convex hull property;
Cichella, Kaminer et al., IEEE TAC 2021).

The formula (negation normal form) gets two kinds of activations per subformula phi,
both in [0, 1], meaning "phi holds with margin rho":

* ``pt[j]``, j = 0..K: at the joint time jT (a single instant: exact position P[j,0]);
* ``seg[k]``, k = 0..K-1: at every instant of segment k (closed).

A region atom's margin is affine in the position, hence a Bezier polynomial on each
segment whose control points are the margins of the control points; requiring them all
to be >= rho certifies the margin on the whole segment. ``!in(O)`` on segment k: one binary
per (segment, face), all control points beyond that face (memoised: shared by every
occurrence). Temporal operators map their windows onto joints and segments
conservatively (``_temporal``): G[a,b] at time t needs its operand throughout every
segment overlapping [t+a, t+b]; F[a,b] needs one witness: a joint inside the window, or
(when there is none) a segment overlapping it; ``F G[0,d]`` (a stay) thus needs a run of
segments.

Atoms (every agent on the same segment grid, so each atom is a Bezier polynomial per
segment whose control points are affine in the variables):

* linear predicates ``sum c_i x_i op c`` over any agents' positions (x, y),
  velocities (vx, vy) and accelerations (ax, ay) of integrators: each term is the
  r-th hodograph's axis, elevated (``bernstein.elevation_matrix``) to the common
  degree N - r_min; every control point of the sum >= rho. At a joint the exact
  value, both one-sided ones where the term may jump (r >= 2); at the final joint an
  input (the trace holds the last input from inside the last segment) by all the
  last segment's control points (``_slots``);
* ``dist(a, b) >= d`` (robustness |p_a - p_b| - d, as the monitor): the difference
  curve has control points P_a - P_b; all of them beyond one face of the octagon
  circumscribing the disc of radius d + rho (u_j . D >= d + rho; one binary per
  activation and face, memoised with the atom) keep the whole curve at distance
  >= d + rho. ``dist(a, b) <= d``: every control point of the difference inside the
  16-gon inscribed in the disc of radius d - rho (rows only).

Operators: p U[a,b] q takes a witness joint m in the window of EVERY instant of the
activation (joint j: [t+a, t+b]; segment k: [(k+1)T + a, kT + b]), q at m and p
throughout the segments from the activation to m (a window with no such joint: not
usable). p R[a,b] q (the dual, as the monitor defines it: every t' in the window has
q, or p at some t'' in [t, t')): q throughout the union of the windows, or a witness
joint w at or after every instant with p at w and q on [t0 + a, min(end, wT)].
``X c`` is c one mission step dt later (``G[dt,dt] c``; ``next_as_shift`` gives the
planner's dense monitor the same reading). Every activation is only an upper bound of
what it relies on, so by induction the continuous-time robustness of the formula at
t = 0 is at least rho: the MILP's rho is a certified lower bound (polyhedral margins
never exceed signed distances, docs/design.md "Robustness").

Not encoded (StlplanError naming it): predicates on a unicycle's speed, heading or
turn rate (not linear in the control points), 3-D models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import next_as_always
from stlplan.milp.halfplanes import halfplanes
from stlplan.milp.model import ModelBuilder
from stlplan.mission.model import Agent, Mission
from stlplan.smooth.bernstein import elevation_matrix

#: relative tolerance when mapping window ends onto the joint grid
GRID_EPS = 1e-9
#: faces of the polygon inscribed in a speed disc |v| <= vmax
SPEED_FACES = 8
#: faces of the polygon circumscribing the disc of ``dist(a, b) >= d`` (one binary each
#: per activation: the octagon's corners ask at most 1/cos(pi/8) = 1.082 d)
DIST_FACES = 8
#: faces of the polygon inscribed in the disc of ``dist(a, b) <= d`` (rows only)
DIST_FACES_INSIDE = 16
#: the models whose planned Bezier curve IS a trajectory of the vehicle (every state and
#: input is a derivative of the position): their plans need no refinement, and their
#: teams are planned here (``teams.wants_team``)
EXACT_MODELS = ("single_integrator", "double_integrator")
#: the models whose position the encoding plans as a Bezier curve, and the derivative
#: order of each of their state / input names (x, y: 0; velocity: 1; acceleration: 2)
FLAT_MODELS: dict[str, dict[str, int]] = {
    "single_integrator": {"x": 0, "y": 0, "vx": 1, "vy": 1},
    "double_integrator": {"x": 0, "y": 0, "vx": 1, "vy": 1, "ax": 2, "ay": 2},
    "unicycle": {"x": 0, "y": 0},
}


def _derivative_coefs(N: int, T: float, r: int) -> np.ndarray:
    """Return the coefficients w (r+1,) of the r-th hodograph: H_r[i] = sum_j w_j P[i+j].

    w_j = N!/(N-r)! / T^r (-1)^(r-j) C(r, j), repeated ``derivative_matrix``.
    """
    scale = math.perm(N, r) / T**r
    return np.array([scale * (-1) ** (r - j) * math.comb(r, j) for j in range(r + 1)])


def _weights(sel: tuple, n: int, held: bool) -> np.ndarray:
    """Return the weights (n+1,) over a degree-n curve's control points of one slot selector.

    ("first",) / ("last",) its end values; ("elev", i, deg) the i-th control point of the
    curve elevated to degree deg; ("held", i, deg) that for an input (``held``), else the
    last value.
    """
    if sel[0] == "elev" or (sel[0] == "held" and held):
        return elevation_matrix(n, sel[2])[sel[1]]
    return np.eye(n + 1)[0 if sel[0] == "first" else -1]


@dataclass(frozen=True, eq=False)
class BezierVars:
    """One agent's variables: control points, hodographs and their bounds.

    Control points P (K, N+1, 2) and hodographs H[r] (K, N+1-r, 2) for r = 1, 2 (where
    the degree allows); lo, hi (K, N+1, 2): the bounds of each control point
    (``_reach``); ``box[r]`` = (lo, hi) of the r-th derivative's control points (r = 0:
    lo, hi), valid for every feasible plan (the big-Ms of predicates on derivatives).
    """

    agent: Agent
    P: np.ndarray
    H: dict[int, np.ndarray]
    lo: np.ndarray
    hi: np.ndarray
    box: dict[int, tuple[np.ndarray, np.ndarray]]

    def curve(self, r: int) -> np.ndarray:
        """Control points of the r-th derivative (r = 0: the position), (K, N+1-r, 2).

        Parameters
        ----------
        r : int
            The derivative's order: 0 (position, metres), 1 (velocity), 2 (acceleration, where
            the degree allows).

        Returns
        -------
        numpy.ndarray of MILP variables, shape (K, N+1-r, 2)
            The control points of that derivative, per segment.
        """
        return self.P if r == 0 else self.H[r]


class BezierEncoder:
    """The continuous-time MILP of one mission over piecewise Bezier positions.

    Parameters
    ----------
    mission : Mission
        The mission.
    mb : ModelBuilder
        The sparse MILP the rows are added to.
    degree : int
        Bezier degree N per segment (>= 2: C^1 joints).
    segments : int
        Segments K over the horizon (>= 1).
    margin : float
        The certified robustness the plan must reach.
    pinned : bool
        Fix rho at ``margin`` (no robustness objective) rather than maximise it.

    Raises
    ------
    StlplanError
        On a degree below 2 or fewer than one segment.
    """

    def __init__(self, mission: Mission, mb: ModelBuilder, degree: int, segments: int,
                 margin: float, pinned: bool):
        if degree < 2:
            raise StlplanError(f"--degree must be at least 2 (C^1 joints), got {degree}")
        if segments < 1:
            raise StlplanError(f"--segments must be at least 1, got {segments}")
        self.m, self.mb = mission, mb
        self.N, self.K = degree, segments
        self.T = mission.horizon / segments
        self.joints = np.arange(segments + 1) * self.T
        xmin, ymin, xmax, ymax = mission.workspace.bounds()
        self.box = (np.array([xmin, ymin]), np.array([xmax, ymax]))
        self.diameter = float(np.hypot(xmax - xmin, ymax - ymin))
        self.rho_ub = margin if pinned else self.diameter
        self.rho = mb.add_vars(1, lb=margin, ub=self.rho_ub)[0]
        self.notes: list[str] = []
        self.agents = {a.name: self._agent(a) for a in mission.agents}
        self.memo: dict[tuple[ast.Formula, str], np.ndarray] = {}

    # -- agents: control points, continuity, start, derivative bounds
    def _agent(self, agent: Agent) -> BezierVars:
        orders = FLAT_MODELS.get(agent.model)
        if orders is None or agent.params.get("dim", 2) != 2:
            raise StlplanError(
                f"the bernstein backend plans planar single/double integrators and "
                f"unicycles/cars (flat output: position); agent {agent.name} has model "
                f"{agent.model}", agent.loc)
        K, N, mb = self.K, self.N, self.mb
        lo, hi = self._reach(agent, orders)
        P = mb.add_vars((K, N + 1, 2), lb=lo.ravel(), ub=hi.ravel())
        H = {r: self._hodograph(P, r) for r in (1, 2) if r <= N}
        eq = lambda a, b: mb.add_rows(np.column_stack([a.ravel(), b.ravel()]), [1.0, -1.0], 0, 0)  # noqa: E731
        eq(P[:-1, N], P[1:, 0])                                 # C^0
        eq(H[1][:-1, N - 1], H[1][1:, 0])                       # C^1
        start = np.array([agent.start["x"], agent.start["y"]])
        mb.add_rows(P[0, 0][:, None], 1.0, start, start)
        if agent.model == "double_integrator":
            v0 = np.array([agent.start.get("vx", 0.0), agent.start.get("vy", 0.0)])
            mb.add_rows(H[1][0, 0][:, None], 1.0, v0, v0)
        if agent.model == "unicycle":
            self._unicycle(agent, P, H[1])
        self._bounds(agent, orders, H)
        box = {0: (lo, hi)} | {r: self._hodograph_box(agent, orders, r, lo, hi) for r in H}
        return BezierVars(agent, P, H, lo, hi, box)

    def _hodograph_box(self, agent: Agent, orders: dict[str, int], r: int, lo: np.ndarray,
                       hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bound H_r's control points by interval arithmetic over the position boxes.

        H_r[i] = sum_j w_j P[i+j], met with the mission's axis bounds (rows of ``_bounds``,
        so every feasible plan meets them).
        """
        w = _derivative_coefs(self.N, self.T, r)
        n = self.N + 1 - r
        win = lambda a: np.stack([a[:, j:j + n] for j in range(r + 1)], axis=-1)  # noqa: E731
        wl, wh = win(lo), win(hi)                                 # (K, n, 2, r+1)
        hlo = np.where(w > 0, w * wl, w * wh).sum(axis=-1)
        hhi = np.where(w > 0, w * wh, w * wl).sum(axis=-1)
        alo, ahi = self._axis_box(agent, orders, r)
        return np.maximum(hlo, alo), np.minimum(hhi, ahi)

    def _axis_box(self, agent: Agent, orders: dict[str, int], r: int
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Bound the r-th derivative per axis from the mission's one-term bounds.

        A unicycle's |v| <= vmax bounds each axis of its velocity by vmax; infinite where
        none is given.
        """
        lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
        for b in agent.state_bounds + agent.input_bounds:
            if len(b.terms) != 1 or b.terms[0][0] == 0:
                continue
            c, name = b.terms[0]
            blo, bhi = sorted((b.lo / c, b.hi / c))
            if agent.model == "unicycle" and name == "v" and r == 1:
                vmax = max(abs(blo), abs(bhi))
                lo, hi = np.maximum(lo, -vmax), np.minimum(hi, vmax)
            elif orders.get(name) == r:
                j = "xy".index(name[-1])
                lo[j], hi[j] = max(lo[j], blo), min(hi[j], bhi)
        return lo, hi

    def _reach(self, agent: Agent, orders: dict[str, int]) -> tuple[np.ndarray, np.ndarray]:
        """Bound every control point (K, N+1, 2), for every plan meeting start and bounds.

        Consecutive control points differ by T/N times a velocity control point
        (P[k,i+1] - P[k,i] = T/N H1[k,i]), and those by T/(N-1) times an acceleration control
        point, so interval propagation along the chains from the start (clipped to the
        workspace and the velocity box) bounds them; early segments get small boxes, hence
        small big-Ms.
        """
        K, N, T = self.K, self.N, self.T
        wlo, whi = self.box
        v_lo, v_hi = self._axis_box(agent, orders, 1)
        a_lo, a_hi = self._axis_box(agent, orders, 2)
        n1 = K * (N - 1) + 1                              # distinct velocity points
        hlo, hhi = np.tile(v_lo, (n1, 1)), np.tile(v_hi, (n1, 1))
        if agent.model == "double_integrator":
            v0 = np.array([agent.start.get("vx", 0.0), agent.start.get("vy", 0.0)])
            hlo[0], hhi[0] = v0, v0
            step = T / (N - 1)
            with np.errstate(invalid="ignore"):
                for g in range(1, n1):
                    hlo[g] = np.maximum(v_lo, hlo[g - 1] + step * a_lo)
                    hhi[g] = np.minimum(v_hi, hhi[g - 1] + step * a_hi)
        k, i = np.divmod(np.arange(K * N), N)
        g1 = k * (N - 1) + i                              # the velocity point of each step
        plo, phi = np.empty((K * N + 1, 2)), np.empty((K * N + 1, 2))
        plo[0] = phi[0] = [agent.start["x"], agent.start["y"]]
        for g in range(K * N):
            plo[g + 1] = np.maximum(wlo, plo[g] + T / N * hlo[g1[g]])
            phi[g + 1] = np.minimum(whi, phi[g] + T / N * hhi[g1[g]])
        idx = np.arange(K)[:, None] * N + np.arange(N + 1)[None, :]
        return plo[idx], phi[idx]

    def _hodograph(self, P: np.ndarray, r: int) -> np.ndarray:
        """Variables H_r (K, N+1-r, 2) tied to P by H_r[k, i] = sum_j w_j P[k, i+j]."""
        K, N = self.K, self.N
        H = self.mb.add_vars((K, N + 1 - r, 2))
        w = _derivative_coefs(N, self.T, r)
        i = np.arange(N + 1 - r)
        cols = P[:, i[:, None] + np.arange(r + 1)[None, :], :]         # (K, N+1-r, r+1, 2)
        cols = np.moveaxis(cols, 2, -1).reshape(-1, r + 1)
        self.mb.add_rows(np.column_stack([H.ravel(), cols]),
                         np.concatenate([[-1.0], w]), 0.0, 0.0)
        return H

    def _unicycle(self, agent: Agent, P: np.ndarray, V: np.ndarray) -> None:
        """Point the first velocity control point along the start heading theta0.

        V[0,0] = lambda (cos, sin) theta0, lambda >= 0: two linear rows.
        """
        th = float(agent.start.get("theta", 0.0))
        c, s = math.cos(th), math.sin(th)
        self.mb.add_rows(V[0, 0][None, :], [[-s, c]], 0.0, 0.0)
        self.mb.add_rows(V[0, 0][None, :], [[c, s]], 0.0, np.inf)
        self.notes.append(
            f"agent {agent.name} ({agent.model}): its position is planned as a Bezier curve "
            "(flat output) with the speed bound; heading and turn-rate limits are met only "
            "after the nonlinear refinement (--refine nonlinear)")

    def _bounds(self, agent: Agent, orders: dict[str, int], H: dict[int, np.ndarray]) -> None:
        """Impose the mission's state and input bounds on every hodograph control point.

        On derivative names (vx, ax, ...), so they hold for all t; a unicycle's |v| <= vmax
        as the inscribed polygon of the speed disc.
        """
        for b in agent.state_bounds + agent.input_bounds:
            names = [n for _, n in b.terms]
            if agent.model == "unicycle" and names == ["v"]:
                self._speed(b, H[1])
                continue
            if agent.model == "unicycle" and names == ["omega"]:
                continue       # the refinement's business (see the note of _unicycle)
            r = {orders.get(n) for n in names}
            if None in r or len(r) != 1 or 0 in r:
                raise StlplanError(
                    f"the bernstein backend cannot encode the bound on {' + '.join(names)} "
                    f"of agent {agent.name} ({agent.model}); it encodes bounds on one "
                    "derivative order at a time (vx, vy or ax, ay)", b.loc)
            (order,) = r
            if order not in H:
                raise StlplanError(f"degree {self.N} has no derivative of order {order}",
                                   b.loc)
            Hr = H[order]
            axis = {"x": 0, "y": 1}
            cols = np.column_stack([Hr[..., axis[n[-1]]].ravel() for n in names])
            self.mb.add_rows(cols, [c for c, _ in b.terms], b.lo, b.hi)

    def _speed(self, b, V: np.ndarray) -> None:
        vmax = max(abs(b.lo), abs(b.hi)) / abs(b.terms[0][0])
        if not math.isfinite(vmax):
            return
        ang = 2 * np.pi * np.arange(SPEED_FACES) / SPEED_FACES
        u = np.column_stack([np.cos(ang), np.sin(ang)])
        pts = V.reshape(-1, 2)
        for ux, uy in u:             # u . v <= vmax cos(pi/M): inside the inscribed polygon
            self.mb.add_rows(pts, [ux, uy], -np.inf, vmax * math.cos(math.pi / SPEED_FACES))

    # -- the formula
    def root(self, f: ast.Formula) -> int:
        """Require ``f`` at t = 0 and return the index of its robustness variable rho.

        rho is first bounded by f's own robustness bound (``upper_bound``): every big-M
        shrinks with it, and the solver can prove optimality where the bound is attained.

        Parameters
        ----------
        f : Formula
            The formula, in negation normal form.

        Returns
        -------
        int
            The index of rho in the model.
        """
        self.rho_ub = min(self.rho_ub, self.upper_bound(f))
        self.mb.add_rows(np.array([[self.rho]]), 1.0, -np.inf, self.rho_ub)
        s = self.at(f, "pt")
        self.mb.add_rows(np.array([[s[0]]]), 1.0, 1.0, 1.0)
        return self.rho

    def upper_bound(self, f: ast.Formula) -> float:
        """Bound f's polyhedral robustness from above, anywhere in the workspace.

        An ``in(A)`` margin is at most half of A's narrower side (plus its buffer); ``!in``
        and linear predicates at most the workspace's diameter; min over ``&``, max over
        ``|``; temporal operators keep their operand's.

        Parameters
        ----------
        f : Formula
            The formula, in negation normal form.

        Returns
        -------
        float
            The bound (atom units).
        """
        match f:
            case ast.InRegion(name, _, buffer):
                b = self.m.regions[name].shape.bounds()
                return max(0.0, 0.5 * min(b[2] - b[0], b[3] - b[1]) + buffer)
            case ast.And(args):
                return min(self.upper_bound(a) for a in args)
            case ast.Or(args):
                return max(self.upper_bound(a) for a in args)
            case ast.Always(_, c) | ast.Eventually(_, c) | ast.Next(c):
                return self.upper_bound(c)
            case ast.Until(_, _, q):
                return self.upper_bound(q)
            case ast.Release(_, p, q):
                return max(self.upper_bound(p), self.upper_bound(q))
            case ast.Dist(_, _, op, d):
                return self.diameter - d if op in (">=", ">") else d
        return self.diameter

    def at(self, f: ast.Formula, kind: str) -> np.ndarray:
        """Activations of ``f``: kind "pt" (K+1 joints) or "seg" (K segments).

        Parameters
        ----------
        f : Formula
            A subformula of the mission's formula (negation normal form).
        kind : str
            ``"pt"`` for the joint instants jT, ``"seg"`` for every instant of each segment.

        Returns
        -------
        numpy.ndarray of MILP variables, shape (K+1,) or (K,)
            The activations, in [0, 1]: where one is 1, ``f`` holds with margin rho there
            (memoised per ``(f, kind)``: encoded once).
        """
        key = (f, kind)
        if key not in self.memo:
            n = self.K + 1 if kind == "pt" else self.K
            s = self.mb.add_vars(n, lb=0.0, ub=1.0)
            self.memo[key] = s
            self._encode(f, kind, s)
        return self.memo[key]

    def _le(self, s: np.ndarray, cols: np.ndarray) -> None:
        if len(s):
            self.mb.add_rows(np.column_stack([s, cols]), [1.0, -1.0], -np.inf, 0.0)

    def _zero(self, s: np.ndarray) -> None:
        if len(s):
            self.mb.add_rows(np.asarray(s)[:, None], 1.0, -np.inf, 0.0)

    def _or(self, s: int, options: list[int]) -> None:
        """Add s <= OR of the activations ``options`` (binaries; s = 0 with none)."""
        if not options:
            self._zero(np.array([s]))
            return
        if len(options) == 1:
            self._le(np.array([s]), np.array(options))
            return
        z = self.mb.add_vars(len(options), binary=True)
        self._le(z, np.array(options))
        self.mb.add_rows(np.concatenate([[s], z])[None, :],
                         np.concatenate([[1.0], -np.ones(len(z))]), -np.inf, 0.0)

    def _encode(self, f: ast.Formula, kind: str, s: np.ndarray) -> None:
        match f:
            case ast.Const(True):
                return
            case ast.Const(False):
                self._zero(s)
            case ast.InRegion() | ast.Not(ast.InRegion()) | ast.LinPred() | ast.Dist():
                self._atom(f, kind, s)
            case ast.And(args):
                for a in args:
                    self._le(s, self.at(a, kind))
            case ast.Or(args):
                kids = [self.at(a, kind) for a in args]
                for i in range(len(s)):
                    self._or(s[i], [int(k[i]) for k in kids])
            case ast.Next(c):           # X c: c one mission step dt later (next_as_shift)
                self._le(s, self.at(next_as_always(c, self.m.dt), kind))
            case ast.Always(i, c) | ast.Eventually(i, c):
                self._temporal(f, i, c, kind, s)
            case ast.Until(i, p, q):
                self._until(f, i, p, q, kind, s)
            case ast.Release(i, p, q):
                self._release(f, i, p, q, kind, s)
            case _:
                raise StlplanError(
                    f"the bernstein backend does not encode {type(f).__name__}",
                    getattr(f, "loc", None), hint="plan this mission with --backend milp")

    # -- time windows on the joint / segment grid
    def _end(self, *operands: ast.Formula) -> float:
        """Return the last time the operands may be used at.

        Unbounded operators: the horizon minus the longest operand horizon, as the monitor
        reads them.
        """
        return self.m.horizon - max(horizon_steps(c, self.m.dt) for c in operands) * self.m.dt

    def _window(self, i: ast.Interval, c: ast.Formula, t0: float) -> tuple[float, float]:
        if not i.bounded:
            return t0 + i.lo, self._end(c)
        return t0 + i.lo, t0 + i.hi

    def _joints_in(self, lo: float, hi: float) -> np.ndarray:
        eps = GRID_EPS * max(1.0, self.m.horizon)
        j = np.arange(self.K + 1)
        return j[(self.joints >= lo - eps) & (self.joints <= hi + eps)]

    def _segments_over(self, lo: float, hi: float, touching: bool) -> tuple[np.ndarray, bool]:
        """Return the segments meeting [lo, hi], and whether [lo, hi] reaches beyond the plan.

        With positive-length overlap (``touching`` False; a point interval: the segments
        containing it), or any common point. Second: whether t > horizon is reached.
        """
        eps = GRID_EPS * max(1.0, self.m.horizon)
        k = np.arange(self.K)
        a, b = k * self.T, (k + 1) * self.T
        if touching or hi - lo <= eps:
            hit = (b >= lo - eps) & (a <= hi + eps)
        else:
            hit = (b > lo + eps) & (a < hi - eps)
        return k[hit], hi > self.m.horizon + eps

    def _temporal(self, f, i: ast.Interval, c: ast.Formula, kind: str, s: np.ndarray) -> None:
        always = isinstance(f, ast.Always)
        for idx in range(len(s)):
            if kind == "pt":
                lo, hi = self._window(i, c, self.joints[idx])
            else:                      # every t in [kT, (k+1)T]
                lo, _ = self._window(i, c, self.joints[idx])
                _, hi = self._window(i, c, self.joints[idx + 1])
            if always:
                self._always(s[idx], lo, hi, c)
            elif kind == "pt":
                self._eventually_pt(s[idx], lo, hi, c)
            else:
                self._eventually_seg(s[idx], i, c, idx)

    def _always(self, s: int, lo: float, hi: float, c: ast.Formula) -> None:
        """Require c at every t in [lo, hi]: throughout each segment meeting it.

        A single instant on a joint: that joint.
        """
        if hi < lo:
            return                         # empty window: G holds (vacuous)
        joints = self._joints_in(lo, hi)
        if hi - lo <= GRID_EPS * max(1.0, self.m.horizon) and len(joints):
            self._le(np.array([s]), self.at(c, "pt")[joints[:1]])
            return
        segs, beyond = self._segments_over(lo, hi, touching=False)
        if beyond:
            self._zero(np.array([s]))
            return
        sc = self.at(c, "seg")
        self._le(np.full(len(segs), s), sc[segs])

    def _eventually_pt(self, s: int, lo: float, hi: float, c: ast.Formula) -> None:
        """Require c at some t in [lo, hi] (within the plan): a joint inside, else a segment.

        A segment meeting the window.
        """
        hi = min(hi, self.m.horizon)
        if hi < lo:
            self._zero(np.array([s]))
            return
        joints = self._joints_in(lo, hi)
        if len(joints):
            sc = self.at(c, "pt")
            self._or(s, [int(sc[j]) for j in joints])
            return
        segs, _ = self._segments_over(lo, hi, touching=True)
        sc = self.at(c, "seg")
        self._or(s, [int(sc[k]) for k in segs])

    def _eventually_seg(self, s: int, i: ast.Interval, c: ast.Formula, k: int) -> None:
        """Require c in [t+a, t+b] for EVERY t in segment k, by one witness for all windows.

        Segment m with k + a/T <= m <= k + b/T, or joint j with k + 1 + a/T <= j <= k + b/T
        (b: the unbounded end, relative).
        """
        T, eps = self.T, GRID_EPS * max(1.0, self.m.horizon)
        a = i.lo
        b = i.hi if i.bounded else self._end(c) - (k + 1) * T
        m = np.arange(self.K)
        segs = m[(m * T >= k * T + a - eps) & (m * T <= k * T + b + eps)]
        j = np.arange(self.K + 1)
        joints = j[(j * T >= (k + 1) * T + a - eps) & (j * T <= k * T + b + eps)]
        options = [int(x) for x in self.at(c, "seg")[segs]] if len(segs) else []
        if len(joints):
            options += [int(x) for x in self.at(c, "pt")[joints]]
        self._or(s, options)

    def _span(self, i: ast.Interval, p: ast.Formula, q: ast.Formula, kind: str, e: int
              ) -> tuple[float, float, float]:
        """Return the instants [t0, t1] activation e of ``p U q`` / ``p R q`` covers, and its end.

        A joint: t0 = t1; the union of their windows ends at ``end`` (unbounded: the
        monitor's last usable time).
        """
        t0 = self.joints[e]
        t1 = self.joints[e + 1] if kind == "seg" else t0
        return t0, t1, t1 + i.hi if i.bounded else self._end(p, q)

    def _until(self, f, i: ast.Interval, p: ast.Formula, q: ast.Formula, kind: str,
               s: np.ndarray) -> None:
        """Encode p U[a,b] q with one witness joint w for every instant of the activation.

        Monitor: a witness t' in [t+a, t+b] with q at t' and p on [t, t'). Here q at w and
        p throughout segments e .. w-1 (which hold [t, wT) for every such t); a window with no
        such joint is not usable (s = 0: conservative).
        """
        for e in range(len(s)):
            t0, t1, end = self._span(i, p, q, kind, e)
            hi = min(t0 + i.hi if i.bounded else end, self.m.horizon)
            options = []
            for w in self._joints_in(t1 + i.lo, hi):    # in the window of every instant
                o = self.mb.add_vars(1, lb=0.0, ub=1.0)
                self._le(o, self.at(q, "pt")[[w]])
                if w > e:
                    self._le(np.full(w - e, o[0]), self.at(p, "seg")[e:w])
                options.append(int(o[0]))
            self._or(int(s[e]), options)

    def _release(self, f, i: ast.Interval, p: ast.Formula, q: ast.Formula, kind: str,
                 s: np.ndarray) -> None:
        """Encode p R[a,b] q = !(!p U[a,b] !q): q throughout, or released by p at a joint.

        Monitor: for every t' in [t+a, t+b], q at t' or p at some t'' in [t, t'). Options: q
        throughout the union of the windows (G), or a joint w at or after every instant t of
        the activation with p at w and q on [t0 + a, min(hi, wT)] (instants t' > wT are
        released by p at wT >= t).
        """
        for e in range(len(s)):
            t0, t1, hi = self._span(i, p, q, kind, e)
            lo = t0 + i.lo
            g = self.mb.add_vars(1, lb=0.0, ub=1.0)
            self._always(int(g[0]), lo, hi, q)
            options = [int(g[0])]
            for w in self._joints_in(t1, min(hi, self.m.horizon)):
                o = self.mb.add_vars(1, lb=0.0, ub=1.0)
                self._le(o, self.at(p, "pt")[[w]])
                self._always(int(o[0]), lo, min(hi, self.joints[w]), q)
                options.append(int(o[0]))
            self._or(int(s[e]), options)

    # -- atoms
    def _points(self, agent: str, kind: str) -> tuple[np.ndarray, ...]:
        """Return the control points, their times and bounds, per segment ("seg") and joint ("pt").

        "seg": (K, N+1, 2), (K, N+1) (the times of the linear function t elevated to degree
        N: kT + i T / N), and the bounds (K, N+1, 2) each; "pt" the joints, (K+1, 1, ...).
        """
        v = self.agents[agent]
        if kind == "seg":
            tt = self.joints[:-1, None] + np.arange(self.N + 1)[None, :] * self.T / self.N
            return v.P, tt, v.lo, v.hi
        ends = lambda a: np.concatenate([a[:, 0], a[-1:, -1]])[:, None, :]  # noqa: E731
        return ends(v.P), self.joints[:, None], ends(v.lo), ends(v.hi)

    def _atom(self, f: ast.Formula, kind: str, s: np.ndarray) -> None:
        match f:
            case ast.LinPred(terms, op, rhs):
                self._linpred(terms, op, rhs, kind, s, f)
            case ast.Dist(a, b, op, d):
                self._dist(a, b, op, d, kind, s)
            case ast.InRegion(name, agent, buffer):
                self._region(name, agent, buffer, True, kind, s)
            case ast.Not(ast.InRegion(name, agent, buffer)):
                self._region(name, agent, buffer, False, kind, s)

    def _margin_rows(self, s: np.ndarray, cols: np.ndarray, coefs: np.ndarray,
                     const: np.ndarray, lo: np.ndarray) -> None:
        """Add coefs . x[cols] + const >= rho - M (1 - s), one row per entry of s.

        M = rho's bound - lo (lo: the least value of the left side over the workspace).
        """
        M = np.maximum(self.rho_ub - lo, 0.0)
        k = len(s)
        if k == 0:
            return
        self.mb.add_rows(np.column_stack([cols, np.full(k, self.rho), s]),
                         np.column_stack([np.broadcast_to(coefs, (k, coefs.shape[-1])),
                                          -np.ones(k), -M]), -M - const, np.inf)

    @staticmethod
    def _least(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Return the min of a . p over the boxes lo <= p <= hi (a broadcast against the boxes)."""
        return np.where(a > 0, a * lo, a * hi).sum(axis=-1)

    def _rows_all(self, s: np.ndarray, parts: list[tuple[np.ndarray, np.ndarray,
                                                            np.ndarray, np.ndarray]],
                  const: np.ndarray) -> None:
        """Add a margin row for every control point of the parts.

        Sum over parts (pts, a, lo, hi) of a . pts[k, i] + const[k, i] >= rho - M (1 - s[k])
        for every control point i (pts (n, m, 2) of one agent each, all of the same shape; M
        from the points' bounds lo, hi).
        """
        n = parts[0][0].shape[1]
        c = np.broadcast_to(const, parts[0][0].shape[:2]).ravel()
        cols = np.column_stack([pts.reshape(-1, 2) for pts, _, _, _ in parts])
        coefs = np.concatenate([a for _, a, _, _ in parts])
        least = sum(self._least(a, lo.reshape(-1, 2), hi.reshape(-1, 2))
                    for _, a, lo, hi in parts)
        self._margin_rows(np.repeat(s, n), cols, coefs, c, least + c)

    def _dist(self, a: str, b: str, op: str, d: float, kind: str, s: np.ndarray) -> None:
        """Encode dist(a, b) >= d or <= d on the difference curve's control points.

        ``>= d`` (robustness |p_a - p_b| - d): the difference curve p_a - p_b is a Bezier
        curve with control points P_a - P_b (same segment grid); when all of them satisfy
        u_j . D >= d + rho for one unit normal u_j of the polygon circumscribing the disc
        (one binary per activation and face), so does the whole curve, and
        |D(t)| >= u_j . D(t) >= d + rho. ``<= d`` (robustness d - |D|): every control point
        in the polygon inscribed in the disc of radius d - rho, u_j . D <= (d - rho)
        cos(pi/M) for every face: then |D(t)| <= d - rho.
        """
        pa, _, la, ha = self._points(a, kind)
        pb, _, lb, hb = self._points(b, kind)
        apart = op in (">=", ">")
        faces = DIST_FACES if apart else DIST_FACES_INSIDE
        ang = 2 * np.pi * np.arange(faces) / faces
        u = np.column_stack([np.cos(ang), np.sin(ang)])
        if not apart:               # d - u . D / cos(pi/M) >= rho, every face
            for uj in u / math.cos(math.pi / faces):
                self._rows_all(s, [(pa, -uj, la, ha), (pb, uj, lb, hb)], np.array(d))
            return
        z = self.mb.add_vars((len(s), faces), binary=True)
        self.mb.add_rows(np.column_stack([s, z]),
                         np.concatenate([[1.0], -np.ones(faces)]), -np.inf, 0.0)
        for j, uj in enumerate(u):  # u_j . (P_a - P_b) - d >= rho on face j
            self._rows_all(z[:, j], [(pa, uj, la, ha), (pb, -uj, lb, hb)], np.array(-d))

    def _linpred(self, terms, op: str, rhs: float, kind: str, s: np.ndarray, f) -> None:
        """Encode sum c_i x_i op rhs over any agents' positions, velocities and accelerations.

        Each term is a Bezier polynomial per segment (its agent's r-th hodograph, one axis),
        all agents on one segment grid; elevated to a common degree their weighted sum is the
        margin's Bezier polynomial, and all its control points >= rho certify the segment
        (``_slots`` for the joints).
        """
        sign = 1.0 if op in (">=", ">") else -1.0
        resolved = [(sign * c, *self._signal(v, f)) for c, v in terms]
        slots = self._slots(kind, resolved)
        act = np.array([s[e] for e, _, _ in slots], dtype=int)
        cols, coefs = [], []
        least = np.zeros(len(slots))
        for c, v, r, axis, held in resolved:
            X = v.curve(r)[..., axis]                                # (K, N+1-r)
            lo, hi = (b[..., axis] for b in v.box[r])
            ks = np.array([k for _, k, _ in slots])
            w = c * np.array([_weights(sel, X.shape[1] - 1, held) for _, _, sel in slots])
            cols.append(X[ks])
            coefs.append(w)
            least = least + self._least(w, lo[ks], hi[ks])
        const = np.full(len(slots), -sign * rhs)
        self._margin_rows(act, np.hstack(cols), np.hstack(coefs), const, least + const)

    def _signal(self, v: ast.Var, f) -> tuple[BezierVars, int, int, bool]:
        """Resolve a predicate's variable: its agent's variables, derivative order, axis, input.

        Whether it is an input (held at the final sample by the plan's trace).
        """
        name = v.agent if v.agent is not None or len(self.agents) != 1 else \
            next(iter(self.agents))
        bv = self.agents.get(name) if name is not None else None
        r = FLAT_MODELS.get(bv.agent.model, {}).get(v.name) if bv is not None else None
        if bv is None or r is None or v.index is not None:
            model = bv.agent.model if bv is not None else "?"
            raise StlplanError(
                f"the bernstein backend encodes predicates on the positions (x, y), "
                f"velocities (vx, vy) and accelerations (ax, ay) of integrators, which are "
                f"linear in the Bezier control points; {v} of {model} agent {name} is not",
                getattr(f, "loc", None), hint="plan this mission with --backend milp")
        return bv, r, "xy".index(v.name[-1]), v.name in bv.agent.inputs

    def _slots(self, kind: str, resolved: list) -> list[tuple[int, int, tuple]]:
        """List the control points a linear predicate is required on.

        As (activation, segment, selector), selectors as ``_weights``. Segment k: the
        N - r_min + 1 elevated control points.
        Joint j: the value at the start of segment j, and where a term may jump there
        (r >= 2: C^1 joints) also the end of segment j-1; the final joint: the end of the
        last segment, and for input terms (held there by the trace from inside the last
        segment) all of its elevated control points.
        """
        K, N = self.K, self.N
        orders = [r for _, _, r, _, _ in resolved]
        if kind == "seg":
            deg = N - min(orders)
            return [(k, k, ("elev", i, deg)) for k in range(K) for i in range(deg + 1)]
        jumps = max(orders) >= 2
        out = [(j, j, ("first",)) for j in range(K)]
        out += [(j, j - 1, ("last",)) for j in range(1, K) if jumps]
        held = [r for _, _, r, _, h in resolved if h]
        if not held:
            return out + [(K, K - 1, ("last",))]
        deg = N - min(held)
        return out + [(K, K - 1, ("held", i, deg)) for i in range(deg + 1)]

    def _region(self, name: str, agent: str | None, buffer: float, inside: bool, kind: str,
                s: np.ndarray) -> None:
        if agent is None:       # stlplan.mission.loader names the agent of every in(R)
            raise ValueError(f"in({name}) names no agent: the formula is not a loaded "
                             "mission's (stlplan.mission.loader resolves the agents)")
        region = self.m.regions[name]
        A, B = halfplanes(region.shape, buffer, outer=not inside)
        pts, tt, lo, hi = self._points(agent, kind)
        v = np.zeros(2) if region.velocity is None else np.asarray(region.velocity, float)
        # b_j(t) = b_j + a_j . v t: affine in t, so exact on the control points' times
        b_t = B[None, None, :] + (A @ v)[None, None, :] * tt[..., None]      # (n, N+1, J)
        present = self._present(region, kind, inside)
        if inside:
            self._zero(s[~present])
            on = np.flatnonzero(present)
            for j in range(len(A)):           # b_j(t) - a_j . p >= rho
                self._rows_all(s[on], [(pts[on], -A[j], lo[on], hi[on])], b_t[on, :, j])
            return
        on = np.flatnonzero(present)
        if not len(on):
            return
        z = self.mb.add_vars((len(on), len(A)), binary=True)
        self.mb.add_rows(np.column_stack([s[on], z]),
                         np.concatenate([[1.0], -np.ones(len(A))]), -np.inf, 0.0)
        for j in range(len(A)):               # a_j . p - b_j(t) >= rho, on one face
            self._rows_all(z[:, j], [(pts[on], A[j], lo[on], hi[on])], -b_t[on, :, j])

    def _present(self, region, kind: str, inside: bool) -> np.ndarray:
        """Tell per joint / segment whether a region is there (conservative both ways).

        For ``in`` whether the region exists throughout; for an avoided one whether it exists
        at some instant.
        """
        if region.closed is None:
            return np.ones(self.K + 1 if kind == "pt" else self.K, bool)
        if kind == "pt":
            return region.present(self.joints)
        lo, hi = self.joints[:-1], self.joints[1:]
        if inside:
            return np.array([any(t0 <= a and b <= t1 for t0, t1 in region.closed)
                             for a, b in zip(lo, hi, strict=True)])
        return np.array([any(t0 <= b and a <= t1 for t0, t1 in region.closed)
                         for a, b in zip(lo, hi, strict=True)])
