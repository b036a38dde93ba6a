"""Nonlinear refinement of a plan by NLP: ``refine(mission, plan, RefineOptions) -> Plan``.

Issue 16, item 3.

The Bernstein transcription of the seeds' optimal control problem (Cichella, Kaminer et
al., "Optimal multi-vehicle motion planning using Bernstein approximants", IEEE TAC
2021) on the vehicle's TRUE nonlinear model (``stlplan.smooth.vehicles``), solved by
casadi's Opti with IPOPT:

* every state and input is K Bezier segments of degree N and duration T = horizon / K
  (control points X[k] (N+1, n), U[k] (N+1, m)); joints are C^0 in every state and
  input and C^1 in position (so the position curve is one that the Bezier MILP of
  ``stlplan.smooth.encode`` could have produced, and its certifier applies);
* dynamics at the N+1 equidistant nodes of each segment: x_N'(t_j) = f(x_N(t_j),
  u_N(t_j)) (through the hodograph matrix), exactly or, with ``residual_exponent``
  delta, within N^-delta (the seed's relaxation);
* the mission's input and state bounds (and the model's own, e.g. a fixed wing's turn
  rate) on the control points, hence for all t (convex hull property);
* the discrete structure of the reference plan, on the position control points: for
  each segment and each region of the formula, "inside" when the reference is inside
  throughout the segment, "beyond face j" when one face separates the reference from
  the region throughout it (obstacles always get their best face), and the same at the
  joints; each with a common margin rho in [0, margin] that the cost maximises. Facts
  on whole segments hold for all t by the convex hull property, so the structure the
  reference had (which window each requirement used, which side of each obstacle) is
  kept in continuous time;
* ``dist(a, b) >= d`` requirements: the squared distance of two agents' curves is a
  Bezier polynomial of degree 2N whose coefficients are quadratic in the control points
  (product of Bernstein polynomials); all of them >= d^2 keeps the agents apart for all
  t (``separation_rows``);
* cost: effort (the upper bound T/(N+1) sum |U_k,j|^2 of int |u|^2, by Jensen) times the
  mission's effort weight, smoothness (squared differences of input control points),
  minus the margin.

The result is checked independently of the NLP: (1) the monitor on dense samples of
the curves (the plan's robustness); (2) the Bezier MILP certifier (helper A's encoder
with the position control points fixed: a certified lower bound of the curve's
continuous-time robustness); (3) scipy's ``solve_ivp`` integrates the nonlinear model
from the start state under the plan's input curves: the deviation from the planned
curve and the monitor's verdict on the simulated trajectory are reported, and the
vehicle's own guarantee is certified robustness minus deviation (robustness of region
predicates is 1-Lipschitz in position).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.robustness import robustness
from stlplan.milp.halfplanes import halfplanes
from stlplan.mission.model import Agent, Mission
from stlplan.results import Plan, SolverReport, Trajectory
from stlplan.smooth import bernstein as bz
from stlplan.smooth.vehicles import Vehicle, agent_vehicle
from stlplan.status import Status

if TYPE_CHECKING:
    import casadi

CONTINUOUS, SAMPLED = "continuous-time certified", "sampled"
REF_SAMPLES = 20            #: reference samples per segment when reading its structure
AGREE_TOL = 1e-6            #: dense monitor >= certified bound - AGREE_TOL, or a bug


@dataclass(frozen=True)
class RefineOptions:
    """How ``refine`` transcribes and solves.

    Parameters
    ----------
    degree : int, optional
        Bezier degree N per segment; None: the reference plan's (a sampled plan: 5).
    segments : int, optional
        Segments K; None: the reference plan's (a sampled plan: one per sample step),
        with one retry on 2K when the local solve fails.
    margin : float, default 0.1
        Robustness margin (metres) sought on every structural constraint (maximised up
        to it).
    margin_weight : float, default 1000.0
        Weight of the margin against the effort in the cost.
    effort_weight : float, default 1.0
        Weight of the effort term (times the mission's effort weight).
    smooth_weight : float, default 1e-2
        Weight of the squared differences of input control points.
    residual_exponent : float, optional
        delta: dynamics residual within N^-delta at the nodes (None: equality).
    time_limit : float or None, default 60.0
        IPOPT wall-clock limit (s).
    certify : bool, default True
        Run the Bezier MILP certifier on the refined position curves.
    solver : str, default "scip"
        The certifier's MILP solver, ``"scip"`` or ``"highs"``.
    max_iter : int, default 3000
        IPOPT iteration limit.
    hessian : str, default "exact"
        IPOPT ``hessian_approximation``: ``"exact"`` or ``"limited-memory"``.
    expand : bool, default True
        Expand casadi's MX graph to SX before solving (faster evaluations).
    """

    degree: int | None = None
    segments: int | None = None
    margin: float = 0.1
    margin_weight: float = 1000.0
    effort_weight: float = 1.0
    smooth_weight: float = 1e-2
    residual_exponent: float | None = None
    time_limit: float | None = 60.0
    certify: bool = True
    solver: str = "scip"
    max_iter: int = 3000
    hessian: str = "exact"          #: IPOPT hessian_approximation: exact | limited-memory
    expand: bool = True             #: casadi: expand the MX graph to SX before solving


def as_refine_options(options: Any) -> RefineOptions:
    """Convert ``options`` to RefineOptions (None: the defaults).

    The bernstein backend passes its BernsteinOptions: its degree is the reference's
    anyway, its time limit and solver carry over.

    Parameters
    ----------
    options : RefineOptions, BernsteinOptions or None
        The backend options given; any object with ``time_limit`` (s) and ``solver``
        attributes carries those over.

    Returns
    -------
    RefineOptions
        ``options`` itself when it is a RefineOptions, else the defaults with that time
        limit (None: 60 s) and solver (None: ``scip``).
    """
    if options is None:
        return RefineOptions()
    if isinstance(options, RefineOptions):
        return options
    limit = getattr(options, "time_limit", None)
    return RefineOptions(time_limit=float(limit) if limit is not None else 60.0,
                         solver=getattr(options, "solver", "scip") or "scip")


# ------------------------------------------------------------------ transcription

@dataclass
class AgentVars:
    """One agent's casadi variables: X[k] (N+1, n), U[k] (N+1, m) per segment."""

    agent: Agent
    vehicle: Vehicle
    X: list
    U: list

    def position(self, k: int):
        """Return segment ``k``'s position control points (N+1, 2): the first two states.

        Parameters
        ----------
        k : int
            The segment's index, 0 .. K-1.

        Returns
        -------
        casadi.MX, shape (N+1, 2)
            The x, y control points (metres).
        """
        return self.X[k][:, 0:2]


class Transcription:
    """The Bernstein transcription of a team's OCP in one casadi Opti.

    Fixed duration T per segment, K segments of degree N.

    Parameters
    ----------
    mission : Mission
        The mission (horizon, bounds, objective weights).
    K : int
        Segments per curve.
    N : int
        Bezier degree per segment.
    options : RefineOptions
        Weights, margin and IPOPT options.
    """

    def __init__(self, mission: Mission, K: int, N: int, options: RefineOptions):
        import casadi
        if N < 2:
            raise StlplanError(f"refine: degree must be at least 2 (C^1 joints), got {N}")
        self.ca, self.m, self.K, self.N, self.opt = casadi, mission, K, N, options
        self.T = mission.horizon / K
        self.opti = casadi.Opti()
        nodes = np.linspace(0.0, 1.0, N + 1)
        self.B = bz.basis(N, nodes)
        #: derivative values at the nodes per unit of 1/T (the hodograph of duration 1)
        self.dB1 = bz.basis(N - 1, nodes) @ bz.derivative_matrix(N, 1.0)
        self.rho = self.opti.variable()
        self.opti.subject_to(self.opti.bounded(0.0, self.rho, options.margin))
        self.cost = -options.margin_weight * self.rho
        self.agents: dict[str, AgentVars] = {}
        self.counts = {"dynamics": 0, "bounds": 0, "structure": 0, "separation": 0}
        #: lifted differences (Q, agent a, agent b, segment k) of ``separate``
        self.lifted: list[tuple[Any, str, str, int]] = []
        #: IPOPT's solution after ``solve`` (None before, or when casadi raised)
        self.sol: casadi.OptiSol | None = None

    def add_agent(self, agent: Agent, T: Any = None) -> AgentVars:
        """Add agent ``agent``'s state and input curves, dynamics and bounds.

        Parameters
        ----------
        agent : Agent
            The mission's agent (its model must be in ``VEHICLES``).
        T : float or casadi expression, optional
            Segment duration; None: horizon / K. A casadi expression for a free arrival
            time: the dynamics are then imposed as x_N'(t_j) T = f T, which stays polynomial
            in T.

        Returns
        -------
        AgentVars
            The agent's variables.
        """
        veh = agent_vehicle(agent)
        T = self.T if T is None else T
        ca, opti, K, N = self.ca, self.opti, self.K, self.N
        n, m = len(veh.states), len(veh.inputs)
        X = [opti.variable(N + 1, n) for _ in range(K)]
        U = [opti.variable(N + 1, m) for _ in range(K)]
        start = np.array([float(agent.start.get(s, 0.0)) for s in veh.states])
        opti.subject_to(X[0][0, :].T == start)
        for k in range(K - 1):
            opti.subject_to(X[k][N, :] == X[k + 1][0, :])
            opti.subject_to(U[k][N, :] == U[k + 1][0, :])
            opti.subject_to(X[k][N, 0:2] - X[k][N - 1, 0:2] == X[k + 1][1, 0:2] - X[k + 1][0, 0:2])
        tol = None if self.opt.residual_exponent is None else N ** -self.opt.residual_exponent
        for k in range(K):
            xv, uv, dx = ca.mtimes(self.B, X[k]), ca.mtimes(self.B, U[k]), ca.mtimes(self.dB1, X[k])
            f = ca.horzcat(*veh.rhs([xv[:, i] for i in range(n)], [uv[:, i] for i in range(m)],
                                    veh.params, ca))
            res = dx / T - f if isinstance(T, float) else dx - T * f
            opti.subject_to(res == 0 if tol is None else opti.bounded(-tol, res, tol))
            self.counts["dynamics"] += (N + 1) * n
        self._bounds(agent, veh, X, U)
        xmin, ymin, xmax, ymax = self.m.workspace.bounds()
        for k in range(K):
            opti.subject_to(opti.bounded(xmin, X[k][:, 0], xmax))
            opti.subject_to(opti.bounded(ymin, X[k][:, 1], ymax))
        w_eff = self.opt.effort_weight * max(self.m.objective.weight("effort"), 1e-3)
        for k in range(K):
            self.cost += w_eff * T / (N + 1) * ca.sumsqr(U[k])
            self.cost += self.opt.smooth_weight * ca.sumsqr(U[k][1:, :] - U[k][:-1, :])
        av = AgentVars(agent, veh, X, U)
        self.agents[agent.name] = av
        return av

    def _bounds(self, agent: Agent, veh: Vehicle, X: list, U: list) -> None:
        """Impose the mission's bounds and the model's own on every control point.

        Linear in states/inputs, so they then hold for all t (convex hull property).
        """
        opti = self.opti

        def column(k: int, name: str):
            if name in veh.states:
                return X[k][:, veh.states.index(name)]
            if name in veh.inputs:
                return U[k][:, veh.inputs.index(name)]
            raise StlplanError(f"refine: agent {agent.name} bounds {name!r}, which its "
                               f"model {agent.model} does not have")

        rows = [(b.terms, b.lo, b.hi) for b in agent.state_bounds + agent.input_bounds]
        rows += [(((1.0, name),), lo, hi) for name, (lo, hi) in veh.builtin_bounds.items()]
        for terms, lo, hi in rows:
            for k in range(self.K):
                expr = sum(c * column(k, name) for c, name in terms)
                if math.isfinite(lo):
                    opti.subject_to(expr >= lo)
                if math.isfinite(hi):
                    opti.subject_to(expr <= hi)
                self.counts["bounds"] += self.N + 1

    # -- structure: faces on control points
    def inside(self, pts, a: np.ndarray, b: np.ndarray) -> None:
        """All rows of ``pts`` (casadi (r, 2)) inside {a p <= b} with margin rho.

        Parameters
        ----------
        pts : casadi.MX, shape (r, 2)
            Control points (metres).
        a : numpy.ndarray, shape (f, 2)
            The outward normals of the region's faces.
        b : numpy.ndarray, shape (f,)
            Their offsets (metres), so that the region is ``a p <= b``.
        """
        ca = self.ca
        rows = ca.repmat(ca.DM(b).T, pts.shape[0], 1) - ca.mtimes(pts, ca.DM(a).T)
        self.opti.subject_to(ca.vec(rows) >= self.rho)          # one call for all faces
        self.counts["structure"] += pts.shape[0] * len(b)

    def beyond(self, pts, a: np.ndarray, b: float) -> None:
        """All rows of ``pts`` beyond the face {a p >= b} with margin rho.

        Parameters
        ----------
        pts : casadi.MX, shape (r, 2)
            Control points (metres).
        a : numpy.ndarray, shape (2,)
            The face's normal.
        b : float
            The face's offset (metres).
        """
        self.opti.subject_to(self.ca.mtimes(pts, a) - b >= self.rho)
        self.counts["structure"] += pts.shape[0]

    def separate(self, a: AgentVars, b: AgentVars | np.ndarray, d: float) -> None:
        """Keep ``dist >= d`` for all t between agent a and agent b (or fixed curves b).

        Every Bernstein coefficient of |p_a - p_b|^2 >= d^2. Between two agents the
        difference is lifted into its own variables Q = p_a - p_b (linear rows), so each
        quadratic row touches one pair's 2(N+1) variables: the Lagrangian's Hessian stays
        block-diagonal per pair and casadi's symbolic Jacobian/Hessian need a few dozen
        colours instead of one per position variable of the whole team (measured: 10
        unicycles, setup 4.6 s -> 0.7 s).

        Parameters
        ----------
        a : AgentVars
            The first agent.
        b : AgentVars or numpy.ndarray
            The second agent, or fixed position curves (K, N+1, 2).
        d : float
            The distance (metres).
        """
        for k in range(self.K):
            if isinstance(b, AgentVars):
                diff = self.opti.variable(self.N + 1, 2)
                self.opti.subject_to(diff == a.position(k) - b.position(k))
                self.lifted.append((diff, a.agent.name, b.agent.name, k))
            else:
                diff = a.position(k) - b[k]
            self.opti.subject_to(separation_rows(self.ca, diff, self.N) >= d * d)
            self.counts["separation"] += 2 * self.N + 1

    def solve(self, initial: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[bool, str, float]:
        """Solve with IPOPT from ``initial`` control points.

        Parameters
        ----------
        initial : dict of str to (numpy.ndarray, numpy.ndarray)
            {agent: (X (K, N+1, n), U (K, N+1, m))}.

        Returns
        -------
        bool
            Success.
        str
            IPOPT's return status.
        float
            Seconds.
        """
        for name, (X0, U0) in initial.items():
            av = self.agents[name]
            for k in range(self.K):
                self.opti.set_initial(av.X[k], X0[k])
                self.opti.set_initial(av.U[k], U0[k])
        for Q, a, b, k in self.lifted:
            if a in initial and b in initial:
                self.opti.set_initial(Q, initial[a][0][k][:, 0:2] - initial[b][0][k][:, 0:2])
        self.opti.set_initial(self.rho, 0.0)
        self.opti.minimize(self.cost)
        ipopt: dict[str, int | float | str] = {
            "print_level": 0, "sb": "yes", "max_iter": self.opt.max_iter, "tol": 1e-7,
            "hessian_approximation": self.opt.hessian}
        if self.opt.time_limit is not None:
            ipopt["max_cpu_time"] = float(self.opt.time_limit)
        self.opti.solver("ipopt", {"print_time": False, "expand": self.opt.expand}, ipopt)
        t0 = time.perf_counter()
        try:
            self.sol = self.opti.solve_limited()
        except RuntimeError:          # casadi raises on IPOPT's hard failures
            self.sol = None
        stats = self.opti.stats()
        self.iterations = int(stats.get("iter_count", 0))
        return self.sol is not None and bool(stats.get("success")), \
            str(stats.get("return_status")), \
            time.perf_counter() - t0

    def values(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Return the solved control points of agent ``name``: X (K, N+1, n), U (K, N+1, m).

        Parameters
        ----------
        name : str
            The agent's name.

        Returns
        -------
        tuple of (numpy.ndarray, numpy.ndarray)
            The state and input control points, shapes (K, N+1, n) and (K, N+1, m).
        """
        av = self.agents[name]
        X = np.stack([self.value(x).reshape(self.N + 1, -1) for x in av.X])
        U = np.stack([self.value(u).reshape(self.N + 1, -1) for u in av.U])
        return X, U

    def value(self, expr: Any) -> np.ndarray:
        """Return the solved value of the casadi expression ``expr`` (after ``solve``).

        Parameters
        ----------
        expr : casadi.MX
            An expression of the transcription's variables.

        Returns
        -------
        numpy.ndarray
            Its value at the solution.
        """
        if self.sol is None:
            raise AssertionError("Transcription.value before a solution")   # a caller's bug
        return np.asarray(self.sol.value(expr))


@lru_cache(maxsize=64)
def product_matrix(N: int) -> np.ndarray:
    """Return W ((2N+1), (N+1)^2), which maps two Bernstein polynomials to their product.

    The Bernstein coefficients of a product of two degree-N polynomials with
    coefficients a, b are W vec(a b^T), (ab)_k = sum_{i+j=k} C(N,i) C(N,j) / C(2N,k)
    a_i b_j (Farouki 2012, eq. (9)); row-major vec.

    Parameters
    ----------
    N : int
        The degree of the two factors.

    Returns
    -------
    numpy.ndarray, shape (2N+1, (N+1)**2)
        The product matrix (read-only: it is cached).
    """
    W = np.zeros((2 * N + 1, (N + 1) ** 2))
    for i in range(N + 1):
        for j in range(N + 1):
            W[i + j, i * (N + 1) + j] = math.comb(N, i) * math.comb(N, j) / math.comb(2 * N, i + j)
    W.setflags(write=False)
    return W


def separation_rows(lib, diff, N: int):
    """Return the Bernstein coefficients (degree 2N) of |q(t)|^2, one matrix product.

    For a curve q with control points ``diff`` ((N+1, 2), casadi or numpy): W vec(q q^T)
    (``product_matrix``), no Python loop over coefficients: a (2N+1,) numpy array or
    (2N+1, 1) casadi column.

    Parameters
    ----------
    lib : module
        ``numpy`` or ``casadi``: the library ``diff`` belongs to.
    diff : numpy.ndarray or casadi.MX, shape (N+1, 2)
        The control points of q (metres), e.g. the difference of two agents' positions.
    N : int
        The degree of q.

    Returns
    -------
    numpy.ndarray, shape (2N+1,), or casadi.MX, shape (2N+1, 1)
        The control points of the squared distance |q(t)|^2 (square metres).
    """
    W = product_matrix(N)
    if lib is np:
        q = np.asarray(diff, dtype=float)
        return W @ (q @ q.T).ravel()
    G = lib.mtimes(diff, diff.T)
    return lib.mtimes(lib.sparsify(lib.DM(W)), lib.vec(G.T))     # vec is column-major


# ------------------------------------------------------------------ the reference

def _region_atoms(f: ast.Formula) -> set[tuple[str | None, str, bool]]:
    """Return (agent, region, positive) of every ``in`` atom of ``f`` in negation normal form.

    positive False: it occurs as ``!in``.
    """
    from stlplan.logic.rewrite import nnf
    g = nnf(f)
    neg = {id(h.child) for h in ast.walk(g) if isinstance(h, ast.Not)}
    return {(h.agent, h.region, id(h) not in neg) for h in ast.walk(g)
            if isinstance(h, ast.InRegion)}


def _distance_atoms(f: ast.Formula) -> list[tuple[str, str, float]]:
    """Return (a, b, d) of every ``dist(a, b) >= d`` (or >) atom of ``f`` in negation normal form.

    ``!(dist(a, b) >= d)`` is ``dist(a, b) < d``: not a separation.
    """
    from stlplan.logic.rewrite import nnf
    return [(g.a, g.b, float(g.rhs)) for g in ast.walk(nnf(f))
            if isinstance(g, ast.Dist) and g.op in (">=", ">")]


def _unencoded_atoms(f: ast.Formula) -> list[str]:
    """Return the atoms of ``f`` the NLP has no rows for (not ``in`` or ``dist >=``), as text."""
    from stlplan.logic.printer import to_text
    from stlplan.logic.rewrite import nnf
    out: list[str] = []
    for g in ast.walk(nnf(f)):
        if isinstance(g, (ast.LinPred, ast.Prop)) or (
                isinstance(g, ast.Dist) and g.op not in (">=", ">")):
            text = to_text(g)
            if text not in out:
                out.append(text)
    return out


def _reference(plan: Plan, agent: str, t: np.ndarray) -> np.ndarray:
    """Return the reference plan's position of ``agent`` at times ``t``: (len(t), 2).

    Bezier where it has coefficients, else linear between samples.
    """
    return plan.evaluate(t)[agent][:, :2]


def add_structure(tr: Transcription, mission: Mission, plan: Plan) -> dict[str, int]:
    """Constrain the position control points to the reference plan's discrete structure.

    See the module docstring; returns the counts of the facts kept.

    Parameters
    ----------
    tr : Transcription
        The NLP the constraints are added to.
    mission : Mission
        The mission (its formula's region atoms and its obstacles).
    plan : Plan
        The reference plan whose structure is kept.

    Returns
    -------
    dict of str to int
        The number of (agent, region, segment) facts kept as ``inside`` and ``beyond``,
        and of those left ``free``.

    Raises
    ------
    StlplanError
        If a region the structure needs moves or has doors.
    """
    K, T = tr.K, tr.T
    atoms = _region_atoms(mission.formula)
    counts = {"inside": 0, "beyond": 0, "free": 0}
    for name, av in tr.agents.items():
        regions = {r for a, r, _ in atoms if a == name} | {o.name for o in mission.obstacles}
        for rname in sorted(regions):
            reg = mission.regions[rname]
            # only the polarity the formula uses: an "outside" fact next to an "inside"
            # one would pin their shared joint on the boundary (margin 0)
            pos = any(a == name and r == rname and p for a, r, p in atoms)
            neg = reg.obstacle or any(a == name and r == rname and not p for a, r, p in atoms)
            if reg.velocity is not None or reg.closed is not None:
                raise StlplanError(f"refine: region {rname} moves or has doors; the "
                                   "nonlinear refinement keeps static regions only")
            a_in, b_in = halfplanes(reg.shape)
            a_out, b_out = halfplanes(reg.shape, buffer=av.agent.size, outer=True)
            for k in range(K):
                ref = _reference(plan, name, np.linspace(k * T, (k + 1) * T, REF_SAMPLES + 1))
                pts = av.position(k)
                margin_in = np.min(b_in[None, :] - ref @ a_in.T)
                face_margin = np.min(ref @ a_out.T - b_out[None, :], axis=0)
                j = int(np.argmax(face_margin))
                if margin_in > 0 and pos:
                    tr.inside(pts, a_in, b_in)
                    counts["inside"] += 1
                elif neg and (face_margin[j] > 0 or reg.obstacle):
                    tr.beyond(pts, a_out[j], b_out[j])
                    counts["beyond"] += 1
                else:
                    counts["free"] += 1
            for k in range(K + 1):                      # joints: single instants
                ref = _reference(plan, name, np.array([k * T]))
                pt = av.X[min(k, K - 1)][0 if k < K else tr.N, 0:2]
                if pos and np.min(b_in - a_in @ ref[0]) > 0:
                    tr.inside(pt, a_in, b_in)
    return counts


def _fit(values: np.ndarray, N: int) -> np.ndarray:
    """Fit least-squares control points (N+1, c) to samples ``values`` (S+1, c) of a segment.

    The samples are taken at equidistant times over the segment.
    """
    B = bz.basis(N, np.linspace(0.0, 1.0, len(values)))
    return np.linalg.lstsq(B, values, rcond=None)[0]


def initial_guess(plan: Plan, av: AgentVars, K: int, N: int, T: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Fit control points to the reference plan, as the NLP's initial guess.

    Its columns by name where it has them, else heading from its velocity and (unicycle,
    fixed wing) v, omega from it.

    Parameters
    ----------
    plan : Plan
        The reference plan.
    av : AgentVars
        The agent's variables (its vehicle's state and input names).
    K : int
        The number of segments.
    N : int
        The degree per segment.
    T : float
        The duration of a segment, in time units.

    Returns
    -------
    numpy.ndarray
        X (K, N+1, n).
    numpy.ndarray
        U (K, N+1, m).
    """
    S = 4 * (N + 1)
    t = np.linspace(0.0, K * T, K * S + 1)
    pos = _reference(plan, av.agent.name, t)
    vel = np.gradient(pos, t, axis=0)
    heading = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    th0 = float(av.agent.start.get("theta", heading[0]))
    heading = heading - 2 * np.pi * np.round((heading[0] - th0) / (2 * np.pi))
    ref_tr = next((tr for tr in plan.trajectories if tr.agent == av.agent.name), None)
    derived = {"x": pos[:, 0], "y": pos[:, 1], "theta": heading,
               "v": np.hypot(vel[:, 0], vel[:, 1]), "omega": np.gradient(heading, t),
               "vx": vel[:, 0], "vy": vel[:, 1]}

    def col(name: str, held: bool) -> np.ndarray:
        if name in ("x", "y"):
            return derived[name]
        if ref_tr is not None:
            names = ref_tr.state_names if not held else ref_tr.input_names
            data = ref_tr.states if not held else ref_tr.inputs
            if name in names and len(data):
                tt = ref_tr.times if not held else ref_tr.times[:len(data)]
                return np.interp(t, tt, data[:, names.index(name)])
        if name == "thrust":
            p = av.vehicle.params
            return np.full(len(t), p.get("mass", 1.0) * p.get("g", 9.81))
        return derived.get(name, np.zeros(len(t)))

    xs = np.column_stack([col(s, False) for s in av.vehicle.states])
    us = np.column_stack([col(u, True) for u in av.vehicle.inputs])
    X0 = np.stack([_fit(xs[k * S:(k + 1) * S + 1], N) for k in range(K)])
    U0 = np.stack([_fit(us[k * S:(k + 1) * S + 1], N) for k in range(K)])
    return X0, U0


# ------------------------------------------------------------------ checks

def dense_trajectories(mission: Mission, curves: dict[str, tuple[np.ndarray, np.ndarray]],
                       T: float, S: int) -> tuple[Trajectory, ...]:
    """Dense samples (S per segment and the end) of every agent's state and input curves.

    Parameters
    ----------
    mission : Mission
        The mission (its agents' state and input names).
    curves : dict of str to (numpy.ndarray, numpy.ndarray)
        Agent name -> state and input control points, (K, N+1, n) and (K, N+1, m).
    T : float
        The duration of a segment, in time units.
    S : int
        Samples per segment.

    Returns
    -------
    tuple of Trajectory
        One per agent, K S + 1 samples at period T / S from t = 0 (inputs: one fewer).
    """
    out = []
    for agent in mission.agents:
        X, U = curves[agent.name]
        K = X.shape[0]
        times = np.arange(K * S + 1) * (T / S)
        xs, us = _sample(X, S), _sample(U, S)
        out.append(Trajectory(agent.name, times, agent.states, xs, agent.inputs, us[:-1]))
    return tuple(out)


def dense_per_segment(mission: Mission, T: float) -> int:
    """Return the dense samples per segment of duration T.

    At least the smooth planner's MIN_SAMPLES, and a whole number per mission step when
    T is a multiple of dt (so every time bound of the formula falls on a sample; else a
    grid of T/MIN_SAMPLES).

    Parameters
    ----------
    mission : Mission
        The mission (its step ``dt``, time units).
    T : float
        The duration of a segment, in time units.

    Returns
    -------
    int
        The number of samples per segment.
    """
    from stlplan.smooth.planner import MIN_SAMPLES
    per_dt = T / mission.dt
    if abs(per_dt - round(per_dt)) < 1e-9 and round(per_dt) >= 1:
        s = round(per_dt)
        return s * math.ceil(MIN_SAMPLES / s)
    return MIN_SAMPLES


def _sample(C: np.ndarray, S: int) -> np.ndarray:
    """Sample the piecewise curve C (K, N+1, c) at S samples per segment and the end.

    Joints once: (K S + 1, c).
    """
    K, n1, _ = C.shape
    B = bz.basis(n1 - 1, np.arange(S) / S)
    body = np.einsum("sj,kjc->ksc", B, C).reshape(K * S, -1)
    return np.vstack([body, C[-1, -1][None, :]])


def simulate(vehicle: Vehicle, start: np.ndarray, U: np.ndarray, T: float,
             times: np.ndarray) -> np.ndarray:
    """Integrate the nonlinear model with scipy's ``solve_ivp``, independently of the NLP.

    RK45, rtol 1e-9, from ``start`` under the input curves, at ``times``; independent of
    the NLP's node equations.

    Parameters
    ----------
    vehicle : Vehicle
        The model.
    start : numpy.ndarray
        Initial state (n,).
    U : numpy.ndarray
        Input control points (K, N+1, m) of segments of duration ``T``.
    T : float
        Segment duration (time units).
    times : numpy.ndarray
        Output times.

    Returns
    -------
    numpy.ndarray
        States (len(times), n).
    """
    return simulate_batch(vehicle, np.asarray(start)[None], np.asarray(U)[None], T, times)[0]


def simulate_batch(vehicle: Vehicle, starts: np.ndarray, U: np.ndarray, T: float,
                   times: np.ndarray) -> np.ndarray:
    """Run ``simulate`` for V vehicles of one model at once (one ``solve_ivp``).

    On the stacked state; the model's rhs is evaluated on (n, V) rows: starts (V, n),
    inputs U (V, K, N+1, m) -> states (V, len(times), n). scipy's error norm is the RMS
    over all V n components, so each vehicle's local error is within sqrt(V) times the
    1e-9 tolerances.

    Parameters
    ----------
    vehicle : Vehicle
        The model the V vehicles share.
    starts : numpy.ndarray, shape (V, n)
        The initial states.
    U : numpy.ndarray, shape (V, K, N+1, m)
        The input control points of each vehicle, per segment.
    T : float
        The duration of a segment, in time units.
    times : numpy.ndarray, shape (s,)
        The output times, in time units (increasing, from the start).

    Returns
    -------
    numpy.ndarray, shape (V, s, n)
        The simulated states.

    Raises
    ------
    StlplanError
        If ``solve_ivp`` fails.
    """
    from scipy.integrate import solve_ivp
    V, K, n1, _ = U.shape
    n = starts.shape[1]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        k = min(int(t // T), K - 1)
        b = bz.basis(n1 - 1, [min(max((t - k * T) / T, 0.0), 1.0)])[0]
        u = np.einsum("j,vjm->mv", b, U[:, k])
        return vehicle.f(x.reshape(V, n).T, u).T.ravel()

    sol = solve_ivp(rhs, (times[0], times[-1]), starts.ravel(), t_eval=times, rtol=1e-9,
                    atol=1e-9, max_step=T / 4)
    if not sol.success:
        raise StlplanError(f"refine: the simulation of {vehicle.model} failed: {sol.message}")
    return sol.y.T.reshape(len(times), V, n).transpose(1, 0, 2)


def certify(mission: Mission, coefficients: Mapping[str, np.ndarray], K: int, N: int,
            solver: str = "scip", time_limit: float | None = 30.0) -> tuple[float | None, str]:
    """Certify a lower bound of the continuous-time robustness of fixed position curves.

    By the Bezier MILP encoding (``stlplan.smooth.encode``) with every control point
    fixed. The agents are planned there as planar points (only their positions are
    fixed; bounds are not re-encoded).

    Parameters
    ----------
    mission : Mission
        The mission.
    coefficients : mapping of str to numpy.ndarray
        Position control points (K, N+1, 2) per agent.
    K, N : int
        Segments and degree.
    solver : str, default "scip"
        MILP solver.
    time_limit : float or None, default 30.0
        Solver limit (s).

    Returns
    -------
    float or None
        The certified bound (None: no certificate).
    str
        Empty, or why there is no certificate.
    """
    from stlplan.dynamics.models import resolve_model
    from stlplan.logic.rewrite import nnf
    from stlplan.milp.model import ModelBuilder
    from stlplan.milp.solvers import SolveOptions, solve
    from stlplan.milp.solvers import Status as MStatus
    from stlplan.smooth.encode import BezierEncoder

    params, sig = resolve_model("single_integrator", {"dim": 2})
    points = tuple(replace(a, model="single_integrator", params=params, signature=sig,
                           input_bounds=(), state_bounds=()) for a in mission.agents)
    flat = replace(mission, agents=points)
    mb = ModelBuilder()
    try:
        enc = BezierEncoder(flat, mb, N, K, 0.0, pinned=False)
        rho = enc.root(nnf(flat.formula))
    except StlplanError as exc:
        return None, f"not certified: {exc.message}"
    for name, v in enc.agents.items():
        vals = coefficients[name].ravel()
        mb.add_rows(v.P.ravel()[:, None], 1.0, vals, vals)
    mb.add_cost(np.array([rho]), -1.0)
    result = solve(mb.build(), solver, SolveOptions(time_limit=time_limit))
    if result.x is None or result.status not in (MStatus.OPTIMAL, MStatus.FEASIBLE):
        return None, f"not certified: the certifier MILP ended {result.status.value}"
    return float(result.x[rho]), ""


# ------------------------------------------------------------------ refine

def _segmentation(mission: Mission, plan: Plan, opt: RefineOptions) -> tuple[int, int]:
    if opt.segments is not None:
        K = int(opt.segments)
    elif plan.durations:
        K = len(plan.durations)
    else:
        K = mission.steps
    if opt.degree is not None:
        N = int(opt.degree)
    elif plan.coefficients:
        N = next(iter(plan.coefficients.values())).shape[1] - 1
    else:
        N = 5
    if K < 1:
        raise StlplanError(f"refine: segments must be at least 1, got {K}")
    return K, N


def refine(mission: Mission, plan: Plan, options: Any = None) -> Plan:
    """Re-solve the plan's discrete structure on every agent's nonlinear model (IPOPT).

    The transcription and the three independent checks (dense monitor, MILP certifier,
    ``solve_ivp`` simulation) are described in the module docstring.

    Parameters
    ----------
    mission : Mission
        The mission the reference plan was made for.
    plan : Plan
        The reference plan (a Bezier or sampled plan with trajectories).
    options : RefineOptions or BernsteinOptions, optional
        Transcription and solver options; a ``BernsteinOptions`` carries its time limit
        and solver over (``as_refine_options``). None: the defaults.

    Returns
    -------
    Plan
        Backend ``<plan.backend>+nlp``: dense samples, position coefficients, the dense
        monitor's robustness, the certified bound and the simulation's deviation.

    Raises
    ------
    StlplanError
        If the reference plan has no trajectories.

    References
    ----------
    Cichella, Kaminer et al., "Optimal multi-vehicle motion planning using Bernstein
    approximants", IEEE TAC 2021.
    """
    opt = as_refine_options(options)
    if not plan.trajectories:
        raise StlplanError("refine: the reference plan has no trajectories")
    K0, N = _segmentation(mission, plan, opt)
    tries = (K0,) if opt.segments is not None else (K0, 2 * K0)
    for K in tries:       # a failed local solve is retried once on halved segments
        t0 = time.perf_counter()
        tr = Transcription(mission, K, N, opt)
        for agent in mission.agents:
            tr.add_agent(agent)
        structure = add_structure(tr, mission, plan)
        for a, b, d in _distance_atoms(mission.formula):
            tr.separate(tr.agents[a], tr.agents[b], d)
        initial = {name: initial_guess(plan, av, K, N, tr.T) for name, av in tr.agents.items()}
        build = time.perf_counter() - t0
        ok, status, seconds = tr.solve(initial)
        if ok:
            break
    stats = {"segments": K, "degree": N, **{f"rows_{k}": v for k, v in tr.counts.items()},
             **{f"structure_{k}": v for k, v in structure.items()}}
    report = SolverReport("ipopt", status, None, None, None, build, seconds,
                          int(tr.opti.nx), 0, int(tr.opti.ng))
    notes: tuple[str, ...] = (
        f"nonlinear refinement (casadi/IPOPT) of the {plan.backend} plan: {K} Bezier "
        f"segments of degree {N}, {tr.T:g} time units each"
        + (f" (IPOPT failed on {K0} segments)" if K != K0 else ""),)
    loose = _unencoded_atoms(mission.formula)
    if loose:
        notes += (f"the NLP does not encode {', '.join(loose[:5])}"
                  + (f" and {len(loose) - 5} more" if len(loose) > 5 else "")
                  + ": the refined plan meets them only if its solution happens to (the "
                  "monitor judges it)",)
    if not ok:
        return Plan(mission.name, f"{plan.backend}+nlp", Status.ERROR, report=report,
                    notes=notes + (f"IPOPT ended {status}: no refined plan (a local "
                                   "solver's failure proves nothing about feasibility)",),
                    stats=stats)
    curves = {name: tr.values(name) for name in tr.agents}
    return check_refined(mission, plan.backend, curves, K, N, tr.T, opt, report, notes, stats,
                         float(tr.value(tr.rho)))


def check_refined(mission: Mission, source: str, curves: dict[str, tuple[np.ndarray, np.ndarray]],
                  K: int, N: int, T: float, opt: RefineOptions, report: SolverReport,
                  notes: Sequence[str], stats: dict, margin: float) -> Plan:
    """Build the refined plan with its three independent checks (module docstring).

    Parameters
    ----------
    mission : Mission
        The mission.
    source : str
        The reference plan's backend (the refined plan's backend is ``source + "+nlp"``).
    curves : dict of str to (numpy.ndarray, numpy.ndarray)
        Agent name -> the solved state and input control points, (K, N+1, n) and
        (K, N+1, m).
    K : int
        The number of segments.
    N : int
        The degree per segment.
    T : float
        The duration of a segment, in time units.
    opt : RefineOptions
        The options (``certify``, ``solver``).
    report : SolverReport
        IPOPT's report.
    notes : Sequence of str
        Notes for the plan, the checks' lines are appended.
    stats : dict
        Statistics for the plan, extended with the checks' figures.
    margin : float
        The margin the NLP reached, in metres.

    Returns
    -------
    Plan
        The plan of dense samples, with the dense monitor's ``robustness``, the certified
        bound as ``milp_robustness`` (None when not certified) and ``guarantee``
        continuous when that bound is positive, else sampled.

    Raises
    ------
    RuntimeError
        If the dense monitor is below the certified bound (a bug in the certifier).
    """
    S = dense_per_segment(mission, T)
    trajs = dense_trajectories(mission, curves, T, S)
    plan = Plan(mission.name, f"{source}+nlp", Status.OPTIMAL, trajs, report=report,
                notes=tuple(notes), stats=stats,
                coefficients={n: X[:, :, :2] for n, (X, _) in curves.items()},
                durations=(T,) * K)
    from stlplan.logic.rewrite import next_as_shift
    formula = next_as_shift(mission.formula, mission.dt)   # X is one mission step dt
    dense = robustness(formula, plan.trace(), mission.regions)
    certified, why = (certify(mission, plan.coefficients, K, N, opt.solver)
                      if opt.certify else (None, "not certified (certify off)"))
    if certified is not None and dense < certified - AGREE_TOL:
        raise RuntimeError(f"refine: dense monitor {dense:.9g} below the certified bound "
                           f"{certified:.9g}: a bug in the certifier")
    sim_trajs, deviation, residual = [], 0.0, 0.0
    for tj in trajs:
        av_agent = mission.agent(tj.agent)
        veh = agent_vehicle(av_agent)
        X, U = curves[tj.agent]
        xs = simulate(veh, tj.states[0], U, T, tj.times)
        deviation = max(deviation, float(np.max(np.hypot(*(xs[:, :2] - tj.states[:, :2]).T))))
        dX = _sample(np.einsum("ij,kjc->kic", bz.derivative_matrix(N, T), X), S)
        f = veh.f(tj.states.T, np.vstack([tj.inputs, tj.inputs[-1:]]).T).T   # every sample
        residual = max(residual, float(np.max(np.abs(dX - f))))
        sim_trajs.append(replace(tj, states=xs))
    simulated = robustness(formula, Plan(mission.name, "sim", Status.OPTIMAL,
                                                 tuple(sim_trajs)).trace(), mission.regions)
    stats = dict(stats) | {"dense_samples_per_segment": S, "nlp_margin": margin,
                           "simulated_robustness": simulated, "sim_max_deviation": deviation,
                           "dynamics_residual_dense": residual}
    guarantee = CONTINUOUS if certified is not None and certified > 0 else SAMPLED
    extra = [f"IPOPT {report.status} in {report.solve_seconds:.2f} s (a local optimum of "
             "the NLP with the reference's discrete structure fixed)",
             f"simulation of the nonlinear model under the plan's inputs (solve_ivp): "
             f"deviation <= {deviation:.3g} m, robustness {simulated:.4g}; dynamics "
             f"residual on dense samples {residual:.3g}"]
    if certified is not None:
        # region margins move 1:1 with the position, distances 2:1 (both agents move); a
        # predicate on other signals (velocities...) moves by what the deviation does not say
        lip = 2.0 if any(isinstance(g, ast.Dist) for g in ast.walk(formula)) else 1.0
        other = any(isinstance(g, (ast.LinPred, ast.Prop)) for g in ast.walk(formula))
        vehicle_bound = certified - lip * deviation
        from stlplan.smooth.planner import round_down
        extra.append(f"certified continuous-time robustness of the curves >= "
                     f"{round_down(certified)}"
                     + (f"; of the simulated vehicle >= {round_down(vehicle_bound)}"
                        f" (certified minus {'twice ' if lip == 2 else ''}the deviation)"
                        if vehicle_bound > 0 and not other else ""))
    else:
        extra.append(why)
    return replace(plan, robustness=dense, milp_robustness=certified, stats=stats,
                   notes=plan.notes + tuple(extra), guarantee=guarantee)
