"""Tubes around a plan's agents and the safety verdict: the plan followed by a tracking
controller under initial-state error, input disturbance and sensor noise.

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
from stlplan.mission.model import Agent, Mission
from stlplan.results import Plan, Trajectory
from stlplan.verify import check, reach


@dataclass(frozen=True)
class UncertaintySpec:
    """Half-widths as the user gave them: a number for every entry, or per name
    (``{"x": 0.05, "vx": 0.01}``; names may be ``agent.name`` for one agent)."""

    x0: float | Mapping[str, float] = 0.0
    disturbance: float | Mapping[str, float] = 0.0
    noise: float | Mapping[str, float] = 0.0

    def for_agent(self, agent: str, states: tuple[str, ...],
                  inputs: tuple[str, ...]) -> reach.Uncertainty:
        return reach.Uncertainty(_vector(self.x0, agent, states, "--x0-box"),
                                 _vector(self.disturbance, agent, inputs, "--disturbance"),
                                 _vector(self.noise, agent, states, "--noise"))


def _vector(spec: float | Mapping[str, float], agent: str, names: tuple[str, ...],
            what: str) -> np.ndarray:
    if isinstance(spec, (int, float)):
        return np.full(len(names), float(spec))
    out = np.zeros(len(names))
    for key, v in spec.items():
        who, _, name = key.rpartition(".")
        if who and who != agent:
            continue
        if name in names:
            out[names.index(name)] = v
    return out


def parse_halfwidths(text: str | None, what: str) -> float | dict[str, float]:
    """``"0.05"`` or ``"x=0.05,y=0.05,a.vx=0.01"`` (half-widths >= 0) for ``what``
    (the option's name, for messages)."""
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
    """One agent's tube (sampled, full state), its gain (m, n; for the unicycle the
    time-varying gains (N, m, n)), and its planar occupancy."""

    agent: str
    tube: reach.Tube
    gain: np.ndarray
    occupancy: check.Occupancy
    uncertainty: reach.Uncertainty
    #: the nonlinear closed loop's nominal (states (N+1, n), inputs (N, m)), when the
    #: tube is around it rather than around the plan
    nominal: tuple[np.ndarray, np.ndarray] | None = None


@dataclass(frozen=True, eq=False)
class Verification:
    report: check.SafetyReport
    tubes: tuple[AgentTube, ...]
    intersample: bool


def agent_model(agent: Agent, dt: float):
    """(A, B, c) of the agent's continuous model and its ZOH discretisation."""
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
    """One agent's tube and occupancy. Linear models: ``reach.tracking_tube`` (plus the
    inter-sample enclosure); the unicycle: ``linearize.unicycle_tube`` around the
    closed-loop nominal, at the samples."""
    if tuple(traj.state_names) != tuple(agent.states):
        raise StlplanError(f"plan agent {agent.name} has states {', '.join(traj.state_names)}; "
                           f"the mission's model has {', '.join(agent.states)}")
    if agent.model == "unicycle":
        return _unicycle_tube(agent, traj, dt, unc, gain, order)
    cont, model = agent_model(agent, dt)
    K = reach.lqr_gain(model) if gain is None else np.asarray(gain, dtype=float)
    if K.shape != (model.m, model.n):
        raise StlplanError(f"gain for agent {agent.name} must be {model.m} x {model.n}, "
                           f"got {K.shape[0]} x {K.shape[1] if K.ndim > 1 else 1}")
    tube = reach.tracking_tube(traj.states, model, K, unc, order, scheme, agent.states)
    ix, iy = agent.states.index("x"), agent.states.index("y")
    xy = tube.project((ix, iy))
    occ = check.sample_occupancy(agent.name, traj.times, xy.centers, xy.generators, agent.size)
    if intersample and cont is not None and len(traj.times) > 1:
        A, B, c = cont
        cs, gs = reach.intersample_xy(traj.states, traj.inputs, A, B, c, K, unc, tube,
                                      (ix, iy), substeps)
        N, s = cs.shape[:2]
        h = dt / s
        t0 = traj.times[:N, None] + h * np.arange(s)[None]
        pieces = check.Occupancy.of_cells(
            agent.name, t0.ravel(), (t0 + h).ravel(), np.repeat(np.arange(N), s),
            cs.reshape(N * s, 2), gs.reshape(N * s, 2, -1), agent.size)
        occ = check.merge(occ, pieces)
    return AgentTube(agent.name, tube, K, occ, unc)


def _unicycle_tube(agent: Agent, traj: Trajectory, dt: float, unc: reach.Uncertainty,
                   gain: np.ndarray | None, order: float) -> AgentTube:
    from stlplan.verify.linearize import unicycle_tube
    N = len(traj.inputs)
    gains = None
    if gain is not None:
        K = np.asarray(gain, dtype=float)
        if K.shape != (2, 3):
            raise StlplanError(f"gain for agent {agent.name} must be 2 x 3, got "
                               f"{K.shape[0]} x {K.shape[1] if K.ndim > 1 else 1}")
        gains = np.broadcast_to(K, (N, 2, 3))
    tube, xn, un, Ks = unicycle_tube(traj.states, traj.inputs, dt, unc, gains, order,
                                     agent.states)
    xy = tube.project((0, 1))
    occ = check.sample_occupancy(agent.name, traj.times, xy.centers, xy.generators, agent.size)
    return AgentTube(agent.name, tube, Ks, occ, unc, (xn, un))


def verify_plan(mission: Mission, plan: Plan, uncertainty: UncertaintySpec = UncertaintySpec(),
                gains: Mapping[str, np.ndarray] | np.ndarray | None = None,
                order: float = reach.DEFAULT_ORDER, scheme: str = "iterative",
                intersample: bool = True, substeps: int = 4,
                separation: float = 0.0) -> Verification:
    """Every agent's tube and the safety report of ``plan`` in ``mission``. ``gains``:
    one matrix for every agent, or per agent name (missing: the LQR gain).
    ``separation``: metres demanded between agents beyond their sizes."""
    if not plan.trajectories:
        raise StlplanError(f"the plan has no trajectories (status {plan.status})")
    names = {a.name for a in mission.agents}
    tubes = []
    for traj in plan.trajectories:
        if traj.agent not in names:
            raise StlplanError(f"plan agent {traj.agent!r} is not in mission {mission.name} "
                               f"(its agents: {', '.join(sorted(names))})")
        agent = mission.agent(traj.agent)
        if len(traj.times) > 1 and not np.allclose(np.diff(traj.times), mission.dt):
            raise StlplanError(f"plan samples of {traj.agent} are not {mission.dt:g} apart "
                               "(the mission's time step)")
        unc = uncertainty.for_agent(agent.name, agent.states, agent.inputs)
        tubes.append(agent_tube(agent, traj, mission.dt, unc,
                                gains if gains is None or isinstance(gains, np.ndarray)
                                else gains.get(agent.name),
                                order, scheme, intersample, substeps))
    report = check.check_occupancies([t.occupancy for t in tubes], mission.obstacles,
                                     plan.trajectories[0].times, separation)
    return Verification(report, tuple(tubes), intersample)
