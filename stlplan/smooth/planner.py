"""The Bezier MILP planner: ``plan_bernstein(mission, BernsteinOptions) -> Plan``.

Builds the continuous-time encoding (``stlplan.smooth.encode``), solves it with the
MILP solver adapters, and checks the plan twice, independently of the solver:

1. the monitor (``stlplan.logic.robustness``) on dense samples of the curves (at least
   ``MIN_SAMPLES`` per segment, joints included) must be at least the certified bound
   rho (else the encoding has a bug: ``EncodingBug``, never a verdict);
2. for every obstacle, the certified minimum distance of each agent's curve
   (``distance.curve_polygon_distance``, hulls and subdivision) over the segments where
   the obstacle exists: the plan's "certified clearance"; for every pair of agents in
   a ``dist`` atom, the certified minimum distance between their curves over the whole
   plan (``distance.curve_curve_distance``): the "certified separation".

The guarantee is "continuous-time certified" when rho > 0 (the MILP's robustness is a
lower bound of the continuous-time robustness), else "sampled". ``X c`` means c one
mission step dt later (``stlplan.logic.rewrite.next_as_shift``), on the dense samples as in the
encoding.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.rewrite import nnf
from stlplan.logic.robustness import robustness
from stlplan.milp.model import ModelBuilder
from stlplan.milp.planner import BYTES_PER_NONZERO, MAX_MODEL_SIZE
from stlplan.milp.solvers import SolveOptions, Status, solve
from stlplan.mission.model import Mission
from stlplan.results import Plan, SolverReport, Trajectory
from stlplan.smooth.bernstein import basis, derivative_matrix
from stlplan.smooth.distance import curve_curve_distance, curve_polygon_distance
from stlplan.logic.rewrite import next_as_shift
from stlplan.smooth.encode import BezierEncoder

DEFAULT_DEGREE = 5      #: Bezier degree per segment (C^1 joints need >= 2; 5 leaves 2 free
                        #: interior control points per axis after position and velocity)
DEFAULT_MARGIN = 1e-3   #: certified robustness the plan must reach
MIN_SAMPLES = 20        #: dense monitor samples per segment (issue 16, item 5)
AGREE_TOL = 1e-6        #: dense monitor >= certified bound - AGREE_TOL, or a bug
CONTINUOUS = "continuous-time certified"
SAMPLED = "sampled"


class EncodingBug(RuntimeError):
    """The dense monitor found the plan below the certified bound: a bug in the encoding.

    Never reported as a verdict.
    """


@dataclass(frozen=True)
class BernsteinOptions:
    """Options of the Bezier MILP planner (``plan_bernstein``; ``--backend bernstein``).

    Parameters
    ----------
    degree : int, default DEFAULT_DEGREE (5)
        Bezier degree per segment (C^1 joints need >= 2).
    segments : int, optional
        Number of segments K over the horizon; None: ``default_segments`` (and one retry
        with 2K when the first segmentation certifies no plan).
    solver : str, default "scip"
        MILP solver, ``"scip"`` or ``"highs"``.
    margin : float, optional
        Certified robustness the plan must reach (atom units; default the mission's
        ``option margin``, else ``DEFAULT_MARGIN``).
    time_limit : float, optional
        Solver wall-clock limit (s).
    gap : float, optional
        Relative optimality gap at which to stop.
    threads : int, optional
        Solver threads.
    verbose : bool, default False
        Print the solver's log.
    refine : str, default "none"
        ``"none"`` or ``"nonlinear"`` (the NLP of ``stlplan.smooth.nlp`` afterwards,
        applied by the backend).
    """

    degree: int = DEFAULT_DEGREE
    segments: int | None = None          #: None: ``default_segments``
    solver: str = "scip"
    margin: float | None = None
    time_limit: float | None = None
    gap: float | None = None
    threads: int | None = None
    verbose: bool = False
    refine: str = "none"                 #: "none" | "nonlinear" (helper B's NLP)


def default_segments(mission: Mission) -> int:
    """Choose the number K of segments, each T = horizon / K in [1, 2] time units.

    The K that puts the most time bounds of the formula on joints (b K / horizon whole: a
    window that starts and ends on joints maps onto segments without loss), then the
    fewest segments (the MILP's binaries grow with K).

    Parameters
    ----------
    mission : Mission
        The mission (its formula and horizon).

    Returns
    -------
    int
        K >= 1.
    """
    bounds = []
    for f in ast.walk(mission.formula):
        i = getattr(f, "interval", None)
        if i is not None:
            bounds += [v for v in (i.lo, i.hi) if math.isfinite(v) and v > 0]
    H = mission.horizon

    def score(K: int) -> tuple[int, int]:
        aligned = sum(abs(b * K / H - round(b * K / H)) < 1e-9 for b in bounds)
        return aligned, -K

    # never empty: [H/2, H] holds an integer when H >= 2, and the range is {1} below
    return max(range(max(1, math.ceil(H / 2 - 1e-9)), max(1, math.floor(H + 1e-9)) + 1),
               key=score)


def _samples_per_segment(mission: Mission, K: int) -> int:
    """Return the dense samples per segment: at least MIN_SAMPLES, dividing dt.

    Every time bound (a multiple of dt) then falls on a sample, and so does every
    joint: with g = gcd(K, steps), S0 = steps / g samples per segment give the period
    dt g / K.
    """
    s0 = mission.steps // math.gcd(K, mission.steps)
    return s0 * math.ceil(MIN_SAMPLES / s0)


def plan_bernstein(mission: Mission, opts: BernsteinOptions = BernsteinOptions()) -> Plan:
    """Plan ``mission`` with piecewise Bezier curves certified in continuous time (MILP).

    With the default segmentation, a mission with no certified plan for it is tried once
    more with twice the segments (the encoding is conservative: shorter segments are
    less so); an explicit ``segments`` is tried alone. The plan is checked by the
    monitor on dense samples and by certified clearances (module docstring).

    Parameters
    ----------
    mission : Mission
        The loaded mission (planar integrators, unicycles, cars, fixed-wing agents).
    opts : BernsteinOptions, optional
        Degree, segmentation and solver options.

    Returns
    -------
    Plan
        Backend ``"bernstein"``: dense samples, Bezier coefficients per agent, the
        dense monitor's robustness, the certified bound (``milp_robustness``) and the
        guarantee (``"continuous-time certified"`` when that bound is > 0, else
        ``"sampled"``).

    Raises
    ------
    StlplanError
        If the mission minimises time (not encoded by this backend).
    EncodingBug
        If the dense monitor is below the certified bound (a bug, never a verdict).

    References
    ----------
    Cichella, Kaminer et al., "Optimal multi-vehicle motion planning using Bernstein
    approximants", IEEE TAC 2021 (Bernstein transcription, convex hull property);
    docs/design.md "Smooth plans: the continuous-time Bezier MILP".
    """
    if mission.objective.weight("time"):
        raise StlplanError("the bernstein backend does not encode `minimize time` yet; "
                           "use --backend milp")
    margin = opts.margin if opts.margin is not None else float(
        mission.options.get("margin", DEFAULT_MARGIN))
    if opts.segments is not None:
        return _plan_with(mission, opts, opts.segments, margin)
    K = default_segments(mission)
    first = _plan_with(mission, opts, K, margin)
    if first.status is not Status.INFEASIBLE:
        return first
    try:
        second = _plan_with(mission, opts, 2 * K, margin)
    except _TooLarge:              # the retry only: the first answer stands
        return first
    return replace(second, notes=first.notes[-1:] + second.notes)


class _TooLarge(StlplanError):
    """The Bezier MILP grew above the mission's model size limit while being built."""


class _SizedBuilder(ModelBuilder):
    """A ``ModelBuilder`` that stops, as soon as its rows pass ``limit`` nonzeros.

    The Bezier MILP grows with segments x degree, and faster where windows span many
    segments (a stay), so it is measured while built rather than estimated.
    """

    def __init__(self, mission: Mission, degree: int, segments: int) -> None:
        super().__init__()
        self._limit = float(mission.options.get("max_model_size", MAX_MODEL_SIZE))
        self._what = (mission.name, degree, segments)
        self._nonzeros = 0

    def add_rows(self, cols: ArrayLike, vals: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> None:
        """Add rows as ``ModelBuilder.add_rows``, refusing a model above the limit.

        Parameters
        ----------
        cols, vals, lo, hi
            As ``ModelBuilder.add_rows``.
        """
        self._nonzeros += np.atleast_2d(np.asarray(cols)).size
        if self._nonzeros > self._limit:
            name, degree, segments = self._what
            raise _TooLarge(
                f"the Bezier MILP of mission {name} with {segments} segments of degree "
                f"{degree} has more than {self._limit:.3g} nonzeros (a solver needs "
                f"roughly {self._limit * BYTES_PER_NONZERO / 1e9:.3g} GB or more for it)",
                hint="use fewer segments (--segments) or a lower --degree, or raise the "
                     "limit with `option max_model_size = N`")
        super().add_rows(cols, vals, lo, hi)


def _plan_with(mission: Mission, opts: BernsteinOptions, K: int, margin: float) -> Plan:
    """Plan ``mission`` with K segments (one try of ``plan_bernstein``)."""
    t0 = time.perf_counter()
    mb = _SizedBuilder(mission, opts.degree, K)
    w_rob = mission.objective.weight("robustness")
    enc = BezierEncoder(mission, mb, opts.degree, K, margin, pinned=not w_rob)
    rho = enc.root(nnf(mission.formula))
    if w_rob:
        mb.add_cost(np.array([rho]), w_rob)
    if mission.objective.weight("effort"):
        _effort(mb, mission, enc, mission.objective.weight("effort"))
    model = mb.build()
    build_seconds = time.perf_counter() - t0
    result = solve(model, opts.solver, SolveOptions(opts.time_limit, opts.gap, opts.threads,
                                                    opts.verbose))
    report = SolverReport(result.solver, result.status.value, result.objective, result.bound,
                          result.gap, build_seconds, result.seconds, model.num_vars,
                          model.num_binaries, model.num_rows)
    notes = tuple(enc.notes) + (f"{K} Bezier segments of degree {opts.degree}, "
                                f"{enc.T:g} time units each, C^1 joints",)
    stats = {"segments": K, "degree": opts.degree}
    if result.x is None or result.status is Status.ERROR:
        if result.status is Status.INFEASIBLE:
            notes += ("infeasible in continuous time for this segmentation: no piecewise "
                      f"Bezier plan of {K} segments of degree {opts.degree} certifies the "
                      "formula (more segments or a higher degree may)",)
        return Plan(mission.name, "bernstein", result.status, report=report,
                    notes=notes, stats=stats, guarantee=SAMPLED)
    coeffs = {name: result.x[v.P] for name, v in enc.agents.items()}
    certified = float(result.x[rho])
    plan = Plan(mission.name, "bernstein", result.status,
                _trajectories(mission, coeffs, enc.T), report=report,
                milp_robustness=certified, notes=notes, stats=stats,
                coefficients=coeffs, durations=(enc.T,) * K,
                guarantee=CONTINUOUS if certified > 0 else SAMPLED)
    return check(mission, plan)


def check(mission: Mission, plan: Plan) -> Plan:
    """Check a Bezier plan independently of the MILP: dense monitor, bounds, clearances.

    Parameters
    ----------
    mission : Mission
        The mission.
    plan : Plan
        A plan with Bezier coefficients and dense samples.

    Returns
    -------
    Plan
        The plan with the dense monitor's robustness (lowered to minus the excess of a
        violated state or input bound), its certified clearances and separations in
        ``notes`` and ``stats``.

    Raises
    ------
    EncodingBug
        When the dense monitor is below the certified bound (by more than
        ``AGREE_TOL``).
    """
    dense = robustness(next_as_shift(mission.formula, mission.dt), plan.trace(),
                       mission.regions)
    certified = plan.milp_robustness
    if certified is not None and dense < certified - AGREE_TOL:
        raise EncodingBug(f"bernstein backend: the dense monitor gives robustness {dense:.9g} "
                          f"below the certified bound {certified:.9g} (mission "
                          f"{mission.name}): a bug in the encoding")
    broken = bound_violations(mission, plan)
    if broken:
        worst = max(v for _, v, _ in broken)
        dense = min(dense, -worst)
        plan = replace(plan, guarantee=SAMPLED, notes=plan.notes + tuple(
            f"agent {a}: the bound {b} is exceeded by {v:.4g} at t = {t:g} on the dense "
            "samples: the plan is not feasible for this vehicle (robustness set to minus "
            "the excess; --refine nonlinear solves on the vehicle's model)"
            for a, v, (b, t) in broken))
    clear = clearances(mission, plan)
    apart = separations(mission, plan)
    notes = plan.notes + tuple(
        f"certified clearance of agent {a} from obstacle {o}: >= {round_down(d)} m"
        for (a, o), d in clear.items()) + tuple(
        f"certified separation of agents {a} and {b} over the whole plan: "
        f">= {round_down(d)} m" for (a, b), d in apart.items())
    stats = dict(plan.stats) | {"dense_samples_per_segment": _samples_per_segment(
        mission, len(plan.durations)) if plan.durations else 0} | {
        f"clearance.{a}.{o}": d for (a, o), d in clear.items()} | {
        f"separation.{a}.{b}": d for (a, b), d in apart.items()}
    return replace(plan, robustness=dense, notes=notes, stats=stats)


def bound_violations(mission: Mission, plan: Plan, tol: float = 1e-6
                     ) -> list[tuple[str, float, tuple[str, float]]]:
    """Evaluate each agent's state and input bounds on the plan's dense samples.

    An independent check of the hodograph rows, and the only check of the bounds the
    encoding leaves to the refinement, such as a car's turn rate.

    Parameters
    ----------
    mission : Mission
        The mission (its agents' bounds).
    plan : Plan
        The plan, with dense samples.
    tol : float, default 1e-6
        Excess (bound units) tolerated.

    Returns
    -------
    list of (str, float, (str, float))
        (agent, excess, (the bound's text, the time of the worst excess)) for each bound
        exceeded by more than ``tol``.
    """
    out = []
    for tr in plan.trajectories:
        agent = mission.agent(tr.agent)
        cols = {n: tr.states[:-1, j] for j, n in enumerate(tr.state_names)}
        cols |= {n: tr.inputs[:, j] for j, n in enumerate(tr.input_names)}
        for b in agent.state_bounds + agent.input_bounds:
            value = sum(c * cols[n] for c, n in b.terms)
            excess = np.maximum(b.lo - value, value - b.hi)
            k = int(np.argmax(excess))
            if excess[k] > tol:
                text = " + ".join(f"{c:g} {n}" for c, n in b.terms)
                out.append((tr.agent, float(excess[k]),
                            (f"{b.lo:g} <= {text} <= {b.hi:g}", float(tr.times[k]))))
    return out


def round_down(x: float, digits: int = 4) -> str:
    """Round ``x`` DOWN to ``digits`` significant digits: a printed lower bound stays one.

    Parameters
    ----------
    x : float
        The value to print (a lower bound: a robustness or clearance, metres).
    digits : int, default 4
        Significant digits kept.

    Returns
    -------
    str
        ``x`` rounded towards -inf to ``digits`` significant digits, in ``%g`` form (a
        negative value's magnitude is rounded up); zero and non-finite values as ``%g``.

    Examples
    --------
    >>> round_down(0.123456), round_down(2.0), round_down(-0.1234561), round_down(-2.0)
    ('0.1234', '2', '-0.1235', '-2')
    """
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    scale = 10 ** (digits - 1 - math.floor(math.log10(abs(x))))
    return f"{math.floor(x * scale) / scale:g}"


def clearances(mission: Mission, plan: Plan, tol: float = 1e-3) -> dict[tuple[str, str], float]:
    """Certify each agent's distance from each obstacle over the segments where it exists.

    Moving obstacles: relative motion, exact as it is affine in t.

    Parameters
    ----------
    mission : Mission
        The mission (its obstacles).
    plan : Plan
        A plan with Bezier coefficients.
    tol : float, default 1e-3
        Tolerance (metres) of the certified distance.

    Returns
    -------
    dict of (str, str) to float
        Per (agent, obstacle): a certified lower bound (metres) of the distance of the
        agent's curve to the obstacle.
    """
    out = {}
    edges = np.concatenate([[0.0], np.cumsum(plan.durations)])
    for name, ctrl in plan.coefficients.items():
        for obs in mission.obstacles:
            lows = []
            for k, P in enumerate(ctrl):
                a, b = edges[k], edges[k + 1]
                if obs.closed is not None and not any(t0 <= b and a <= t1
                                                      for t0, t1 in obs.closed):
                    continue
                rel = P
                if obs.velocity is not None:      # the curve relative to the moving shape
                    n = len(P) - 1
                    tt = a + np.arange(n + 1) * (b - a) / n
                    rel = P - tt[:, None] * np.asarray(obs.velocity)[None, :]
                verts = np.asarray(obs.shape.polygon.exterior.coords)[:-1]
                lows.append(curve_polygon_distance(rel, verts, tol, a, b).lower)
            if lows:
                out[(name, obs.name)] = float(min(lows))
    return out


def separations(mission: Mission, plan: Plan, tol: float = 1e-3
                ) -> dict[tuple[str, str], float]:
    """Certify the distance of each pair of agents named together in a ``dist`` atom.

    ``curve_curve_distance`` segment by segment: hulls of the difference curve and
    subdivision.

    Parameters
    ----------
    mission : Mission
        The mission (its ``dist`` atoms).
    plan : Plan
        A plan with Bezier coefficients.
    tol : float, default 1e-3
        Tolerance (metres) of the certified distance.

    Returns
    -------
    dict of (str, str) to float
        Per pair (sorted names): a certified lower bound (metres) of min over the whole
        plan of |p_a(t) - p_b(t)|.
    """
    pairs = {tuple(sorted((f.a, f.b))) for f in ast.walk(mission.formula)
             if isinstance(f, ast.Dist)}
    edges = np.concatenate([[0.0], np.cumsum(plan.durations)])
    return {(a, b): float(min(
        curve_curve_distance(Pa, Pb, tol, edges[k], edges[k + 1]).lower
        for k, (Pa, Pb) in enumerate(zip(plan.coefficients[a], plan.coefficients[b],
                                         strict=True))))
        for a, b in sorted(pairs)}


def _effort(mb: ModelBuilder, mission: Mission, enc: BezierEncoder, weight: float) -> None:
    """Add the effort cost: an upper bound of the integral of |u| or u^2 over the plan.

    ``option effort = l1`` or ``quadratic``; u is the input's hodograph (velocity for a
    single integrator or a unicycle, acceleration for a double integrator), replaced by
    the upper bound sum_i |c_i| T / (M+1) (resp. c_i^2): by convexity (Jensen, the basis
    is a partition of unity) |sum c_i b_i| <= sum |c_i| b_i, and int b_i = T / (M+1).
    """
    quadratic = mission.options.get("effort", "l1") == "quadratic"
    for v in enc.agents.values():
        r = 2 if v.agent.model == "double_integrator" else 1
        H = v.H[r]
        w = weight * enc.T / H.shape[1]
        if quadratic:
            mb.add_quad_cost(H, w)
            continue
        S = mb.add_vars(H.shape, lb=0.0)
        pairs = np.column_stack([S.ravel(), H.ravel()])
        for sign in (1.0, -1.0):                     # S >= +-H
            mb.add_rows(pairs, [1.0, -sign], 0.0, np.inf)
        mb.add_cost(S, w)


def _trajectories(mission: Mission, coeffs: dict[str, np.ndarray], T: float
                  ) -> tuple[Trajectory, ...]:
    """Sample each agent's states and inputs densely, from the curves and their hodographs.

    ``_samples_per_segment`` samples per segment, on one time grid.
    """
    K = next(iter(coeffs.values())).shape[0]
    S = _samples_per_segment(mission, K)
    times = np.arange(K * S + 1) * (T / S)
    out = []
    for agent in mission.agents:
        P = coeffs[agent.name]
        pos, vel, acc = (_sample(P, T, S, r) for r in (0, 1, 2))
        cols = {"x": pos[:, 0], "y": pos[:, 1], "vx": vel[:, 0], "vy": vel[:, 1],
                "ax": acc[:, 0], "ay": acc[:, 1]}
        if agent.model == "unicycle":
            speed = np.hypot(vel[:, 0], vel[:, 1])
            cols["theta"] = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
            cols["v"] = speed
            cross = vel[:, 0] * acc[:, 1] - vel[:, 1] * acc[:, 0]
            cols["omega"] = np.divide(cross, speed**2, out=np.zeros_like(speed),
                                      where=speed > 1e-9)
        states = np.column_stack([cols[n] for n in agent.states])
        inputs = np.column_stack([cols[n][:-1] for n in agent.inputs])
        out.append(Trajectory(agent.name, times, agent.states, states, agent.inputs, inputs))
    return tuple(out)


def _sample(P: np.ndarray, T: float, S: int, r: int) -> np.ndarray:
    """Sample the r-th derivative of the piecewise curve P (K, N+1, d).

    At S samples per segment plus the final time: ((K S + 1), d).
    """
    K, n1, d = P.shape
    N = n1 - 1
    C = P
    for j in range(r):
        C = np.einsum("ij,kjd->kid", derivative_matrix(N - j, T), C)
    B = basis(N - r, np.arange(S + 1) / S)                  # (S+1, N-r+1)
    vals = np.einsum("si,kid->ksd", B, C)                   # (K, S+1, d)
    return np.concatenate([vals[:, :-1].reshape(-1, d), vals[-1, -1:]])
