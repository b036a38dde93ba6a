"""Time-critical coordination of several vehicles along planned paths (virtual time).

Each agent i follows its planned path through a virtual time gamma_i (time units)
instead of wall time: its reference is the plan's point at plan time
sigma_i(gamma_i), where sigma_i maps the common virtual clock onto the agent's own
plan so that gamma = A_i is the moment agent i arrives (A_i the same for every agent
for simultaneous arrival, A_0 + k I for arrivals every I time units). The virtual
times follow the distributed law of Cichella, Kaminer, Xargay, Hovakimyan, Pascoal
(time-critical cooperative path following over time-varying networks):

    gamma_i'' = -b (gamma_i' - 1) - a sum_{j in N_i(t)} (gamma_i - gamma_j) - alpha_i(e_i)

with alpha_i(e_i) = k_alpha (p_ref' . e_i) / (||p_ref'|| + delta), e_i = p_ref - p_i the
path-following error (an agent that lags its reference slows its virtual time), and
in the leader-follower variant the leader tracks a pace r(t) while each follower
replaces the 1 by an integral state chi_i' = -b_I sum_j (gamma_i - gamma_j), which
learns the leader's pace. Agent i uses only the gamma_j its neighbours sent it (the
network of ``stlplan.control.network``, with drop-outs); an agent broadcasts either
every integration step or, event-triggered, only when its gamma leaves the
prediction gamma(t_k) + gamma'(t_k)(t - t_k) that its neighbours extrapolate by more
than ``trigger`` (counting messages either way).

The vehicles are the plants of ``stlplan.control.plants`` (double integrator; a
kinematic single integrator for ``single_integrator`` agents; their equations are
``stlplan.dynamics.vehicles``) integrated with RK4
(``stlplan.control.simulate.rk4_step``) under a seeded bounded disturbance
(``simulate.Disturbance``), tracking the moving reference with the PD law of
``stlplan.control.controllers`` plus the plan's feed-forward (a proportional law
with velocity feed-forward for single integrators). The executed
trajectories are re-checked by the monitor (``stlplan.logic.robustness``) at the
integration step, over the mission horizon (the formula's own semantics, with the
same end of trace as the plan's): every requirement and the whole original formula.
A verdict of "coordinated" needs that robustness > 0 (``CoordinationResult.verdict``).
A Ctrl-C during the simulation ends it at the step reached: the result so far is
kept, marked interrupted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from stlplan.control.controllers import DoubleIntegratorPD
from stlplan.control.network import (NetworkReport, Topology, analyse, default_window,
                                     drop_links, realise)
from stlplan.control.plants import DoubleIntegrator, Plant, SingleIntegrator
from stlplan.control.reference import RefPoint
from stlplan.control.simulate import Disturbance, DisturbanceSignal, rk4_step
from stlplan.dynamics import vehicles
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace
from stlplan.mission.model import Mission, Network
from stlplan.results import Plan, Trajectory

SCHEMA = "stlplan.coordination/1"
#: the virtual time gamma'' = acc, a double integrator: its exact step under a held
#: acceleration (``stlplan.dynamics.vehicles``)
_VIRTUAL_TIME = vehicles.DoubleIntegrator


@dataclass(frozen=True)
class Gains:
    """Gains of the coordination law and of the path followers.

    ``a`` consensus gain (1/time^2), ``b`` pace damping (1/time), ``b_int`` the
    followers' integral gain, ``k_alpha`` and ``delta`` (m/s) the path-error coupling,
    ``kp`` (1/s^2, 1/s for single integrators) and ``kd`` (1/s) the tracking PD gains,
    ``h`` the integration step (time units). The integral gain must stay small
    against ``a`` and ``b``: on coop_simultaneous, b_int = 2 with a = 1, b = 2 diverges.
    """

    a: float = 1.0
    b: float = 2.0
    b_int: float = 0.5
    k_alpha: float = 0.5
    delta: float = 0.1
    kp: float = 4.0
    kd: float = 4.0
    h: float = 0.02


@dataclass(frozen=True)
class CoordinationResult:
    """What the coordinated team did. Times in time units, lengths in metres.

    ``times``/``gamma``/``gamma_rate``/``error`` are at every integration step;
    ``error`` is the coordination error max_ij |gamma_i - gamma_j| and ``path_error``
    (steps, n) each agent's distance to its reference. ``executed`` holds the
    vehicles' trajectories at the mission's dt. Arrival times are when each agent
    first comes within ``arrive_tol`` of its goal region (``goal_regions``; plans
    reach their goals with a tiny margin, so a tracking error must not hide an
    arrival), else within ``arrive_tol`` of its path's end to stay (None: never);
    ``arrival_spread`` is the spread of (arrival - scheduled offset) over agents.
    ``guaranteed`` says whether the network guarantees that the coordination error
    converges, with ``reason``. ``fine`` holds the same trajectories at every
    integration step; the monitor reads them over [0, horizon] for ``requirements``
    (each requirement's robustness), ``separation`` (those of them built only from
    ``dist``) and ``robustness`` (the whole formula; None: it could not be
    evaluated). ``interrupted``: a Ctrl-C ended the simulation early.
    """

    mission: str
    agents: tuple[str, ...]
    times: np.ndarray
    gamma: np.ndarray
    gamma_rate: np.ndarray
    error: np.ndarray
    path_error: np.ndarray
    executed: tuple[Trajectory, ...]
    planned_arrival: tuple[float, ...]
    target_arrival: tuple[float, ...]
    arrival_times: tuple[float | None, ...]
    arrival_spread: float
    messages: int
    messages_periodic: int
    topology: Topology
    network: NetworkReport
    guaranteed: bool
    reason: str
    separation: tuple[tuple[str, float], ...]
    robustness: float | None
    notes: tuple[str, ...] = field(default=())
    fine: tuple[Trajectory, ...] = field(default=())
    requirements: tuple[tuple[str, float], ...] = field(default=())
    horizon: float = math.inf
    interrupted: bool = False

    @property
    def verdict(self) -> str:
        """The verdict of the coordinated execution.

        ``interrupted``; ``unknown`` (the formula could not be evaluated on the
        execution); ``violated`` (robustness <= 0 on the executed trajectories);
        ``not coordinated`` (the network cannot guarantee it, or an agent never
        arrived); else ``coordinated``.

        Returns
        -------
        str
            One of "interrupted", "unknown", "violated", "not coordinated", "coordinated".
        """
        if self.interrupted:
            return "interrupted"
        if self.robustness is None:
            return "unknown"
        if not self.robustness > 0:
            return "violated"
        if not self.guaranteed or any(t is None for t in self.arrival_times):
            return "not coordinated"
        return "coordinated"

    @property
    def failed(self) -> tuple[tuple[str, float], ...]:
        """The requirements with robustness <= 0 on the execution (name, robustness).

        Returns
        -------
        tuple of (str, float)
            Name and robustness of each failed requirement, in the mission's order.
        """
        return tuple((n, rho) for n, rho in self.requirements if not rho > 0)

    @property
    def separation_holds(self) -> bool:
        """Every separation requirement re-checked by the monitor with robustness > 0.

        Returns
        -------
        bool
            True when every separation requirement's robustness is > 0 (also when there are
            none).
        """
        return all(rho > 0 for _, rho in self.separation)

    def trace(self) -> Trace:
        """Return the executed trajectories as a monitorable trace (``agent.state``).

        Returns
        -------
        Trace
            The states and the zero-order-held inputs of ``executed``, at the mission's dt.
        """
        cols: dict[str, np.ndarray] = {}
        for tr in self.executed:
            for j, name in enumerate(tr.state_names):
                cols[f"{tr.agent}.{name}"] = tr.states[:, j]
            held = np.vstack([tr.inputs, tr.inputs[-1:]])
            for j, name in enumerate(tr.input_names):
                cols[f"{tr.agent}.{name}"] = held[:, j]
        return Trace(self.executed[0].times, cols)

    def to_dict(self, every: int | None = None) -> dict:
        """Return the JSON fragment of the coordination.

        The JSON fragment: gamma(t) (sampled every ``every`` integration steps,
        default at the mission's dt), messages, topology switches with the links in
        force as [sender, receiver] pairs (an undirected link appears both ways),
        errors, arrivals, the guarantee and why.

        Parameters
        ----------
        every : int or None
            Sample the time series every ``every`` integration steps; None: at the
            mission's dt.

        Returns
        -------
        dict
            The strict-JSON-ready coordination (schema ``SCHEMA``); non-finite numbers as None.
        """
        dt = float(self.executed[0].times[1] - self.executed[0].times[0])
        h = float(self.times[1] - self.times[0])
        every = every or max(1, round(dt / h))
        idx = np.arange(0, len(self.times), every)

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)
        top = self.topology
        changes = [0.0, *self.network.switch_times]
        return {
            "schema": SCHEMA, "mission": self.mission, "agents": list(self.agents),
            "times": self.times[idx].tolist(),
            "gamma": {a: self.gamma[idx, i].tolist() for i, a in enumerate(self.agents)},
            "coordination_error": self.error[idx].tolist(),
            "max_coordination_error": float(self.error.max()),
            "final_coordination_error": float(self.error[-1]),
            "max_path_error": {a: float(self.path_error[:, i].max())
                               for i, a in enumerate(self.agents)},
            "messages": self.messages, "messages_periodic": self.messages_periodic,
            "directed": top.directed,
            "topology": [{"time": t, "edges": [[top.agents[j], top.agents[i]]
                                                for i, j in zip(*np.nonzero(top.at(t)),
                                                                strict=True)]}
                         for t in changes],
            "network": {"window": self.network.window, "mu": num(self.network.mu),
                        "rate_estimate": self.network.rate,
                        "spanning_tree_always": self.network.spanning_tree_always,
                        "spanning_tree_in_union": self.network.spanning_tree_in_union,
                        "laplacian_t0": self.network.laplacian0.tolist()},
            "planned_arrival": list(self.planned_arrival),
            "target_arrival": list(self.target_arrival),
            "arrival_times": [num(t) for t in self.arrival_times],
            "arrival_spread": num(self.arrival_spread),
            "separation": {name: rho for name, rho in self.separation},
            "robustness": num(self.robustness),
            "guaranteed": self.guaranteed, "reason": self.reason, "notes": list(self.notes),
            "status": "interrupted" if self.interrupted else "complete",
            "verdict": self.verdict,
            "requirements": {name: num(rho) for name, rho in self.requirements},
            "monitored_until": num(self.horizon),
            "executed": {tr.agent: {"times": tr.times.tolist(), "states": {
                n: tr.states[:, j].tolist() for j, n in enumerate(tr.state_names)}}
                for tr in self.executed},
        }

    def to_json(self) -> str:
        """Strict JSON (infinities as "inf"/"-inf", ``stlplan.io.dumps_json``).

        Returns
        -------
        str
            ``to_dict()`` serialised.
        """
        from stlplan.io import dumps_json
        return dumps_json(self.to_dict())


# ------------------------------------------------------------------ the paths


@dataclass(frozen=True)
class Paths:
    """The agents' planned paths, stacked.

    Sample k at plan time k*dt with position,
    velocity and acceleration (n, N+1, 2); between samples the position is the exact
    constant-acceleration arc of the plan's zero-order-hold input.
    """

    dt: float
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (n, 2) of each agent i at plan time s[i].

        Parameters
        ----------
        s : numpy.ndarray, shape (n,)
            Plan time of each agent, time units (clipped to the plan).

        Returns
        -------
        tuple of numpy.ndarray
            Position (m), velocity (m/time unit) and acceleration (m/time unit^2), each (n, 2).
        """
        n, last = self.pos.shape[0], self.pos.shape[1] - 1
        s = np.clip(s, 0.0, last * self.dt)
        k = np.minimum((s / self.dt).astype(int), last)
        tau = (s - k * self.dt)[:, None]
        rows = np.arange(n)
        p, v, a = self.pos[rows, k], self.vel[rows, k], self.acc[rows, k]
        return p + v * tau + 0.5 * a * tau**2, v + a * tau, a


def plan_paths(plan: Plan) -> Paths:
    """Return the plan's positions as ``Paths``.

    The plan's positions as ``Paths``: velocities and accelerations from the
    states vx, vy and inputs ax, ay of double integrators, else from differences.

    Parameters
    ----------
    plan : Plan
        A plan, one trajectory per agent with states x, y, all at one dt.

    Returns
    -------
    Paths
        The stacked positions, velocities and accelerations.

    Raises
    ------
    StlplanError
        The plan has no trajectories, or an agent has no planar position x, y.
    """
    if not plan.trajectories:
        raise StlplanError(f"the plan of {plan.mission} has no trajectories to coordinate")
    pos, vel, acc = [], [], []
    for tr in plan.trajectories:
        names = tr.state_names
        if "x" not in names or "y" not in names:
            raise StlplanError(f"agent {tr.agent}'s plan has no planar position x, y")
        p = tr.states[:, [names.index("x"), names.index("y")]]
        dt = float(tr.times[1] - tr.times[0])
        if {"vx", "vy"} <= set(names) and {"ax", "ay"} <= set(tr.input_names):
            v = tr.states[:, [names.index("vx"), names.index("vy")]]
            u = tr.inputs[:, [tr.input_names.index("ax"), tr.input_names.index("ay")]]
            a = np.vstack([u, np.zeros((1, 2))])
        else:
            v = np.vstack([np.diff(p, axis=0) / dt, np.zeros((1, 2))])
            a = np.zeros_like(p)
        pos.append(p)
        vel.append(v)
        acc.append(a)
    return Paths(float(plan.trajectories[0].times[1] - plan.trajectories[0].times[0]),
                 np.stack(pos), np.stack(vel), np.stack(acc))


def goal_regions(mission: Mission) -> dict[str, str]:
    """Return each agent's goal region.

    Each agent's goal: the first region (not an obstacle) that the formula asks it,
    un-negated, to reach inside an ``F`` (eventually). Agents without one are left out.

    Parameters
    ----------
    mission : Mission
        The loaded mission.

    Returns
    -------
    dict of str to str
        Agent name -> goal region name.
    """
    goals: dict[str, str] = {}

    def visit(f: ast.Formula, under_f: bool, negated: bool) -> None:
        match f:
            case ast.Not(child):
                visit(child, under_f, not negated)
                return
            case ast.InRegion(region, agent):
                if agent is None:   # stlplan.mission.loader names the agent of every in(R)
                    raise ValueError(f"in({region}) names no agent: not a loaded mission")
                if under_f and not negated and not mission.regions[region].obstacle:
                    goals.setdefault(agent, region)
                return
            case ast.Eventually():
                under_f = True
        for c in ast.children(f):
            visit(c, under_f, negated)

    visit(mission.formula, False, False)
    return goals


def _inside(mission: Mission, region: str, xy: np.ndarray, grow: float) -> np.ndarray:
    import shapely
    poly = mission.regions[region].shape.polygon
    return shapely.contains_xy(poly.buffer(grow) if grow > 0 else poly, xy[:, 0], xy[:, 1])


def arrival_index(mission: Mission, agent: str, xy: np.ndarray, end: np.ndarray,
                  tol: float, grow: float = 0.0) -> int | None:
    """Return the first sample at which ``agent`` has arrived (None: never).

    The first sample of positions ``xy`` (K, 2) at which ``agent`` has arrived: is
    inside its goal region (``goal_regions``) grown by ``grow`` metres, else within
    ``tol`` metres of ``end`` and staying there. None: never.

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    agent : str
        The agent's name.
    xy : numpy.ndarray, shape (K, 2)
        Its positions, m.
    end : numpy.ndarray, shape (2,)
        Its path's end, m (used when it has no goal region).
    tol : float
        Distance to ``end`` that counts as arrived, m.
    grow : float
        How far the goal region is grown, m (default 0).

    Returns
    -------
    int or None
        The sample index, None when it never arrives.
    """
    goal = goal_regions(mission).get(agent)
    if goal is not None:
        hit = _inside(mission, goal, xy, grow)
        return int(np.argmax(hit)) if hit.any() else None
    far = np.linalg.norm(xy - end, axis=1) > tol
    if not far.any():
        return 0
    k = len(far) - 1 - int(np.argmax(far[::-1]))
    return k + 1 if k + 1 < len(far) else None


def planned_arrivals(mission: Mission, paths: Paths, tol: float) -> np.ndarray:
    """Return each agent's arrival time in its plan.

    Each agent's arrival in its plan (time units, see ``arrival_index``); an agent
    that never arrives in its plan counts as arriving at the plan's end.

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    paths : Paths
        The planned paths, in the mission's agent order.
    tol : float
        Distance to a path's end that counts as arrived, m.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Each agent's planned arrival, time units.
    """
    last = paths.pos.shape[1] - 1
    out = []
    for i, a in enumerate(a.name for a in mission.agents):
        k = arrival_index(mission, a, paths.pos[i], paths.pos[i, -1], tol)
        out.append((last if k is None else k) * paths.dt)
    return np.array(out, float)


def _network(mission: Mission) -> Network:
    """Return the mission's ``network`` block (StlplanError without one)."""
    if mission.network is None:
        raise StlplanError(f"mission {mission.name} has no `network` block to coordinate over")
    if mission.network.delay > 0:       # never simulate a network the mission did not ask for
        raise StlplanError(f"the network's `delay {mission.network.delay:g}` is simulated by "
                           "`stlplan formation` and `follow`; virtual-time coordination "
                           "(`coordinate`, its falsification) does not model delays yet",
                           mission.network.loc)
    return mission.network


def target_arrivals(mission: Mission, planned: np.ndarray) -> np.ndarray:
    """Return the virtual arrival times A_i.

    Virtual arrival times A_i: the latest planned arrival for everyone (simultaneous),
    or A_0 + k I with A_0 the smallest start that asks no agent to be faster than its
    plan (intervals, agents in declaration order).

    Parameters
    ----------
    mission : Mission
        A mission with a ``network`` block.
    planned : numpy.ndarray, shape (n,)
        Planned arrivals, time units (``planned_arrivals``).

    Returns
    -------
    numpy.ndarray, shape (n,)
        The virtual arrival times A_i, time units.

    Raises
    ------
    StlplanError
        The mission has no ``network`` block, or its network has a delay.
    """
    c = _network(mission).coordination
    if c.arrival == "intervals":
        offs = c.interval * np.arange(len(planned))
        return float(np.max(planned - offs)) + offs
    return np.full(len(planned), float(np.max(planned)))


def separation_requirements(mission: Mission) -> tuple[tuple[str, ast.Formula], ...]:
    """Return the requirements whose atoms are all ``dist`` (inter-vehicle separation).

    Parameters
    ----------
    mission : Mission
        The loaded mission.

    Returns
    -------
    tuple of (str, Formula)
        Name and formula of each separation requirement, in the mission's order.
    """
    out = []
    for r in mission.requirements:
        atoms = [f for f in ast.walk(r.formula) if not ast.children(f)]
        if atoms and all(isinstance(f, ast.Dist) for f in atoms):
            out.append((r.name, r.formula))
    return tuple(out)


def input_limits(mission: Mission, inputs: tuple[str, ...]) -> tuple[float, ...] | None:
    """Return the tightest symmetric input bounds per input.

    The tightest symmetric bound |u_j| <= c over the agents' one-term input bounds
    (``input |ax| <= 1``), per input; None when some input has no such bound.

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    inputs : tuple of str
        Input names, e.g. ("ax", "ay").

    Returns
    -------
    tuple of float or None
        The bound c of each input (its unit: m/s^2 for ax, m/s for vx), None when some
        input is unbounded.
    """
    out = []
    for name in inputs:
        c = math.inf
        for agent in mission.agents:
            for bd in agent.input_bounds:
                if len(bd.terms) == 1 and bd.terms[0][1] == name:
                    coef = abs(bd.terms[0][0])
                    c = min(c, min(abs(bd.lo), abs(bd.hi)) / coef)
        out.append(c)
    return None if any(math.isinf(c) for c in out) else tuple(out)


def _plant(mission: Mission) -> Plant:
    """Return the team's plant, saturating at the agents' input bounds."""
    models = {a.model for a in mission.agents}
    if models == {"double_integrator"}:
        return DoubleIntegrator(input_bounds=input_limits(mission, ("ax", "ay")))
    if models == {"single_integrator"}:
        return SingleIntegrator(input_bounds=input_limits(mission, ("vx", "vy")))
    raise StlplanError("coordination simulates teams of planar double_integrator or of "
                       "single_integrator agents; this mission has "
                       + ", ".join(sorted(models)))


# ------------------------------------------------------------------ the margin

#: metres: the margin ``stlplan coordinate`` plans with on top of the disturbance bound,
#: for what the bound leaves out (the integration and the motion between samples)
DEFAULT_MARGIN = 0.05


def deviation_gain(mission: Mission, gains: Gains = Gains()) -> float:
    """Return the path followers' deviation gain (m per unit of disturbance).

    How far (metres per unit of disturbance) the path followers stray from their
    references under a disturbance ||w|| <= 1, while no input saturates.

    With the plan's feed-forward the error e = p_ref - p obeys e'' + kd e' + kp e = -w
    (double integrator, PD law) or e' + kp e = -w (single integrator), from e = 0, so
    ||e(t)|| <= sup ||w|| * integral of |g| with g the impulse response: 1/kp when the
    poles are real (g >= 0), computed numerically when they are complex.

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    gains : Gains
        The tracking gains ``kp``, ``kd``.

    Returns
    -------
    float
        The gain, m per unit of disturbance (time units^2 for a double integrator).

    Raises
    ------
    StlplanError
        The team is not one of planar double or single integrators.
    """
    g = gains
    if _plant(mission).n != 4 or g.kd ** 2 >= 4 * g.kp:
        return 1.0 / g.kp
    sigma, omega = g.kd / 2, math.sqrt(g.kp - g.kd ** 2 / 4)
    t = np.linspace(0.0, 40.0 / sigma, 200001)
    return float(np.trapezoid(np.abs(np.exp(-sigma * t) * np.sin(omega * t)) / omega, t))


def coordination_margin(mission: Mission, disturbance: float, gains: Gains = Gains()) -> float:
    """Return the default planning margin epsilon (m) for coordination.

    The epsilon (metres) a plan for coordination is made with by default:
    ``DEFAULT_MARGIN`` plus the tracking error bound ``disturbance * deviation_gain``.
    Re-timing that saturates the inputs can stray further; the verdict's monitor
    catches that.

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    disturbance : float
        Bound on ||w|| (m/s^2 on double integrators, m/s on single integrators).
    gains : Gains
        The tracking gains.

    Returns
    -------
    float
        epsilon, m.

    Raises
    ------
    StlplanError
        The team is not one of planar double or single integrators.
    """
    return DEFAULT_MARGIN + disturbance * deviation_gain(mission, gains)


# ------------------------------------------------------------------ the law


def disturbance_bounds(mission: Mission, disturbance) -> tuple[float, np.ndarray | None]:
    """Convert a disturbance option to a bound and ellipsoid half-axes.

    ``disturbance`` (a number, or bounds per name of the team plant's disturbed
    states, ``AGENT.NAME`` for one agent: ``cli_types.bounds``) as ``Disturbance``
    draws it: (radius, half-axes or None), the names checked (``cli_types.ellipsoid``).

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    disturbance : float or dict or tuple
        A bound on ||w||, or bounds per disturbed state name (``cli_types.bounds``).

    Returns
    -------
    tuple of (float, numpy.ndarray or None)
        The radius and the ellipsoid's half-axes (None: a ball).

    Raises
    ------
    StlplanError
        An unknown name, or a team that is not of planar double or single integrators.
    """
    from stlplan.cli_types import ellipsoid
    plant = _plant(mission)
    return ellipsoid(disturbance, tuple(a.name for a in mission.agents),
                     tuple(plant.state_names[i] for i in plant.disturbed), "--disturbance",
                     f"disturbed states of the {plant.name} plant")


def coordinate(mission: Mission, plan: Plan, *, seed: int = 0,
               disturbance: float | dict[str, float] | tuple = 0.0,
               gains: Gains = Gains(), trigger: float | None = None,
               gamma0: np.ndarray | None = None, pace: Callable[[float], float] | None = None,
               arrive_tol: float = 0.1, settle: float = 2.0,
               disturbance_signal: DisturbanceSignal | None = None,
               dropouts: tuple[tuple[str, str, float, float], ...] = ()
               ) -> CoordinationResult:
    """Coordinate the team of ``mission`` along the paths of ``plan``.

    Virtual-time coordination over the mission's ``network`` block (this module's
    docstring); the verdict (``CoordinationResult.verdict``) comes from the monitor on
    the executed trajectories. The stages: the schedule of arrivals and the clock
    (``_Schedule``), the realised network, the initial team state (``_initial_team``),
    the simulation loop (``_simulate``), then the arrivals, the monitor and the notes
    (``_result``).

    Parameters
    ----------
    mission : Mission
        A mission with a ``network`` block (and ``coordinate`` statement).
    plan : Plan
        A plan of the mission, one trajectory per agent.
    seed : int, default 0
        Seeds the disturbance and, when the network block gives no seed (or
        ``seed 0``), the link drop-outs.
    disturbance : float or dict or tuple, default 0.0
        Bound of an additive disturbance (m/s^2 on double integrators, m/s on single
        integrators), redrawn every time unit: a number bounds ||w||; per name
        (vx=0.1, r1.vy=0.2) the half-axes of an ellipsoid (``disturbance_bounds``).
    gains : Gains, optional
        Gains of the coordination law and the path followers.
    trigger : float, optional
        Event-triggered broadcasting threshold (virtual time units); None: periodic.
    gamma0 : numpy.ndarray, optional
        Initial virtual times, one per agent (default 0).
    pace : callable, optional
        The leader's pace r(t) (default the mission's constant pace).
    arrive_tol : float, default 0.1
        Distance (m) within which an agent counts as arrived (``arrival_index``).
    settle : float, default 2.0
        Time units simulated after the last target arrival.
    disturbance_signal : DisturbanceSignal, optional
        An explicit w(t) (one run, the agents in the mission's order, 2 components)
        instead of the seeded draws.
    dropouts : tuple of (str, str, float, float), default ()
        Links forced down, (sender, receiver, start, end) on [start, end) time units
        (``network.drop_links``). With ``disturbance_signal``, the falsifier's search
        variables (``stlplan.campaign.falsify.CoopLoop``).

    Returns
    -------
    CoordinationResult
        The virtual times, errors, messages, topology, executed trajectories and
        their robustness.

    Raises
    ------
    StlplanError
        If the mission has no network, its team is not one of planar single or
        double integrators, the plan's agents are not the mission's, ``gamma0`` or
        ``disturbance_signal`` has the wrong shape, or a disturbance name is unknown.
    """
    net = _network(mission)
    names = tuple(a.name for a in mission.agents)
    plan = _in_mission_order(plan, names)
    plant = _plant(mission)
    coord = net.coordination
    leader = names.index(coord.leader) if coord.leader else None
    r = pace or (lambda t: coord.pace)
    sched = _Schedule.of(mission, plan_paths(plan), r, arrive_tol, settle, gains.h)
    net_steps = sched.steps // sched.sub
    top = drop_links(realise(net, names, mission.dt, net_steps,
                             seed=None if net.dropout == 0 or net.seed else seed), dropouts)
    window = default_window(net, mission.dt)
    report = analyse(top, min(window, net_steps * mission.dt), gains.a, gains.b)
    x, gam = _initial_team(plant, plan, gamma0)
    bound, axes = disturbance_bounds(mission, disturbance)
    draw = _disturbance_draw(bound, axes, seed, sched.h, len(names), disturbance_signal)
    run = _simulate(plant, sched, top, gains, x, gam, leader, r, trigger, draw)
    return _result(mission, plant, sched, run, top, report, r, arrive_tol, bound, trigger)


def _in_mission_order(plan: Plan, names: tuple[str, ...]) -> Plan:
    """Return ``plan`` with its trajectories in the order of the mission's agents ``names``.

    Every later array is indexed by agent in the mission's order.

    Raises
    ------
    StlplanError
        If the plan's agents are not the mission's.
    """
    by_agent = {tr.agent: tr for tr in plan.trajectories}
    if set(by_agent) != set(names):
        raise StlplanError(f"the plan's agents ({', '.join(by_agent)}) are not the mission's "
                           f"({', '.join(names)})")
    return Plan(plan.mission, plan.backend, plan.status, tuple(by_agent[a] for a in names))


@dataclass(frozen=True)
class _Schedule:
    """How each agent's virtual time maps onto its plan, and the simulated clock.

    An agent's plan time is ``scale * gamma`` until its virtual time reaches its target
    arrival ``targets`` (plan time ``planned``), then ``planned + (gamma - targets)``,
    so that gamma = target is the moment it arrives (module docstring). The clock:
    ``sub`` integration steps of ``h`` time units per mission step, ``steps`` in all,
    covering ``t_end`` (the last target arrival at the initial pace plus ``settle``,
    at least the mission's horizon). Arrays are (n,) in the mission's agent order.
    """

    paths: Paths
    planned: np.ndarray
    targets: np.ndarray
    scale: np.ndarray
    h: float
    sub: int
    steps: int
    t_end: float

    @staticmethod
    def of(mission: Mission, paths: Paths, pace: Callable[[float], float],
           arrive_tol: float, settle: float, h: float) -> _Schedule:
        """Return the schedule of ``mission`` along ``paths``.

        Parameters
        ----------
        mission : Mission
            The mission (its ``coordinate`` statement, ``dt`` and horizon).
        paths : Paths
            The planned paths, in the mission's agent order.
        pace : callable
            The leader's pace r(t) (virtual time units per time unit).
        arrive_tol : float
            Distance (m) within which a planned path counts as arrived.
        settle : float
            Time units simulated after the last target arrival.
        h : float
            The requested integration step (time units), rounded to divide ``dt``.

        Returns
        -------
        _Schedule
            The arrivals, the time scaling and the clock.
        """
        planned = planned_arrivals(mission, paths, arrive_tol)
        targets = target_arrivals(mission, planned)
        scale = np.where(targets > 0, planned / np.maximum(targets, 1e-12), 1.0)
        t_end = max(float(targets.max()) / max(pace(0.0), 1e-6) + settle, mission.horizon)
        sub = max(1, round(mission.dt / h))
        steps = math.ceil(t_end / mission.dt) * sub
        return _Schedule(paths, planned, targets, scale, mission.dt / sub, sub, steps, t_end)

    def reference(self, gam: np.ndarray, rate: np.ndarray, acc_g: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return the references at virtual times ``gam`` moving at ``rate``, ``acc_g``.

        Parameters
        ----------
        gam, rate, acc_g : numpy.ndarray
            Virtual times (n,), their rates and accelerations.

        Returns
        -------
        tuple of numpy.ndarray
            Position (n, 2) in m, velocity (m/time unit) and acceleration of the
            references (zero once a path has ended), and dp/dgamma (n, 2).
        """
        before = gam <= self.targets
        s = np.where(before, self.scale * gam, self.planned + (gam - self.targets))
        ds = np.where(before, self.scale, 1.0)
        last = (self.paths.pos.shape[1] - 1) * self.paths.dt
        s = np.clip(s, 0.0, last)
        p, v, a = self.paths.at(s)
        ended = (s >= last)[:, None]
        sdot = (ds * rate)[:, None]
        vr = np.where(ended, 0.0, v * sdot)
        ar = np.where(ended, 0.0, a * sdot**2 + v * (ds * acc_g)[:, None])
        return p, vr, ar, v * ds[:, None]


def _initial_team(plant: Plant, plan: Plan, gamma0: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Return the vehicles' initial states (n, plant.n) and virtual times (n,).

    Each state is the plan's first sample of the plant's state names (0 for a state
    the plan does not have); the virtual times are ``gamma0``, by default 0.

    Raises
    ------
    StlplanError
        If ``gamma0`` is not one finite virtual time per agent.
    """
    n = len(plan.trajectories)
    x = np.zeros((n, plant.n))
    for i, tr in enumerate(plan.trajectories):
        for j, s in enumerate(plant.state_names):
            x[i, j] = tr.states[0, tr.state_names.index(s)] if s in tr.state_names else 0.0
    gam = np.zeros(n) if gamma0 is None else np.asarray(gamma0, float).copy()
    if gam.shape != (n,) or not np.all(np.isfinite(gam)):
        raise StlplanError(f"gamma0 needs one finite virtual time per agent ({n}), got "
                           f"{gam.shape}")
    return x, gam


def _disturbance_draw(bound: float, axes: np.ndarray | None, seed: int, h: float, n: int,
                      signal: DisturbanceSignal | None) -> Callable[[int], np.ndarray]:
    """Return w at integration step k, (n, 2): the seeded draws or an explicit signal.

    The seeded draws (``simulate.Disturbance``) are held for one time unit.

    Raises
    ------
    StlplanError
        If ``signal`` is not for one run of ``n`` agents with 2 components.
    """
    draw = Disturbance(bound, seed, hold=max(1, round(1.0 / h)), axes=axes).sampler(n, 2, n)
    if signal is None:
        return draw
    shape = signal.values.shape
    if shape[:2] != (1, n) or shape[3] != 2:
        raise StlplanError(f"a disturbance signal for {n} agents needs values (1, {n}, "
                           f"knots, 2), got {shape}")
    return lambda k: signal.at(k * h)[0]


@dataclass(frozen=True)
class _Run:
    """What the simulation loop recorded, up to the last step reached.

    ``times`` (steps + 1,), virtual times ``G`` and rates ``GR`` (steps + 1, n), states
    ``X`` (steps + 1, n, plant.n), inputs ``U`` (steps, n, plant.m), path errors
    ``PE`` (m), the ``messages`` broadcast and whether a Ctrl-C ended it early.
    """

    times: np.ndarray
    G: np.ndarray
    GR: np.ndarray
    X: np.ndarray
    U: np.ndarray
    PE: np.ndarray
    messages: int
    interrupted: bool

    @property
    def steps(self) -> int:
        """Return the number of integration steps simulated."""
        return len(self.times) - 1


def _simulate(plant: Plant, sched: _Schedule, top: Topology, g: Gains, x: np.ndarray,
              gam: np.ndarray, leader: int | None, r: Callable[[float], float],
              trigger: float | None, draw: Callable[[int], np.ndarray]) -> _Run:
    """Integrate the virtual times and the vehicles over the schedule's clock.

    One vectorised step per integration step: the message exchange (``_Mailbox``:
    periodic, or when gamma leaves the neighbours' prediction by more than
    ``trigger``), the coordination law on what each agent heard (``_virtual_time_law``,
    module docstring), the tracking law (``_tracking_law``), the integration (RK4 on
    the plant, the exact step of the virtual times) and the logging (``_Log``). A
    Ctrl-C keeps the steps reached (re-raised before one mission sample).

    Parameters
    ----------
    plant : Plant
        The team plant (``_plant``).
    sched : _Schedule
        Arrivals, time scaling and clock.
    top : Topology
        The realised network, one adjacency per mission step.
    g : Gains
        Gains of the law and the followers.
    x, gam : numpy.ndarray
        Initial states (n, plant.n) and virtual times (n,).
    leader : int or None
        Index of the leader (leader-follower variant), None: every agent paced.
    r : callable
        The pace r(t).
    trigger : float or None
        Event-triggered threshold (virtual time units); None: periodic broadcast.
    draw : callable
        The disturbance at integration step k, (n, 2).

    Returns
    -------
    _Run
        The recorded steps.
    """
    n, h, sub, steps = len(gam), sched.h, sched.sub, sched.steps
    net_steps = steps // sub
    rate = np.ones(n)             # nominal pace; a leader starts at its own
    chi = np.ones(n)
    if leader is not None:
        rate[leader] = chi[leader] = r(0.0)
    acc_g = np.zeros(n)
    mail = _Mailbox(gam, rate, trigger)
    law = _tracking_law(plant, g)
    log = _Log(steps, h, n, plant)
    done = -1                 # the last step whose state is recorded
    try:
        for k in range(steps + 1):
            t = k * h
            adj = top.adjacency[min(k // sub, net_steps - 1)]
            p_ref, v_ref, a_ref, dpdg = sched.reference(gam, rate, acc_g)
            e = p_ref - x[:, :2]
            log.record(k, gam, rate, x, e)
            done = k
            if k == steps:
                break
            heard = mail.exchange(k, t, adj, gam, rate)
            acc_g, chi = _virtual_time_law(g, adj, gam, heard, rate, chi, dpdg, e, leader,
                                           r(t), h)
            u = law(x, e, p_ref, v_ref, a_ref)
            log.U[k] = u
            x = rk4_step(plant, x, u, h, draw(k))
            gam, rate = _VIRTUAL_TIME.flow2(gam, rate, acc_g, h)
    except KeyboardInterrupt:     # Ctrl-C: keep what was simulated, marked interrupted
        if done < sub:        # not even one sample at the mission's dt
            raise
    return log.run(done, mail.messages)


class _Mailbox:
    """The message exchange of the virtual times: what each agent sent and heard.

    Each agent broadcasts (gamma, gamma') at every step (periodic, ``trigger`` None) or
    when gamma leaves the prediction gamma_s + gamma'_s (t - t_s) its neighbours
    extrapolate from its last message by more than ``trigger`` (virtual time units);
    receiver i holds sender j's last message (``est_*[i, j]``: value, rate, time) that
    arrived over a link up. Event-triggered, a link that comes up brings the sender's
    last broadcast (a handshake, as ``stlplan.control.formation`` does): without it a
    receiver that was cut off when its neighbour broadcast would extrapolate an older
    message for as long as the neighbour stays within its prediction, so what it hears
    would not be within ``trigger`` of the neighbour's virtual time.
    """

    def __init__(self, gam: np.ndarray, rate: np.ndarray, trigger: float | None) -> None:
        n = len(gam)
        self.trigger = trigger
        self.est_v, self.est_r, self.est_t = np.tile(gam, (n, 1)), np.tile(rate, (n, 1)), \
            np.zeros((n, n))
        self.sent_v, self.sent_r, self.sent_t = gam.copy(), rate.copy(), np.zeros(n)
        self.before = np.zeros((n, n))   #: the links up at the previous step
        self.messages = 0            #: broadcasts so far (and handshakes)

    def exchange(self, k: int, t: float, adj: np.ndarray, gam: np.ndarray, rate: np.ndarray
                 ) -> np.ndarray:
        """Broadcast at step ``k`` (time ``t``) over ``adj``; return what was heard.

        Returns receiver i's value of sender j's virtual time (n, n): the last message
        (periodic) or its extrapolation to ``t`` (event-triggered). Every agent sends at
        step 0.
        """
        pred = self.sent_v + self.sent_r * (t - self.sent_t)
        trigger = self.trigger
        send = np.ones(len(gam), bool) if trigger is None else (np.abs(gam - pred) > trigger)
        if k == 0:
            send[:] = True
        if send.any():
            self.messages += int(send.sum())
            self.sent_v = np.where(send, gam, self.sent_v)
            self.sent_r = np.where(send, rate, self.sent_r)
            self.sent_t = np.where(send, t, self.sent_t)
            got = (adj > 0) & send[None, :]
            self.est_v = np.where(got, gam[None, :], self.est_v)
            self.est_r = np.where(got, rate[None, :], self.est_r)
            self.est_t = np.where(got, t, self.est_t)
        if trigger is not None:      # handshake: a link that came up brings the last broadcast
            fresh = (adj > 0) & (self.before == 0) & ~send[None, :]
            if fresh.any():
                self.messages += int(fresh.sum())
                self.est_v = np.where(fresh, self.sent_v[None, :], self.est_v)
                self.est_r = np.where(fresh, self.sent_r[None, :], self.est_r)
                self.est_t = np.where(fresh, self.sent_t[None, :], self.est_t)
        self.before = adj
        if trigger is None:
            return self.est_v
        return self.est_v + self.est_r * (t - self.est_t)


def _virtual_time_law(g: Gains, adj: np.ndarray, gam: np.ndarray, heard: np.ndarray,
                      rate: np.ndarray, chi: np.ndarray, dpdg: np.ndarray, e: np.ndarray,
                      leader: int | None, pace: float, h: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Return the virtual times' acceleration (n,) and the pace integrators chi after h.

    The coordination law of the module docstring: gamma'' = -b (gamma' - r_ref) -
    a sum_j a_ij (gamma_i - heard_ij) - alpha, alpha = k_alpha (dp/dgamma . e) /
    (|dp/dgamma| + delta) slowing an agent that lags its reference point by ``e`` (m);
    r_ref is the pace r(t) = ``pace`` for every agent, or for the ``leader`` only with
    the followers' integrators chi' = -b_int sum_j a_ij (gamma_i - heard_ij).
    """
    cons = (adj * (gam[:, None] - heard)).sum(axis=1)
    speed = np.linalg.norm(dpdg, axis=1)
    alpha = g.k_alpha * (dpdg * e).sum(axis=1) / (speed + g.delta)
    ref_rate = chi.copy()
    if leader is None:
        ref_rate[:] = pace
    else:
        ref_rate[leader] = pace
    acc_g = -g.b * (rate - ref_rate) - g.a * cons - alpha
    if leader is not None:
        dchi = -g.b_int * cons
        dchi[leader] = 0.0
        chi = chi + h * dchi
    return acc_g, chi


def _tracking_law(plant: Plant, g: Gains) -> Callable[..., np.ndarray]:
    """Return the followers' law u(x, e, p_ref, v_ref, a_ref) (n, plant.m).

    Double integrators: issue 5's PD law a_ref + kp e + kd (v_ref - v), saturated;
    single integrators: v_ref + kp e, saturated (``e`` = p_ref - position, m).
    """
    if plant.n == 4:
        pd = DoubleIntegratorPD(plant, g.kp, g.kd)

        def pd_law(x, e, p_ref, v_ref, a_ref):
            no_heading = np.zeros(len(x))
            return pd(x, RefPoint(p_ref, v_ref, a_ref, no_heading, no_heading))
        return pd_law

    def proportional(x, e, p_ref, v_ref, a_ref):
        return plant.saturate(v_ref + g.kp * e)
    return proportional


class _Log:
    """The recorded run: times, virtual times and rates, states, inputs, path errors."""

    def __init__(self, steps: int, h: float, n: int, plant: Plant) -> None:
        self.times = np.arange(steps + 1) * h
        self.G, self.GR = np.zeros((steps + 1, n)), np.zeros((steps + 1, n))
        self.X = np.zeros((steps + 1, n, plant.n))
        self.U = np.zeros((steps, n, plant.m))
        self.PE = np.zeros((steps + 1, n))

    def record(self, k: int, gam: np.ndarray, rate: np.ndarray, x: np.ndarray, e: np.ndarray
               ) -> None:
        """Record step k's virtual times, rates, states and path errors |e| (m)."""
        self.G[k], self.GR[k], self.X[k], self.PE[k] = gam, rate, x, np.linalg.norm(e, axis=1)

    def run(self, done: int, messages: int) -> _Run:
        """Return the ``_Run`` up to step ``done`` (interrupted if short of the last)."""
        if done < len(self.times) - 1:
            k = done + 1
            return _Run(self.times[:k], self.G[:k], self.GR[:k], self.X[:k], self.U[:done],
                        self.PE[:k], messages, True)
        return _Run(self.times, self.G, self.GR, self.X, self.U, self.PE, messages, False)


def _arrivals(mission: Mission, sched: _Schedule, run: _Run, pace0: float,
              arrive_tol: float) -> tuple[tuple[float | None, ...], float]:
    """Return each agent's arrival time (None: never) and the arrival spread.

    An arrival is the first time within ``arrive_tol`` of the goal region, else of
    the path's end to stay (``arrival_index``); the spread is that of (arrival -
    scheduled offset), the offsets at the initial pace ``pace0`` (inf if one never
    arrives).
    """
    names = tuple(a.name for a in mission.agents)
    arrivals = tuple(
        None if (ka := arrival_index(mission, a, run.X[:, i, :2], sched.paths.pos[i, -1],
                                     arrive_tol, grow=arrive_tol)) is None
        else float(run.times[ka]) for i, a in enumerate(names))
    offsets = (sched.targets - sched.targets.min()) / max(pace0, 1e-6)
    if all(a is not None for a in arrivals):
        rel = np.array(arrivals) - offsets
        return arrivals, float(rel.max() - rel.min())
    return arrivals, math.inf


def _result(mission: Mission, plant: Plant, sched: _Schedule, run: _Run, top: Topology,
            report: NetworkReport, r: Callable[[float], float], arrive_tol: float,
            bound: float, trigger: float | None) -> CoordinationResult:
    """Assemble the result: arrivals, trajectories, the monitor's verdict data, notes.

    The executed trajectories (at the mission's dt) and the fine ones (every
    integration step) are built from the run; the monitor (``_monitor``) reads the fine
    ones for each requirement's and the formula's robustness, the independent check
    behind ``CoordinationResult.verdict``.
    """
    names = tuple(a.name for a in mission.agents)
    n, steps, times, X, U = len(names), run.steps, run.times, run.X, run.U
    error = run.G.max(axis=1) - run.G.min(axis=1)
    arrivals, spread = _arrivals(mission, sched, run, r(0.0), arrive_tol)
    idx = np.arange(0, steps + 1, sched.sub)
    executed = tuple(Trajectory(a, times[idx], plant.state_names, X[idx, i],
                                plant.input_names, U[idx[:-1], i]) for i, a in enumerate(names))
    fine = tuple(Trajectory(a, times, plant.state_names, X[:, i], plant.input_names, U[:, i])
                 for i, a in enumerate(names))
    notes = ([f"interrupted (Ctrl-C) at t = {times[-1]:g} of {sched.t_end:g}"]
             if run.interrupted else [])
    requirements, rho = _monitor(mission, fine, notes)
    seps = {name for name, _ in separation_requirements(mission)}
    separation = tuple((name, v) for name, v in requirements if name in seps)
    if bound:
        notes.append(f"with a disturbance of {bound:g} the error converges to a "
                     "neighbourhood of 0, not to 0")
    if trigger is not None:
        notes.append(f"event-triggered broadcast (threshold {trigger:g}): {run.messages} "
                     f"messages instead of {n * steps}; each agent hears its neighbours' "
                     f"virtual times to within {trigger:g}, so the error converges to a "
                     "neighbourhood of 0 set by the threshold, not to 0")
    return CoordinationResult(
        mission.name, names, times, run.G, run.GR, error, run.PE, executed,
        tuple(float(v) for v in sched.planned), tuple(float(v) for v in sched.targets),
        arrivals, spread, run.messages, n * steps, top, report, report.guaranteed,
        report.reason, separation, rho, tuple(notes), fine, requirements, mission.horizon,
        run.interrupted)


def _monitor(mission: Mission, fine: tuple[Trajectory, ...], notes: list[str]
             ) -> tuple[tuple[tuple[str, float], ...], float | None]:
    """Monitor the executed trajectories: each requirement's and the formula's robustness.

    Each requirement's robustness and the whole formula's on the executed
    trajectories ``fine`` over [0, horizon] (the mission's semantics: unbounded
    operators reach the horizon, as in the plan); a requirement that cannot be
    evaluated (a run interrupted before its horizon) is left out, with a note.
    """
    return requirement_robustness(mission, _until(fine, mission.horizon), notes)


def requirement_robustness(mission: Mission, trace: Trace, notes: list[str],
                           on: str = "the execution"
                           ) -> tuple[tuple[tuple[str, float], ...], float | None]:
    """Monitor an executed trace: each requirement's and the formula's robustness.

    The monitor on an executed ``trace``: each requirement's robustness and the whole
    formula's (None when it cannot be evaluated); a requirement that cannot be evaluated
    (a run too short for it) is left out, with a note appended to ``notes``. Shared by
    ``coordinate`` and ``stlplan formation``.

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    trace : Trace
        The executed trace (``agent.state`` columns).
    notes : list of str
        Receives a note for each requirement that could not be evaluated.
    on : str
        What the trace is, in words, for those notes.

    Returns
    -------
    tuple
        The (name, robustness) of each evaluated requirement, and the whole formula's
        robustness (None: not evaluable).
    """
    out = []
    for r in mission.requirements:
        try:
            out.append((r.name, robustness(r.formula, trace, mission.regions)))
        except StlplanError as exc:
            notes.append(f"requirement {r.name} was not evaluated on {on}: {exc.message}")
    try:
        rho = robustness(mission.formula, trace, mission.regions)
    except StlplanError:
        rho = None
    return tuple(out), rho


def _until(fine: tuple[Trajectory, ...], horizon: float) -> Trace:
    """Return the trace of trajectories ``fine`` over [0, ``horizon``] (time units)."""
    keep = fine[0].times <= horizon + 1e-9
    return _trace(tuple(Trajectory(tr.agent, tr.times[keep], tr.state_names, tr.states[keep],
                                   tr.input_names, tr.inputs[keep[1:]]) for tr in fine))


def _trace(executed: tuple[Trajectory, ...]) -> Trace:
    cols: dict[str, np.ndarray] = {}
    for tr in executed:
        for j, name in enumerate(tr.state_names):
            cols[f"{tr.agent}.{name}"] = tr.states[:, j]
    return Trace(executed[0].times, cols)


def simulate_virtual_time(top: Topology, a: float, b: float, gamma0: np.ndarray,
                          t_end: float, h: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Simulate the coordination law alone over the realised topology.

    The coordination law alone (no vehicles, alpha = 0, pace 1) over the realised
    topology: times and gamma (steps, n) from gamma(0) = ``gamma0``, gamma'(0) = 1.
    Topologies beyond the realised steps repeat the last one. What the rate estimate
    of ``stlplan.control.network`` bounds.

    Parameters
    ----------
    top : Topology
        The realised network.
    a : float
        Consensus gain, 1/time unit^2.
    b : float
        Pace damping, 1/time unit.
    gamma0 : numpy.ndarray, shape (n,)
        Initial virtual times, time units.
    t_end : float
        Simulated time, time units.
    h : float
        Requested integration step, time units (rounded to divide the network's dt).

    Returns
    -------
    tuple of numpy.ndarray
        The times (steps+1,) and the virtual times (steps+1, n), time units.
    """
    sub = max(1, round(top.dt / h))
    h = top.dt / sub
    steps = math.ceil(t_end / h)
    lap = np.eye(top.n) * top.adjacency.sum(axis=2)[:, :, None] - top.adjacency
    gam = np.asarray(gamma0, float).copy()
    rate = np.ones(top.n)
    out = np.empty((steps + 1, top.n))
    out[0] = gam
    for k in range(steps):
        L = lap[min(k // sub, top.steps - 1)]
        acc = -b * (rate - 1.0) - a * (L @ gam)
        gam, rate = _VIRTUAL_TIME.flow2(gam, rate, acc, h)
        out[k + 1] = gam
    return np.arange(steps + 1) * h, out
