"""Teams of vehicles on Bezier curves: ``plan_team(mission, TeamOptions) -> Plan``.

Issue 16, item 4; the seeds' cooperative missions: Cichella, Kaminer et al., "Optimal
planning strategies for multiple UAV missions"; BeBOT's multi-vehicle examples.

Each agent flies ONE Bezier curve of degree N (every state and input, on its true
nonlinear model: ``stlplan.smooth.nlp.Transcription``) from its start to its goal region
(the one region its requirements ask it to reach), arriving at t_f,i, a decision
variable:

* ``coordinate arrival simultaneous`` (or no coordinate statement): one t_f for all;
* ``coordinate arrival every D``: t_f,i = t_f,0 + i D (declaration order), the seeds'
  "temporal separation"; one row per consecutive pair.

Spatial separation ``dist(a, b) >= d`` holds for all t: with a common t_f, every
Bernstein coefficient of |p_a - p_b|^2 (degree 2N) is >= (d + separation_margin)^2
(2N+1 rows per pair, ``Transcription.separate``, the difference lifted into its own
variables); with staggered arrivals the curves have different time scales, so the rows
are taken at ``separation_samples`` instants instead (the plan then says so), and
certified afterwards either way. Only pairs that can come close get rows: those whose
initial guesses are certified closer than d + ``near``; after the solve every pair
without rows is certified, and any closer than d + margin / 2 gets rows and the NLP is
solved again from the solution (at most ``MAX_ROUNDS`` times).

``mode``: "joint" solves every vehicle in one NLP (jointly optimal, locally); "sequential"
solves them one at a time, each against the curves already planned (BeBOT's approach
for large teams); "auto" is joint up to ``joint_limit`` vehicles. The plan records
which (``stats["team_mode"]``). After its arrival a vehicle's samples hold its arrival
state (its mission is over; the plan goes on to the horizon for the monitor). A vehicle
whose NLP fails is tried again from initial guesses bent to either side; a vehicle that
cannot reach its goal within the horizon at its speed bound proves the mission
infeasible (status infeasible, the vehicle named).

Checks, independent of the NLP (``_check_team``): the monitor on dense samples (the
plan's robustness); the certified minimum distance of every pair over the whole
horizon (hull bounds, then ``distance.curve_curve_distance`` for the pairs that come
close, on the curves split at the arrival times; a held vehicle is a constant curve);
and ``certified_robustness``, a lower bound of the formula's continuous-time robustness
of the stored position curves. The Bezier MILP certifier (``nlp.certify``) does not
apply here: its segments are uniform and C^1, and a team plan's pieces end at the
arrival times, where the velocity jumps to zero.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from stlplan.dynamics.models import _scalar
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.horizon import horizon_steps
from stlplan.logic.rewrite import nnf
from stlplan.logic.robustness import robustness
from stlplan.milp.halfplanes import halfplanes
from stlplan.mission.model import Mission
from stlplan.results import Plan, SolverReport, Trajectory
from stlplan.smooth import bernstein as bz
from stlplan.smooth.distance import _plane_lower, curve_curve_distance
from stlplan.smooth.nlp import (RefineOptions, Transcription, _distance_atoms, _region_atoms,
                                simulate_batch)
from stlplan.smooth.vehicles import agent_vehicle
from stlplan.status import Status

SAMPLED, CONTINUOUS = "sampled", "continuous-time certified"
MAX_ROUNDS = 3          #: NLP solves per group when unrowed pairs come too close
BENDS = (0.0, 0.3, -0.3)  #: initial guesses: straight, then bent left / right (x trip)
AGREE_TOL = 1e-9        #: dense monitor >= certified bound - AGREE_TOL, or a bug
WITNESS_SPLITS = 4      #: stretches per piece tried as witnesses of F (``_Certifier``)


class CertifierBug(RuntimeError):
    """The dense monitor found a team plan below its certified bound: a certifier bug.

    Never reported as a verdict.
    """


@dataclass(frozen=True)
class TeamOptions:
    """Options of the team planner ``plan_team``.

    Parameters
    ----------
    degree : int, default 10
        Degree N of each vehicle's Bezier curve.
    mode : str, default "auto"
        ``"joint"`` (one NLP for all), ``"sequential"`` (one vehicle at a time, against
        the curves already planned) or ``"auto"`` (joint up to ``joint_limit``).
    joint_limit : int, default 12
        Largest team ``"auto"`` plans jointly.
    goal_margin : float, default 0.05
        Depth (metres) inside the goal region at arrival.
    separation_margin : float, default 0.01
        Added (metres) to every required distance in the NLP, so that the certificate
        (tolerance ``tol``) clears it.
    near : float, default 2.0
        Pairs whose initial guesses come within d + ``near`` (metres) get separation rows.
    separation_samples : int, default 40
        Instants of the sampled separation rows (staggered arrivals only).
    time_limit : float or None, default 60.0
        IPOPT wall-clock limit (s) per NLP.
    effort_weight : float, default 1.0
        Weight of the input effort in each NLP's cost.
    time_weight : float, default 0.1
        Weight of the arrival time in each NLP's cost.
    tol : float, default 1e-3
        Tolerance (metres) of the certified minimum distances.
    hessian : str, default "exact"
        IPOPT ``hessian_approximation``: ``"exact"`` or ``"limited-memory"``.
    """

    degree: int = 10
    mode: str = "auto"
    joint_limit: int = 12
    goal_margin: float = 0.05
    separation_margin: float = 0.01
    near: float = 2.0
    separation_samples: int = 40
    time_limit: float | None = 60.0
    effort_weight: float = 1.0
    time_weight: float = 0.1
    tol: float = 1e-3             #: certified-distance tolerance (metres)
    hessian: str = "exact"


def wants_team(mission: Mission) -> bool:
    """Decide whether ``plan --backend bernstein`` plans ``mission`` with ``plan_team``.

    THE routing rule (README "Smooth plans"): several agents and either a ``coordinate
    arrival`` statement (free arrival times: the Bezier MILP's segment grid is fixed), or
    a ``dist(a, b) >= d`` requirement with some agent that is not a planar integrator
    (its separation must hold on its true model). Integrator teams go to the Bezier MILP
    (``encode.EXACT_MODELS``), which encodes dist exactly and certifies it.

    Parameters
    ----------
    mission : Mission
        The mission.

    Returns
    -------
    bool
        True for the team NLP.
    """
    from stlplan.smooth.encode import EXACT_MODELS
    coordinated = mission.network is not None and mission.network.loc is not None and \
        mission.network.coordination.loc is not None
    exact = all(a.model in EXACT_MODELS and a.params.get("dim", 2) == 2
                for a in mission.agents)
    return len(mission.agents) > 1 and (
        coordinated or (bool(_distance_atoms(mission.formula)) and not exact))


def _goals(mission: Mission) -> dict[str, str]:
    """Each agent's goal region: the one region its requirements ask it to be in."""
    atoms = _region_atoms(mission.formula)
    out = {}
    for agent in mission.agents:
        regs = sorted({r for a, r, pos in atoms if a == agent.name and pos})
        if len(regs) != 1:
            raise StlplanError(f"plan_team: agent {agent.name} needs exactly one goal region "
                               f"(an in(...) it must reach), it has {regs or 'none'}",
                               agent.loc)
        out[agent.name] = regs[0]
    return out


def _arrivals(mission: Mission) -> tuple[str, float]:
    c = mission.network.coordination if mission.network is not None else None
    if c is None or c.arrival == "simultaneous":
        return "simultaneous", 0.0
    return "intervals", float(c.interval)


def _separations(mission: Mission) -> dict[tuple[str, str], float]:
    out: dict[tuple[str, str], float] = {}
    for a, b, d in _distance_atoms(mission.formula):
        key = (a, b) if a < b else (b, a)
        out[key] = max(out.get(key, 0.0), d)
    return out


class _Team:
    """One NLP over a subset of the team (all of it: joint; one agent: sequential)."""

    def __init__(self, mission: Mission, names: list[str], opts: TeamOptions,
                 fixed_tf: dict[str, float], interval: float, order: dict[str, int],
                 tf0: float | None = None):
        ropt = RefineOptions(margin=opts.goal_margin, effort_weight=opts.effort_weight,
                             time_limit=opts.time_limit, hessian=opts.hessian)
        self.tr = tr = Transcription(mission, 1, opts.degree, ropt)
        opti = tr.opti
        self.tf: dict[str, Any] = {}
        base = None
        for name in names:
            if name in fixed_tf:
                self.tf[name] = float(fixed_tf[name])
                continue
            if base is None:
                base = opti.variable()
                opti.subject_to(opti.bounded(1e-2, base, mission.horizon
                                             - interval * (len(mission.agents) - 1)))
                opti.set_initial(base, tf0 if tf0 is not None else
                                 _tf_guess(mission, _goals(mission), names, interval, order))
                tr.cost += opts.time_weight * base
                self.base_order = order[name]
            self.tf[name] = base + interval * (order[name] - self.base_order)
        for name in names:
            tr.add_agent(mission.agent(name), T=self.tf[name])

    def solve(self, initial) -> tuple[bool, str, float]:
        return self.tr.solve(initial)

    def tf_value(self, name: str) -> float:
        v = self.tf[name]
        return float(v) if isinstance(v, float) else float(self.tr.value(v))


def _goal_rows(team: _Team, mission: Mission, goals: dict[str, str], names: list[str]) -> None:
    for name in names:
        a, b = halfplanes(mission.regions[goals[name]].shape)
        av = team.tr.agents[name]
        team.tr.inside(av.X[0][team.tr.N, 0:2], a, b)


def _obstacle_rows(team: _Team, mission: Mission, goals: dict[str, str], names: list[str]) -> None:
    """Each obstacle: the face that best separates the straight line start -> goal."""
    for name in names:
        agent = mission.agent(name)
        goal = np.array(mission.regions[goals[name]].shape.polygon.centroid.coords[0])
        start = np.array([agent.start["x"], agent.start["y"]])
        line = start + np.linspace(0, 1, 21)[:, None] * (goal - start)
        for obs in mission.obstacles:
            a, b = halfplanes(obs.shape, buffer=agent.size, outer=True)
            j = int(np.argmax(np.min(line @ a.T - b[None, :], axis=0)))
            team.tr.beyond(team.tr.agents[name].X[0][:, 0:2], a[j], b[j])


def _sym_position(ca, X, N: int, tau):
    """Position at the (symbolic or numeric) curve parameter tau in [0, 1]."""
    # no x**0 terms: casadi differentiates 0**0 into 0 * inf = NaN
    w = [math.comb(N, k) * (tau**k if k else 1.0) * ((1 - tau) ** (N - k) if k < N else 1.0)
         for k in range(N + 1)]
    rows = [X[k, 0:2].reshape(1, 2) if isinstance(X, np.ndarray) else X[k, 0:2]
            for k in range(N + 1)]
    return sum(w[k] * rows[k] for k in range(N + 1))


def _separation(team: _Team, mission: Mission, pairs: dict, names: list[str],
                fixed: dict[str, tuple[np.ndarray, float]], opts: TeamOptions,
                common_tf: bool, order: dict[str, int]) -> None:
    """Add separation rows (distance d + separation_margin) for the given ``pairs``.

    Between the agents of this NLP, and between them and ``fixed`` curves
    {name: (ctrl (N+1, 2), tf)} (module docstring).
    """
    tr, ca, N = team.tr, team.tr.ca, team.tr.N
    for (a, b), d0 in pairs.items():
        d = d0 + opts.separation_margin
        ins = [n for n in (a, b) if n in names]
        if not ins or not all(n in names or n in fixed for n in (a, b)):
            continue
        me, other = ins[0], (b if ins[0] == a else a)
        if common_tf:
            tr.separate(tr.agents[me], tr.agents[other] if other in names
                        else fixed[other][0][None], d)
            continue
        # staggered arrivals: sample along the earlier arrival's curve (parameter s, time
        # s tf_e), the later one at the same instant (parameter s tf_e / tf_l <= 1), then
        # the earlier one held at its goal against the rest of the later one's curve
        def curve(n):
            return (tr.agents[n].X[0], team.tf[n]) if n in names else (fixed[n][0], fixed[n][1])
        early, late = sorted((a, b), key=lambda n: order[n])
        (Pe, tfe), (Pl, tfl) = curve(early), curve(late)

        def at(P, tau):
            if isinstance(P, np.ndarray) and isinstance(tau, float):
                return bz.evaluate(P, [tau])[0].reshape(1, 2)
            return _sym_position(ca, P, N, tau)
        M = opts.separation_samples
        for s in np.linspace(0.0, 1.0, M + 1)[1:]:                 # t = 0: the starts
            tr.opti.subject_to(ca.sumsqr(at(Pe, float(s)) - at(Pl, s * tfe / tfl)) >= d * d)
            r = tfe / tfl + s * (1 - tfe / tfl)
            tr.opti.subject_to(ca.sumsqr(at(Pe, 1.0) - at(Pl, r)) >= d * d)
            tr.counts["separation"] += 2


def _initial(mission: Mission, name: str, goal: str, N: int, tf: float, bend: float = 0.0):
    """Guess a curve: start -> goal centre at constant parameter speed, bowed by ``bend``.

    Bowed sideways by ``bend`` times the trip length at mid-way (0: a straight line),
    heading along the curve.
    """
    agent = mission.agent(name)
    veh = agent_vehicle(agent)
    start = np.array([agent.start.get("x", 0.0), agent.start.get("y", 0.0)])
    end = np.array(mission.regions[goal].shape.polygon.centroid.coords[0])
    s = np.linspace(0, 1, N + 1)[:, None]
    trip = end - start
    normal = np.array([-trip[1], trip[0]])
    pos = start + s * trip + bend * 4 * s * (1 - s) * normal
    tangent = trip + bend * 4 * (1 - 2 * s) * normal            # d pos / d s
    heading = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    th0 = float(agent.start.get("theta", heading[0]))
    heading -= 2 * np.pi * np.round((heading[0] - th0) / (2 * np.pi))
    X = np.zeros((1, N + 1, len(veh.states)))
    X[0, :, :2] = pos
    cols = {"theta": heading, "vx": tangent[:, 0] / tf, "vy": tangent[:, 1] / tf}
    for i, st in enumerate(veh.states[2:], start=2):
        X[0, :, i] = cols.get(st, 0.0)
    U = np.zeros((1, N + 1, len(veh.inputs)))
    if "v" in veh.inputs:
        U[0, :, veh.inputs.index("v")] = np.linalg.norm(tangent, axis=1) / tf
    return X, U


# ------------------------------------------------------------------ pair distances

def _pieces(X: np.ndarray, tf: float, edges: np.ndarray) -> np.ndarray:
    """Split the curve X (N+1, c) on [0, tf], then held, on the common ``edges``.

    Returns (len(edges)-1, N+1, c) control points (de Casteljau, exact).
    """
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        out.append(_restrict(X, tf, lo, hi))
    return np.stack(out)


def _restrict(X: np.ndarray, tf: float, lo: float, hi: float) -> np.ndarray:
    """Restrict the curve X on [0, tf] (held after tf) to [lo, hi]: control points (N+1, c).

    [lo, hi] must not straddle tf (exact de Casteljau subdivision).
    """
    if lo >= tf - 1e-12:
        return np.repeat(X[-1:], len(X), axis=0)
    s0, s1 = lo / tf, min(hi / tf, 1.0)
    left = bz.subdivide(X, s1)[0] if s1 < 1.0 else X
    return bz.subdivide(left, s0 / s1)[1] if s0 > 0 else left


def _pair_lower(pa: np.ndarray, pb: np.ndarray, edges: np.ndarray, d, precise: bool,
                tol: float) -> np.ndarray:
    """Certify lower bounds (..., K) of |a(t) - b(t)| on each piece.

    For pieces pa, pb (..., K, N+1, 2) on ``edges`` (leading axes: pairs, all at once):
    the hull bound of the difference curve (box and plane, ``distance._plane_lower``),
    and where that is below the required d (scalar or (...,)) + 2 tol and ``precise``,
    hulls and subdivision to ``tol`` (``curve_curve_distance``).
    """
    diff = pa - pb
    low = _plane_lower(diff.reshape(-1, *diff.shape[-2:])).reshape(diff.shape[:-2])
    if precise:
        need = np.asarray(d, dtype=float)[..., None] + 2 * tol
        for idx in zip(*np.nonzero(low < need), strict=True):
            k = idx[-1]
            if edges[k + 1] > edges[k]:
                c = curve_curve_distance(pa[idx], pb[idx], tol, edges[k], edges[k + 1])
                low[idx] = max(low[idx], c.lower)
    return low


def _closest(curves: dict[str, tuple[np.ndarray, float]], pairs: dict[tuple[str, str], float],
             horizon: float, precise: bool, tol: float) -> dict[tuple[str, str], float]:
    """Certify the minimum distance over [0, horizon] of each pair of ``curves``.

    ``curves`` {name: (position ctrl (N+1, 2), tf)}; all pairs in one batch on the
    pieces between every arrival time.
    """
    if not pairs:
        return {}
    names = sorted({n for p in pairs for n in p})
    edges = np.unique([0.0, horizon, *[min(curves[n][1], horizon) for n in names]])
    pieces = {n: _pieces(curves[n][0], curves[n][1], edges) for n in names}
    return {p: float(v.min()) for p, v in _pairs_lower(pieces, pairs, edges, precise,
                                                       tol).items()}


def _pairs_lower(pieces: dict[str, np.ndarray], pairs: dict[tuple[str, str], float],
                 edges: np.ndarray, precise: bool, tol: float) -> dict[tuple[str, str], np.ndarray]:
    """``_pair_lower`` for every pair {(a, b): d} at once: {(a, b): (K,)}."""
    keys = list(pairs)
    if not keys:
        return {}
    low = _pair_lower(np.stack([pieces[a] for a, _ in keys]),
                      np.stack([pieces[b] for _, b in keys]), edges,
                      np.array([pairs[p] for p in keys]), precise, tol)
    return dict(zip(keys, low, strict=True))


# ------------------------------------------------------------------ planning

def _unreachable(mission: Mission, goals: dict[str, str], interval: float,
                 order: dict[str, int]) -> list[str]:
    """List the vehicles that no trajectory within their speed bound brings to their goal in time.

    The straight-line distance to the region over the speed bound exceeds the latest
    arrival the horizon allows (the mission's, minus the later arrivals' intervals). A
    proof of infeasibility of the mission; empty when none.
    """
    out = []
    n = len(mission.agents)
    required = _must_visit(nnf(mission.formula))
    for name, goal in goals.items():
        vmax = _speed_bound(mission, name)
        region = mission.regions[goal]
        # only a goal every satisfying run must enter proves anything (not one side of an
        # `|`), and only a region that stays where it is at t = 0
        if vmax is None or (name, goal) not in required or region.velocity is not None:
            continue
        a = mission.agent(name)
        # to the region as the formula has it (``in(a, G + 2)``: grown), exact for circles
        gap = max(0.0, -float(region.signed_distance(
            np.array([[a.start["x"], a.start["y"]]]), np.zeros(1),
            required[(name, goal)])[0]))
        latest = mission.horizon - interval * (n - 1 - order[name])
        if gap > vmax * latest + 1e-9:
            need = f"needs {gap / vmax:.4g} time units" if vmax > 0 else "cannot move"
            out.append(f"vehicle {name} cannot reach {goal}: {gap:.4g} m away at speed "
                       f"<= {vmax:g} {need}, the horizon leaves {latest:g}")
    return out


def _must_visit(f: ast.Formula) -> dict[tuple[str | None, str], float]:
    """Return the (agent, region) pairs every run satisfying ``f`` (NNF) is inside at some instant.

    With the largest buffer of the ``in`` atoms that require it (the most generous region).
    ``&``: either side's; ``|``: both sides'; F, G, X, and the right side of U: the
    operand's; release and negations: none.
    """
    match f:
        case ast.InRegion(region, agent, buffer):
            return {(agent, region): buffer}
        case ast.And(args):
            out: dict[tuple[str | None, str], float] = {}
            for g in args:
                for k, b in _must_visit(g).items():
                    out[k] = max(out.get(k, -math.inf), b)
            return out
        case ast.Or(args):
            sides = [_must_visit(g) for g in args]
            if not sides:
                return {}
            keys = set(sides[0]).intersection(*sides[1:])
            return {k: max(s[k] for s in sides) for k in keys}
        case ast.Eventually(_, c) | ast.Always(_, c) | ast.Next(c) | ast.Until(_, _, c):
            return _must_visit(c)
    return {}


def _speed_bound(mission: Mission, name: str) -> float | None:
    """Return the most the vehicle's speed can be, or None when the model has no bound.

    A fixed wing's airspeed, a unicycle's bound on v.
    """
    agent = mission.agent(name)
    if agent.model == "fixed_wing":
        return _scalar(agent.params, "speed")
    if agent.model == "unicycle":
        for b in agent.input_bounds:
            if [n for _, n in b.terms] == ["v"]:
                c = abs(b.terms[0][0])
                bound = max(abs(b.lo), abs(b.hi)) / c
                if math.isfinite(bound):
                    return bound
    return None


@dataclass
class _Solved:
    """One group's solution and what solving it cost.

    Curves {name: (X, U)}, arrival times, IPOPT's status, the seconds in IPOPT, the row
    counts of the last NLP and its separation pairs.
    """

    curves: dict[str, tuple[np.ndarray, np.ndarray]]
    tfs: dict[str, float]
    ok: bool
    status: str
    seconds: float
    rows: dict[str, int]
    rowed: int


def _solve_group(mission: Mission, group: list[str], goals, pairs, opts: TeamOptions,
                 fixed_tf: dict[str, float], interval: float, order: dict[str, int],
                 planned: dict[str, tuple[np.ndarray, float]], common: bool,
                 t_first: float, by_name: dict[str, list[tuple[str, str]]]) -> _Solved:
    """Solve the NLP of ``group`` against the ``planned`` curves {name: (ctrl, tf)}.

    Initial guesses straight, then bent (``BENDS``); rows for the pairs that can come
    close, more rows and a warm re-solve when an unrowed pair comes closer than allowed.
    """
    relevant = {p: pairs[p] for n in group for p in by_name.get(n, ())
                if all(x in group or x in planned for x in p)}
    guess_tf = {n: fixed_tf.get(n, t_first + interval * order[n]) for n in group}
    seconds, status = 0.0, "not solved"
    for bend in BENDS:
        initial = {n: _initial(mission, n, goals[n], opts.degree, guess_tf[n], bend)
                   for n in group}
        guess = planned | {n: (initial[n][0][0, :, :2], guess_tf[n]) for n in group}
        near = _closest(guess, relevant, mission.horizon, False, opts.tol)
        rowed = {p: d for p, d in relevant.items() if near[p] < d + opts.near}
        tf0 = None
        for _ in range(MAX_ROUNDS):
            team = _Team(mission, group, opts, fixed_tf, interval, order, tf0)
            _goal_rows(team, mission, goals, group)
            _obstacle_rows(team, mission, goals, group)
            _separation(team, mission, rowed, group, planned, opts, common, order)
            ok, status, secs = team.solve(initial)
            seconds += secs
            if not ok:
                break
            sol = {n: team.tr.values(n) for n in group}
            tfs = {n: team.tf_value(n) for n in group}
            pos = planned | {n: (sol[n][0][0, :, :2], tfs[n]) for n in group}
            rest = {p: d for p, d in relevant.items() if p not in rowed}
            got = _closest(pos, rest, mission.horizon, True, opts.tol)
            close = {p: d for p, d in rest.items()
                     if got[p] < d + opts.separation_margin / 2}
            if not close:
                return _Solved(sol, tfs, True, status, seconds, dict(team.tr.counts),
                               len(rowed))
            rowed |= close
            free = [n for n in group if n not in fixed_tf]
            initial, tf0 = sol, (tfs[free[0]] if free else None)
        else:
            status = f"{status}, but pairs without rows stayed too close after {MAX_ROUNDS} solves"
    return _Solved({}, {}, False, status, seconds, {}, 0)


def plan_team(mission: Mission, options: TeamOptions | None = None) -> Plan:
    """Plan the team of ``mission``: one Bezier curve per vehicle on its nonlinear model.

    Separation and arrival coordination, the joint/sequential modes and the checks
    independent of the NLP are described in the module docstring.

    Parameters
    ----------
    mission : Mission
        A mission of several agents, each with one goal region (``wants_team``).
    options : TeamOptions, optional
        Degree, mode, margins and limits; None: the defaults.

    Returns
    -------
    Plan
        Backend ``"bernstein-team"``: dense samples, the dense monitor's robustness,
        the certified pairwise distances and ``certified_robustness``; status
        infeasible (with the vehicle named) when a vehicle cannot reach its goal
        within the horizon at its speed bound.

    Raises
    ------
    StlplanError
        If ``options.mode`` is not auto, joint or sequential.

    References
    ----------
    Cichella, Kaminer et al., "Optimal planning strategies for multiple UAV missions"
    (temporal and spatial separation by Bernstein coefficients).
    """
    opts = options or TeamOptions()
    if opts.mode not in ("auto", "joint", "sequential"):
        raise StlplanError(f"plan_team: mode must be auto, joint or sequential, got {opts.mode!r}")
    goals, pairs = _goals(mission), _separations(mission)
    arrival, interval = _arrivals(mission)
    names = [a.name for a in mission.agents]
    order = {n: i for i, n in enumerate(names)}
    mode = opts.mode if opts.mode != "auto" else (
        "joint" if len(names) <= opts.joint_limit else "sequential")
    common = arrival == "simultaneous"
    t0 = time.perf_counter()
    unreachable = _unreachable(mission, goals, 0.0, order)     # the formula's own horizon
    if unreachable:
        return Plan(mission.name, "bernstein-team", Status.INFEASIBLE, notes=tuple(
            unreachable) + ("proved by distance over speed: no trajectory satisfies the "
                            "mission",), stats={"team_mode": mode})
    late = _unreachable(mission, goals, interval, order) if interval else []
    if late:     # only the arrival schedule is impossible: the formula itself may hold
        return Plan(mission.name, "bernstein-team", Status.ERROR, notes=tuple(late) + (
            f"the arrival schedule (every {interval:g}) leaves too little time; no team plan "
            "with it (this does not prove that no trajectory satisfies the formula)",),
            stats={"team_mode": mode})
    if mode == "joint":
        groups = [names]
    else:
        if common:   # the longest trip first: it sets the common arrival time
            names = sorted(names, key=lambda n: -_trip(mission, n, goals[n]))
        groups = [[n] for n in names]
    t_first = _tf_guess(mission, goals, names, interval, order)
    by_name: dict[str, list[tuple[str, str]]] = {}
    for p in pairs:
        for n in p:
            by_name.setdefault(n, []).append(p)
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    planned: dict[str, tuple[np.ndarray, float]] = {}
    tfs: dict[str, float] = {}
    solve_s, statuses, rowed = 0.0, [], 0
    rows = {"separation": 0, "dynamics": 0, "structure": 0, "bounds": 0}
    for group in groups:
        fixed_tf = {}
        if tfs and common:
            fixed_tf = {n: next(iter(tfs.values())) for n in group}
        elif tfs:
            lead = min(tfs, key=lambda n: order[n])
            fixed_tf = {n: tfs[lead] + interval * (order[n] - order[lead]) for n in group}
        got = _solve_group(mission, group, goals, pairs, opts, fixed_tf, interval, order,
                           planned, common, t_first, by_name)
        solve_s += got.seconds
        statuses.append(got.status)
        if not got.ok:
            done = f" ({len(curves)} planned before)" if mode == "sequential" else ""
            return Plan(mission.name, "bernstein-team", Status.ERROR, notes=(
                f"team planning ({mode}): IPOPT ended {got.status} for {', '.join(group)} "
                f"from {len(BENDS)} initial guesses{done}; no plan (a local solver's failure "
                "proves nothing about feasibility)",), stats={"team_mode": mode})
        for k, v in got.rows.items():
            rows[k] += v
        rowed += got.rowed
        curves |= got.curves
        tfs |= got.tfs
        planned |= {n: (got.curves[n][0][0, :, :2], got.tfs[n]) for n in group}
    report = SolverReport("ipopt", statuses[-1], None, None, None,
                          time.perf_counter() - t0 - solve_s, solve_s, 0, 0, sum(rows.values()))
    rows["separated_pairs"] = rowed
    return _check_team(mission, curves, tfs, pairs, opts, mode, arrival, interval, report, rows)


def _speed(mission: Mission, name: str) -> float:
    """Return a speed to guess arrival times by: the speed bound (1 when there is none)."""
    v = _speed_bound(mission, name)
    return 1.0 if v is None else v


def _tf_guess(mission: Mission, goals: dict[str, str], names: list[str], interval: float,
              order: dict[str, int]) -> float:
    """Return the first arrival time at which every trip is possible at its speed (straight)."""
    need = max(_trip(mission, n, goals[n]) / _speed(mission, n) - interval * order[n]
               for n in names)
    top = mission.horizon - interval * (len(mission.agents) - 1)
    return float(min(max(need * 1.1, 1e-2), top))


def _trip(mission: Mission, name: str, goal: str) -> float:
    a = mission.agent(name)
    c = np.array(mission.regions[goal].shape.polygon.centroid.coords[0])
    return float(np.hypot(a.start["x"] - c[0], a.start["y"] - c[1]))


# ------------------------------------------------------------------ checks

class _NotCertified(Exception):
    """The formula has a construct ``certified_robustness`` does not bound."""


class _Certifier:
    """Bound below the continuous-time robustness of NNF formulas over Bezier position curves.

    On [lo, hi], over piecewise Bezier position curves (``certified_robustness``).
    """

    def __init__(self, mission: Mission, coeffs: dict[str, np.ndarray], edges: np.ndarray,
                 h: float, pair_bounds: dict[tuple[str, str], np.ndarray], tol: float):
        self.m, self.c, self.e, self.h, self.tol = mission, coeffs, edges, h, tol
        self.pairs = pair_bounds
        self.end = float(edges[-1])
        self.memo: dict[tuple[int, float, float], float] = {}

    def bound(self, f: ast.Formula, lo: float, hi: float) -> float:
        key = (id(f), lo, hi)
        if key not in self.memo:
            self.memo[key] = self._bound(f, lo, hi)
        return self.memo[key]

    def _covering(self, lo: float, hi: float) -> list[tuple[int, float, float]]:
        """(piece k, lo_k, hi_k): the pieces that cover [lo, hi], clipped to it."""
        e = self.e
        if hi <= lo:
            k = min(int(np.searchsorted(e, lo, side="right")) - 1, len(e) - 2)
            return [(max(k, 0), lo, lo)]
        ks = np.flatnonzero((e[:-1] < hi) & (e[1:] > lo))
        return [(int(k), max(e[k], lo), min(e[k + 1], hi)) for k in ks]

    def _bound(self, f: ast.Formula, lo: float, hi: float) -> float:
        match f:
            case ast.Const(v):
                return math.inf if v else -math.inf
            case ast.And(args):
                return min((self.bound(a, lo, hi) for a in args), default=math.inf)
            case ast.Or(args):
                return max((self.bound(a, lo, hi) for a in args), default=-math.inf)
            case ast.Always(i, c):
                wlo, whi = lo + i.lo, self._window_end(i, c, hi)
                if wlo > whi + 1e-12:
                    return math.inf              # the monitor's +inf fill past the end
                return min(self.bound(c, a, b) for _, a, b in self._covering(wlo, whi))
            case ast.Eventually(i, c):
                return self._eventually(i, c, lo, hi, 0)
            case ast.InRegion() | ast.Dist():
                return self._atom(f, f, lo, hi)
            case ast.Not(ast.InRegion() as g):
                return self._atom(f, g, lo, hi)
        raise _NotCertified(f"{type(f).__name__} is not bounded on team plans")

    def _window_end(self, i: ast.Interval, c: ast.Formula, hi: float) -> float:
        """Return where a window from time ``hi`` ends.

        ``hi + b``, or for an unbounded operator the last instant at which the operand's own
        horizon fits (the monitor's rule).
        """
        if i.bounded:
            return min(hi + i.hi, self.end)
        return self.end - horizon_steps(c, self.m.dt) * self.m.dt

    def _eventually(self, i: ast.Interval, c: ast.Formula, lo: float, hi: float,
                    depth: int) -> float:
        """Bound F: a witness instant s in every window [t + a, t + b], t in [lo, hi].

        That is s in [hi + a, lo + b]; only sample instants count as witnesses (so the bound
        holds for the sampled monitor too). [lo, hi] is halved when that is empty.
        """
        wlo, whi = hi + i.lo, self._window_end(i, c, lo)
        if wlo > whi + 1e-12:
            if hi - lo > 1e-9 and depth < 8:
                mid = 0.5 * (lo + hi)
                return min(self._eventually(i, c, lo, mid, depth + 1),
                           self._eventually(i, c, mid, hi, depth + 1))
            return -math.inf
        best = -math.inf
        for _, a, b in self._covering(wlo, whi):
            a, b = math.ceil(a / self.h - 1e-9) * self.h, math.floor(b / self.h + 1e-9) * self.h
            if a > b + 1e-12:
                continue
            # witnesses: the piece's first and last sample instants and the stretches of
            # WITNESS_SPLITS equal parts of it (one instant suffices; stretches are
            # bounded as a whole, so shorter ones are less conservative)
            cuts = np.unique(np.round(np.linspace(a, max(a, b), WITNESS_SPLITS + 1)
                                      / self.h)) * self.h          # on the sample grid
            spans = [(a, a), (b, b)] + list(zip(cuts[:-1], cuts[1:], strict=True))
            best = max(best, max(self.bound(c, float(u), float(max(u, v))) for u, v in spans))
        return best

    def _points(self, agent: str, lo: float, hi: float) -> tuple[np.ndarray, int]:
        """Control points of ``agent``'s curve on [lo, hi] (inside one piece)."""
        k, _, _ = self._covering(lo, hi)[0]
        P, a, b = self.c[agent][k], self.e[k], self.e[k + 1]
        if lo <= a and hi >= b:
            return P, k
        if hi <= lo:
            return bz.evaluate(P, [lo], a, b), k
        return _restrict(P, 1.0, (lo - a) / (b - a), (hi - a) / (b - a)), k

    def _atom(self, f: ast.Formula, g, lo: float, hi: float) -> float:
        if isinstance(g, ast.Dist):
            if g.op not in (">=", ">"):
                raise _NotCertified(f"dist(...) {g.op} is not bounded on team plans")
            pa, k = self._points(g.a, lo, hi)
            pb, _ = self._points(g.b, lo, hi)
            if pa.shape == self.c[g.a][k].shape and lo <= self.e[k] and hi >= self.e[k + 1]:
                key = (g.a, g.b) if (g.a, g.b) in self.pairs else (g.b, g.a)
                return float(self.pairs[key][k]) - g.rhs
            low = _pair_lower(pa[None], pb[None], np.array([lo, max(hi, lo + 1e-12)]),
                              g.rhs, hi > lo, self.tol)
            return float(low[0]) - g.rhs
        region = self.m.regions[g.region]
        if region.velocity is not None or region.closed is not None:
            raise _NotCertified(f"region {g.region} moves or has doors")
        inside = f is g
        A, B = halfplanes(region.shape, g.buffer, outer=not inside)
        pts, _ = self._points(g.agent, lo, hi)
        margins = pts @ A.T - B[None, :]                  # (points, faces): a p - b
        if not inside:
            return float(np.max(np.min(margins, axis=0)))
        inner = float(np.min(-margins))
        if inner >= 0:
            return inner
        # a control point outside: the polyhedral margin is no lower bound there (the
        # distance to a corner exceeds every face's); the distance to the convex region
        # is convex, so on the hull it is at most its largest value at a control point
        sd = region.signed_distance(pts, np.zeros(len(pts)), g.buffer)
        return float(min(0.0, np.min(sd)))


def certified_robustness(mission: Mission, coeffs: dict[str, np.ndarray], edges: np.ndarray,
                         h: float, pair_bounds: dict[tuple[str, str], np.ndarray],
                         tol: float = 1e-3) -> tuple[float | None, str]:
    """Bound below the robustness of ``mission.formula`` at t = 0 over Bezier position curves.

    Both in continuous time and on any sample grid of period ``h``. Atoms on a piece (or
    part of one, by exact subdivision), as the Bezier MILP encodes them
    (``stlplan.smooth.encode``): ``in(R)`` the least polyhedral margin of the control
    points inside R's faces (``halfplanes``, inscribed for circles), ``!in(R)`` the best
    single face with every control point beyond it (circumscribed), affine margins being
    Bezier polynomials whose values lie between their control points'; ``dist(a, b) >=
    d`` the certified distance minus d. ``&``/``|``: min/max; ``G``: the least bound over
    the pieces its windows touch; ``F``: the best bound over sample instants in every
    window.

    Parameters
    ----------
    mission : Mission
        The mission.
    coeffs : dict of str to numpy.ndarray
        Position control points (K, N+1, 2) per agent, on the pieces between ``edges``.
    edges : numpy.ndarray
        The K+1 piece boundaries (time units).
    h : float
        Sample period (time units) of the grids the bound also holds on.
    pair_bounds : dict of (str, str) to numpy.ndarray
        Certified lower bounds (K,) of each pair's distance per piece (metres).
    tol : float, default 1e-3
        Tolerance (metres) of the certified distances.

    Returns
    -------
    float or None
        The bound; None for a construct it does not bound (until, next, predicates on
        other signals, moving regions).
    str
        Empty, or why there is no bound.
    """
    try:
        cert = _Certifier(mission, coeffs, edges, h, pair_bounds, tol)
        return cert.bound(nnf(mission.formula), 0.0, 0.0), ""
    except _NotCertified as exc:
        return None, f"not certified: {exc}"


def _simulated_deviation(mission: Mission, curves, tfs, trajs) -> tuple[float, float]:
    """Return the largest |simulated - planned position|: up to the arrivals, and over the horizon.

    The nonlinear model integrated (``nlp.simulate_batch``, the vehicles of one model and
    arrival time together) under the plan's input curves up to each vehicle's arrival,
    then on from its simulated arrival state under the plan's inputs there (zero),
    against the arrival state the plan holds: a unicycle stops, a fixed wing flies on.
    """
    groups: dict[tuple, list] = {}
    for tj in trajs:
        veh = agent_vehicle(mission.agent(tj.agent))
        key = (veh.model, tuple(sorted(veh.params.items())), veh.states, tfs[tj.agent])
        groups.setdefault(key, []).append((veh, tj))
    flight = held = 0.0
    for (_, _, _, tf), members in groups.items():
        veh, times = members[0][0], members[0][1].times
        flying = times <= tf
        fly_t = times[flying] if times[flying][-1] >= tf else np.append(times[flying], tf)
        starts = np.stack([curves[tj.agent][0][0, 0] for _, tj in members])
        U = np.stack([curves[tj.agent][1] for _, tj in members])
        xs = simulate_batch(veh, starts, U, tf, fly_t)
        planned = np.stack([tj.states[flying, :2] for _, tj in members])
        flight = max(flight, float(np.max(np.linalg.norm(xs[:, :int(flying.sum()), :2]
                                                         - planned, axis=2))))
        later = times[~flying]
        if len(later):
            zero = np.zeros((len(members), 1, 2, len(veh.inputs)))
            after = simulate_batch(veh, xs[:, -1], zero, float(later[-1]),
                                   np.concatenate([[tf], later]))[:, 1:]
            kept = np.stack([tj.states[~flying, :2] for _, tj in members])
            held = max(held, float(np.max(np.linalg.norm(after[:, :, :2] - kept, axis=2))))
    return flight, max(flight, held)


def _check_team(mission: Mission, curves, tfs, pairs, opts: TeamOptions, mode: str,
                arrival: str, interval: float, report: SolverReport, rows: dict) -> Plan:
    """Check a team plan independently of the NLP (module docstring).

    Dense monitor, certified pair distances, certified robustness (the guarantee),
    simulation.
    """
    from stlplan.smooth.planner import MIN_SAMPLES
    edges = np.unique(np.concatenate([[0.0, mission.horizon], [min(t, mission.horizon)
                                                               for t in tfs.values()]]))
    coeffs = {n: _pieces(X[0, :, :2], tfs[n], edges) for n, (X, _) in curves.items()}
    h = mission.dt / math.ceil(MIN_SAMPLES * mission.dt / max(min(np.diff(edges)), mission.dt))
    times = np.arange(round(mission.horizon / h) + 1) * h
    trajs = []
    for agent in mission.agents:
        X, U = curves[agent.name]
        tf = tfs[agent.name]
        tau = np.clip(times / tf, 0.0, 1.0)
        xs = bz.evaluate(X[0], tau)
        us = np.where((times < tf)[:, None], bz.evaluate(U[0], tau), 0.0)[:-1]
        trajs.append(Trajectory(agent.name, times, agent.states, xs, agent.inputs, us))
    flight, deviation = _simulated_deviation(mission, curves, tfs, trajs)
    pair_bounds = _pairs_lower(coeffs, pairs, edges, True, opts.tol)
    sep = {p: float(v.min()) for p, v in pair_bounds.items()}
    worst = min((sep[p] - d for p, d in pairs.items()), default=math.inf)
    plan = Plan(mission.name, "bernstein-team", Status.OPTIMAL, tuple(trajs), report=report,
                coefficients=coeffs, durations=tuple(float(x) for x in np.diff(edges)))
    from stlplan.logic.rewrite import next_as_shift
    dense = robustness(next_as_shift(mission.formula, mission.dt), plan.trace(),
                       mission.regions)     # X is one mission step dt on the dense trace
    certified, why = certified_robustness(mission, coeffs, edges, h, pair_bounds, opts.tol)
    if certified is not None and dense < certified - AGREE_TOL:
        raise CertifierBug(f"plan_team: the dense monitor gives robustness {dense:.9g} below "
                           f"the certified bound {certified:.9g} (mission {mission.name}): "
                           "a bug in the certifier")
    # the guarantee is about the curves; it is given only when the vehicles, simulated
    # under the plan's inputs, keep it too: a distance moves by both agents' deviations
    flown = certified is not None and certified > 2 * flight
    guarantee = CONTINUOUS if certified is not None and certified > 0 and flown else SAMPLED
    notes = _team_notes(curves, tfs, pairs, sep, opts, mode, arrival, interval, flight,
                        deviation, certified, why)
    if certified is not None and certified > 0 and not flown:
        notes.append(f"no continuous-time guarantee: the vehicles simulated under the plan's "
                     f"inputs stray up to {flight:.3g} m from the curves before arriving, "
                     f"more than half the certified robustness {certified:.3g}")
    stats = {"team_mode": mode, "vehicles": len(curves), "sim_max_deviation": deviation,
             "sim_max_deviation_flight": flight,
             "certified_separation_margin": worst if math.isfinite(worst) else 0.0,
             "dense_samples_per_segment": int(round(min(np.diff(edges)) / h)),
             **({"certified_robustness": certified} if certified is not None else {}),
             **{f"arrival_{n}": t for n, t in tfs.items()},
             **{f"rows_{k}": v for k, v in rows.items()}}
    return replace(plan, robustness=dense, milp_robustness=certified, guarantee=guarantee,
                   notes=tuple(notes), stats=stats)


def _team_notes(curves, tfs, pairs, sep, opts: TeamOptions, mode: str, arrival: str,
                interval: float, flight: float, deviation: float, certified: float | None,
                why: str) -> list[str]:
    from stlplan.smooth.planner import round_down
    how = "one NLP" if mode == "joint" else \
        "one NLP per vehicle, each against the curves already planned"
    sep_rows = ("Bernstein coefficients of the squared distance (all t)"
                if arrival == "simultaneous" else f"{opts.separation_samples} sampled instants")
    shown = list(tfs.items())[:10]
    notes = [f"team of {len(curves)} planned {mode} ({how}), "
             f"arrival {arrival}" + (f" every {interval:g}" if arrival == "intervals" else "")
             + ": arrival times " + ", ".join(f"{n} {t:.3f}" for n, t in shown)
             + (", ..." if len(tfs) > len(shown) else ""),
             "after its arrival a vehicle's samples hold its arrival state",
             f"separation rows: {sep_rows}, for the pairs whose curves can come within "
             f"{opts.near:g} m of the required distance (the others certified after the solve)"]
    closest = sorted(sep, key=lambda p: sep[p] - pairs[p])[:10]
    notes += [f"certified distance {a}-{b} >= {round_down(sep[(a, b)])} m (required "
              f"{pairs[(a, b)]:g})" for a, b in closest]
    if len(sep) > len(closest):
        notes.append(f"... and {len(sep) - len(closest)} more pairs, each further from its "
                     "required distance")
    if certified is None:
        notes.append(why)
    else:
        notes.append(f"certified continuous-time robustness of the stored position curves "
                     f">= {round_down(certified)} (control points, polyhedral margins, certified "
                     "distances)" + ("" if certified > 0 else ": not positive, so the plan "
                                     "is only checked on samples"))
    bound = "" if certified is None else (
        f"; the vehicles' robustness is then >= {round_down(certified - 2 * deviation)} (certified "
        "minus twice the deviation: region margins move 1:1, distances 2:1 with it)"
        if certified - 2 * deviation > 0 else "; no bound for the vehicles themselves: "
        "the certified robustness does not exceed twice the deviation")
    after = "" if deviation <= flight else (
        f" up to the arrivals, {deviation:.3g} m over the horizon (after its arrival a "
        "vehicle under the plan's inputs there, zero, leaves the arrival state the plan "
        "holds: a fixed wing flies on at its airspeed, an integrator coasts)")
    notes.append("the guarantee is about the position curves the plan stores; simulation of "
                 f"the nonlinear models under the plan's inputs (solve_ivp): deviation <= "
                 f"{flight:.3g} m" + after + bound)
    return notes
