"""The MILP planner: a Mission in, a Plan out (re-checked by the monitor)."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from stlplan.dynamics.lti import Discrete, zoh
from stlplan.dynamics.models import MODELS
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.rewrite import nnf
from stlplan.logic.robustness import robustness
from stlplan.milp.encode import BIG, AgentVars, FormulaEncoder
from stlplan.milp.model import ModelBuilder, MilpModel
from stlplan.milp.solvers import Progress, SolveOptions, Status, solve, write_model
from stlplan.mission.model import Agent, Mission
from stlplan.results import Plan, SolverReport, Trajectory

DEFAULT_MARGIN = 1e-3   #: robustness the plan must reach (metres / signal units), > 0


@dataclass(frozen=True)
class MilpOptions:
    solver: str = "scip"
    margin: float | None = None
    time_limit: float | None = None
    gap: float | None = None
    threads: int | None = None
    verbose: bool = False
    write_model: str | None = None
    intersample: bool = True
    progress: Progress | None = None
    seed: int | None = None


def discretise(agent: Agent, dt: float) -> list[tuple[float | None, Discrete]]:
    """The agent's discrete model(s): one for a linear model; for a model given by
    linearisations, one per operating heading (heading, model)."""
    spec = MODELS[agent.model]
    if spec.linearisations is not None:
        # the headings within half a turn (plus a sector) of the start heading
        lin = spec.linearisations(agent.params)
        sector = 2 * np.pi / int(agent.params["headings"])
        th0 = agent.start.get("theta", 0.0)
        return [(th, zoh(A, B, c, dt)) for th, A, B, c in lin
                if abs(th - th0) <= np.pi + sector]
    if spec.matrices is None:
        raise StlplanError(f"the milp backend does not support model {agent.model} yet "
                           f"(agent {agent.name}); supported: " + ", ".join(
                               n for n, s in MODELS.items() if s.matrices or s.linearisations),
                           agent.loc)
    A, B, c, discrete = spec.matrices(agent.params)
    return [(None, Discrete(A, B, c, dt) if discrete else zoh(A, B, c, dt))]


def equilibrium_input(agent: Agent) -> np.ndarray:
    """The input that holds the model still (hover thrust for the quadrotor): effort is
    measured from it, as in the seeds' linearisation about hover."""
    spec = MODELS[agent.model]
    if spec.matrices is None:
        return np.zeros(len(agent.inputs))
    A, B, c, discrete = spec.matrices(agent.params)
    if discrete or not np.any(c):
        return np.zeros(B.shape[1])
    return np.linalg.lstsq(B, -c, rcond=None)[0]


def _agent_vars(mb: ModelBuilder, mission: Mission, agent: Agent,
                models: list[tuple[float | None, Discrete]]) -> AgentVars:
    N, n, m = mission.steps, models[0][1].n, models[0][1].m
    lb, ub = np.full(n, -BIG), np.full(n, BIG)
    xmin, ymin, xmax, ymax = mission.workspace.bounds()
    ix, iy = agent.states.index("x"), agent.states.index("y")
    lb[ix], ub[ix], lb[iy], ub[iy] = xmin, xmax, ymin, ymax
    headings = [th for th, _ in models if th is not None]
    if headings:                                  # theta within the linearised range
        sector = 2 * np.pi / int(agent.params["headings"])
        j = agent.states.index("theta")
        lb[j], ub[j] = min(headings) - sector / 2, max(headings) + sector / 2
    ulb, uub = np.full(m, -BIG), np.full(m, BIG)
    rows = []
    for bounds, names, lo_arr, hi_arr, kind in ((agent.state_bounds, agent.states, lb, ub, "s"),
                                                (agent.input_bounds, agent.inputs, ulb, uub, "u")):
        for b in bounds:
            if len(b.terms) == 1 and b.terms[0][0] != 0:
                c, name = b.terms[0]
                j = names.index(name)
                lo, hi = (b.lo / c, b.hi / c) if c > 0 else (b.hi / c, b.lo / c)
                lo_arr[j], hi_arr[j] = max(lo_arr[j], lo), min(hi_arr[j], hi)
            else:
                rows.append((kind, b))
    start = np.array([agent.start[s] for s in agent.states])
    if np.any(start < lb - 1e-9) or np.any(start > ub + 1e-9):
        raise StlplanError(f"agent {agent.name} starts outside its state bounds", agent.loc)
    lo, hi = reach_intervals(models, start, (lb, ub), (ulb, uub), N)
    bulge = path_bulge(agent, ulb, uub, mission.dt)
    X = mb.add_vars((N + 1, n), lb=lo.ravel(), ub=hi.ravel())
    U = mb.add_vars((N, m), lb=np.tile(ulb, N), ub=np.tile(uub, N))
    mb.add_rows(X[0][:, None], 1.0, start, start)
    for kind, b in rows:
        names = agent.states if kind == "s" else agent.inputs
        V = X if kind == "s" else U
        cols = np.column_stack([V[:, names.index(name)] for _, name in b.terms])
        mb.add_rows(cols, [c for c, _ in b.terms], b.lo, b.hi)
    # dynamics: x[k+1] - Ad x[k] - Bd u[k] = cd, n rows per step
    cols = np.concatenate([X[1:, :, None], np.repeat(X[:-1, None, :], n, axis=1),
                           np.repeat(U[:, None, :], n, axis=1)], axis=2)      # (N, n, 1+n+m)
    cols = cols.reshape(N * n, -1)
    if len(models) == 1:
        model = models[0][1]
        vals = np.concatenate([np.ones((n, 1)), -model.A, -model.B], axis=1)  # (n, 1+n+m)
        mb.add_rows(cols, np.tile(vals, (N, 1)), np.tile(model.c, N), np.tile(model.c, N))
        return AgentVars(X, U, lb, ub, lo, hi, bulge)
    _switched_dynamics(mb, agent, models, X, U, cols, (lb, ub, ulb, uub))
    return AgentVars(X, U, lb, ub, lo, hi, bulge)


def path_bulge(agent: Agent, ulb: np.ndarray, uub: np.ndarray, dt: float) -> np.ndarray:
    """How far (metres, per axis x, y) the continuous path between two samples may stray
    from the straight segment joining them. A double integrator under a held
    acceleration a moves on a parabola p(t) = p0 + v0 t + a t^2 / 2, which leaves the
    chord by a (t (dt - t)) / 2 <= |a| dt^2 / 8. Single integrators move straight (0).
    Other models are not bounded here (0: the segment is taken as the path; `stlplan
    verify` checks the real motion)."""
    if agent.model != "double_integrator":
        return np.zeros(2)
    amax = np.maximum(np.abs(ulb), np.abs(uub))[[agent.inputs.index("ax"),
                                                 agent.inputs.index("ay")]]
    return np.where(amax < BIG, amax * dt**2 / 8, 0.0)


def reach_intervals(models: list[tuple[float | None, Discrete]], start: np.ndarray,
                    state_box: tuple[np.ndarray, np.ndarray],
                    input_box: tuple[np.ndarray, np.ndarray], N: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Interval bounds (lo, hi), each (N+1, n), on the state at every sample: the
    interval image of x[k+1] = A x[k] + B u[k] + c over the box of x[k] and the input
    box, intersected with the state box (the hull over the models of a switched
    system), from the fixed start. Valid because every trajectory that meets the
    dynamics, the start and the bounds stays in them (interval arithmetic encloses the
    image of a box); the early samples, near the start, get tight bounds, so the big-M
    of each row at those samples shrinks (interval reachability, Moore's interval
    arithmetic applied step by step)."""
    lb, ub = state_box
    ulb, uub = input_box
    n = len(start)
    lo, hi = np.empty((N + 1, n)), np.empty((N + 1, n))
    lo[0] = hi[0] = start
    for k in range(N):                     # one vector step per sample (N is small)
        nlo, nhi = np.full(n, np.inf), np.full(n, -np.inf)
        for _, d in models:
            Ap, An = np.maximum(d.A, 0), np.minimum(d.A, 0)
            Bp, Bn = np.maximum(d.B, 0), np.minimum(d.B, 0)
            nlo = np.minimum(nlo, Ap @ lo[k] + An @ hi[k] + Bp @ ulb + Bn @ uub + d.c)
            nhi = np.maximum(nhi, Ap @ hi[k] + An @ lo[k] + Bp @ uub + Bn @ ulb + d.c)
        lo[k + 1] = np.clip(nlo, lb, ub)
        hi[k + 1] = np.clip(nhi, lb, ub)
    return lo, hi


def _switched_dynamics(mb: ModelBuilder, agent: Agent, models, X, U, cols, box) -> None:
    """One binary per (step, heading) picks the linearisation that holds at that step
    (the heading must lie within half a sector of it); the others are relaxed by a
    big-M sized from the state and input box of each row."""
    lb, ub, ulb, uub = box
    N, n = U.shape[0], X.shape[1]
    H = len(models)
    pick = mb.add_vars((N, H), binary=True)
    # Branch on the picks in time order: fixing the early headings first builds the
    # path forward from the start (3 of task2_car's stays without obstacles, feasibility
    # only: 7-15 s against 24 s to over 80 s in SCIP's own order, seeds 0-2;
    # benchmarks/README.md, "Update 5").
    mb.branch_first(pick, (N - np.arange(N))[:, None])
    mb.add_rows(pick, 1.0, 1.0, 1.0)
    j = agent.states.index("theta")
    sector = 2 * np.pi / int(agent.params["headings"])
    span = ub[j] - lb[j]
    lo_box = np.concatenate([lb, lb, ulb])          # x[k+1], x[k], u[k]
    hi_box = np.concatenate([ub, ub, uub])
    for h, (th, model) in enumerate(models):
        vals = np.concatenate([np.ones((n, 1)), -model.A, -model.B], axis=1)  # (n, 1+n+m)
        # the range of x[k+1] - A x[k] - B u[k] over the box (interval arithmetic)
        full = np.zeros((n, 2 * n + len(ulb)))
        full[:, :n] = np.eye(n)
        full[:, n:] = vals[:, 1:]
        row_lo = np.where(full > 0, full * lo_box, full * hi_box).sum(axis=1) - model.c
        row_hi = np.where(full > 0, full * hi_box, full * lo_box).sum(axis=1) - model.c
        z = np.repeat(pick[:, h], n)
        up, down = np.tile(np.maximum(row_hi, 0), N), np.tile(np.minimum(row_lo, 0), N)
        ct = np.tile(model.c, N)
        both = np.column_stack([cols, z])
        # row - c <= up (1 - pick) and row - c >= down (1 - pick)
        mb.add_rows(both, np.column_stack([np.tile(vals, (N, 1)), up]), -np.inf, ct + up)
        mb.add_rows(both, np.column_stack([np.tile(vals, (N, 1)), down]), ct + down, np.inf)
        # th - sector/2 <= theta[k] <= th + sector/2 when picked
        theta = np.column_stack([X[:-1, j], pick[:, h]])
        mb.add_rows(theta, [1.0, span], -np.inf, th + sector / 2 + span)
        mb.add_rows(theta, [1.0, -span], th - sector / 2 - span, np.inf)


@dataclass(frozen=True, eq=False)
class Built:
    """A mission's MILP and what reads its solutions: the agents' variables, the
    relaxation binaries (``build(relax=True)``) and the encoder (its robustness
    variable; ``violations`` under lazy avoidance)."""
    model: MilpModel
    agents: dict
    encoder: FormulaEncoder
    drop: np.ndarray | None = None

    @property
    def rho(self) -> int:
        """The robustness variable's column."""
        return self.encoder.rho


def build(mission: Mission, margin: float, intersample: bool = True, relax: bool = False,
          lazy: dict | None = None) -> Built:
    """The MILP of ``mission``. With ``relax``, requirement i may be dropped by setting
    its binary d_i, and the objective is the number of dropped requirements. ``lazy``:
    the samples at which each avoided region is encoded (``FormulaEncoder``)."""
    mb = ModelBuilder()
    agents = {a.name: _agent_vars(mb, mission, a, discretise(a, mission.dt))
              for a in mission.agents}
    w_rob = mission.objective.weight("robustness")
    enc = FormulaEncoder(mission, mb, agents, intersample,
                         str(mission.options.get("disjunctions", "binary")),
                         margin, pinned=not w_rob, lazy=lazy)
    if relax:
        enc.bound_rho(nnf(mission.formula))
        drop = mb.add_vars(len(mission.requirements), binary=True)
        for k, req in enumerate(mission.requirements):   # requirement k holds unless d_k
            s = enc.holds(nnf(req.formula))
            mb.add_rows(np.array([[s[0], drop[k]]]), [1.0, 1.0], 1.0, np.inf)
        mb.add_cost(drop, 1.0)
        return Built(mb.build(), agents, enc, drop)
    rho = enc.root(nnf(mission.formula))
    w_effort = mission.objective.weight("effort")
    if w_effort:
        add_effort(mb, mission, agents, w_effort)
    if w_rob:
        mb.add_cost(np.array([rho]), w_rob)
    w_time = mission.objective.weight("time")
    if w_time:
        mb.add_cost(completion_time(mb, enc, mission.horizon), w_time)
    return Built(mb.build(), agents, enc)


def add_effort(mb: ModelBuilder, mission: Mission, agents: dict, weight: float) -> None:
    """Effort sum_k |u_k - u_eq| dt (the seeds' cost, exactly linear: S >= +-(u - u_eq))
    or, with ``option effort = quadratic``, sum_k (u_k - u_eq)^2 dt (a MIQP: SCIP only)."""
    norm = mission.options.get("effort", "l1")
    for a in mission.agents:
        U, ueq = agents[a.name].inputs, equilibrium_input(a)
        S = mb.add_vars(U.shape, lb=0.0 if norm == "l1" else -np.inf)
        N = len(U)
        pairs = np.column_stack([S.ravel(), U.ravel()])
        if norm == "quadratic":                        # S = u - ueq
            mb.add_rows(pairs, [1.0, -1.0], np.tile(-ueq, N), np.tile(-ueq, N))
            mb.add_quad_cost(S, weight * mission.dt)
            continue
        for sign in (1.0, -1.0):                       # S >= +-(u - ueq)
            mb.add_rows(pairs, [1.0, -sign], np.tile(-sign * ueq, N), np.inf)
        mb.add_cost(S, weight * mission.dt)


def completion_time(mb: ModelBuilder, enc: FormulaEncoder, horizon: float) -> np.ndarray:
    """The variable t_f (time units) that ``minimize time`` minimises: the time by which
    every eventuality the plan relies on is settled, i.e. t_f >= (w + h) dt for each
    ``F`` (and right side of ``U``) whose witness is sample w, h the horizon of its
    operand (so ``F G[0,2] A`` is settled when the 2 s stay ends). Eventualities that
    the plan does not rely on do not count; with none, t_f = 0."""
    tf = mb.add_vars(1, lb=0.0, ub=horizon)
    if enc.witnesses:
        z = np.concatenate([w[0] for w in enc.witnesses])
        when = np.concatenate([w[1] for w in enc.witnesses])
        mb.add_rows(np.column_stack([np.full(len(z), tf[0]), z]),
                    np.column_stack([np.ones(len(z)), -when]), 0.0, np.inf)
    return tf


def diagnose(mission: Mission, margin: float, opts: MilpOptions) -> tuple[str, ...]:
    """Why an infeasible mission is infeasible, as sentences: a smallest set of
    requirements whose removal makes the rest satisfiable (one relaxation binary per
    requirement, minimising how many are dropped), and whether doubling the horizon
    or the input bounds would make the whole mission satisfiable."""
    sopts = SolveOptions(opts.time_limit, None, opts.threads)
    notes = []
    built = build(mission, margin, opts.intersample, relax=True)
    res = solve(built.model, opts.solver, sopts)
    if res.x is not None and res.status is Status.OPTIMAL:
        names = [r.name for r, d in zip(mission.requirements, res.x[built.drop], strict=True)
                 if d > 0.5]
        if names and len(mission.requirements) > 1:
            notes.append("smallest set of requirements that cannot hold with the others: "
                         + ", ".join(names))
        elif names:
            notes.append(f"requirement {names[0]} cannot hold on its own")
        else:
            notes.append("every requirement can hold on its own; the dynamics or the start "
                         "state conflict with their conjunction")
    elif res.status is Status.INFEASIBLE:
        notes.append("even with every requirement dropped there is no trajectory: the start "
                     "state violates the state bounds or the dynamics")
        return tuple(notes)
    for what, changed in (
            (f"a horizon of {2 * mission.horizon:g} (double)",
             replace(mission, horizon=2 * mission.horizon)),
            ("input bounds twice as wide", replace(mission, agents=tuple(
                replace(a, input_bounds=tuple(replace(b, lo=2 * b.lo, hi=2 * b.hi)
                                              for b in a.input_bounds)) for a in mission.agents)))):
        try:
            r = solve(build(changed, margin, opts.intersample).model, opts.solver, sopts)
        except StlplanError:
            continue
        verdict = ("would make the mission satisfiable" if r.x is not None
                   else "would not help" if r.status is Status.INFEASIBLE else "undecided")
        notes.append(f"{what} {verdict}")
    return tuple(notes)


def plan_milp(mission: Mission, opts: MilpOptions = MilpOptions()) -> Plan:
    """Plan ``mission`` with the MILP backend; the plan's robustness is the monitor's.
    An infeasible mission's plan carries a diagnosis in ``notes``."""
    margin = opts.margin if opts.margin is not None else float(
        mission.options.get("margin", DEFAULT_MARGIN))
    if str(mission.options.get("avoidance", "lazy")) == "lazy":
        if opts.write_model:              # the whole (eager) model, for other solvers
            write_model(build(mission, margin, opts.intersample).model, opts.write_model)
        built, result, build_seconds, notes = _solve_lazily(mission, margin, opts)
    else:
        t0 = time.perf_counter()
        built = build(mission, margin, opts.intersample)
        build_seconds = time.perf_counter() - t0
        if opts.write_model:
            write_model(built.model, opts.write_model)
        result, notes = solve(built.model, opts.solver, _solve_options(opts)), ()
    model = built.model
    report = SolverReport(result.solver, result.status.value, result.objective, result.bound,
                          result.gap, build_seconds, result.seconds, model.num_vars,
                          model.num_binaries, model.num_rows, len(model.sos1))
    if result.status is Status.INFEASIBLE:
        return Plan(mission.name, "milp", result.status.value, report=report,
                    notes=notes + diagnose(mission, margin, opts))
    if result.x is None or result.status is Status.ERROR:
        return Plan(mission.name, "milp", result.status.value, report=report, notes=notes)
    x = result.x
    times = np.arange(mission.steps + 1) * mission.dt
    trajs = []
    for a in mission.agents:
        v = built.agents[a.name]
        trajs.append(Trajectory(a.name, times, a.states, x[v.states], a.inputs, x[v.inputs]))
    plan = Plan(mission.name, "milp", result.status.value, tuple(trajs), report,
                milp_robustness=float(x[built.rho]), notes=notes)
    return replace(plan, robustness=robustness(mission.formula, plan.trace(), mission.regions))


def _solve_options(opts: MilpOptions, time_limit: float | None = None,
                   offset: float = 0.0) -> SolveOptions:
    progress = opts.progress
    if progress is not None and offset:
        def progress(t, inc, bound, gap, report=opts.progress):
            report(t + offset, inc, bound, gap)
    return SolveOptions(opts.time_limit if time_limit is None else time_limit, opts.gap,
                        opts.threads, opts.verbose, progress, opts.seed)


def _solve_lazily(mission: Mission, margin: float, opts: MilpOptions):
    """Lazy avoidance (constraint generation): solve with no rows for avoided regions,
    then add them at the samples where the solution enters one (and the samples either
    side) and solve again, until a solution needs none. That solution satisfies every
    row of the eager model, and it is optimal for the relaxation, so it is optimal for
    the eager model too; each round's bound is a valid bound for it. Pays where most
    obstacles are far from the optimal path (seed Task 1: none binds)."""
    lazy: dict = {}
    build_seconds = solve_seconds = 0.0
    rounds = 0
    while True:
        rounds += 1
        t0 = time.perf_counter()
        built = build(mission, margin, opts.intersample, lazy=lazy)
        build_seconds += time.perf_counter() - t0
        left = None if opts.time_limit is None else max(opts.time_limit - solve_seconds, 0.0)
        result = solve(built.model, opts.solver, _solve_options(opts, left, solve_seconds))
        solve_seconds += result.seconds
        bad = built.encoder.violations(result.x) if result.x is not None else {}
        if not bad or (left is not None and left <= result.seconds):
            break
        for f, mask in bad.items():
            grow = mask.copy()
            grow[1:] |= mask[:-1]
            grow[:-1] |= mask[1:]
            lazy[f] = lazy.get(f, np.zeros_like(mask)) | grow
    if bad:                                   # out of time with a solution that enters one
        result = replace(result, status=Status.TIME_LIMIT, x=None, objective=None, gap=None)
    result = replace(result, seconds=solve_seconds)
    if not any(isinstance(f, ast.Not) for f in built.encoder.memo):
        return built, result, build_seconds, ()       # no region to avoid
    encoded = sum(int(m.sum()) for m in lazy.values())
    notes = (f"lazy avoidance: {rounds} round(s); avoided regions encoded at {encoded} "
             f"(region, sample) pairs",)
    if result.status is Status.TIME_LIMIT:
        notes += (f"the time limit ended lazy round {rounds} before it settled; where the "
                  "path must wind between obstacles, `option avoidance = eager` finds a "
                  "plan sooner (specs/task2.stl)",)
    return built, result, build_seconds, notes
