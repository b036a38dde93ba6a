"""Atoms as MILP rows (part of ``FormulaEncoder``, stlplan/milp/encode.py).

Each atom's rows read ``margin(x_t) >= rho - M (1 - s)``, one per sample (and face),
with M sized for its own row and sample from the reachable interval of each state
there (``AgentVars.lo`` / ``hi``).

- ``a.x - c``: one row;  ``in(A)``: one row per half-plane of A;  ``!in(A)``: at least
  one half-plane violated (binaries; moving obstacles shift b_j with time, absent doors
  drop the rows, and by default the next sample must lie beyond the same half-plane,
  both by the agent's bulge more: the most its path strays from the straight segment)
- ``dist(a, b) >= d``: one of DIST_FACES faces of a polygon of the norm; by default the
  face also holds at the next sample, so agents do not cross between samples

With ``lazy`` (lazy avoidance) a ``!in(A)`` atom gets rows only at the samples of its
mask (stlplan/milp/lazy.py adds the rest round by round).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.milp.disjunctions import DisjunctionRows
from stlplan.milp.halfplanes import halfplanes
from stlplan.mission.model import Mission

DIST_FACES = 8       #: faces of the polygon that approximates the Euclidean norm
#: the least largest coefficient of a linear predicate the MILP takes: SCIP's and HiGHS's
#: feasibility tolerance (1e-6) is absolute, and SCIP drops coefficients below 1e-9
MIN_COEFFICIENT = 1e-6


@dataclass(frozen=True, eq=False)
class AgentVars:
    """One agent's columns in the MILP and the bounds the encoding sizes its big-Ms by.

    ``states`` (N+1, n) and ``inputs`` (N, m) are column indices; ``lb``, ``ub`` (n,) the
    box of each state over the horizon, ``lo``, ``hi`` (N+1, n) its reachable interval at
    each sample (``reach_intervals`` in stlplan/milp/planner.py), in the states' units.
    """

    states: np.ndarray      # (N+1, n) variable indices
    inputs: np.ndarray      # (N, m)
    lb: np.ndarray          # (n,) bounds of each state
    ub: np.ndarray
    lo: np.ndarray          # (N+1, n) bounds of each state at each sample (reachable)
    hi: np.ndarray
    #: (2,) metres: how far the x, y path between two samples may stray from the straight
    #: segment joining them (zero when it is straight or the model gives no bound)
    bulge: np.ndarray = field(default_factory=lambda: np.zeros(2))
    #: (2,) metres each: bounds of one step p(k+1) - p(k) of (x, y) (``step_bounds`` in
    #: stlplan/milp/planner.py; infinite where the model gives none)
    step_lo: np.ndarray = field(default_factory=lambda: np.full(2, -np.inf))
    step_hi: np.ndarray = field(default_factory=lambda: np.full(2, np.inf))


class AtomRows(DisjunctionRows):
    """The rows of predicates, regions (to reach or avoid) and distances.

    Over the agents' state columns, against the shared robustness column ``rho``.
    """

    m: Mission
    agents: dict[str, AgentVars]
    N: int                  #: samples 0 .. N
    times: np.ndarray       #: (N+1,) time units of each sample
    diameter: float         #: metres: the workspace's diagonal
    intersample: bool
    relaxed_geometry: bool  #: approximations turned outward (``FormulaEncoder``)
    lazy: dict[ast.Formula, np.ndarray] | None
    rho: int
    rho_ub: float

    @staticmethod
    def _who(agent: str | None) -> str:
        """Return the agent a region atom names.

        ``resolve_formula`` (stlplan/mission/loader.py) names one in every atom a planner is
        given, so None here is a bug.
        """
        if agent is None:
            raise AssertionError("an atom without its agent reached the milp encoder")
        return agent

    def _position(self, agent: str) -> tuple[np.ndarray, np.ndarray]:
        a = self.agents[agent]
        names = self.m.agent(agent).states
        return a.states[:, names.index("x")], a.states[:, names.index("y")]

    def _margin_rows(self, s: np.ndarray, cols: np.ndarray, coefs: np.ndarray,
                     const: np.ndarray, lo: np.ndarray) -> None:
        """Add rows coefs . x[cols] + const >= rho - M (1 - s), one per entry of s.

        M = rho's bound - lo (the least value of the left side).
        """
        M = np.maximum(self.rho_bound_for_rows - lo, 0.0)
        k = len(s)
        self.mb.add_rows(np.column_stack([cols, np.full(k, self.rho), s]),
                         np.column_stack([np.broadcast_to(coefs, (k, coefs.shape[-1])),
                                          -np.ones(k), -M]), -M - const, np.inf)

    @property
    def rho_bound_for_rows(self) -> float:
        """The upper bound of rho the big-M rows are sized by.

        Returns
        -------
        float
            rho's upper bound (metres / signal units) when finite, else the workspace's
            diagonal (metres).
        """
        return self.rho_ub if np.isfinite(self.rho_ub) else self.diameter

    def _linear(self, terms, op, per_sample: bool = False):
        """Return the signed coefficients, the terms' variables' bounds, and their columns.

        The bounds are the state box, or with ``per_sample`` (N+1, k) arrays of the
        reachable intervals at each sample.
        """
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
        """Refuse a linear predicate on a signal with no finite bound at some sample.

        Its big-M would be infinite, and no bound is made up (issue 13). The bounds come from
        the workspace, the state bounds, and the input bounds through the dynamics
        (``AgentVars.lo``/``hi``).
        """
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
        """Return (lo, hi), each (N+1, 2): the reachable interval of the agent's (x, y).

        At each sample, within the workspace.
        """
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
                if not np.abs(coefs).max() >= MIN_COEFFICIENT:
                    raise StlplanError(
                        f"the milp backend cannot weigh a predicate whose coefficients are "
                        f"all below {MIN_COEFFICIENT:g} in magnitude: the solvers' "
                        "tolerances would decide it, not the plan", f.loc,
                        hint="multiply the predicate through by a constant (its robustness "
                        "is in the units it is written in)")
                lo = self._range(coefs, lbs, ubs)[0] - sign * rhs
                self._margin_rows(s, np.column_stack(cols), coefs,
                                  np.full(self.N + 1, -sign * rhs), lo)
            case ast.InRegion(name, agent, buffer):
                self._region(self.m.regions[name], self._who(agent), buffer, True, s, f)
            case ast.Not(ast.InRegion(name, agent, buffer)):
                self._region(self.m.regions[name], self._who(agent), buffer, False, s, f)
            case ast.Dist(a, b, op, d):
                self._dist(a, b, op, d, s)

    def _shape_rows(self, region, buffer: float, inside: bool
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (A (J, 2), b (N+1, J), present (N+1,)): the region's half-planes over time.

        a_j . p <= b_j(t) at each sample (a moving region shifts b_j with time), and whether
        it exists.
        """
        outer = inside if self.relaxed_geometry else not inside
        try:
            A, B = halfplanes(region.shape, buffer, outer=outer)
        except StlplanError as e:          # a non-convex polygon: name it where declared
            raise StlplanError(f"region {region.name}: {e.message}", region.loc,
                               hint=e.hint) from None
        b_t = np.repeat(B[None, :], self.N + 1, axis=0)
        if region.velocity is not None:
            b_t = b_t + (A @ np.asarray(region.velocity))[None, :] * self.times[:, None]
        return A, b_t, region.present(self.times)

    def _between(self, region, agent: str, A: np.ndarray) -> tuple[bool, np.ndarray]:
        """Tell whether the side of an avoided region chosen at t must also hold at t + 1.

        That is inter-sample safety, for obstacles; also return the margin (J,) each side
        needs beyond rho: the agent's bulge, the most its path strays from the straight
        segment.
        """
        between = self.intersample and region.obstacle
        return between, (np.abs(A) @ self._bulge(agent) if between else np.zeros(len(A)))

    def _bulge(self, agent: str) -> np.ndarray:
        """Return the agent's bulge (``AgentVars.bulge``), refused when infinite.

        Inter-sample safety of a double integrator needs its acceleration bounds.
        """
        bulge = self.agents[agent].bulge
        if not np.all(np.isfinite(bulge)):
            raise StlplanError(
                f"inter-sample safety of agent {agent} needs bounds on its accelerations "
                "(how far its path may bulge between samples); the mission gives none",
                self.m.agent(agent).loc, hint="add `input |ax| <= ..., |ay| <= ...`, or plan "
                "with --no-intersample (`option intersample = off`)")
        return bulge

    def _region(self, region, agent: str, buffer: float, inside: bool, s: np.ndarray,
                atom: ast.Formula) -> None:
        """Rows of ``atom``: ``in(region)`` (``inside``) or ``!in(region)``."""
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
        z = self._choice(len(on), len(A), self.disjunctions in ("log", "log-obstacles"))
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

    def _dist(self, a: str, b: str, op: str, d: float, s: np.ndarray) -> None:
        """Encode ||p_a - p_b|| by a regular polygon with DIST_FACES unit normals n_k.

        At least max_k n_k . delta (so ``>=`` needs one face: a disjunction) and at most
        max_k n_k . delta / cos(pi / K) (so ``<=`` needs every face: a conjunction).
        ``relaxed_geometry`` (``FormulaEncoder``) swaps the two polygons: every pair of positions
        that meets the distance meets the rows.
        """
        ax, ay = self._position(a)
        bx, by = self._position(b)
        ang = 2 * np.pi * np.arange(DIST_FACES) / DIST_FACES
        normals = np.column_stack([np.cos(ang), np.sin(ang)])
        cols = np.column_stack([ax, ay, bx, by])
        n1 = self.N + 1
        alo, ahi = self._position_box(a)
        blo, bhi = self._position_box(b)
        dlo, dhi = alo - bhi, ahi - blo                       # (N+1, 2): p_a - p_b
        scale = 1.0 / np.cos(np.pi / DIST_FACES)
        if self.relaxed_geometry == (op in (">=", ">")):
            normals = normals * scale          # the polygon outside the circle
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
        for k, (nx, ny) in enumerate(normals):   # d - n.(pa - pb) / cos(pi/K) >= rho, all faces
            self._margin_rows(s, cols, np.array([-nx, -ny, nx, ny]), np.full(n1, d),
                              d - nd_hi[:, k])
