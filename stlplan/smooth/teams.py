"""Teams of vehicles on Bezier curves: ``plan_team(mission, TeamOptions) -> Plan``
(issue 16, item 4; the seeds' cooperative missions: Cichella, Kaminer et al., "Optimal
planning strategies for multiple UAV missions"; BeBOT's multi-vehicle examples).

Each agent flies ONE Bezier curve of degree N (every state and input, on its true
nonlinear model: ``stlplan.smooth.nlp.Transcription``) from its start to its goal region
(the one region its requirements ask it to reach), arriving at t_f,i, a decision
variable:

* ``coordinate arrival simultaneous`` (or no coordinate statement): one t_f for all;
* ``coordinate arrival every D``: t_f,i = t_f,0 + i D (declaration order), the seeds'
  "temporal separation"; one row per consecutive pair.

Spatial separation ``dist(a, b) >= d`` holds for all t: with a common t_f, every
Bernstein coefficient of |p_a - p_b|^2 (degree 2N) is >= d^2 (2N+1 rows per pair,
``nlp.separation_rows``); with staggered arrivals the curves have different time
scales, so the rows are taken at ``separation_samples`` instants instead (the plan
then says so), and certified afterwards either way.

``mode``: "joint" solves every vehicle in one NLP (jointly optimal, locally); "sequential"
solves them one at a time, each against the curves already planned (BeBOT's approach
for large teams); "auto" is joint up to ``joint_limit`` vehicles. The plan records
which (``stats["team_mode"]``). After its arrival a vehicle's samples hold its arrival
state (its mission is over; the plan goes on to the horizon for the monitor).

Checks, independent of the NLP: the monitor on dense samples (the plan's robustness);
the certified minimum distance of every pair over the whole horizon
(``distance.curve_curve_distance`` on the curves split at the arrival times; a held
vehicle is a constant curve), reported beside the required d.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic.robustness import robustness
from stlplan.milp.halfplanes import halfplanes
from stlplan.mission.model import Mission
from stlplan.results import Plan, SolverReport, Trajectory
from stlplan.smooth import bernstein as bz
from stlplan.smooth.distance import curve_curve_distance
from stlplan.smooth.nlp import (RefineOptions, Transcription, _distance_atoms, _region_atoms,
                                separation_rows, simulate)
from stlplan.smooth.vehicles import agent_vehicle
from stlplan.status import Status

SAMPLED, CONTINUOUS = "sampled", "continuous-time certified"


@dataclass(frozen=True)
class TeamOptions:
    """``degree`` N of each vehicle's curve; ``mode`` joint | sequential | auto;
    ``joint_limit``: auto plans jointly up to this many vehicles; ``goal_margin``
    (metres) inside the goal at arrival; ``separation_samples``: instants of the sampled
    separation rows (staggered arrivals only); ``time_limit`` (s) per NLP."""

    degree: int = 10
    mode: str = "auto"
    joint_limit: int = 12
    goal_margin: float = 0.05
    separation_samples: int = 40
    time_limit: float | None = 60.0
    effort_weight: float = 1.0
    time_weight: float = 0.1
    tol: float = 1e-3             #: certified-distance tolerance (metres)


def wants_team(mission: Mission) -> bool:
    """Whether ``plan --backend bernstein`` should plan ``mission`` with ``plan_team``:
    several agents and a ``dist(a, b) >= d`` requirement or a ``coordinate arrival``
    statement (the Bezier MILP encodes neither)."""
    coordinated = mission.network is not None and mission.network.loc is not None and \
        mission.network.coordination.loc is not None
    return len(mission.agents) > 1 and (bool(_distance_atoms(mission.formula)) or coordinated)


def _goals(mission: Mission) -> dict[str, str]:
    """Each agent's goal region: the one region its requirements ask it to be in."""
    out = {}
    for agent in mission.agents:
        regs = sorted({r for a, r, pos in _region_atoms(mission.formula)
                       if a == agent.name and pos})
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
                 fixed_tf: dict[str, float], interval: float, order: dict[str, int]):
        ropt = RefineOptions(margin=opts.goal_margin, effort_weight=opts.effort_weight,
                             time_limit=opts.time_limit)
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
                opti.set_initial(base, _tf_guess(mission, names, interval, order))
                tr.cost += opts.time_weight * base
                self.base_order = order[name]
            self.tf[name] = base + interval * (order[name] - self.base_order)
        for name in names:
            tr.add_agent(mission.agent(name), T=self.tf[name])

    def solve(self, initial) -> tuple[bool, str, float]:
        return self.tr.solve(initial)

    def tf_value(self, name: str) -> float:
        v = self.tf[name]
        return float(v) if isinstance(v, float) else float(self.tr.sol.value(v))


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
    """Separation rows between the agents of this NLP and between them and ``fixed``
    curves {name: (ctrl (N+1, 2), tf)} (module docstring)."""
    tr, ca, N = team.tr, team.tr.ca, team.tr.N
    for (a, b), d in pairs.items():
        ins = [n for n in (a, b) if n in names]
        if not ins or not all(n in names or n in fixed for n in (a, b)):
            continue
        me, other = ins[0], (b if ins[0] == a else a)
        if common_tf:
            Pm = tr.agents[me].X[0]
            Po = tr.agents[other].X[0][:, 0:2] if other in names else fixed[other][0]
            for row in separation_rows(ca, Pm[:, 0:2] - Po, N):
                tr.opti.subject_to(row >= d * d)
            tr.counts["separation"] += 2 * N + 1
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


def _initial(mission: Mission, name: str, goal: str, N: int, tf: float):
    """A straight line start -> goal centre at constant speed, heading along it."""
    agent = mission.agent(name)
    veh = agent_vehicle(agent)
    start = np.array([agent.start.get("x", 0.0), agent.start.get("y", 0.0)])
    end = np.array(mission.regions[goal].shape.polygon.centroid.coords[0])
    s = np.linspace(0, 1, N + 1)[:, None]
    pos = start + s * (end - start)
    heading = math.atan2(*(end - start)[::-1])
    X = np.zeros((1, N + 1, len(veh.states)))
    X[0, :, :2] = pos
    cols = {"theta": heading, "vx": (end - start)[0] / tf, "vy": (end - start)[1] / tf}
    for i, st in enumerate(veh.states[2:], start=2):
        X[0, :, i] = cols.get(st, 0.0)
    U = np.zeros((1, N + 1, len(veh.inputs)))
    if "v" in veh.inputs:
        U[0, :, veh.inputs.index("v")] = np.linalg.norm(end - start) / tf
    return X, U


def plan_team(mission: Mission, options: TeamOptions | None = None) -> Plan:
    """Plan the team of ``mission`` (module docstring)."""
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
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    tfs: dict[str, float] = {}
    solve_s, statuses = 0.0, []
    rows = {"separation": 0, "dynamics": 0, "structure": 0, "bounds": 0}
    if mode == "joint":
        groups = [names]
    else:
        if common:   # the longest trip first: it sets the common arrival time
            names = sorted(names, key=lambda n: -_trip(mission, n, goals[n]))
        groups = [[n] for n in names]
    for group in groups:
        fixed_tf = {}
        if tfs and common:
            fixed_tf = {n: next(iter(tfs.values())) for n in group}
        elif tfs:
            lead = min(tfs, key=lambda n: order[n])
            fixed_tf = {n: tfs[lead] + interval * (order[n] - order[lead]) for n in group}
        team = _Team(mission, group, opts, fixed_tf, interval, order)
        _goal_rows(team, mission, goals, group)
        _obstacle_rows(team, mission, goals, group)
        fixed = {n: (curves[n][0][0, :, :2], tfs[n]) for n in curves}
        _separation(team, mission, pairs, group, fixed, opts, common, order)
        t_first = _tf_guess(mission, names, interval, order)
        guess = {n: fixed_tf.get(n, t_first + interval * order[n]) for n in group}
        ok, status, secs = team.solve({n: _initial(mission, n, goals[n], opts.degree, guess[n])
                                       for n in group})
        solve_s += secs
        statuses.append(status)
        for k, v in team.tr.counts.items():
            rows[k] += v
        if not ok:
            return Plan(mission.name, "bernstein-team", Status.ERROR, notes=(
                f"team planning ({mode}): IPOPT ended {status} for {', '.join(group)}; no plan "
                "(a local solver's failure proves nothing about feasibility)",),
                stats={"team_mode": mode})
        for n in group:
            curves[n] = team.tr.values(n)
            tfs[n] = team.tf_value(n)
    report = SolverReport("ipopt", statuses[-1], None, None, None,
                          time.perf_counter() - t0 - solve_s, solve_s, 0, 0, sum(rows.values()))
    return _check_team(mission, curves, tfs, pairs, opts, mode, arrival, interval, report, rows)


def _speed(mission: Mission, name: str) -> float:
    """A speed to guess arrival times by: a fixed wing's airspeed, else the bound on v
    (1 when there is none)."""
    agent = mission.agent(name)
    if "speed" in agent.params and agent.model == "fixed_wing":
        return float(agent.params["speed"])
    for b in agent.input_bounds:
        if [n for _, n in b.terms] == ["v"] and math.isfinite(b.hi):
            return float(b.hi)
    return 1.0


def _tf_guess(mission: Mission, names: list[str], interval: float, order: dict[str, int]) -> float:
    """The first arrival time at which every trip is possible at its speed (straight)."""
    goals = _goals(mission)
    need = max(_trip(mission, n, goals[n]) / _speed(mission, n) - interval * order[n]
               for n in names)
    top = mission.horizon - interval * (len(mission.agents) - 1)
    return float(min(max(need * 1.1, 1e-2), top))


def _trip(mission: Mission, name: str, goal: str) -> float:
    a = mission.agent(name)
    c = np.array(mission.regions[goal].shape.polygon.centroid.coords[0])
    return float(np.hypot(a.start["x"] - c[0], a.start["y"] - c[1]))


def _pieces(X: np.ndarray, tf: float, edges: np.ndarray) -> np.ndarray:
    """The curve X (N+1, c) on [0, tf], then held, split on the common ``edges``:
    (len(edges)-1, N+1, c) control points (de Casteljau, exact)."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if lo >= tf - 1e-12:
            out.append(np.repeat(X[-1:], len(X), axis=0))
            continue
        s0, s1 = lo / tf, min(hi / tf, 1.0)
        left = bz.subdivide(X, s1)[0] if s1 < 1.0 else X
        out.append(bz.subdivide(left, s0 / s1)[1] if s0 > 0 else left)
    return np.stack(out)


def _check_team(mission: Mission, curves, tfs, pairs, opts: TeamOptions, mode: str,
                arrival: str, interval: float, report: SolverReport, rows: dict) -> Plan:
    from stlplan.smooth.planner import MIN_SAMPLES
    edges = np.unique(np.concatenate([[0.0, mission.horizon], [min(t, mission.horizon)
                                                               for t in tfs.values()]]))
    K = len(edges) - 1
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
    deviation = 0.0
    for tj in trajs:                  # the nonlinear model under the plan's inputs
        X, U = curves[tj.agent]
        tf = tfs[tj.agent]
        flying = tj.times <= tf
        xs = simulate(agent_vehicle(mission.agent(tj.agent)), X[0, 0], U, tf, tj.times[flying])
        gap = xs[:, :2] - tj.states[flying, :2]
        deviation = max(deviation, float(np.max(np.hypot(gap[:, 0], gap[:, 1]))))
    sep = {}
    for (a, b) in pairs:
        sep[(a, b)] = min(curve_curve_distance(coeffs[a][k], coeffs[b][k], opts.tol,
                                               edges[k], edges[k + 1]).lower for k in range(K))
    worst = min((sep[p] - d for p, d in pairs.items()), default=math.inf)
    how = "one NLP" if mode == "joint" else \
        "one NLP per vehicle, each against the curves already planned"
    sep_rows = ("Bernstein coefficients of the squared distance (all t)"
                if arrival == "simultaneous" else f"{opts.separation_samples} sampled instants")
    notes = [f"team of {len(curves)} planned {mode} ({how}), "
             f"arrival {arrival}" + (f" every {interval:g}" if arrival == "intervals" else "")
             + ": arrival times " + ", ".join(f"{n} {t:.3f}" for n, t in tfs.items()),
             "after its arrival a vehicle's samples hold its arrival state",
             f"simulation of the nonlinear models under the plan's inputs (solve_ivp): "
             f"deviation <= {deviation:.3g} m",
             f"separation rows: {sep_rows}"]
    notes += [f"certified distance {a}-{b} >= {v:.4g} m (required {pairs[(a, b)]:g})"
              for (a, b), v in sep.items()]
    plan = Plan(mission.name, "bernstein-team", Status.OPTIMAL, tuple(trajs), report=report,
                notes=tuple(notes), coefficients=coeffs,
                durations=tuple(float(x) for x in np.diff(edges)),
                stats={"team_mode": mode, "vehicles": len(curves), "sim_max_deviation": deviation,
                       "certified_separation_margin": worst if math.isfinite(worst) else 0.0,
                       **{f"arrival_{n}": t for n, t in tfs.items()},
                       **{f"rows_{k}": v for k, v in rows.items()}})
    rho = robustness(mission.formula, plan.trace(), mission.regions)
    return replace(plan, robustness=rho, guarantee=SAMPLED)
