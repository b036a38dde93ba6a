"""The MILP planner: a Mission in, a Plan out (re-checked by the monitor)."""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, replace

import numpy as np

from stlplan.dynamics.lti import Discrete, zoh
from stlplan.dynamics.models import MODELS, _scalar
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.rewrite import nnf, scale_time
from stlplan.logic.robustness import robustness
from stlplan.milp.attain import Run, pin_value, solve_at_bound
from stlplan.milp.encode import AgentVars, FormulaEncoder
from stlplan.milp.inverse import Inverse, avoided
from stlplan.milp.halfplanes import CIRCLE_FACES
from stlplan.milp.model import ModelBuilder, MilpModel
from stlplan.milp.registry import SOLVERS
from stlplan.milp.solvers import (Progress, ScipSession, SolveOptions, SolveResult, Status,
                                  solve, write_model)
from stlplan.mission.geometry import Shape
from stlplan.mission.model import Agent, Mission, Objective
from stlplan.results import Plan, SolverReport, Trajectory

DEFAULT_MARGIN = 1e-3   #: robustness the plan must reach (metres / signal units), > 0
#: the largest MILP built by default, in nonzeros of its matrix (estimated first by
#: ``estimate_size``); raise it with ``option max_model_size`` or ``--max-model-size``
MAX_MODEL_SIZE = 10_000_000
#: rough memory a solver takes per nonzero (SCIP keeps row and column copies, the LP
#: and presolve more): what the refusal message quotes
BYTES_PER_NONZERO = 100


@dataclass(frozen=True)
class MilpOptions:
    """How ``plan_milp`` plans: the solver and its limits, and the encoding's choices.

    ``solver`` names a ``stlplan.milp.registry.SOLVERS`` entry; ``margin`` is the
    robustness the plan must reach (None: the mission's ``option margin``, else
    DEFAULT_MARGIN); ``time_limit`` (s), ``gap`` (relative), ``threads`` and ``seed`` go to
    the solver (None: its default); ``write_model`` names an .mps or .lp file to write the
    eager model to; ``intersample`` asks for inter-sample avoidance rows; ``progress`` is
    called during the solve. The fields below say their own defaults.
    """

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
    max_model_size: float | None = None   #: nonzeros; None: option max_model_size, else default
    #: "auto", "eager" or "lazy"; None: the mission's ``option avoidance``, else "auto"
    avoidance: str | None = None
    #: seconds for the whole diagnosis of an infeasible mission; None: the mission's
    #: ``option diagnosis_time``, else DIAGNOSIS_TIME
    diagnosis_time: float | None = None
    #: ask first for rho at its a priori bound (``bound_pin``, stlplan/milp/attain.py);
    #: None: the mission's ``option bound_first``, else on
    bound_first: bool | None = None


AVOIDANCE = ("auto", "eager", "lazy")   #: the modes of obstacle avoidance
#: ``avoidance = auto`` goes eager from the start when the avoided regions cover at least
#: this share of the workspace (the path must wind between them, so lazy rounds keep
#: finding new crossings: DoorPuzzle 0.49, NarrowPassage 0.31, seed Task 2 0.13) ...
CROWDED = 0.1
#: ... or when eager avoidance adds at most this many binaries (half-plane, sample
#: pairs) per binary or SOS1 member of the rest of the model (the obstacles are then a
#: small part of the search: RandomMultitarget 0.4 at T = 50, EitherOr 1.6; Task 1,
#: whose stays are SOS1 sets and whose obstacles bind nowhere, 3.5; task1_ordered 2.1).
#: Measured in benchmarks/README.md ("Update 6").
PAIRS_PER_BINARY = 2.0
DIAGNOSIS_TIME = 30.0   #: s: default budget of the whole infeasibility diagnosis


def _headings(agent: Agent) -> int:
    """Return the number of headings H a unicycle is linearised about.

    Its ``headings`` parameter, a whole number: ``resolve_model`` checked it.
    """
    return int(_scalar(agent.params, "headings"))


def discretise(agent: Agent, dt: float) -> list[tuple[float | None, Discrete]]:
    """Return the agent's discrete model(s).

    One for a linear model; for a model given by linearisations (the unicycle), one per
    operating heading within half a turn (plus a sector) of the start heading.

    Parameters
    ----------
    agent : Agent
        The agent.
    dt : float
        The time step (time units).

    Returns
    -------
    list of tuple (float or None, Discrete)
        (heading in rad, or None for a linear model; its discrete model).

    Raises
    ------
    StlplanError
        When the agent's model has neither matrices nor linearisations.
    """
    spec = MODELS[agent.model]
    if spec.linearisations is not None:
        # the headings within half a turn (plus a sector) of the start heading
        lin = spec.linearisations(agent.params)
        sector = 2 * np.pi / _headings(agent)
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
    """Return the input that holds the model still (hover thrust for the quadrotor).

    Effort is measured from it, as in the seeds' linearisation about hover.

    Parameters
    ----------
    agent : Agent
        The agent.

    Returns
    -------
    numpy.ndarray, shape (m,)
        The input (its units: N for thrust, m/s or m/s^2 otherwise); zeros when the
        model has no drift term or is not linear.
    """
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
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)     # no silent bounds (issue 13)
    xmin, ymin, xmax, ymax = mission.workspace.bounds()
    ix, iy = agent.states.index("x"), agent.states.index("y")
    lb[ix], ub[ix], lb[iy], ub[iy] = xmin, xmax, ymin, ymax
    headings = [th for th, _ in models if th is not None]
    if headings:                                  # theta within the linearised range
        sector = 2 * np.pi / _headings(agent)
        j = agent.states.index("theta")
        lb[j], ub[j] = min(headings) - sector / 2, max(headings) + sector / 2
    ulb, uub = np.full(m, -np.inf), np.full(m, np.inf)
    rows = []
    for bounds, names, lo_arr, hi_arr, kind in ((agent.state_bounds, agent.states, lb, ub, "s"),
                                                (agent.input_bounds, agent.inputs, ulb, uub, "u")):
        for b in bounds:
            if len(b.terms) == 1 and b.terms[0][0] != 0:
                c, name = b.terms[0]
                j = names.index(name)
                blo, bhi = (b.lo / c, b.hi / c) if c > 0 else (b.hi / c, b.lo / c)
                lo_arr[j], hi_arr[j] = max(lo_arr[j], blo), min(hi_arr[j], bhi)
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
    if mission.options.get("terminal") == "stop":
        terminal_stop(mb, agent, models, X, U, (ulb, uub))
    # the hull of the reachable intervals: a valid (and tighter) box of each state
    out = AgentVars(X, U, lo.min(axis=0), hi.max(axis=0), lo, hi, bulge,
                    *step_bounds(models, lo, hi, (ulb, uub), [ix, iy]))
    # dynamics: x[k+1] - Ad x[k] - Bd u[k] = cd, n rows per step
    cols = np.concatenate([X[1:, :, None], np.repeat(X[:-1, None, :], n, axis=1),
                           np.repeat(U[:, None, :], n, axis=1)], axis=2)      # (N, n, 1+n+m)
    cols = cols.reshape(N * n, -1)
    if len(models) == 1:
        model = models[0][1]
        vals = np.concatenate([np.ones((n, 1)), -model.A, -model.B], axis=1)  # (n, 1+n+m)
        mb.add_rows(cols, np.tile(vals, (N, 1)), np.tile(model.c, N), np.tile(model.c, N))
        return out
    _switched_dynamics(mb, agent, models, X, U, cols, (out.lb, out.ub, ulb, uub))
    return out


#: models whose inputs are velocities: they are at rest when the input is zero
KINEMATIC = ("single_integrator", "unicycle", "omni")


def terminal_stop(mb: ModelBuilder, agent: Agent, models: list[tuple[float | None, Discrete]],
                  X: np.ndarray, U: np.ndarray, input_box: tuple[np.ndarray, np.ndarray]) -> None:
    """Make the agent end the horizon at rest (``option terminal = stop``).

    A ``G`` or stay that the horizon cuts short then goes on holding after it (for
    regions that do not move). A kinematic model (inputs are velocities, ``KINEMATIC``)
    gets its last input zero: it does not move over the last step. Any other linear model
    gets a last state that it can hold for ever: x_N = A x_N + B u + c for some input u
    within the input box (velocities zero for a double integrator, level hover for the
    quadrotor).

    Parameters
    ----------
    mb : ModelBuilder
        The model the rows are added to.
    agent : Agent
        The agent.
    models : list of tuple (float or None, Discrete)
        Its discrete models (``discretise``).
    X : numpy.ndarray of int, shape (N+1, n)
        Its state columns.
    U : numpy.ndarray of int, shape (N, m)
        Its input columns.
    input_box : tuple of numpy.ndarray
        (lower, upper) input bounds, each (m,).

    Raises
    ------
    StlplanError
        For a switched (linearised, non-kinematic) model, which has no rest state here.
    """
    if agent.model in KINEMATIC:
        mb.add_rows(U[-1][:, None], 1.0, 0.0, 0.0)
        return
    if len(models) != 1:
        raise StlplanError(f"option terminal = stop: no rest state is defined for agent "
                           f"{agent.name}'s model {agent.model}", agent.loc)
    d = models[0][1]
    hold = mb.add_vars(d.m, lb=input_box[0], ub=input_box[1])
    # (I - A) x_N - B u = c, one row per state
    cols = np.column_stack([np.tile(X[-1], (d.n, 1)), np.tile(hold, (d.n, 1))])
    mb.add_rows(cols, np.column_stack([np.eye(d.n) - d.A, -d.B]), d.c, d.c)


def path_bulge(agent: Agent, ulb: np.ndarray, uub: np.ndarray, dt: float) -> np.ndarray:
    """Bound how far the continuous path between two samples strays from its chord.

    A double integrator under a held acceleration a moves on a parabola p(t) = p0 + v0 t
    + a t^2 / 2, which leaves the chord by a (t (dt - t)) / 2 <= |a| dt^2 / 8 (inf: the
    acceleration is unbounded, so is the bulge). Single integrators move straight (0).
    Other models are not bounded here (0: the segment is taken as the path; `stlplan
    verify` checks the real motion).

    Parameters
    ----------
    agent : Agent
        The agent.
    ulb, uub : numpy.ndarray, shape (m,)
        Its input bounds (m/s^2 for a double integrator).
    dt : float
        The time step (s).

    Returns
    -------
    numpy.ndarray, shape (2,)
        The bulge per axis x, y (metres).
    """
    if agent.model != "double_integrator":
        return np.zeros(2)
    amax = np.maximum(np.abs(ulb), np.abs(uub))[[agent.inputs.index("ax"),
                                                 agent.inputs.index("ay")]]
    return amax * dt**2 / 8


def reach_intervals(models: list[tuple[float | None, Discrete]], start: np.ndarray,
                    state_box: tuple[np.ndarray, np.ndarray],
                    input_box: tuple[np.ndarray, np.ndarray], N: int
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Bound the state at every sample by interval reachability from the fixed start.

    The interval image of x[k+1] = A x[k] + B u[k] + c over the box of x[k] and the input
    box, intersected with the state box (the hull over the models of a switched system).
    Valid because every trajectory that meets the dynamics, the start and the bounds
    stays in them (interval arithmetic encloses the image of a box); the early samples,
    near the start, get tight bounds, so the big-M of each row at those samples shrinks
    (interval reachability, Moore's interval arithmetic applied step by step).

    Parameters
    ----------
    models : list of tuple (float or None, Discrete)
        The agent's discrete models (``discretise``).
    start : numpy.ndarray, shape (n,)
        The start state.
    state_box, input_box : tuple of numpy.ndarray
        (lower, upper) bounds of the state (n,) and of the input (m,); may be infinite.
    N : int
        Steps of the horizon.

    Returns
    -------
    lo, hi : numpy.ndarray, shape (N+1, n)
        Lower and upper bounds of the state at each sample.
    """
    lb, ub = state_box
    ulb, uub = input_box
    n = len(start)
    lo, hi = np.empty((N + 1, n)), np.empty((N + 1, n))
    lo[0] = hi[0] = start
    inputs = [_interval_image(d.B, ulb, uub) for _, d in models]   # the same every step
    for k in range(N):                     # one vector step per sample (N is small)
        nlo, nhi = np.full(n, np.inf), np.full(n, -np.inf)
        for (_, d), (ulo, uhi) in zip(models, inputs, strict=True):
            xlo, xhi = _interval_image(d.A, lo[k], hi[k])
            nlo = np.minimum(nlo, xlo + ulo + d.c)
            nhi = np.maximum(nhi, xhi + uhi + d.c)
        lo[k + 1] = np.clip(nlo, lb, ub)
        hi[k + 1] = np.clip(nhi, lb, ub)
    return lo, hi


def step_bounds(models: list[tuple[float | None, Discrete]], lo: np.ndarray, hi: np.ndarray,
                input_box: tuple[np.ndarray, np.ndarray], pos: list[int]
                ) -> tuple[np.ndarray, np.ndarray]:
    """Bound every step x[k+1] - x[k] of the states ``pos`` (the position).

    The bounds (dlo, dhi) are for ``FormulaEncoder``'s corridor bound
    (stlplan/milp/corridor.py).

    Parameters
    ----------
    models : list of (float or None, Discrete)
        The agent's discrete models (``discretise``); only a single one gets bounds.
    lo, hi : numpy.ndarray, shape (N+1, n)
        The reachable interval of each state at each sample (``reach_intervals``).
    input_box : (numpy.ndarray, numpy.ndarray)
        The input bounds (may be infinite).
    pos : list of int
        The indices of the position states (x, y).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Each of len(pos): the interval image of (A - I) x + B u + c over the reachable
        box at each sample and the input box, the hull over the steps (valid: every
        trajectory meets the dynamics and stays in those boxes); infinite for a
        switched model.
    """
    if len(models) != 1 or len(lo) < 2:
        return np.full(len(pos), -np.inf), np.full(len(pos), np.inf)
    d = models[0][1]
    M = (d.A - np.eye(d.n))[pos]
    ulo, uhi = _interval_image(d.B[pos], *input_box)
    slo, shi = _interval_image(M, lo[:-1], hi[:-1])           # (N, len(pos)): every step
    return slo.min(axis=0) + ulo + d.c[pos], shi.max(axis=0) + uhi + d.c[pos]


def _interval_image(M: np.ndarray, lo: np.ndarray, hi: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Return the least and greatest of M v over the box lo <= v <= hi.

    ``lo``, ``hi`` (..., n) may stack several boxes; the results are then (..., rows).
    Bounds may be infinite; a zero coefficient ignores its variable, so 0 * inf counts
    as 0.
    """
    lo, hi = lo[..., None, :], hi[..., None, :]
    with np.errstate(invalid="ignore"):
        pos = np.where(M > 0, M * lo, np.where(M < 0, M * hi, 0.0)).sum(axis=-1)
        neg = np.where(M > 0, M * hi, np.where(M < 0, M * lo, 0.0)).sum(axis=-1)
    return pos, neg


def _switched_dynamics(mb: ModelBuilder, agent: Agent,
                       models: list[tuple[float | None, Discrete]], X: np.ndarray,
                       U: np.ndarray, cols: np.ndarray,
                       box: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> None:
    """Add one binary per (step, heading) that picks the linearisation holding at that step.

    The heading must lie within half a sector of it; the others are relaxed by a big-M
    sized from the state and input box of each row.
    """
    lb, ub, ulb, uub = box
    _need_bounds(agent, agent.states, lb, ub, "state", "the big-M of its switched "
                 "linearisations")
    _need_bounds(agent, agent.inputs, ulb, uub, "input", "the big-M of its switched "
                 "linearisations")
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
    sector = 2 * np.pi / _headings(agent)
    span = ub[j] - lb[j]
    lo_box = np.concatenate([lb, lb, ulb])          # x[k+1], x[k], u[k]
    hi_box = np.concatenate([ub, ub, uub])
    for h, (th, model) in enumerate(models):
        assert th is not None, "a switched model is linearised about a heading"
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


def _need_bounds(agent: Agent, names: tuple[str, ...], lo: np.ndarray, hi: np.ndarray,
                 kind: str, why: str) -> None:
    """Refuse (StlplanError) where the encoding needs a finite bound the mission lacks.

    No bound is ever made up (issue 13).
    """
    free = [nm for nm, a, b in zip(names, lo, hi, strict=True) if not np.isfinite(a - b)]
    if free:
        raise StlplanError(
            f"agent {agent.name} ({agent.model}): the milp backend needs bounds on "
            f"{kind}(s) {', '.join(free)} for {why}; the mission gives none",
            agent.loc, hint=f"add e.g. `{kind} " + ", ".join(f"|{nm}| <= ..." for nm in free)
            + f"` to agent {agent.name}")


@dataclass(frozen=True, eq=False)
class Built:
    """A mission's MILP and what reads its solutions back.

    The agents' variables, the relaxation binaries (``build(relax=True)``), the
    ``Inverse`` (the robustness column, the atoms' activations, lazy avoidance's
    ``violations``) and, under lazy avoidance only, the live encoder, whose ``extend``
    appends a next round's rows to the model in place (None otherwise: nothing is read
    back from it).
    """

    model: MilpModel
    agents: dict[str, AgentVars]
    inverse: Inverse
    drop: np.ndarray | None = None
    encoder: FormulaEncoder | None = None
    #: rho's a priori upper bound (``FormulaEncoder.bound_rho``; inf: none)
    rho_bound: float = np.inf

    @property
    def rho(self) -> int:
        """The robustness variable's column.

        Returns
        -------
        int
            Its index in the model.
        """
        return self.inverse.rho


def build(mission: Mission, margin: float, intersample: bool = True, relax: bool = False,
          lazy: dict[ast.Formula, np.ndarray] | None = None,
          relaxed_geometry: bool = False) -> Built:
    """Build the MILP of ``mission``.

    With ``relax``, requirement i may be dropped by setting its binary d_i, and the
    objective is the number of dropped requirements; rho is pinned to the margin there (a
    requirement that cannot reach it is dropped, not the whole model made infeasible, as
    bounding rho by the whole formula did).

    Parameters
    ----------
    mission : Mission
        The mission.
    margin : float
        The robustness the plan must reach (metres / signal units), > 0.
    intersample : bool
        Add inter-sample avoidance rows.
    relax : bool
        Build the relaxation of ``diagnose`` instead (see above).
    lazy : dict of Formula to numpy.ndarray, or None
        Lazy avoidance: the samples ((N+1,) bool masks) at which each avoided region is
        encoded (``FormulaEncoder``); None: every sample (eager).
    relaxed_geometry : bool
        Approximate circles and distances from outside (``FormulaEncoder``), for
        ``exact_check``.

    Returns
    -------
    Built
        The model and its read-back data.
    """
    mb = ModelBuilder()
    agents = {a.name: _agent_vars(mb, mission, a, discretise(a, mission.dt))
              for a in mission.agents}
    w_rob = mission.objective.weight("robustness")
    enc = FormulaEncoder(mission, mb, agents, intersample,
                         str(mission.options.get("disjunctions", "binary")),
                         margin, pinned=relax or not w_rob, lazy=lazy,
                         relaxed_geometry=relaxed_geometry)
    if relax:
        drop = mb.add_vars(len(mission.requirements), binary=True)
        for k, req in enumerate(mission.requirements):   # requirement k holds unless d_k
            s = enc.holds(nnf(req.formula))
            mb.add_rows(np.array([[s[0], drop[k]]]), [1.0, 1.0], 1.0, np.inf)
        mb.add_cost(drop, 1.0)
        return Built(mb.build(), agents, enc.inverse(), drop)
    rho = enc.root(nnf(mission.formula))
    w_effort = mission.objective.weight("effort")
    if w_effort:
        add_effort(mb, mission, agents, w_effort)
    if w_rob:
        mb.add_cost(np.array([rho]), w_rob)
    w_time = mission.objective.weight("time")
    if w_time:
        mb.add_cost(completion_time(mb, enc, mission.horizon), w_time)
    return Built(mb.build(), agents, enc.inverse(),
                 encoder=enc if lazy is not None else None, rho_bound=enc.rho_ub)


def add_effort(mb: ModelBuilder, mission: Mission, agents: dict[str, AgentVars],
               weight: float) -> None:
    """Add the effort cost of every agent to the objective.

    Effort sum_k |u_k - u_eq| dt (the seeds' cost, exactly linear) or, with ``option
    effort = quadratic``, sum_k (u_k - u_eq)^2 dt (a MIQP: SCIP only).

    The L1 norm is split, u - u_eq = P - N with P, N >= 0 and cost (P + N) dt: one
    equality per input and step. Exact for a positive weight, since an optimum never has
    both P and N positive (lowering both by their minimum keeps the row and lowers the
    cost), so P + N = |u - u_eq| there. The epigraph form S >= +-(u - u_eq) (two
    inequalities) poses the same LP, but SCIP's dual simplex took twice the iterations on
    it: seed Task 1, 52,584-64,919 against 28,184-28,585 LP iterations, 8.1-9.7 s
    against 5.3-5.6 s (benchmarks/README.md, "Update 8").

    Parameters
    ----------
    mb : ModelBuilder
        The model the columns, rows and costs are added to.
    mission : Mission
        The mission (its time step, agents and ``option effort``).
    agents : dict of str to AgentVars
        Each agent's columns.
    weight : float
        The objective's weight of effort.
    """
    norm = mission.options.get("effort", "l1")
    for a in mission.agents:
        U, ueq = agents[a.name].inputs, equilibrium_input(a)
        N = len(U)
        if norm == "quadratic":                        # S = u - ueq
            S = mb.add_vars(U.shape)
            mb.add_rows(np.column_stack([S.ravel(), U.ravel()]), [1.0, -1.0],
                        np.tile(-ueq, N), np.tile(-ueq, N))
            mb.add_quad_cost(S, weight * mission.dt)
            continue
        pos, neg = mb.add_vars(U.shape, lb=0.0), mb.add_vars(U.shape, lb=0.0)
        mb.add_rows(np.column_stack([U.ravel(), pos.ravel(), neg.ravel()]),
                    [1.0, -1.0, 1.0], np.tile(ueq, N), np.tile(ueq, N))   # u - P + N = ueq
        mb.add_cost(np.concatenate([pos.ravel(), neg.ravel()]), weight * mission.dt)


def completion_time(mb: ModelBuilder, enc: FormulaEncoder, horizon: float) -> np.ndarray:
    """Add the variable t_f (time units) that ``minimize time`` minimises.

    The time by which every eventuality the plan relies on is settled, i.e. t_f >= (w +
    h) dt for each ``F`` (and right side of ``U``) whose witness is sample w, h the
    horizon of its operand (so ``F G[0,2] A`` is settled when the 2 s stay ends).
    Eventualities that the plan does not rely on do not count; with none, t_f = 0.

    Parameters
    ----------
    mb : ModelBuilder
        The model.
    enc : FormulaEncoder
        The encoder of the formula (its ``witnesses``).
    horizon : float
        The mission's horizon (time units): t_f's upper bound.

    Returns
    -------
    numpy.ndarray of int, shape (1,)
        t_f's column.
    """
    tf = mb.add_vars(1, lb=0.0, ub=horizon)
    if enc.witnesses:
        z = np.concatenate([w[0] for w in enc.witnesses])
        when = np.concatenate([w[1] for w in enc.witnesses])
        mb.add_rows(np.column_stack([np.full(len(z), tf[0]), z]),
                    np.column_stack([np.ones(len(z)), -when]), 0.0, np.inf)
    return tf


def diagnose(mission: Mission, margin: float, opts: MilpOptions) -> tuple[str, ...]:
    """Explain why an infeasible mission is infeasible, as sentences.

    Regions that a buffer (an epsilon-robust formula) made empty or all-covering; a
    smallest set of requirements whose removal makes the rest satisfiable (one relaxation
    binary per requirement, minimising how many are dropped), or, when even dropping all
    leaves no trajectory, which agent cannot stay within its bounds and from when; and
    what each of doubling the horizon only, doubling the horizon and every time window,
    and doubling the input bounds would do (a "satisfiable" verdict is a plan the
    monitor accepted). Ctrl-C during one of its solves ends the diagnosis with what it
    found so far; so does its time budget (``_diagnosis_budget``: all its solves
    together, not each one the plan's time limit), and the last note says how long it
    took.

    Parameters
    ----------
    mission : Mission
        The infeasible mission.
    margin : float
        The robustness the plan had to reach.
    opts : MilpOptions
        The plan's options (solver, threads, ``diagnosis_time``).

    Returns
    -------
    tuple of str
        The sentences, in the order the checks ran.
    """
    notes = list(_vanished_regions(mission))
    budget = _Budget(_diagnosis_budget(mission, opts))
    try:
        _diagnose(mission, margin, opts, notes, budget)
    except _DiagnosisInterrupted:
        notes.append("diagnosis interrupted (Ctrl-C): no further solve was run")
    except _DiagnosisOutOfTime:
        notes.append(f"diagnosis stopped at its time budget of {budget.seconds:g} s "
                     "(option diagnosis_time): the checks above are all it ran")
    notes.append(f"diagnosis: {budget.solves} solve(s) in {budget.elapsed():.2f} s "
                 f"(budget {budget.seconds:g} s)")
    return tuple(notes)


def _diagnosis_budget(mission: Mission, opts: MilpOptions) -> float:
    """Return the seconds for the whole diagnosis.

    ``opts.diagnosis_time``, else the mission's ``option diagnosis_time``, else
    DIAGNOSIS_TIME.
    """
    if opts.diagnosis_time is not None:
        return float(opts.diagnosis_time)
    return float(mission.options.get("diagnosis_time", DIAGNOSIS_TIME))


class _DiagnosisInterrupted(Exception):
    """A solve of the diagnosis returned Status.INTERRUPTED: no further solve is run."""


class _DiagnosisOutOfTime(Exception):
    """The diagnosis's time budget is spent: no further solve is run."""


class _Budget:
    """The diagnosis's clock: every solve gets the time left of one shared budget."""

    def __init__(self, seconds: float):
        self.seconds, self.start, self.solves = seconds, time.perf_counter(), 0

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def options(self, threads: int | None) -> SolveOptions:
        """Return the options of the next solve, limited to the time left.

        _DiagnosisOutOfTime when none is.
        """
        left = self.seconds - self.elapsed()
        if left <= 0:
            raise _DiagnosisOutOfTime
        self.solves += 1
        return SolveOptions(left, None, threads)


def _diagnosis_solve(model: MilpModel, opts: MilpOptions, budget: _Budget) -> SolveResult:
    """Run ``solve`` within what is left of the budget.

    _DiagnosisOutOfTime when nothing is; raises _DiagnosisInterrupted when Ctrl-C stopped
    it. A solve that the budget cut short reports its undecided status; the next one is
    not run.
    """
    r = solve(model, opts.solver, budget.options(opts.threads))
    if r.status is Status.INTERRUPTED:
        raise _DiagnosisInterrupted
    return r


def _diagnose(mission: Mission, margin: float, opts: MilpOptions, notes: list[str],
              budget: _Budget) -> None:
    """``diagnose``'s solves, appending their sentences to ``notes``."""
    built = build(mission, margin, opts.intersample, relax=True)
    res = _diagnosis_solve(built.model, opts, budget)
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
        notes += _stuck_agents(mission, opts, budget)
        return
    for what, changed in _larger_missions(mission):
        notes.append(f"{what} {_verdict(changed, margin, opts, budget)}")


def _larger_missions(mission: Mission) -> Iterator[tuple[str, Mission]]:
    """Yield (what was changed, the changed mission) for the diagnosis to try."""
    twice = 2 * mission.horizon
    yield (f"doubling the horizon only (to {twice:g}, the formula's time windows kept)",
           replace(mission, horizon=twice))
    if any(getattr(f, "interval", ast.Interval()).bounded for f in ast.walk(mission.formula)):
        yield (f"doubling the horizon (to {twice:g}) and every time window of the formula",
               replace(mission, horizon=twice, requirements=tuple(
                   replace(r, formula=scale_time(r.formula, 2.0)) for r in mission.requirements)))
    if any(a.input_bounds for a in mission.agents):
        yield ("input bounds twice as wide", replace(mission, agents=tuple(
            replace(a, input_bounds=tuple(replace(b, lo=2 * b.lo, hi=2 * b.hi)
                                          for b in a.input_bounds)) for a in mission.agents)))


def _verdict(mission: Mission, margin: float, opts: MilpOptions, budget: _Budget) -> str:
    """Whether ``mission`` has a plan: solved, and a plan re-checked by the monitor."""
    try:
        check_size(mission, _size_limit(mission, opts))
        built = build(mission, margin, opts.intersample)
        r = _diagnosis_solve(built.model, opts, budget)
    except StlplanError as e:
        return f"was not tried ({e.message})"
    if r.x is not None:
        trace = _plan_of(mission, built, r).trace()
        if robustness(mission.formula, trace, mission.regions) > 0:
            return "would make the mission satisfiable"
        return "is undecided (the solver's plan fails the monitor)"
    if r.status is not Status.INFEASIBLE:
        return "is undecided"
    r = _diagnosis_solve(_relaxed(mission).model, opts, budget)    # as exact_check
    return "would not help" if _no_robustness(r) else "is undecided"


def _vanished_regions(mission: Mission) -> list[str]:
    """Note regions a buffer turned into nothing to enter or into an all-covering obstacle.

    The buffer is ``robustify``'s epsilon, or a written one; the obstacle would cover
    the whole workspace.
    """
    notes = []
    for f in dict.fromkeys(ast.walk(nnf(mission.formula))):
        if isinstance(f, ast.InRegion) and f.buffer < 0:
            if mission.regions[f.region].shape.polygon.buffer(f.buffer).is_empty:
                notes.append(f"region {f.region} shrunk by {-f.buffer:g} m (an "
                             "epsilon-robust or buffered `in`) is empty: nothing is inside it")
        elif isinstance(f, ast.Not) and isinstance(f.child, ast.InRegion) and f.child.buffer > 0:
            grown = mission.regions[f.child.region].shape.polygon.buffer(f.child.buffer)
            if grown.contains(mission.workspace.polygon):
                notes.append(f"region {f.child.region} grown by {f.child.buffer:g} m (an "
                             "epsilon-robust or buffered `!in`) covers the whole workspace")
    return notes


def _stuck_agents(mission: Mission, opts: MilpOptions, budget: _Budget) -> list[str]:
    """Find, for a mission with no trajectory even without requirements, the stuck agents.

    Each agent that cannot stay within the workspace and its state bounds over the
    horizon, with the last time it can (bisection on the horizon of its
    dynamics-and-bounds model).
    """
    notes = []
    for agent in mission.agents:
        if _alone(mission, agent, mission.steps, opts, budget):
            continue
        ok, bad = 0, mission.steps              # feasible with ok steps, not with bad
        while bad - ok > 1:
            mid = (ok + bad) // 2
            ok, bad = (mid, bad) if _alone(mission, agent, mid, opts, budget) else (ok, mid)
        note = (f"even with every requirement dropped there is no trajectory: agent "
                f"{agent.name} cannot stay within the workspace and its state bounds past "
                f"t = {ok * mission.dt:g} (the horizon is {mission.horizon:g}) under its "
                "dynamics and input bounds, from its start")
        if agent.model == "lti" and agent.params.get("discrete", 0) == 0:
            note += ("; its lti model is continuous-time (x' = A x + B u): if A and B are "
                     "the matrices of a discrete-time model, add `discrete = 1`")
        notes.append(note)
    return notes or ["even with every requirement dropped the solver finds no trajectory, "
                     "yet each agent alone stays within its bounds over the horizon "
                     "(undecided: numerical trouble?)"]


def _alone(mission: Mission, agent: Agent, steps: int, opts: MilpOptions,
           budget: _Budget) -> bool:
    """Tell whether ``agent`` has a trajectory over ``steps`` samples on its own.

    One that meets its dynamics, start, state and input bounds and the workspace
    (nothing else).
    """
    mb = ModelBuilder()
    _agent_vars(mb, replace(mission, horizon=steps * mission.dt), agent,
                discretise(agent, mission.dt))
    r = _diagnosis_solve(mb.build(), opts, budget)
    return r.status is not Status.INFEASIBLE


def _plan_of(mission: Mission, built: Built, result: SolveResult) -> Plan:
    """Return the plan that solution ``result.x`` of ``built`` describes (robustness unset)."""
    x = result.x
    assert x is not None, "a plan is read from a solution"
    times = np.arange(mission.steps + 1) * mission.dt
    trajs = tuple(Trajectory(a.name, times, a.states, x[built.agents[a.name].states],
                             a.inputs, x[built.agents[a.name].inputs]) for a in mission.agents)
    return Plan(mission.name, "milp", result.status, trajs,
                milp_robustness=float(x[built.rho]))


@dataclass(frozen=True)
class ModelSize:
    """An estimate of a mission's MILP: columns, rows, nonzeros of the matrix."""

    variables: float
    rows: float
    nonzeros: float


def estimate_size(mission: Mission) -> ModelSize:
    """Estimate the MILP's size from the mission alone.

    In time linear in the formula's size and independent of the horizon (so a horizon of
    10^8 samples is refused at once): per sample and per distinct subformula of the NNF,
    the variables and rows its encoding adds (``FormulaEncoder``), and per agent the
    dynamics rows. An estimate of the same order as what ``build`` makes
    (tests/milp/test_planner.py checks it against built models), used only to refuse a
    model too large to build.

    Parameters
    ----------
    mission : Mission
        The mission.

    Returns
    -------
    ModelSize
        Estimated variables, rows and nonzeros.
    """
    n1 = mission.steps + 1
    size = np.zeros(3)                                   # variables, rows, nonzeros
    for agent in mission.agents:
        n, m = len(agent.states), len(agent.inputs)
        H = 2 * _headings(agent) if agent.model == "unicycle" else 1
        size += n1 * np.array([n + m + H, n * (2 * H - 1) + 2 * H, n * (2 * H) * (2 + n + m)])
    for f in dict.fromkeys(ast.walk(nnf(mission.formula))):
        size += n1 * np.array(_per_sample(mission, f))
    return ModelSize(*map(float, size))


def _per_sample(mission: Mission, f: ast.Formula) -> tuple[float, float, float]:
    """(variables, rows, nonzeros) that the encoding of ``f`` adds per sample."""
    dt = mission.dt
    match f:
        case ast.LinPred(terms):
            return 1, 1, len(terms) + 2
        case ast.InRegion(name) | ast.Not(ast.InRegion(name)):
            J = _faces(mission.regions[name].shape)
            if isinstance(f, ast.InRegion):
                return 1, J, 4 * J
            return 1 + J, 1 + 2 * J, 1 + 9 * J
        case ast.Dist():
            return 9, 17, 97
        case ast.And(args) | ast.Or(args):
            return 1 + len(args), 1 + len(args), 3 * len(args) + 1
        case ast.Eventually(i, _) | ast.Always(i, _):
            a, b = i.steps(dt)
            w = 3 if b is None else b - a + 1
            return 1 + w, 1 + w, 3 * w + 1
        case ast.Until(i, _, _) | ast.Release(i, _, _):
            a, b = i.steps(dt)
            w = 1 if b is None else b - a + 1
            return 3 + w, 6 + a + w, 3 * (6 + a + w)
    return 1, 1, 2


def _faces(shape: Shape) -> int:
    """Half-planes of a region (``halfplanes``)."""
    if shape.kind == "box":
        return 4
    if shape.kind == "circle":
        return CIRCLE_FACES
    return len(shape.data)


def _size_limit(mission: Mission, opts: MilpOptions) -> float:
    if opts.max_model_size is not None:
        return float(opts.max_model_size)
    return float(mission.options.get("max_model_size", MAX_MODEL_SIZE))


def check_size(mission: Mission, limit: float) -> None:
    """Refuse a mission whose MILP ``estimate_size`` puts above ``limit`` nonzeros.

    This runs before anything of its size is built.

    Parameters
    ----------
    mission : Mission
        The mission.
    limit : float
        The largest number of nonzeros allowed.

    Raises
    ------
    StlplanError
        When the estimate is above ``limit`` (the message gives the estimate, the memory
        it needs and how to raise the limit).
    """
    est = estimate_size(mission)
    if est.nonzeros > limit:
        raise StlplanError(
            f"the MILP of mission {mission.name} would have about {est.variables:.3g} "
            f"variables, {est.rows:.3g} rows and {est.nonzeros:.3g} nonzeros (a solver "
            f"needs roughly {est.nonzeros * BYTES_PER_NONZERO / 1e9:.3g} GB for it), above "
            f"the limit of {limit:.3g} nonzeros ({mission.steps} samples: horizon "
            f"{mission.horizon:g} / time step {mission.dt:g})",
            hint="shorten the horizon or lengthen the time step, or raise the limit with "
                 "`option max_model_size = N` (stlplan plan --max-model-size N)")


def plan_milp(mission: Mission, opts: MilpOptions = MilpOptions()) -> Plan:
    """Plan ``mission`` with the MILP backend; the plan's robustness is the monitor's.

    An infeasible mission's plan carries a diagnosis in ``notes`` (within its own time
    budget, ``diagnosis_time``). A mission whose MILP would be too large (``check_size``)
    is refused before it is built. The plan's ``stats`` say what the solver did,
    ``settings`` what it was asked (to reproduce the plan), and ``guarantee`` whether
    avoidance also holds between samples (``plan_guarantee``).

    Parameters
    ----------
    mission : Mission
        The mission.
    opts : MilpOptions
        Solver and encoding options (defaults: SCIP, no limits).

    Returns
    -------
    Plan
        The plan, with trajectories when a solution was found; its ``robustness`` is
        ``stlplan.logic.robustness`` of the sampled trace.

    Raises
    ------
    StlplanError
        For a mission the backend cannot encode (too large, unsupported model, missing
        bounds), a bad option value, or an unknown or missing solver.
    """
    margin = opts.margin if opts.margin is not None else float(
        mission.options.get("margin", DEFAULT_MARGIN))
    check_size(mission, _size_limit(mission, opts))
    if opts.write_model:                  # the whole (eager) model, for other solvers
        write_model(build(mission, margin, opts.intersample).model, opts.write_model)
    run = _solve(mission, margin, opts)
    built, result = run.built, run.result
    model = built.model
    report = SolverReport(result.solver, result.status.value, result.objective, result.bound,
                          result.gap, run.build_seconds, result.seconds, model.num_vars,
                          model.num_binaries, model.num_rows, len(model.sos1))
    stats = _stats(run)
    settings = _settings(mission, margin, opts, run)
    notes = run.notes + result.notes
    if result.status is Status.INFEASIBLE:
        t0 = time.perf_counter()
        check, checked = exact_check(mission, opts)
        stats["exact_check_seconds"] = time.perf_counter() - t0
        unproved = _unproved(mission, margin, check, checked, notes, stats, settings)
        if unproved is not None:
            return unproved
        t0 = time.perf_counter()
        notes += diagnose(mission, margin, opts)
        stats["diagnosis_seconds"] = time.perf_counter() - t0
        return Plan(mission.name, "milp", result.status, report=report, notes=notes,
                    stats=stats, settings=settings)
    if result.x is None or result.status is Status.ERROR:
        return Plan(mission.name, "milp", result.status, report=report, notes=notes,
                    stats=stats, settings=settings)
    plan = replace(_plan_of(mission, built, result), report=report, notes=notes, stats=stats,
                   settings=settings)
    guarantee, why = plan_guarantee(mission, built.inverse, result.x, plan)
    plan = replace(plan, guarantee=guarantee, notes=plan.notes + why)
    return replace(plan, robustness=robustness(mission.formula, plan.trace(), mission.regions))


def exact_check(mission: Mission, opts: MilpOptions) -> tuple[Built, SolveResult]:
    """Solve the relaxation that decides whether an infeasible plan model proves anything.

    The plan's model is conservative: robustness at least the margin (> 0), the
    inter-sample rows (with a double integrator's bulge), circles inscribed where
    entered and circumscribed where avoided, the norm's polygon of ``dist`` inside the
    circle. Its infeasibility is not a proof that no trajectory satisfies the formula
    (a region entered through a gap narrower than the bulge, a robustness of 0.0005).
    This model has margin 0, no inter-sample rows, the geometry approximated from
    outside (``FormulaEncoder``'s ``relaxed_geometry``), and maximises rho (the
    mission's objective dropped). Every trajectory with sampled robustness >= 0 is a
    solution at rho = 0 (polygons' half-planes decide the sign exactly; clique rows
    are not added), so its infeasibility proves that none satisfies the formula.

    Parameters
    ----------
    mission : Mission
        The mission whose plan model is infeasible.
    opts : MilpOptions
        The plan's options (solver, time limit, threads, seed).

    Returns
    -------
    built : Built
        The relaxation.
    result : SolveResult
        Its solve.
    """
    built = _relaxed(mission)
    return built, solve(built.model, opts.solver, _solve_options(opts))


def _relaxed(mission: Mission) -> Built:
    """Build ``exact_check``'s model of ``mission``."""
    most_robust = replace(mission, objective=Objective(((-1.0, "robustness"),), "maximize"))
    return build(most_robust, 0.0, intersample=False, relaxed_geometry=True)


def _unproved(mission: Mission, margin: float, check: Built, checked: SolveResult,
              notes: tuple[str, ...], stats: dict[str, float],
              settings: Mapping[str, float | str]) -> Plan | None:
    """Return the plan of a mission whose plan model is infeasible, or None when it has none.

    None when ``checked`` (``exact_check``) proves it: no solution, or rho at most
    NO_ROBUSTNESS in every solution (a proved optimum of the relaxation; e.g. a goal
    reached exactly at its boundary). A solution the monitor accepts is a ``feasible``
    plan (never ``optimal``: the mission's objective was dropped); one it rejects is
    reported as such, undecided; without a solution the status is the check's (time
    limit, interrupted, error).
    """
    if checked.status is Status.INFEASIBLE:
        return None
    report = SolverReport(checked.solver, checked.status.value, checked.objective,
                          checked.bound, checked.gap, 0.0, checked.seconds,
                          check.model.num_vars, check.model.num_binaries,
                          check.model.num_rows, len(check.model.sos1))
    model = (f"the planner's model (robustness >= {margin:g}, the inter-sample rows, "
             "circles and distances approximated from inside) has no solution")
    if checked.x is None or checked.status is Status.ERROR:
        status = (checked.status if checked.status in (Status.INTERRUPTED, Status.ERROR)
                  else Status.TIME_LIMIT)
        return Plan(mission.name, "milp", status, report=report, stats=stats,
                    settings=settings, notes=notes + (
                        f"{model}; whether the mission has none was not decided (the check "
                        f"without them ended: {checked.status.value})",))
    plan = replace(_plan_of(mission, check, checked), status=Status.FEASIBLE,
                   report=report, stats=stats, settings=settings)
    rob = robustness(mission.formula, plan.trace(), mission.regions)
    if rob <= 0 and _no_robustness(checked):
        return None
    why = (f"{model}; this plan is from the model without them and maximises robustness "
           "(the mission's objective dropped)")
    if rob <= 0:
        why += ": the monitor rejects it, so whether the mission can be met is not decided"
    guarantee, reasons = plan_guarantee(mission, check.inverse, checked.x, plan)
    return replace(plan, guarantee=guarantee, robustness=rob,
                   notes=notes + (why,) + reasons)


#: the most robustness (signal units) a proved optimum of ``exact_check``'s model may
#: have for the mission to count as infeasible (the solvers' tolerances are 1e-9 or more)
NO_ROBUSTNESS = 1e-9


def _no_robustness(r: SolveResult) -> bool:
    """Tell whether ``exact_check``'s solve ``r`` proves no trajectory has robustness > 0.

    Infeasible, or a proved optimum of rho (its objective is -rho) at most NO_ROBUSTNESS.
    """
    return r.status is Status.INFEASIBLE or (
        r.status is Status.OPTIMAL and r.bound is not None and -r.bound <= NO_ROBUSTNESS)


#: models whose continuous path between two samples the inter-sample rows bound: a
#: straight segment (single integrator, velocity held) or a parabola within
#: ``path_bulge`` of its chord (double integrator, acceleration held)
BOUNDED_PATH = ("single_integrator", "double_integrator")
INTER_SAMPLE, SAMPLED = "inter-sample", "sampled"    #: of stlplan.results.GUARANTEES


def plan_guarantee(mission: Mission, inverse: Inverse, x: np.ndarray, plan: Plan
                   ) -> tuple[str, tuple[str, ...]]:
    """Return the guarantee of the plan made of solution ``x``, with notes.

    INTER_SAMPLE when every avoidance atom of the encoded formula (each ``!in(O)`` and
    ``dist(a, b) >= d``) has inter-sample rows that hold along the continuous path: the
    side chosen at a sample also holds at the next one, beyond the agent's bulge, so the
    atom holds on the whole path from each sample it is relied on at to the next
    (``FormulaEncoder._region`` / ``_dist``). That needs the rows (``intersample``, and
    O declared an ``obstacle``: a ``region`` gets none), a path the bulge bounds
    (``BOUNDED_PATH``), and doors that open and close at sample times only (one that
    appears between two samples is not seen); and the claim is then re-checked on the
    path itself (``_path_violations``), a failure noted. SAMPLED otherwise, and when the
    formula avoids nothing (the other atoms, ``in(A)`` among them, are checked at the
    samples only).

    Parameters
    ----------
    mission : Mission
        The mission.
    inverse : Inverse
        The read-back data of the model ``x`` solves.
    x : numpy.ndarray, shape (num_vars,)
        The solution.
    plan : Plan
        The plan read from it (its trajectories are simulated).

    Returns
    -------
    guarantee : str
        INTER_SAMPLE or SAMPLED.
    notes : tuple of str
        Why the re-check on the path failed, when it did.
    """
    avoid = [f for f in inverse.atoms if avoided(f) is not None
             or (isinstance(f, ast.Dist) and f.op in (">=", ">"))]
    if not inverse.intersample or not avoid:
        return SAMPLED, ()

    def bounded(agent: str) -> bool:
        return mission.agent(agent).model in BOUNDED_PATH

    def on_samples(times: tuple[tuple[float, float], ...] | None) -> bool:
        k = np.asarray(times if times is not None else (), dtype=float) / mission.dt
        return bool(np.all(np.abs(k - np.round(k)) <= 1e-9 * np.maximum(1.0, np.abs(k))))
    for f in avoid:
        if isinstance(f, ast.Dist):
            ok = bounded(f.a) and bounded(f.b)
        else:
            atom, agent = _region_atom(f)
            region = mission.regions[atom.region]
            ok = region.obstacle and bounded(agent) and on_samples(region.closed)
        if not ok:
            return SAMPLED, ()
    bad = _path_violations(mission, inverse, x, plan, avoid)
    if bad:
        return SAMPLED, (f"inter-sample check: the continuous path breaks {bad}; the plan "
                         "holds at its samples only (please report this)",)
    return INTER_SAMPLE, ()


def _region_atom(f: ast.Formula) -> tuple[ast.InRegion, str]:
    """Return (``in(a, R)``, a) of the avoidance atom ``f`` = ``!in(a, R)``.

    ``resolve_formula`` (stlplan/mission/loader.py) names the agent in every atom a
    planner is given.
    """
    atom = avoided(f)
    assert atom is not None and atom.agent is not None, f"{f} is not an !in(agent, R) atom"
    return atom, atom.agent


PATH_POINTS = 16    #: points per step at which ``_path_violations`` checks the path
PATH_TOL = 1e-5     #: metres: the solvers' feasibility tolerance (relative to rows of ~10 m)


def continuous_path(mission: Mission, plan: Plan, points: int = PATH_POINTS
                    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Simulate each agent's path between its samples.

    From each sample with that step's input held over ``points`` sub-steps (the exact
    zero-order hold of its continuous model, by ``zoh``, independent of the encoding's
    bulge). Only agents with a continuous-time linear model have a path here: a unicycle
    (planned through its linearisations) or a discrete-time lti model has none to
    simulate (tests/milp/test_types.py).

    Parameters
    ----------
    mission : Mission
        The mission.
    plan : Plan
        The plan (sampled states and inputs of each agent).
    points : int
        Sub-steps per step.

    Returns
    -------
    times : numpy.ndarray, shape (N * points + 1,)
        The times of the path's points (time units).
    paths : dict of str to numpy.ndarray
        Each such agent's (x, y) at those times, shape (N * points + 1, 2), metres.
    """
    h = mission.dt / points
    times = np.arange(mission.steps * points + 1) * h
    out = {}
    for a, tr in zip(mission.agents, plan.trajectories, strict=True):
        matrices = MODELS[a.model].matrices
        if matrices is None:
            continue
        A, B, c, discrete = matrices(a.params)
        if discrete:
            continue
        d = zoh(A, B, c, h)
        xs = [tr.states[0]]
        for k in range(mission.steps):
            x = tr.states[k]
            for _ in range(points):
                x = d.A @ x + d.B @ tr.inputs[k] + d.c
                xs.append(x)
        states = np.array(xs)
        out[a.name] = states[:, [a.states.index("x"), a.states.index("y")]]
    return times, out


def _path_violations(mission: Mission, inverse: Inverse, x: np.ndarray, plan: Plan,
                     avoid: list[ast.Formula]) -> str:
    """Return the first avoidance atom (as text) that the continuous path breaks, else "".

    The path is ``continuous_path``'s; an atom counts on a step [t, t + 1] from a sample
    t that the solution relies on it at (activation > 0) and, for an obstacle, where it
    is present at t (the rows' samples: one absent at t is absent between t and t + 1
    too, as doors switch at samples).
    """
    times, path = continuous_path(mission, plan)
    samples = np.arange(mission.steps) * mission.dt
    rely = np.zeros(len(times), bool)
    for f in avoid:
        used = x[inverse.atoms[f]][:-1] > 1e-6
        if isinstance(f, ast.Not):
            used &= mission.regions[_region_atom(f)[0].region].present(samples)
        on = np.flatnonzero(used)                                  # steps [t, t + 1]
        rely[:] = False
        for k in range(PATH_POINTS + 1):
            rely[on * PATH_POINTS + k] = True
        if isinstance(f, ast.Dist):
            gap = np.hypot(*(path[f.a][rely] - path[f.b][rely]).T)
            broken = np.any(gap < f.rhs - PATH_TOL)
        else:
            atom, agent = _region_atom(f)
            region = mission.regions[atom.region]
            inside = region.signed_distance(path[agent][rely], times[rely], atom.buffer)
            broken = np.any(inside > PATH_TOL)
        if broken:
            return str(f)
    return ""


@dataclass(frozen=True, eq=False)
class _Run:
    """What ``_solve`` did: the last model and its result, and the avoidance mode used.

    Seconds are summed over lazy rounds; also the measures ``auto`` chose the mode by.
    """

    built: Built
    result: SolveResult
    build_seconds: float
    mode: str                     #: "eager" or "lazy": what was run
    rounds: int = 1
    notes: tuple[str, ...] = ()
    pairs: int = 0                #: (half-plane, sample) pairs of avoided regions
    crowding: float = 0.0         #: share of the workspace the avoided regions cover
    nodes: int = 0                #: summed over the rounds
    lp_iterations: int = 0


def avoidance_mode(mission: Mission, opts: MilpOptions) -> str:
    """Return the requested avoidance mode ("auto", "eager" or "lazy").

    ``opts.avoidance``, else the mission's ``option avoidance``, else "auto".

    Parameters
    ----------
    mission : Mission
        The mission.
    opts : MilpOptions
        The plan's options.

    Returns
    -------
    str
        One of AVOIDANCE.

    Raises
    ------
    StlplanError
        When the mode named is not one of AVOIDANCE.
    """
    mode = opts.avoidance or str(mission.options.get("avoidance", "auto"))
    if mode not in AVOIDANCE:
        raise StlplanError(f"avoidance must be one of {', '.join(AVOIDANCE)}, got {mode!r}")
    return mode


def crowding(mission: Mission, built: Built) -> float:
    """Return the share of the workspace's area that the avoided regions cover.

    The regions the formula avoids (``!in``), each at its place at t = 0.

    Parameters
    ----------
    mission : Mission
        The mission.
    built : Built
        Its model (the avoided regions are read from its ``inverse``).

    Returns
    -------
    float
        The share, in [0, 1]; 0 when the formula avoids nothing.
    """
    from shapely.ops import unary_union
    regions = {_region_atom(a.atom)[0].region for a in built.inverse.avoid}
    if not regions:
        return 0.0
    ws = mission.workspace.polygon
    cover = unary_union([mission.regions[r].shape.polygon for r in sorted(regions)])
    return float(cover.intersection(ws).area / ws.area)


def _solve(mission: Mission, margin: float, opts: MilpOptions) -> _Run:
    """Build and solve under the avoidance mode.

    Eager (every row at once), lazy (``_solve_lazily``), or auto: the model without
    avoidance rows (lazy's first round) is built, then eager is chosen when the
    workspace is CROWDED or eager's avoidance binaries are few beside the rest
    (PAIRS_PER_BINARY), lazy otherwise.
    """
    mode = avoidance_mode(mission, opts)
    t0 = time.perf_counter()
    first = build(mission, margin, opts.intersample, lazy={}) if mode != "eager" else None
    pairs, crowd = 0, 0.0
    if first is not None:
        chosen, pairs, crowd = auto_avoidance(mission, first)
        mode = chosen if mode == "auto" or pairs == 0 else mode
    if mode == "lazy" and first is not None:     # (lazy is only ever chosen with first)
        return replace(_solve_lazily(mission, margin, opts, first, time.perf_counter() - t0),
                       pairs=pairs, crowding=crowd)
    # lazy's first model made eager in place: every avoided region at every sample
    # (with nothing to avoid it is the eager one already); eager asked for: built so
    built = build(mission, margin, opts.intersample) if first is None else _all_avoided(first)
    if first is None:                      # eager asked for: its measures, for the stats
        pairs, crowd = built.inverse.pairs, crowding(mission, built)
    build_seconds = time.perf_counter() - t0
    pin = bound_pin(mission, built, opts)
    if pin is None:
        result = solve(built.model, opts.solver, _solve_options(opts))
    else:
        result = solve_at_bound(built.model, built.rho, pin, _runner(opts), opts.time_limit)
    return _Run(built, result, build_seconds, "eager", 1, (), pairs, crowd,
                int(result.stats.get("nodes") or 0), int(result.stats.get("lp_iterations") or 0))


def bound_pin(mission: Mission, built: Built, opts: MilpOptions) -> float | None:
    """Return the bound rho is first asked to reach (``solve_at_bound``), or None.

    rho's a priori bound when robustness is the whole objective (``maximize
    robustness``), the pin is finite and above the margin, and neither
    ``opts.bound_first`` nor the mission's ``option bound_first`` is off.

    Parameters
    ----------
    mission : Mission
        The mission.
    built : Built
        Its model.
    opts : MilpOptions
        The planner's options.

    Returns
    -------
    float or None
        The bound (metres / signal units), or None: solve the model as posed.
    """
    obj = mission.objective
    alone = obj.weight("robustness") < 0 and not any(
        obj.weight(t) for t in {t for _, t in obj.terms} - {"robustness"})
    # (a pin at or below rho's own lower bound would pose the same model twice)
    lb = built.model.lb[built.rho]
    return (built.rho_bound if _bound_first(mission, opts) and alone
            and np.isfinite(built.rho_bound) and pin_value(built.rho_bound) > lb else None)


def _bound_first(mission: Mission, opts: MilpOptions) -> bool:
    """Tell whether rho is asked at its bound first: ``opts``, else the mission, else on."""
    if opts.bound_first is not None:
        return opts.bound_first
    return mission.options.get("bound_first", "on") == "on"


def _runner(opts: MilpOptions) -> Run:
    """Return the ``attain.Run`` of ``opts``: one solve with its solver and settings."""
    def run(model: MilpModel, time_limit: float | None, nodes: int | None,
            offset: float) -> SolveResult:
        return solve(model, opts.solver, replace(_solve_options(opts, time_limit, offset),
                                                 node_limit=nodes))
    return run


def _all_avoided(first: Built) -> Built:
    """Return ``first`` (lazy's first model) with each avoided region encoded at every sample.

    The eager model's rows, appended (``FormulaEncoder.extend``) instead of a second
    build of the whole mission.
    """
    enc = first.encoder
    assert enc is not None, "lazy's first model keeps its encoder"
    full: dict[ast.Formula, np.ndarray] = {a.atom: np.ones(enc.N + 1, bool)
                                           for a in first.inverse.avoid}
    if not full:
        return first
    enc.extend(full)
    return replace(first, model=enc.mb.build(), inverse=enc.inverse(), encoder=None)


def auto_avoidance(mission: Mission, first: Built) -> tuple[str, int, float]:
    """Choose what ``avoidance = auto`` runs for ``mission``.

    Given its model ``first`` without avoidance rows: eager when the avoided regions
    cover at least CROWDED of the workspace, or when eager's avoidance binaries
    (``pairs``, one per half-plane and sample) number at most PAIRS_PER_BINARY per
    binary or SOS1 member of ``first``; lazy otherwise; eager when nothing is avoided
    (one model).

    Parameters
    ----------
    mission : Mission
        The mission.
    first : Built
        Its model without avoidance rows (lazy's first round).

    Returns
    -------
    mode : str
        "eager" or "lazy".
    pairs : int
        Eager's (half-plane, sample) pairs.
    crowding : float
        The share of the workspace the avoided regions cover.
    """
    pairs = first.inverse.pairs
    crowd = crowding(mission, first)
    rest = first.model.num_binaries + sum(len(g) for g in first.model.sos1)
    eager = pairs == 0 or crowd >= CROWDED or pairs <= PAIRS_PER_BINARY * rest
    return ("eager" if eager else "lazy"), pairs, crowd


def _stats(run: _Run) -> dict[str, float]:
    """Return the plan's ``stats``: model size, lazy rounds, solver work, times per phase (s).

    With ``bound_first``, also the seconds of the pinned attempt and whether its plan
    reached the bound (1) or not (0; ``solve_at_bound``).

    Numbers only (a value the solver did not give is left out).
    """
    m, r = run.built.model, run.result
    stats = {"variables": m.num_vars, "binaries": m.num_binaries, "rows": m.num_rows,
             "sos1_sets": len(m.sos1), "avoidance_pairs": run.pairs,
             "crowding": round(run.crowding, 4), "lazy_rounds": run.rounds if run.mode ==
             "lazy" else 0, "nodes": run.nodes, "lp_iterations": run.lp_iterations,
             "root_bound": r.stats.get("root_bound"), "build_seconds": run.build_seconds,
             "presolve_seconds": r.stats.get("presolve_seconds"), "solve_seconds": r.seconds,
             "pin_seconds": r.stats.get("pin_seconds"),
             "pin_attained": r.stats.get("pin_attained")}
    return {k: v for k, v in stats.items() if v is not None}


def _settings(mission: Mission, margin: float, opts: MilpOptions,
              run: _Run) -> dict[str, str | float]:
    """Return the plan's ``settings``: what it was made with (to reproduce it)."""
    out = {"solver": run.result.solver, "solver_version": run.result.version,
           "avoidance": avoidance_mode(mission, opts), "avoidance_used": run.mode,
           "intersample": "on" if opts.intersample else "off", "margin": margin,
           "time_limit": opts.time_limit, "gap": opts.gap, "threads": opts.threads,
           "seed": opts.seed, "max_model_size": _size_limit(mission, opts),
           "disjunctions": str(mission.options.get("disjunctions", "binary")),
           "diagnosis_time": _diagnosis_budget(mission, opts),
           "bound_first": "on" if _bound_first(mission, opts) else "off"}
    return {k: v for k, v in out.items() if v is not None and v != ""}


def _solve_options(opts: MilpOptions, time_limit: float | None = None,
                   offset: float = 0.0) -> SolveOptions:
    progress = opts.progress
    if progress is not None and offset:
        report = progress

        def shifted(t: float, inc: float | None, bound: float, gap: float | None) -> None:
            report(t + offset, inc, bound, gap)
        progress = shifted
    return SolveOptions(opts.time_limit if time_limit is None else time_limit, opts.gap,
                        opts.threads, opts.verbose, progress, opts.seed)


def _solve_lazily(mission: Mission, margin: float, opts: MilpOptions, first: Built,
                  build_seconds: float) -> _Run:
    """Plan by lazy avoidance (constraint generation).

    Solve ``first`` (no rows for avoided regions), then add them at the samples where
    the solution enters one (and the samples either side) and solve again, until a
    solution needs none. That solution satisfies every row of the eager model, and it is
    optimal for the relaxation, so it is optimal for the eager model too; each round's
    bound is a valid bound for it. Pays where most obstacles are far from the optimal
    path (seed Task 1: none binds). With SCIP the rounds extend one model in place
    (``FormulaEncoder.extend``, ``ScipSession``); other solvers get the model rebuilt
    each round.
    """
    session = ScipSession() if opts.solver == "scip" and SOLVERS["scip"].available() else None
    solve_seconds = 0.0
    rounds = nodes = iterations = 0
    built = first
    grow: dict[ast.Formula, np.ndarray] = {}
    while True:
        rounds += 1
        if rounds > 1:
            t0 = time.perf_counter()
            built = _next_round(mission, margin, opts, built, grow, session is not None)
            build_seconds += time.perf_counter() - t0
        left = None if opts.time_limit is None else max(opts.time_limit - solve_seconds, 0.0)
        o = _solve_options(opts, left, solve_seconds)
        if session is None:
            result = solve(built.model, opts.solver, o)
        else:
            result = (session.solve if rounds == 1 else session.extend)(built.model, o)
        solve_seconds += result.seconds
        nodes += int(result.stats.get("nodes") or 0)
        iterations += int(result.stats.get("lp_iterations") or 0)
        bad = built.inverse.violations(result.x) if result.x is not None else {}
        stopped = result.status is Status.INTERRUPTED or (left is not None
                                                          and left <= result.seconds)
        if not bad or stopped:
            break
        grow = {}
        for f, mask in bad.items():
            grow[f] = mask.copy()
            grow[f][1:] |= mask[:-1]
            grow[f][:-1] |= mask[1:]
    if bad:              # out of time or Ctrl-C, with a best solution that enters one
        result = _best_avoiding(result, built.inverse)
    result = replace(result, seconds=solve_seconds)
    encoded = sum(int(m.sum()) for m in (built.inverse.lazy or {}).values())
    notes: tuple[str, ...] = (f"lazy avoidance: {rounds} round(s); avoided regions encoded "
                              f"at {encoded} (region, sample) pairs",)
    if result.status is Status.INTERRUPTED and result.x is None and bad:
        notes += (f"Ctrl-C came before lazy round {rounds} found a solution that avoids every "
                  "obstacle (the incumbents shown enter one): no plan is kept",)
    if result.status is Status.TIME_LIMIT:
        notes += (f"the time limit ended lazy round {rounds} before it settled; where the "
                  "path must wind between obstacles, `option avoidance = eager` finds a "
                  "plan sooner (specs/task2.stl)",)
    return _Run(built, result, build_seconds, "lazy", rounds, notes, nodes=nodes,
                lp_iterations=iterations)


def _best_avoiding(result: SolveResult, inverse: Inverse) -> SolveResult:
    """Replace a stopped lazy round's solution by its best pooled one that avoids all.

    ``result`` is a lazy round stopped (Ctrl-C, time limit) with a best solution that
    enters an avoided region; it gets its best pooled solution that enters none in its
    place (a plan of the eager model, not proved optimal), or no solution when none
    does. The gap is relative to that solution's objective.
    """
    status = Status.INTERRUPTED if result.status is Status.INTERRUPTED else Status.TIME_LIMIT
    for obj, x in result.pool:
        if not inverse.violations(x):
            gap = (abs(obj - result.bound) / max(abs(obj), 1e-9)
                   if result.bound is not None and np.isfinite(result.bound) else None)
            return replace(result, status=status, x=x, objective=obj, gap=gap)
    return replace(result, status=status, x=None, objective=None, gap=None)


def _next_round(mission: Mission, margin: float, opts: MilpOptions, built: Built,
                grow: dict[ast.Formula, np.ndarray], in_place: bool) -> Built:
    """Return the model of lazy avoidance's next round.

    ``built``'s with each avoided region also encoded at the samples of ``grow``;
    ``in_place``: appended to ``built``'s own model (its columns and rows keep their
    indices), else built anew.
    """
    if in_place:
        enc = built.encoder
        assert enc is not None, "a lazy round's model keeps its encoder"
        enc.extend(grow)
        return replace(built, model=enc.mb.build(), inverse=enc.inverse())
    masks = dict(built.inverse.lazy or {})
    for f, mask in grow.items():
        masks[f] = masks.get(f, np.zeros_like(mask)) | mask
    return build(mission, margin, opts.intersample, lazy=masks)
