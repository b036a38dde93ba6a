"""Tubes around a plan's agents and the safety verdict.

The plan is followed by a tracking controller under initial-state error, input
disturbance and sensor noise.

For each agent: its model's exact ZOH discretisation (the one the MILP planned with),
the LQR gain (``reach.lqr_gain``, weights Q = I, R = I) or a gain given by the user,
the sampled tube (``reach.tracking_tube``) and, unless switched off, the inter-sample
enclosure (``reach.intersample_xy``); then the planar occupancies go to
``check.check_occupancies`` against the mission's obstacles and each other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from stlplan.dynamics.lti import zoh
from stlplan.dynamics.models import MODELS
from stlplan.errors import StlplanError
from stlplan.mission.fingerprint import check_plan_matches
from stlplan.mission.model import Agent, Bound, Mission
from stlplan.results import Plan, Trajectory
from stlplan.verify import check, reach
from stlplan.verify.linearize import UnicycleLoop, unicycle_intersample, unicycle_tube


@dataclass(frozen=True)
class UncertaintySpec:
    """The uncertainty's half-widths as the user gave them.

    Half-widths as the user gave them: a number for every entry, or per name
    (``{"x": 0.05, "vx": 0.01}``; names may be ``agent.name`` for one agent).
    """

    x0: float | Mapping[str, float] = 0.0
    disturbance: float | Mapping[str, float] = 0.0
    noise: float | Mapping[str, float] = 0.0

    def for_agent(self, agent: str, states: tuple[str, ...],
                  inputs: tuple[str, ...]) -> reach.Uncertainty:
        """Return the half-width vectors of ``agent`` for its states and inputs.

        Parameters
        ----------
        agent : str
            The agent's name (selects the ``agent.name`` entries).
        states : tuple of str
            The agent's state names, in model order.
        inputs : tuple of str
            The agent's input names, in model order.

        Returns
        -------
        reach.Uncertainty
            ``x0`` and ``noise`` (len(states),) and ``disturbance`` (len(inputs),), in the
            states' and inputs' units; a name not given gets 0.
        """
        return reach.Uncertainty(_vector(self.x0, agent, states),
                                 _vector(self.disturbance, agent, inputs),
                                 _vector(self.noise, agent, states))

    def check_names(self, mission: Mission) -> None:
        """Check that every name is a state or input of the mission's agents.

        Raise StlplanError on a name that is no state (``--x0-box``, ``--noise``) or
        input (``--disturbance``) of any agent of ``mission`` (of agent A for ``A.name``):
        an unknown name would otherwise silently mean a zero half-width.

        Parameters
        ----------
        mission : Mission
            The mission whose agents' state and input names are valid.

        Raises
        ------
        StlplanError
            On an unknown agent, or a name that is not a state or input (as the option
            demands) of the agents it may apply to.
        """
        for spec, what, kind in ((self.x0, "--x0-box", "states"),
                                 (self.disturbance, "--disturbance", "inputs"),
                                 (self.noise, "--noise", "states")):
            if not isinstance(spec, (int, float)):
                for key in spec:
                    _check_name(key, mission, what, kind)


def _check_name(key: str, mission: Mission, what: str, kind: str) -> None:
    who, _, name = key.rpartition(".")
    agents = [a for a in mission.agents if not who or a.name == who]
    if not agents:
        raise StlplanError(f"{what}: {key!r}: no agent {who!r} in mission {mission.name} "
                           f"(agents: {', '.join(a.name for a in mission.agents)})")
    valid = sorted({n for a in agents for n in getattr(a, kind)})
    if name not in valid:
        raise StlplanError(f"{what}: {key!r}: {name!r} is not one of the {kind[:-1]} names "
                           f"of {who or 'any agent'}; valid: {', '.join(valid)} (for one "
                           "agent: AGENT.NAME)")


def _vector(spec: float | Mapping[str, float], agent: str, names: tuple[str, ...]) -> np.ndarray:
    """Return the half-widths of ``agent``'s ``names`` (names checked by ``check_names``)."""
    if isinstance(spec, (int, float)):
        return np.full(len(names), float(spec))
    out = np.zeros(len(names))
    for key, v in spec.items():
        who, _, name = key.rpartition(".")
        if (not who or who == agent) and name in names:
            out[names.index(name)] = v
    return out


def parse_halfwidths(text: str | None, what: str) -> float | dict[str, float]:
    """Parse half-widths: one number, or NAME=VALUE pairs.

    ``"0.05"`` or ``"x=0.05,y=0.05,a.vx=0.01"`` (half-widths >= 0) for ``what``
    (the option's name, for messages).

    Parameters
    ----------
    text : str or None
        The option's value; None (option not given): 0.
    what : str
        The option's name, e.g. ``"--noise"``.

    Returns
    -------
    float or dict of str to float
        One half-width for every entry, or the half-width per (possibly
        ``agent.``-qualified) name, in that name's units.

    Raises
    ------
    StlplanError
        On a value that is not a finite number >= 0, or a part that is not NAME=VALUE.
    """
    if text is None:
        return 0.0
    def number(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise StlplanError(f"{what}: {s!r} is not a number") from None
        if not np.isfinite(v) or v < 0:
            raise StlplanError(f"{what}: half-widths must be finite and >= 0, got {s}")
        return v
    if "=" not in text:
        return number(text.strip())
    out: dict[str, float] = {}
    for part in text.split(","):
        name, eq, val = part.partition("=")
        if not eq or not name.strip():
            raise StlplanError(f"{what}: expected NAME=VALUE, got {part!r}")
        out[name.strip()] = number(val.strip())
    return out


@dataclass(frozen=True, eq=False)
class AgentTube:
    """One agent's tube, its gain and its planar occupancy.

    One agent's tube (sampled, full state), its gain (m, n; for the unicycle the
    time-varying gains (N, m, n)), and its planar occupancy; ``between`` says whether
    the occupancy covers the motion between samples too (not for discrete-time models,
    whose motion between samples is not defined, nor under ``intersample=False``).
    """

    agent: str
    tube: reach.Tube
    gain: np.ndarray
    occupancy: check.Occupancy
    uncertainty: reach.Uncertainty
    between: bool = False
    #: whether the controller's inputs reach the bounds, where the actuator saturates
    #: (then the tube is the saturated loop's, ``reach.saturated_tracking_tube``)
    saturated: bool = False
    #: the nonlinear closed loop (its nominal, gains, saturation), when the tube is
    #: around its nominal rather than around the plan
    loop: UnicycleLoop | None = None


@dataclass(frozen=True, eq=False)
class Verification:
    """The safety report and each agent's tube.

    The safety report and each agent's tube (each says whether it encloses the
    motion between samples: ``AgentTube.between``).
    """

    report: check.SafetyReport
    tubes: tuple[AgentTube, ...]


def agent_model(agent: Agent, dt: float):
    """Return (A, B, c) of the agent's continuous model and its ZOH discretisation.

    Parameters
    ----------
    agent : Agent
        The agent; its model must be linear (``MODELS[agent.model].matrices``).
    dt : float
        The sampling period, in time units.

    Returns
    -------
    tuple
        ``((A, B, c), Discrete)`` for a continuous-time model, or ``(None, Discrete)``
        for a model that is discrete-time already (then ``dt`` is only recorded).

    Raises
    ------
    StlplanError
        When the agent's model has no matrices (not linear).
    """
    spec = MODELS[agent.model]
    if spec.matrices is None:
        raise StlplanError(f"verify supports linear models (integrators, quadrotor_hover, lti) "
                           f"and the unicycle; agent {agent.name} is a {agent.model}", agent.loc)
    A, B, c, discrete = spec.matrices(agent.params)
    if discrete:
        from stlplan.dynamics.lti import Discrete
        return None, Discrete(A, B, c, dt)
    return (A, B, c), zoh(A, B, c, dt)


def agent_tube(agent: Agent, traj: Trajectory, dt: float, unc: reach.Uncertainty,
               gain: np.ndarray | None = None, order: float = reach.DEFAULT_ORDER,
               scheme: str = "iterative", intersample: bool = True,
               substeps: int = 4) -> AgentTube:
    """Compute one agent's tube and occupancy.

    One agent's tube and occupancy, with the inter-sample enclosure when
    ``intersample`` (continuous-time models). Linear models: ``reach.tracking_tube``
    while the commanded inputs stay within the input bounds, else (the actuator
    saturates) ``reach.saturated_tracking_tube``; then ``reach.intersample_xy``. The
    unicycle: ``linearize.unicycle_tube`` around the saturated closed-loop nominal and
    ``linearize.unicycle_intersample``.

    Parameters
    ----------
    agent : Agent
        The agent: model, states, inputs, input bounds, size (metres).
    traj : Trajectory
        The agent's planned trajectory (times, states (N+1, n), inputs (N, m)).
    dt : float
        The sampling period, in time units.
    unc : reach.Uncertainty
        The agent's uncertainty half-widths.
    gain : numpy.ndarray or None
        The tracking gain (m, n); None: the LQR gain (the unicycle: time-varying LQR).
    order : float
        The generators per dimension kept in each set.
    scheme : str
        ``"iterative"`` or ``"recursive"`` (``reach.propagate``).
    intersample : bool
        Whether to enclose the motion between samples too.
    substeps : int
        Pieces per step of the inter-sample enclosure.

    Returns
    -------
    AgentTube
        The tube, its gain, the planar occupancy (samples and, when ``between``, the
        pieces between them) and whether the actuator saturates.

    Raises
    ------
    StlplanError
        When the model is not supported, the gain has the wrong shape, or the commanded
        inputs break a bound on a combination of inputs (or saturate while such a bound
        exists).
    """
    if agent.model == "unicycle":
        return _unicycle_tube(agent, traj, dt, unc, gain, order, intersample, substeps)
    cont, model = agent_model(agent, dt)
    K = reach.lqr_gain(model) if gain is None else np.asarray(gain, dtype=float)
    if K.shape != (model.m, model.n):
        raise StlplanError(f"gain for agent {agent.name} must be {model.m} x {model.n}, "
                           f"got {K.shape[0]} x {K.shape[1] if K.ndim > 1 else 1}")
    tube = reach.tracking_tube(traj.states, model, K, unc, order, scheme, agent.states)
    lo, hi, others = input_box(agent)
    uc, ug = _commanded_inputs(traj, K, unc, tube)
    _check_bounds(agent, traj, others, uc, ug)
    inputs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    if len(traj.inputs) and _saturates(lo, hi, uc, ug):
        if others:
            raise StlplanError(f"agent {agent.name}: the tracking controller saturates its "
                               "inputs, and verify models saturation only for agents whose "
                               "input bounds are all on single inputs", others[0].loc)
        tube, gains, w_centers, w_generators = reach.saturated_tracking_tube(
            traj.states, traj.inputs, model, K, unc, lo, hi, order, agent.states)
        inputs = (gains, w_centers, w_generators)
    ix, iy = agent.states.index("x"), agent.states.index("y")
    xy = tube.project((ix, iy))
    occ = check.sample_occupancy(agent.name, traj.times, xy.centers, xy.generators, agent.size)
    between = intersample and cont is not None and len(traj.times) > 1
    if between:
        A, B, c = cont
        cs, gs = reach.intersample_xy(traj.states, traj.inputs, A, B, c, K, unc, tube,
                                      (ix, iy), substeps, inputs)
        occ = check.merge(occ, _pieces(agent, traj, dt, cs, gs))
    return AgentTube(agent.name, tube, K, occ, unc, between, inputs is not None)


#: relative tolerance of ``_check_follows_model`` (the MILP solvers' feasibility
#: tolerance is 1e-6 on its rows)
_MODEL_TOL = 1e-5


def _check_follows_model(agent: Agent, traj: Trajectory, dt: float, plan_file: str) -> None:
    """Refuse a plan whose samples do not follow the agent's model or start.

    The tube is the plan's states plus the tracking error from the plan's first state,
    whose recursion assumes x[k+1] = Ad x[k] + Bd u[k] + cd (the feed-forward cancels);
    a plan that starts elsewhere than the agent's start, or whose samples break the
    recursion (edited, or of another model), would get a tube around states the
    vehicle does not follow, and a "safe" that is not true. The unicycle's tube is
    around its own simulated nominal, so only its start is checked.
    """
    X, U = traj.states, traj.inputs
    for name, want in agent.start.items():
        i = agent.states.index(name) if name in agent.states else None
        if i is not None and abs(X[0, i] - want) > _MODEL_TOL * (1.0 + abs(want)):
            raise StlplanError(
                f"{plan_file}: agent {agent.name} starts at {name} = {X[0, i]:.6g}, not at "
                f"its start {name} = {want:g} in the mission; verify's tube starts at the "
                "plan's first state", hint="plan the mission again")
    if agent.model == "unicycle" or not len(U):
        return
    model = agent_model(agent, dt)[1]
    pred = X[:-1] @ model.A.T + U @ model.B.T + model.c
    gap = np.abs(pred - X[1:])
    scale = 1.0 + np.maximum(np.abs(pred), np.abs(X[1:]))
    bad = np.argwhere(gap > _MODEL_TOL * scale)
    if len(bad):
        k, i = (int(j) for j in bad[0])
        raise StlplanError(
            f"{plan_file}: agent {agent.name}'s states do not follow its inputs through "
            f"its {agent.model} model: from step {k} (t = {traj.times[k]:g}) the inputs "
            f"lead to {agent.states[i]} = {pred[k, i]:.6g} at step {k + 1}, the plan has "
            f"{X[k + 1, i]:.6g}; verify's tube is around the plan's states, which the "
            "tracked vehicle follows only when they follow the inputs",
            hint="plan the mission again (`stlplan plan SPEC -o PLAN.json`)")


def _unicycle_tube(agent: Agent, traj: Trajectory, dt: float, unc: reach.Uncertainty,
                   gain: np.ndarray | None, order: float, intersample: bool,
                   substeps: int) -> AgentTube:
    N = len(traj.inputs)
    gains = None
    if gain is not None:
        K = np.asarray(gain, dtype=float)
        if K.shape != (2, 3):
            raise StlplanError(f"gain for agent {agent.name} must be 2 x 3, got "
                               f"{K.shape[0]} x {K.shape[1] if K.ndim > 1 else 1}")
        gains = np.broadcast_to(K, (N, 2, 3))
    lo, hi, others = input_box(agent)
    if others:
        raise StlplanError(f"verify models the unicycle's input bounds as saturation of "
                           f"each input; agent {agent.name} has a bound on a combination of "
                           "inputs", others[0].loc)
    ut = unicycle_tube(traj.states, traj.inputs, dt, unc, gains, order, agent.states, lo, hi)
    tube = ut.tube
    xy = tube.project((0, 1))
    occ = check.sample_occupancy(agent.name, traj.times, xy.centers, xy.generators, agent.size)
    between = intersample and len(traj.inputs) > 0
    if between:
        cs, gs = unicycle_intersample(ut, substeps, order)
        occ = check.merge(occ, _pieces(agent, traj, dt, cs, gs))
    return AgentTube(agent.name, tube, ut.loop.gains, occ, unc, between, ut.saturated, ut.loop)


def _pieces(agent: Agent, traj: Trajectory, dt: float, cs: np.ndarray,
            gs: np.ndarray) -> check.Occupancy:
    """Build the inter-sample occupancy cells.

    Inter-sample cells: piece j of step k (centres (N, S, 2), generators
    (N, S, 2, p)) covers [t_k + j dt / S, t_k + (j+1) dt / S].
    """
    N, S = cs.shape[:2]
    h = dt / S
    t0 = traj.times[:N, None] + h * np.arange(S)[None]
    return check.Occupancy.of_cells(agent.name, t0.ravel(), (t0 + h).ravel(),
                                    np.repeat(np.arange(N), S), cs.reshape(N * S, 2),
                                    gs.reshape(N * S, 2, -1), agent.size)


def input_box(agent: Agent) -> tuple[np.ndarray, np.ndarray, list[Bound]]:
    """Return the box of the agent's one-input bounds, and its other input bounds.

    The box [lo, hi] (m,) of the agent's one-input bounds (c u <= hi etc.), and the
    bounds on combinations of inputs (not boxes).

    Parameters
    ----------
    agent : Agent
        The agent, with its input names and input bounds.

    Returns
    -------
    tuple
        ``(lo (m,), hi (m,), others)``: the box in input units (``+-inf`` where
        unbounded) and the list of the other :class:`Bound` objects.
    """
    m = len(agent.inputs)
    lo, hi = np.full(m, -np.inf), np.full(m, np.inf)
    others = []
    for b in agent.input_bounds:
        if len(b.terms) == 1 and b.terms[0][0] != 0:
            c, name = b.terms[0]
            j = agent.inputs.index(name)
            a, z = (b.lo / c, b.hi / c) if c > 0 else (b.hi / c, b.lo / c)
            lo[j], hi[j] = max(lo[j], a), min(hi[j], z)
        else:
            others.append(b)
    return lo, hi, others


def _commanded_inputs(traj: Trajectory, K: np.ndarray, unc: reach.Uncertainty,
                      tube: reach.Tube) -> tuple[np.ndarray, np.ndarray]:
    """Return the input sets the tracking controller commands, as zonotopes.

    The inputs the tracking controller commands, u_ref[k] - K (e + noise) for every
    error e in the tube's set k, as zonotopes: centres (N, m), generators (N, m, q).
    """
    N = len(traj.inputs)
    ec, eg = tube.centers[:N] - traj.states[:N], tube.generators[:N]
    ug = np.concatenate([-np.einsum("mn,knp->kmp", K, eg),
                         np.broadcast_to(-K @ np.diag(unc.noise), (N,) + K.shape)], axis=2)
    return traj.inputs - ec @ K.T, ug


def _check_bounds(agent: Agent, traj: Trajectory, bounds: list[Bound], uc: np.ndarray,
                  ug: np.ndarray) -> None:
    """Check that the commanded input sets satisfy the combined input bounds.

    Raise StlplanError unless the input sets (centres uc (N, m), generators ug
    (N, m, q)) satisfy every bound in ``bounds`` at every step: bounds on combinations
    of inputs, which verify does not model as saturation.
    """
    for b in bounds:
        a = np.zeros(len(agent.inputs))
        for c, name in b.terms:
            a[agent.inputs.index(name)] += c
        mid, rad = uc @ a, np.abs(np.einsum("m,kmp->kp", a, ug)).sum(axis=1)
        bad = np.nonzero((mid - rad < b.lo - 1e-9) | (mid + rad > b.hi + 1e-9))[0]
        if len(bad):
            k = int(bad[0])
            raise StlplanError(
                f"agent {agent.name}: at step {k} (t = {traj.times[k]:g}) the tracking "
                f"controller commands {_terms(b)} in [{mid[k] - rad[k]:.4g}, "
                f"{mid[k] + rad[k]:.4g}], outside its bound [{b.lo:g}, {b.hi:g}]; verify "
                "models saturation of single inputs only, so it cannot certify this plan",
                b.loc, hint="a smaller uncertainty, a softer --gain, or a plan with "
                            "input margin")


def _saturates(lo: np.ndarray, hi: np.ndarray, uc: np.ndarray, ug: np.ndarray) -> bool:
    """Return whether some commanded input set leaves the input box.

    Whether some commanded input set (centres (N, m), generators (N, m, q)) leaves
    the box [lo, hi] at some step.
    """
    r = np.abs(ug).sum(axis=2)
    return bool(np.any(uc - r < lo - 1e-12) or np.any(uc + r > hi + 1e-12))


def _terms(b: Bound) -> str:
    return " + ".join(n if c == 1 else f"{c:g} {n}" for c, n in b.terms)


def verify_plan(mission: Mission, plan: Plan, uncertainty: UncertaintySpec = UncertaintySpec(),
                gains: Mapping[str, np.ndarray] | np.ndarray | None = None,
                order: float = reach.DEFAULT_ORDER, scheme: str = "iterative",
                intersample: bool = True, substeps: int = 4,
                separation: float = 0.0,
                sources: tuple[str, str] = ("the plan", "the spec")) -> Verification:
    """Verify a plan: every agent's tube and the safety report.

    The tubes enclose every state the plan followed by the tracking controller can
    reach under ``uncertainty`` (this module's docstring); the verdict comes from the
    independent geometric check ``check.check_occupancies`` of their planar
    occupancies against the obstacles and each other.

    Parameters
    ----------
    mission : Mission
        The mission the plan is of (its obstacles, agents' models and bounds).
    plan : Plan
        The plan to verify; it must match ``mission`` (``check_plan_matches``).
    uncertainty : UncertaintySpec, optional
        Half-widths of the initial-state error, the input disturbance and the sensor
        noise (state and input units: m, m/s, rad, ...); default none.
    gains : numpy.ndarray or mapping of str to numpy.ndarray, optional
        The tracking gain K (m, n): one matrix for every agent, or per agent name;
        missing: the LQR gain (``reach.lqr_gain``).
    order : float, default ``reach.DEFAULT_ORDER``
        Zonotope order kept when reducing (generators per dimension).
    scheme : {"iterative", "recursive"}, default "iterative"
        How the sampled sets are propagated (``reach.propagate``).
    intersample : bool, default True
        Also enclose the motion between samples (continuous-time models).
    substeps : int, default 4
        Pieces per sample step of the inter-sample enclosure.
    separation : float, default 0.0
        Distance (m) demanded between agents beyond their sizes.
    sources : tuple of (str, str), default ("the plan", "the spec")
        Names of the plan file and the spec file in messages.

    Returns
    -------
    Verification
        The safety report (per step: safe, clearance in metres; the first unsafe
        step) and each agent's tube.

    Raises
    ------
    StlplanError
        If the plan is not of ``mission`` (or starts elsewhere than its agents' starts,
        or its samples do not follow its inputs through a linear model), the
        uncertainty names no state or input of an agent, a gain has the wrong shape, the
        model is not supported, or the commanded inputs break a bound on a combination
        of inputs.
    """
    check_plan_matches(mission, plan, *sources)
    uncertainty.check_names(mission)
    tubes = []
    for traj in plan.trajectories:
        agent = mission.agent(traj.agent)
        unc = uncertainty.for_agent(agent.name, agent.states, agent.inputs)
        _check_follows_model(agent, traj, mission.dt, sources[0])
        tubes.append(agent_tube(agent, traj, mission.dt, unc,
                                gains if gains is None or isinstance(gains, np.ndarray)
                                else gains.get(agent.name),
                                order, scheme, intersample, substeps))
    report = check.check_occupancies([t.occupancy for t in tubes], mission.obstacles,
                                     plan.trajectories[0].times, separation)
    return Verification(report, tuple(tubes))
