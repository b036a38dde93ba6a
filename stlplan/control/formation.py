"""Virtual-structure formation control with consensus-based formation-state estimation.

Virtual-structure formation control with consensus-based formation-state estimation
(Ren and Sorensen, distributed coordination architecture for multi-robot formation
control; Ren and Beard 2008, ch. 9; seed 004).

Two levels, both distributed over the mission's ``network`` (``adjacency[i, j] = 1``
when vehicle i receives j):

1. Estimation. Each vehicle i keeps an estimate xi_i = [x, y, theta] of the formation
   frame. The leaders know the desired frame motion xi_d(t) (``frame_motion``); all
   run ``consensus.track_step``: xi_i' = (1/kappa_i) [sum_j a_ij (xi_j' - gamma (xi_i -
   xi_j)) + l_i (xi_d' - gamma (xi_i - xi_d))], with the neighbours' xi_j and xi_j'
   taken from their last messages (one damped Jacobi sweep of this implicit law per
   update, see ``track_step``). Followers start from their own pose (they do not
   know the frame), leaders from xi_d(0).
2. Control. Vehicle i's place is r_i^d = [x_i, y_i] + R(theta_i) r_iF (its estimate, its
   offset r_iF) and it steers its point r_i by
   u_i = r_i^d' - alpha (r_i - r_i^d) - k sum_j a_ij [(r_i - r_i^d) - (r_j - r_j^d)],
   the e_j = r_j - r_j^d also sent by the neighbours. Single integrators: r' = u.
   Double integrators: a = r_i^d'' + c (u_i - v_i) (c the ``damping`` gain; r^d'' by a
   backward difference), so e'' = -c e' - c (alpha + k L) e. Unicycles: r_i is the
   point d ahead of the axle, r_i = [x, y] + d [cos th, sin th]; its velocity is
   M(th) [v, omega] with M = [[cos th, -d sin th], [sin th, d cos th]], invertible, so
   [v, omega] = M^-1 u makes r_i' = u exactly (feedback linearisation).

Without leaders the block is leaderless consensus: xi stays 0, r_i^d = r_iF and alpha =
0, so the vehicles agree on r_i - r_iF (rendezvous with the shape ``point``).

The control runs at a fixed rate (default 100 Hz; inputs held between updates); the
plants are integrated exactly over each update (constant velocity, constant
acceleration, or the unicycle's exact arc: the vehicles' ``step`` of
``stlplan.dynamics.vehicles``), under an optional seeded bounded
disturbance on the velocity (m/s; m/s^2 for double integrators). Messages: every
update (periodic), or event-triggered: vehicle j broadcasts when its estimate leaves
the prediction xi_j(t_s) + xi_j'(t_s)(t - t_s) its neighbours extrapolate, or its e_j
moves, by more than ``trigger`` (metres; the derivative xi_j' by more than ``trigger``
per second: the neighbours use it in their own estimation law, so a stale one biases
them). Drop-outs and switching come from ``stlplan.control.network.realise`` at the
mission's time step (the graph is held between steps).

``formation_error(a)`` = ||r_a - (p_d + R(theta_d) r_aF)|| (metres), the distance of
a's controlled point from its place in the desired frame (leaderless: from its place
around the team's mean, ||(r_a - r_aF) - mean_j (r_j - r_jF)||); ``formation_error`` is
the largest over the team. Both are columns of the executed trace, so requirements
such as ``G[10,60] formation_error <= 0.1`` are evaluated by the monitor
(``stlplan.logic.robustness``) on the executed run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from stlplan.control.consensus import track_step
from stlplan.control.consensus_theory import ConsensusReport, guarantee
from stlplan.control.network import Topology, default_window, realise
from stlplan.control.simulate import Disturbance
from stlplan.dynamics import rigid_body
from stlplan.dynamics.vehicles import (
    DoubleIntegrator,
    SingleIntegrator,
    Unicycle,
    arc,
    vehicle_model,
)
from stlplan.errors import StlplanError
from stlplan.logic.trace import Trace
from stlplan.mission.model import Formation, FormationFrame, Mission, Network
from stlplan.results import Plan

SCHEMA = "stlplan.formation/1"
_UNICYCLE = Unicycle()     #: the frame's motion (``stlplan.dynamics.vehicles``)
#: the planar vehicles a formation runs (``stlplan.dynamics.vehicles``, default parameters)
_MODELS = {name: vehicle_model(name) for name in
           ("single_integrator", "double_integrator", "unicycle", "rigid_body")}
#: what the plant's states are called in the trace, per model (the vehicle's names)
STATES = {name: v.states for name, v in _MODELS.items()}
INPUTS = {name: v.inputs for name, v in _MODELS.items()}
#: the states whose derivative the seeded disturbance enters: the names of
#: ``--disturbance NAME=B,...`` (velocity m/s, acceleration m/s^2, torque N m)
DISTURBED = {name: v.disturbed for name, v in _MODELS.items()}


def frame_motion(frame: FormationFrame, t: np.ndarray, plan: Plan | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Return the desired frame motion xi_d(t) and its derivative.

    xi_d(t) and xi_d'(t), each (len(t), 3): [x, y, theta] in metres and radians;
    ``plan`` is the plan a ``plan`` frame follows.

    Parameters
    ----------
    frame : FormationFrame
        The formation block's ``frame`` (line, circle, waypoints or plan).
    t : numpy.ndarray, shape (K,)
        Times, s.
    plan : Plan or None
        The plan a ``plan`` frame follows (else ignored).

    Returns
    -------
    tuple of numpy.ndarray
        xi_d (K, 3) in m, m, rad, and xi_d' (K, 3) in m/s, m/s, rad/s.

    Raises
    ------
    StlplanError
        A ``plan`` frame without ``plan``, or whose agent the plan lacks or is not planar.
    """
    t = np.asarray(t, float)
    if frame.kind == "plan":
        return planned_frame(plan, frame.agent, t)
    x0, y0 = frame.start
    v, w, th0 = frame.speed, frame.rate, frame.heading
    if frame.kind == "waypoints":
        return _waypoints(frame, t)
    xi = _UNICYCLE.step(np.array([x0, y0, th0]), np.array([v, w]), t)   # circle or line
    return xi, _UNICYCLE.f(xi, np.array([v, w]))


def planned_frame(plan: Plan | None, agent: str, t: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Return the frame along ``agent``'s planned trajectory at the times ``t``.

    The frame along ``agent``'s planned trajectory (either planner: ``Plan.evaluate``
    gives its position at any time, held after the plan's end) at the update times ``t``
    (uniform): heading along the velocity (held while the frame stands still; before it
    first moves, the heading it first moves in), and the derivatives as forward
    differences over the updates, so the leaders' Euler-integrated estimates follow the
    planned points exactly.

    Parameters
    ----------
    plan : Plan or None
        The plan the frame follows.
    agent : str
        The agent whose trajectory is the frame's.
    t : numpy.ndarray, shape (K,)
        Uniform update times, s.

    Returns
    -------
    tuple of numpy.ndarray
        The frame [x, y, theta] (K, 3) in m and rad, and its derivative (K, 3) in m/s and
        rad/s (zero at the last update).

    Raises
    ------
    StlplanError
        ``plan`` is None, lacks ``agent``, or the agent's trajectory is not planar.
    """
    if plan is None:
        raise StlplanError(f"the formation's frame follows a plan (`frame plan(agent = "
                           f"{agent})`): give it with --frame-plan PLAN.json")
    names = [tr.agent for tr in plan.trajectories]
    if agent not in names:
        raise StlplanError(f"the frame follows agent {agent!r}, which the plan of mission "
                           f"{plan.mission} does not have (agents: {', '.join(names)})")
    end = float(plan.trajectories[names.index(agent)].times[-1])
    pos = plan.evaluate(np.minimum(t, end))[agent]
    if pos.shape[1] != 2:
        raise StlplanError(f"the frame follows a planar trajectory; agent {agent} of the "
                           f"plan moves in {pos.shape[1]} dimensions")
    step = np.diff(t)[:, None] if len(t) > 1 else np.ones((0, 1))
    vel = np.vstack([np.diff(pos, axis=0) / step, np.zeros((1, 2))])
    moving = np.hypot(vel[:, 0], vel[:, 1]) > 1e-9
    angle = np.arctan2(vel[:, 1], vel[:, 0])
    if moving.any():
        last = np.maximum.accumulate(np.where(moving, np.arange(len(t)), -1))
        theta = np.unwrap(angle[np.where(last < 0, int(np.argmax(moving)), last)])
    else:
        theta = np.zeros(len(t))
    rate = np.append(np.diff(theta) / step[:, 0], 0.0)
    return np.column_stack([pos, theta]), np.column_stack([vel, rate])


def frame_clearance(mission: Mission, frame: np.ndarray) -> float | None:
    """Return the desired frame path's smallest distance (m) from the obstacles.

    The smallest distance (metres, shapely) of the desired frame path ``frame`` (K,
    3) from the mission's obstacles (their shapes; None without obstacles): what the
    formation's radius plus allowance must not exceed for every vehicle to keep clear.

    Parameters
    ----------
    mission : Mission
        The mission (its obstacles).
    frame : numpy.ndarray, shape (K, 3)
        The desired frame [x, y, theta], m and rad.

    Returns
    -------
    float or None
        The clearance, m; None without obstacles.
    """
    from shapely.geometry import LineString, Point
    obstacles = mission.obstacles
    if not obstacles:
        return None
    xy = np.unique(np.round(frame[:, :2], 9), axis=0)
    path = Point(xy[0]) if len(xy) == 1 else LineString(frame[:, :2])
    return float(min(o.shape.polygon.distance(path) for o in obstacles))


def _waypoints(frame: FormationFrame, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.array(frame.points, float)
    seg = np.diff(pts, axis=0)
    length = np.linalg.norm(seg, axis=1)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = np.clip(frame.speed * t, 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    frac = ((s - cum[k]) / length[k])[:, None]
    pos = pts[k] + frac * seg[k]
    moving = (frame.speed * t < cum[-1])[:, None]
    vel = np.where(moving, frame.speed * seg[k] / length[k][:, None], 0.0)
    return (np.column_stack([pos, heading[k]]),
            np.column_stack([vel, np.zeros(len(t))]))


def _limits(mission: Mission, model: str) -> tuple[np.ndarray, np.ndarray]:
    """Return per agent and input the tightest one-term input bounds (lo, hi).

    Per agent and input, the tightest bounds lo <= u_j <= hi written as one-term input
    bounds (``input |v| <= 0.3``); +-inf where none.
    """
    names = INPUTS[model]
    lo = np.full((len(mission.agents), len(names)), -np.inf)
    hi = np.full_like(lo, np.inf)
    for i, a in enumerate(mission.agents):
        for bd in a.input_bounds:
            if len(bd.terms) == 1 and bd.terms[0][1] in names:
                c, name = bd.terms[0]
                j = names.index(name)
                b_lo, b_hi = sorted((bd.lo / c, bd.hi / c))
                lo[i, j], hi[i, j] = max(lo[i, j], b_lo), min(hi[i, j], b_hi)
    return lo, hi


@dataclass(frozen=True)
class FormationResult:
    """What the team did in one formation run (``simulate_formation``).

    Arrays are sampled at every control update: K updates, n agents (in ``agents``
    order), s plant states, m inputs.

    Parameters
    ----------
    mission : str
        The mission's name.
    agents : tuple of str
        The agents' names.
    model : str
        The team's vehicle model (a key of ``STATES``).
    offsets : numpy.ndarray
        (n, 2) each agent's offset r_iF in the formation frame (m).
    times : numpy.ndarray
        (K,) the update times (s).
    points : numpy.ndarray
        (K, n, 2) the controlled points r_i (m).
    states : numpy.ndarray
        (K, n, s) the plant states (``STATES[model]``; m, rad, m/s).
    inputs : numpy.ndarray
        (K, n, m) the inputs (``INPUTS[model]``), the last one held.
    estimates : numpy.ndarray
        (K, n, 3) each agent's estimate xi_i = [x, y, theta] of the frame (m, rad).
    frame : numpy.ndarray or None
        (K, 3) the desired frame xi_d (m, rad); None leaderless.
    error : numpy.ndarray
        (K, n) each agent's formation error (m; rad for rigid-body attitudes).
    estimation_error : numpy.ndarray
        (K, n) ||position part of xi_i - xi_d|| (m).
    heading_error : numpy.ndarray
        (K, n) |theta_i - theta_d| (rad).
    messages : int
        Messages broadcast during the run.
    messages_periodic : int
        Messages a periodic broadcast at every update would have sent (n times the
        steps).
    topology : Topology
        The realised communication graph over time.
    theory : ConsensusReport
        The consensus guarantee and predicted rate for this network.
    measured_rate : float or None
        The decay rate (1/s) fitted to the team's error (``decay_rate``); None:
        nothing to fit.
    requirements : tuple of (str, float)
        Each requirement's robustness on the executed trace over [0, horizon].
    robustness : float or None
        The whole formula's robustness on that trace (the monitor,
        ``stlplan.logic.robustness``); None: it could not be evaluated.
    horizon : float
        The end (s) of the monitored interval.
    notes : tuple of str, default ()
        What the user should know about the run (interruptions, disturbances, ...).
    interrupted : bool, default False
        Ctrl-C ended the run early; the arrays end at the last update completed.
    clearance : float, optional
        The desired frame path's distance from the obstacles (m); None: no obstacles
        or no frame.
    radius : float, default 0.0
        The formation's radius max |r_iF| plus the frame's allowance (m).
    """

    mission: str
    agents: tuple[str, ...]
    model: str
    offsets: np.ndarray
    times: np.ndarray
    points: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    estimates: np.ndarray
    frame: np.ndarray | None
    error: np.ndarray
    estimation_error: np.ndarray
    heading_error: np.ndarray
    messages: int
    messages_periodic: int
    topology: Topology
    theory: ConsensusReport
    measured_rate: float | None
    requirements: tuple[tuple[str, float], ...]
    robustness: float | None
    horizon: float
    notes: tuple[str, ...] = field(default=())
    interrupted: bool = False
    #: the desired frame path's distance from the obstacles (m; None: no obstacles or
    #: no frame) and the formation's radius max |r_iF| plus the frame's allowance
    clearance: float | None = None
    radius: float = 0.0

    @property
    def team_error(self) -> np.ndarray:
        """The team's formation error: the largest agent's, at every update.

        Returns
        -------
        numpy.ndarray, shape (K,)
            The largest formation error over the agents, m (rad for attitudes).
        """
        return self.error.max(axis=1)

    @property
    def verdict(self) -> str:
        """The verdict of the formation run.

        ``interrupted``; ``unknown`` (the formula could not be evaluated on the run);
        ``violated`` (robustness <= 0 on the executed trace); ``not guaranteed`` (the
        network cannot guarantee the formation); else ``satisfied``.

        Returns
        -------
        str
            One of "interrupted", "unknown", "violated", "not guaranteed", "satisfied".
        """
        if self.interrupted:
            return "interrupted"
        if self.robustness is None:
            return "unknown"
        if not self.robustness > 0:
            return "violated"
        if not self.theory.guaranteed:
            return "not guaranteed"
        return "satisfied"

    @property
    def failed(self) -> tuple[tuple[str, float], ...]:
        """The requirements whose robustness is not positive, as (name, robustness).

        Returns
        -------
        tuple of (str, float)
            Name and robustness of each failed requirement, in the mission's order.
        """
        return tuple((n, rho) for n, rho in self.requirements if not rho > 0)

    def settling_time(self, tol: float) -> float | None:
        """Return the first time after which the team's error stays <= ``tol`` metres.

        Parameters
        ----------
        tol : float
            The band, m (rad for attitudes).

        Returns
        -------
        float or None
            The settling time, s: 0 when always within ``tol``, None when the last update
            is still outside.
        """
        above = self.team_error > tol
        if not above.any():
            return 0.0
        k = len(above) - 1 - int(np.argmax(above[::-1]))
        return None if k + 1 >= len(above) else float(self.times[k + 1])

    def trace(self, horizon: float | None = None) -> Trace:
        """Return the executed run as a monitorable trace over [0, horizon].

        The executed run as a monitorable trace over [0, horizon]: ``a.x``, ``a.y``,
        the model's other states and held inputs, ``a.formation_error`` and
        ``formation_error``.

        Parameters
        ----------
        horizon : float or None
            End of the trace, s; None: ``self.horizon``.

        Returns
        -------
        Trace
            The columns above at the update times up to ``horizon``.
        """
        keep = self.times <= (self.horizon if horizon is None else horizon) + 1e-9
        cols: dict[str, np.ndarray] = {"formation_error": self.team_error[keep]}
        for i, a in enumerate(self.agents):
            for j, s in enumerate(STATES[self.model]):
                cols[f"{a}.{s}"] = self.states[keep, i, j]
            for j, s in enumerate(INPUTS[self.model]):
                cols[f"{a}.{s}"] = self.inputs[keep, i, j]
            cols[f"{a}.formation_error"] = self.error[keep, i]
        return Trace(self.times[keep], cols)

    def to_dict(self, every: int = 1) -> dict:
        """Return the JSON fragment, sampled every ``every`` updates.

        Parameters
        ----------
        every : int
            Sample the time series every ``every`` updates (the last one always kept).

        Returns
        -------
        dict
            The strict-JSON-ready run (schema ``SCHEMA``); non-finite numbers as None;
            the links from t = 0 and from every switch on (all of them, as
            ``coordinate`` writes: at most one per mission step).
        """
        idx = np.arange(0, len(self.times), max(1, every))
        if idx[-1] != len(self.times) - 1:
            idx = np.append(idx, len(self.times) - 1)

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)
        top = self.topology
        changes = [0.0, *(float(t) for t in top.switches())]
        return {
            "schema": SCHEMA, "mission": self.mission, "agents": list(self.agents),
            "model": self.model, "offsets": {a: self.offsets[i].tolist()
                                             for i, a in enumerate(self.agents)},
            "times": self.times[idx].tolist(),
            "points": {a: self.points[idx, i].tolist() for i, a in enumerate(self.agents)},
            "states": {a: {s: self.states[idx, i, j].tolist()
                           for j, s in enumerate(STATES[self.model])}
                       for i, a in enumerate(self.agents)},
            "frame": None if self.frame is None else self.frame[idx].tolist(),
            "formation_error": {a: self.error[idx, i].tolist()
                                for i, a in enumerate(self.agents)},
            "estimation_error": {a: self.estimation_error[idx, i].tolist()
                                 for i, a in enumerate(self.agents)},
            "final_formation_error": float(self.team_error[-1]),
            "max_formation_error": float(self.team_error.max()),
            "measured_rate": num(self.measured_rate),
            "messages": self.messages, "messages_periodic": self.messages_periodic,
            "directed": top.directed,
            "topology": [{"time": t, "edges": [[top.agents[j], top.agents[i]]
                                                for i, j in zip(*np.nonzero(top.at(t)),
                                                                strict=True)]}
                         for t in changes],
            "theory": self.theory.to_dict(),
            "requirements": {n: num(r) for n, r in self.requirements},
            "robustness": num(self.robustness), "monitored_until": self.horizon,
            "frame_clearance": num(self.clearance), "formation_radius": self.radius,
            "notes": list(self.notes),
            "status": "interrupted" if self.interrupted else "complete",
            "verdict": self.verdict,
        }

    def to_json(self, every: int = 1) -> str:
        """Return the result as strict JSON (``to_dict``).

        Parameters
        ----------
        every : int
            Sample the time series every ``every`` updates.

        Returns
        -------
        str
            ``to_dict(every)`` serialised.
        """
        from stlplan.io import dumps_json
        return dumps_json(self.to_dict(every))


def decay_rate(times: np.ndarray, err: np.ndarray, lo: float = 1e-7) -> float | None:
    """Fit the exponential decay rate (1/s) of ``err``.

    The exponential decay rate (1/s) fitted to ``err`` by least squares on log(err)
    over the samples after the error first falls below half its peak, while it stays
    above the floor it settles to (30 times the median of its last tenth: disturbances,
    discretisation, round-off; at least ``lo`` times the peak); None when fewer than 10
    samples qualify.

    Parameters
    ----------
    times : numpy.ndarray, shape (K,)
        Sample times, s.
    err : numpy.ndarray, shape (K,)
        The error (any unit, >= 0).
    lo : float
        The smallest floor, as a fraction of the peak.

    Returns
    -------
    float or None
        The fitted rate, 1/s (positive for a decay); None when the error never falls
        below half its peak, is never positive, or fewer than 10 samples qualify.
    """
    err = np.asarray(err, float)
    peak = float(err.max())
    if not peak > 0:
        return None
    start = int(np.argmax(err < 0.5 * peak))
    if err[start] >= 0.5 * peak:
        return None
    floor = float(np.median(err[-max(1, len(err) // 10):]))
    above = err[start:] > max(lo * peak, 30 * floor)
    run = int(np.argmin(above)) if not above.all() else len(above)   # until the floor
    sel = np.zeros(len(err), bool)
    sel[start:start + run] = True
    if sel.sum() < 10:
        return None
    slope = np.polyfit(times[sel], np.log(err[sel]), 1)[0]
    return float(-slope)


#: the most control updates a formation run simulates (its arrays grow with them)
MAX_UPDATES = 1_000_000


def simulate_formation(mission: Mission, *, duration: float | None = None,
                       rate: float = 100.0, disturbance: float | dict | tuple = 0.0,
                       seed: int = 0,
                       trigger: float | None = None, frame_plan: Plan | None = None
                       ) -> FormationResult:
    """Run the mission's formation, then monitor its requirements on the executed trace.

    The scheme is this module's (Ren and Sorensen; Ren and Beard 2008, ch. 9); a
    ``shape attitude`` formation runs rigid-body attitude consensus instead (Ren 2010).

    Parameters
    ----------
    mission : Mission
        A mission with ``formation`` and ``network`` blocks and one vehicle model.
    duration : float, optional
        How long to simulate (s, > 0); default: the mission's horizon.
    rate : float, default 100.0
        The control rate (Hz, > 0), rounded so that an update falls on every mission
        step.
    disturbance : float or dict or tuple, default 0.0
        The seeded bounded disturbance on the states ``DISTURBED[model]`` (m/s; m/s^2
        for double integrators; N m for rigid bodies): a number bounds ||w||; per name
        (``AGENT.NAME`` for one agent) the half-axes of an ellipsoid
        (``cli_types.ellipsoid``).
    seed : int, default 0
        Seeds the disturbance and the network's drop-outs (unless the network gives
        its own seed).
    trigger : float, optional
        The event-triggered broadcast threshold (m; m/s for the estimate's
        derivative); None: a message at every update.
    frame_plan : Plan, optional
        The plan a ``frame plan(agent = NAME)`` follows.

    Returns
    -------
    FormationResult
        The executed run with its requirements' robustness and the consensus report.
        Ctrl-C keeps the updates completed (``interrupted``).

    Raises
    ------
    StlplanError
        If the mission has no ``formation`` or ``network`` block, mixes vehicle
        models, ``rate`` or ``duration`` is not a positive finite number, the
        disturbance names an unknown agent or state, or an attitude formation is
        given a trigger or a delayed network.
    """
    from stlplan.cli_types import ellipsoid
    form = mission.formation
    if form is None:
        raise StlplanError(f"mission {mission.name} has no `formation` block")
    if mission.network is None:
        raise StlplanError(f"mission {mission.name} has no `network` block")
    if not (math.isfinite(rate) and rate > 0):
        raise StlplanError(f"the control rate must be a positive number of Hz, got {rate}")
    duration = mission.horizon if duration is None else duration
    if not (math.isfinite(duration) and duration > 0):
        raise StlplanError(f"the duration must be a positive number of seconds, got {duration}")
    names = tuple(a.name for a in mission.agents)
    models = {a.model for a in mission.agents}
    if len(models) != 1:
        raise StlplanError("a formation simulates a team of one model; this one mixes "
                           + ", ".join(sorted(models)))
    model = models.pop()
    bound, axes = ellipsoid(disturbance, names, DISTURBED[model], "--disturbance",
                            f"disturbed states of the {model} model")
    sub = max(1, round(mission.dt * rate))
    h = mission.dt / sub
    steps = max(1, round(duration / h))
    if steps > MAX_UPDATES:
        raise StlplanError(f"the duration {duration:g} s is {steps:.3g} control updates at "
                           f"{1 / h:g} Hz; at most {MAX_UPDATES:.0e} are simulated (a "
                           f"duration of at most {MAX_UPDATES * h:g} s at this rate)")
    # the graph changes (switches, drop-outs) at the mission's steps; held in between
    top = realise(mission.network, names, mission.dt, math.ceil(steps / sub),
                  seed=None if mission.network.dropout == 0 or mission.network.seed else seed)
    if form.shape == "attitude":
        if trigger is not None or mission.network.delay:
            raise StlplanError("attitude consensus is simulated with periodic, undelayed "
                               "messages: drop --trigger and the network's `delay`")
        return _run_attitude(mission, form, names, h, sub, steps, top, bound, seed, axes)
    with np.errstate(over="ignore", invalid="ignore"):    # a diverging run: _monitored
        return _run(mission, form, model, names, h, sub, steps, top, bound, seed, trigger,
                    frame_plan, axes)


def _run_attitude(mission: Mission, form: Formation, names: tuple[str, ...], h: float,
                  sub: int, steps: int, top: Topology, disturbance: float,
                  seed: int, axes: np.ndarray | None = None) -> FormationResult:
    """Simulate rigid-body attitude consensus.

    Rigid-body attitude consensus (``stlplan.dynamics.rigid_body``): Ren's torque law
    over the realised graph, RK4 with the torque held over each update, q normalised.
    ``formation_error(a)`` is the largest angle (rad) between a's attitude and another
    body's, by ``pair_angles`` on the executed run; ``formation_error`` the largest over
    the team. An optional seeded disturbance torque (N m) is added.
    """
    from stlplan.control.consensus_theory import absolute_damping_rate
    n = len(names)
    start = np.array([[a.start.get(s, 0.0) for s in rigid_body.STATES] for a in mission.agents])
    if np.any(np.linalg.norm(start[:, 2:6], axis=1) < 1e-9):
        raise StlplanError("every rigid body needs a start attitude q0..q3 that is not all 0",
                           hint="start q0 = 1, q1 = 0, q2 = 0, q3 = 0")
    q, w = rigid_body.normalise(start[:, 2:6]), start[:, 6:9].copy()
    inertia = np.array([[float(a.params[k]) for k in ("Jx", "Jy", "Jz")]  # type: ignore[arg-type]
                        for a in mission.agents])
    k_gain, damp = form.gains["k"], form.gains["damping"]
    draw = Disturbance(disturbance, seed, hold=max(1, round(1.0 / h)), axes=axes).sampler(n, 3, n)
    Q, W = np.empty((steps + 1, n, 4)), np.empty((steps + 1, n, 3))
    U = np.zeros((steps + 1, n, 3))
    done = -1
    try:
        for k in range(steps + 1):
            Q[k], W[k] = q, w
            done = k
            if k == steps:
                break
            tau = rigid_body.consensus_torque(q, w, top.adjacency[k // sub], k_gain, damp)
            U[k] = tau
            q, w = rigid_body.rk4_step(q, w, tau + draw(k) if disturbance else tau, inertia, h)
    except KeyboardInterrupt:
        if done < 1:
            raise
    K = done + 1
    Q, W, U = Q[:K], W[:K], U[:K]
    if K > 1:
        U[-1] = U[-2]
    times = np.arange(K) * h
    err = rigid_body.pair_angles(Q).max(axis=2)
    place = np.broadcast_to(start[None, :, :2], (K, n, 2))
    states = np.concatenate([place, Q, W], axis=2)
    window = default_window(_network(mission), mission.dt)
    theory = guarantee(top.adjacency, np.zeros(n), mission.dt,
                       min(window, top.steps * mission.dt), 0.0, k_gain, 1.0,
                       leaderless=True)
    # the linearisation about alignment, per axis: J_a theta'' = -(k/2) L theta - K_d theta'
    adj0 = top.adjacency[0]
    local = min(absolute_damping_rate(adj0 * k_gain / (2 * j), damp / j)
                for j in inertia.max(axis=0))
    symmetric = all(np.array_equal(a, a.T) for a in top.adjacency)
    guaranteed = theory.guaranteed and symmetric
    reason = (f"{theory.reason.split(':')[0]}: the attitudes align (Ren 2010: undirected, "
              f"connected in the union); locally the misalignment decays at rate "
              f"{local:.4g}/s (linearised about alignment)" if guaranteed else
              "the graph is directed: Ren's alignment proof needs an undirected graph"
              if theory.guaranteed else theory.reason)
    from dataclasses import replace
    theory = replace(theory, guaranteed=guaranteed, reason=reason, estimation_rate=math.inf,
                     tracking_rate=local, predicted_rate=local if guaranteed else 0.0)
    notes = [] if K == steps + 1 else [f"interrupted (Ctrl-C) at t = {times[-1]:g} of "
                                       f"{steps * h:g} s"]
    if disturbance:
        notes.append(f"with a disturbance torque of {disturbance:g} N m the attitudes align "
                     "to a neighbourhood, not exactly")
    zeros = np.zeros((K, n))
    result = FormationResult(
        mission.name, names, "rigid_body", np.zeros((n, 2)), times, np.array(place), states,
        U, np.zeros((K, n, 3)), None, err, zeros, zeros, n * (K - 1), n * steps, top, theory,
        decay_rate(times, err.max(axis=1)), (), None, min(mission.horizon, float(times[-1])),
        tuple(notes), K < steps + 1)
    return _monitored(mission, result)


def _run(mission: Mission, form: Formation, model: str, names: tuple[str, ...], h: float,
         sub: int, steps: int, top: Topology, disturbance: float, seed: int,
         trigger: float | None, frame_plan: Plan | None,
         axes: np.ndarray | None = None) -> FormationResult:
    """Simulate the two-level formation scheme.

    The two-level scheme, vectorised over vehicles. Planar vectors are complex
    numbers (x + i y): a rotation by theta is a product with exp(i theta). A message is
    the row [xi_p, xi_theta, xi_p', xi_theta', e] (complex; the angles real).
    Each control update: logging (``_FormationLog``), the graph of the mission step,
    the message exchange and the estimation with the coupling errors (``_Estimator``),
    then the control law and the exact integration of the vehicles (``_Team``).
    """
    n = len(names)
    rf = np.array([complex(*form.offsets[a]) for a in names])
    lead = np.array([1.0 if a in form.leaders else 0.0 for a in names])
    leaderless = not form.leaders
    g = form.gains
    alpha = 0.0 if leaderless else g["alpha"]
    k_gain, gamma, damp, d = g["k"], g["gamma"], g["damping"], form.lookahead
    times = np.arange(steps + 1) * h
    ref, dref = _frame_reference(form, times, frame_plan, leaderless)
    team = _Team(mission, model, d, damp, h)
    lag = round(_network(mission).delay / h)     # the delay in control updates
    if lag and trigger is not None:
        raise StlplanError("event-triggered broadcasting with a communication delay is not "
                           "simulated: drop --trigger or the network's `delay`")
    est = _Estimator(top, lead, leaderless, rf, (ref, dref), (team.z, team.th),
                     (alpha, k_gain, gamma), h, sub, lag, trigger)
    draw = Disturbance(disturbance, seed, hold=max(1, round(1.0 / h)), axes=axes).sampler(n, 2, n)
    log = _FormationLog(steps, n)
    done = -1
    try:
        for k in range(steps + 1):
            pt = team.point()
            log.record(k, pt, team, est.xi)
            done = k
            if k == steps:
                break
            if k % sub == 0:            # the graph of this mission step
                est.graph(k)
            rd_dot, coupling = est.step(k, pt)
            wz: complex | np.ndarray = 0.0
            if disturbance:
                w = draw(k)
                wz = w[:, 0] + 1j * w[:, 1]
            log.UC[k] = team.step(rd_dot, rd_dot - coupling, wz, bool(disturbance))
    except KeyboardInterrupt:      # Ctrl-C: keep what was simulated, marked interrupted
        if done < 1:
            raise
    messages = n * done if trigger is None else est.messages
    K = done + 1
    times, Z, TH, VZ, XI = times[:K], log.Z[:K], log.TH[:K], log.VZ[:K], log.XI[:K]
    states, points, U = _recorded(model, d, Z, TH, VZ, log.UC[:K])
    estimates = np.stack([XI[:, :, 0].real, XI[:, :, 0].imag, XI[:, :, 1].real], axis=2)
    err, est_err, head, frame = _errors(Z, XI, rf, ref[:K], leaderless)
    window = default_window(_network(mission), mission.dt)
    theory = guarantee(top.adjacency, lead, mission.dt, min(window, top.steps * mission.dt),
                       alpha, k_gain, gamma,
                       order=2 if model == "double_integrator" else 1, damping=damp,
                       leaderless=leaderless, delay=max(lag * h, _network(mission).delay),
                       step=h)
    interrupted = done < steps
    notes = _notes(_network(mission).delay, lag, h, times, steps, interrupted, disturbance,
                   trigger, messages, n)
    offsets = np.column_stack([rf.real, rf.imag])
    radius = float(np.abs(rf).max()) + (form.frame.allowance if form.frame else 0.0)
    clearance = None if frame is None else frame_clearance(mission, frame)
    if clearance is not None and clearance < radius:
        notes.append(f"the frame path passes {clearance:.3g} m from an obstacle, less than "
                     f"the formation's radius plus allowance {radius:.3g} m: plan it with the "
                     f"obstacles grown by {radius:.3g} m so that every vehicle keeps clear")
    result = FormationResult(
        mission.name, names, model, offsets, times, points, states, U, estimates, frame,
        err, est_err, head, messages, n * steps, top, theory,
        decay_rate(times, err.max(axis=1)), (), None,
        min(mission.horizon, float(times[-1])), tuple(notes), interrupted, clearance, radius)
    return _monitored(mission, result)


class _Team:
    """The vehicles of a formation run: their state, the control law and its integration.

    Controlled points r_i are complex numbers z (the centre) for the integrators, the
    point ``d`` metres ahead of the axle for unicycles; ``th`` the headings (rad,
    zeros but for unicycles), ``vz`` the velocities (complex m/s, zeros but for double
    integrators). The inputs saturate at the agents' one-term bounds (``_limits``).
    """

    def __init__(self, mission: Mission, model: str, d: float, damp: float, h: float) -> None:
        n = len(mission.agents)
        self.model, self.d, self.damp, self.h = model, d, damp, h
        self.lo, self.hi = _limits(mission, model)
        self.bounded = bool(np.isfinite(self.lo).any() or np.isfinite(self.hi).any())
        start = np.array([[a.start.get(s, 0.0) for s in STATES[model]]
                          for a in mission.agents])
        self.z = start[:, 0] + 1j * start[:, 1]
        self.th = start[:, 2].copy() if model == "unicycle" else np.zeros(n)
        self.vz = start[:, 2] + 1j * start[:, 3] if model == "double_integrator" \
            else np.zeros(n, complex)
        self.ph = np.ones(n, complex)        # exp(i th), unicycles
        self.rd_dot_prev: np.ndarray | None = None

    def point(self) -> np.ndarray:
        """Return the controlled points r_i (complex, m)."""
        if self.model != "unicycle":
            return self.z
        self.ph = np.exp(1j * self.th)
        return self.z + self.d * self.ph

    def _clip(self, u: np.ndarray) -> np.ndarray:
        """Clip the complex inputs u0 + i u1 to the bounds (when there are any)."""
        if not self.bounded:
            return u
        lo, hi = self.lo, self.hi
        return np.clip(u.real, lo[:, 0], hi[:, 0]) + 1j * np.clip(u.imag, lo[:, 1], hi[:, 1])

    def step(self, rd_dot: np.ndarray, u: np.ndarray, wz: complex | np.ndarray,
             disturbed: bool) -> np.ndarray:
        """Apply the law for the point velocity ``u`` over one update; return the input.

        Single integrators: r' = u; double integrators: a = r^d'' + c (u - v) with r^d''
        the backward difference of ``rd_dot``; unicycles: [v, omega] = M(th)^-1 u. Each
        saturated, then integrated exactly over h (the vehicles' ``flow``, ``flow2``,
        ``arc``) with the disturbance ``wz`` (complex; ``disturbed`` False: none).
        Returns the applied input as u0 + i u1 (before the disturbance).
        """
        h = self.h
        if self.model == "single_integrator":
            u = self._clip(u)
            self.z = SingleIntegrator.flow(self.z, u + wz if disturbed else u, h)
            return u
        if self.model == "double_integrator":
            prev = self.rd_dot_prev
            rdd = 0.0 if prev is None else (rd_dot - prev) / h
            a = self._clip(rdd + self.damp * (u - self.vz))
            self.z, self.vz = DoubleIntegrator.flow2(self.z, self.vz, a + wz, h)
            self.rd_dot_prev = rd_dot
            return a
        local = u * np.conj(self.ph)             # unicycle: [v, omega] = M(th)^-1 u
        v, om = local.real, local.imag / self.d
        if self.bounded:
            v, om = (np.clip(v, self.lo[:, 0], self.hi[:, 0]),
                     np.clip(om, self.lo[:, 1], self.hi[:, 1]))
        xn, yn, self.th = arc(self.z.real, self.z.imag, self.th, v, om, h)   # exact arc
        self.z = xn + 1j * yn + h * wz
        return v + 1j * om


class _Estimator:
    """Level 1 with its messages: the frame estimates xi, xi' and the coupling errors e.

    ``Y`` stacks the estimates xi (rows :n) and their derivatives xi' (rows n:),
    columns [position (complex), heading (real part)]. Periodic messages without a
    delay: one matrix product per update (``_estimation_matrices``, built once per
    graph); with a delay of ``lag`` updates the couplings use the states that old (a
    ring of the last updates); event-triggered: each receiver holds each sender's last
    message and extrapolates it (module docstring).
    """

    def __init__(self, top: Topology, lead: np.ndarray, leaderless: bool, rf: np.ndarray,
                 frame: tuple[np.ndarray, np.ndarray], pose: tuple[np.ndarray, np.ndarray],
                 gains: tuple[float, float, float], h: float, sub: int, lag: int,
                 trigger: float | None) -> None:
        """Start the estimates: leaders at the frame's reference, followers at ``pose``.

        ``frame`` is the reference (xi_d, xi_d') per update, ``pose`` the vehicles'
        start (z, theta), ``gains`` (alpha, k, gamma); leaderless, xi stays 0.
        """
        n = len(rf)
        (ref, dref), (z, th) = frame, pose
        self.top, self.lead, self.rf, self.ref, self.dref = top, lead, rf, ref, dref
        self.alpha, self.k_gain, self.gamma = gains
        self.h, self.sub, self.lag, self.trigger = h, sub, lag, trigger
        self.leaderless = leaderless
        self.Y = np.zeros((2 * n, 2), complex)
        if not self.leaderless:
            self.Y[:n] = np.where(lead[:, None] > 0, ref[0], np.column_stack([z, th]))
        self.xi, self.dxi = self.Y[:n], self.Y[n:]                       # views
        self.refs = np.stack([dref, ref], axis=1)   # (steps+1, 2, 2): xi_d', xi_d per update
        self.ring = np.empty((lag + 1, 2 * n, 2), complex)   # Y of the last updates (delays)
        self.ring_e = np.empty((lag + 1, n), complex)        # e of the last updates
        self.msg = np.zeros((n, 5), complex)
        self.held = np.zeros((n, n, 5), complex)     # what receiver i holds of sender j
        self.held_t = np.zeros((n, n))
        self.sent, self.sent_t = np.zeros((n, 5), complex), np.zeros(n)
        self.messages = 0                            # event-triggered broadcasts
        self.laws: dict[bytes, tuple[np.ndarray, ...]] = {}

    def graph(self, k: int) -> None:
        """Take the graph of the mission step that starts at update ``k``.

        Periodic: its matrices (built once per graph) and their reference terms
        C [xi_d'; xi_d] over the mission step.
        """
        net_k = k // self.sub
        adj = self.top.adjacency[net_k]
        self.adj, self.deg = adj, adj.sum(axis=1)
        self.before = self.top.adjacency[net_k - 1] if net_k else np.zeros_like(adj)
        if self.trigger is not None:
            return
        key = adj.tobytes()
        if key not in self.laws:
            n = len(adj)
            p_now, p_del, c_ref = _estimation_matrices(adj, self.lead, self.gamma,
                                                       self.leaderless)
            lap = self.k_gain * (np.diag(self.deg) - adj)
            if not self.lag:    # one product per level and update: Y <- M Y + b
                p_now, lap = p_now + p_del, lap + self.alpha * np.eye(n)
                p_now = np.vstack([np.eye(n, 2 * n) + self.h * p_now, p_now])
                c_ref = np.vstack([self.h * c_ref, c_ref])
            self.laws[key] = p_now, p_del, c_ref, lap
        self.p_now, self.p_del, c_ref, self.lap = self.laws[key]
        self.ahead = c_ref @ self.refs[k:k + self.sub]

    def step(self, k: int, pt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exchange the messages of update ``k`` and advance the estimates over h.

        ``pt`` are the controlled points (complex, m). Returns the place's velocity
        r_i^d' (complex) and the coupling alpha e_i + k sum_j a_ij (e_i - e_j) of the
        control law (module docstring).
        """
        n, h = len(pt), self.h
        xi, dxi = self.xi, self.dxi
        rot_rf = np.exp(1j * xi[:, 1].real) * self.rf
        e = pt - xi[:, 0] - rot_rf
        if self.trigger is not None:
            new, coupling = self._triggered(k, xi, dxi, e)
        elif self.lag:                   # every message arrives where a link is up, lag
            if k == 0:                   # updates late: the couplings use states that old
                self.ring[:], self.ring_e[:] = self.Y, e   # (before t = 0: the initial ones)
            lag = self.lag
            self.ring[k % (lag + 1)], self.ring_e[k % (lag + 1)] = self.Y, e
            old = (k + 1) % (lag + 1)
            new = self.p_now @ self.Y + self.p_del @ self.ring[old] + self.ahead[k % self.sub]
            coupling = self.alpha * e + self.lap @ self.ring_e[old]
        else:                            # Y = [xi + h xi'; xi'] with the new xi'
            self.Y = self.p_now @ self.Y
            self.Y += self.ahead[k % self.sub]
            self.xi, self.dxi = self.Y[:n], self.Y[n:]
            new = self.dxi
            coupling = self.lap @ e
        rd_dot = new[:, 0] + 1j * new[:, 1].real * rot_rf
        if new is not self.dxi:          # (the periodic undelayed step updated Y already)
            self.dxi[:] = new
            self.xi += h * new
        return rd_dot, coupling

    def _triggered(self, k: int, xi: np.ndarray, dxi: np.ndarray, e: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Broadcast where the state left the prediction; return the new xi' and coupling.

        Vehicle j sends when its estimate leaves the prediction xi_j(t_s) + xi_j'(t_s)
        (t - t_s), xi_j' or e_j moves by more than ``trigger``; a link that comes up
        brings the sender's current state (a handshake).
        """
        n, t, trigger, adj = len(e), k * self.h, self.trigger, self.adj
        msg, sent, sent_t = self.msg, self.sent, self.sent_t
        msg[:, 0:2], msg[:, 2:4], msg[:, 4] = xi, dxi, e
        if k == 0:
            send = np.ones(n, bool)
        else:
            pred = sent[:, 0:2] + sent[:, 2:4] * (t - sent_t)[:, None]
            send = ((np.abs(xi - pred).max(axis=1) > trigger)
                    | (np.abs(dxi - sent[:, 2:4]).max(axis=1) > trigger)
                    | (np.abs(e - sent[:, 4]) > trigger))
        fresh = (adj > 0) & (self.before == 0) if k % self.sub == 0 \
            else np.zeros_like(adj, bool)
        self.messages += int(send.sum()) + int(fresh[:, ~send].sum())
        self.sent = np.where(send[:, None], msg, sent)
        self.sent_t = np.where(send, t, sent_t)
        got = ((adj > 0) & send[None, :]) | fresh
        self.held = np.where(got[:, :, None], msg[None, :, :], self.held)
        self.held_t = np.where(got, t, self.held_t)
        heard = self.held.copy()
        heard[:, :, 0:2] += self.held[:, :, 2:4] * (t - self.held_t)[:, :, None]
        sums = np.einsum("ij,ijc->ic", adj, heard)
        new = dxi if self.leaderless else track_step(
            self.deg, self.lead, xi, sums[:, 0:2], sums[:, 2:4], self.ref[k], self.dref[k],
            self.gamma, dxi)
        return new, self.alpha * e + self.k_gain * (self.deg * e - sums[:, 4])


class _FormationLog:
    """The recorded run per update: controlled points, headings, velocities, inputs, xi."""

    def __init__(self, steps: int, n: int) -> None:
        self.Z = np.empty((steps + 1, n), complex)        # controlled points
        self.TH = np.zeros((steps + 1, n))
        self.VZ = np.zeros((steps + 1, n), complex)
        self.UC = np.zeros((steps + 1, n), complex)       # inputs as complex u0 + i u1
        self.XI = np.empty((steps + 1, n, 2), complex)

    def record(self, k: int, pt: np.ndarray, team: _Team, xi: np.ndarray) -> None:
        """Record update k: the points ``pt``, the team's headings and velocities, xi."""
        self.Z[k], self.XI[k], self.TH[k], self.VZ[k] = pt, xi, team.th, team.vz


def _frame_reference(form: Formation, times: np.ndarray, frame_plan: Plan | None,
                     leaderless: bool) -> tuple[np.ndarray, np.ndarray]:
    """Return the frame's reference and its derivative at ``times``, (steps + 1, 2).

    Columns [position (complex x + i y, m), heading (real part, rad)] and their time
    derivatives; zero for a leaderless formation or one without a frame (the
    leaders then hold their start).
    """
    if leaderless or form.frame is None:
        ref = np.zeros((len(times), 2), complex)
        return ref, ref
    r3, dr3 = frame_motion(form.frame, times, frame_plan)
    return (np.column_stack([r3[:, 0] + 1j * r3[:, 1], r3[:, 2]]),
            np.column_stack([dr3[:, 0] + 1j * dr3[:, 1], dr3[:, 2]]))


def _recorded(model: str, d: float, Z: np.ndarray, TH: np.ndarray, VZ: np.ndarray,
              UC: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the recorded run as real arrays: states, controlled points and inputs.

    Parameters
    ----------
    model : str
        The vehicle model (``STATES``).
    d : float
        The unicycle's look-ahead distance (m) from the centre to the controlled point.
    Z, TH, VZ, UC : numpy.ndarray
        Controlled points (complex, m), headings (rad), velocities (complex, m/s) and
        inputs (complex u0 + i u1), (K, n) each.

    Returns
    -------
    tuple of numpy.ndarray
        States (K, n, len(STATES[model])), points (K, n, 2) and inputs (K, n, 2), the
        last input repeated (none is applied after the last sample).
    """
    U = np.stack([UC.real, UC.imag], axis=2)
    if len(U) > 1:
        U[-1] = U[-2]
    centre = Z - d * np.exp(1j * TH) if model == "unicycle" else Z
    cols = [centre.real, centre.imag]
    if model == "unicycle":
        cols.append(TH)
    elif model == "double_integrator":
        cols += [VZ.real, VZ.imag]
    return np.stack(cols, axis=2), np.stack([Z.real, Z.imag], axis=2), U


def _errors(Z: np.ndarray, XI: np.ndarray, rf: np.ndarray, ref: np.ndarray,
            leaderless: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Return the formation, estimate and heading errors (K, n) and the frame (K, 3).

    With leaders: each vehicle's distance (m) to its place in the reference frame
    ``ref``, its estimate's distance to the frame's position and heading error (rad),
    and the frame [x, y, theta]. Leaderless: the distance of each vehicle's
    offset-corrected point to the team's mean (the shape, wherever it is), no
    estimation errors and no frame.
    """
    if leaderless:
        q = Z - rf[None]
        zero = np.zeros(Z.shape)
        return np.abs(q - q.mean(axis=1, keepdims=True)), zero, zero, None
    fz, fth = ref[:, 0], ref[:, 1].real
    err = np.abs(Z - (fz[:, None] + np.exp(1j * fth)[:, None] * rf[None]))
    est = np.abs(XI[:, :, 0] - fz[:, None])
    head = np.abs(XI[:, :, 1].real - fth[:, None])
    return err, est, head, np.column_stack([fz.real, fz.imag, fth])


def _notes(delay: float, lag: int, h: float, times: np.ndarray, steps: int,
           interrupted: bool, disturbance: float, trigger: float | None, messages: int,
           n: int) -> list[str]:
    """Return the run's notes: a rounded delay, a Ctrl-C, a disturbance, the messages.

    ``delay`` (s) as simulated in ``lag`` updates of ``h`` s, the time reached of
    ``steps`` updates, the disturbance bound and the event-triggered message count.
    """
    notes = []
    if abs(lag * h - delay) > 1e-9:
        notes.append(f"the delay {delay:g} s is simulated as {lag} control updates "
                     f"({lag * h:g} s)")
    if interrupted:
        notes.append(f"interrupted (Ctrl-C) at t = {times[-1]:g} of {steps * h:g} s")
    if disturbance:
        notes.append(f"with a disturbance of {disturbance:g} the errors converge to a "
                     "neighbourhood of 0, not to 0")
    if trigger is not None:
        notes.append(f"event-triggered broadcast (threshold {trigger:g}): {messages} "
                     f"messages instead of {n * steps}; the errors converge to a "
                     "neighbourhood of 0 set by the threshold, not to 0 (the rates above "
                     "are those of periodic messages)")
    return notes


def _estimation_matrices(adj: np.ndarray, lead: np.ndarray, gamma: float, leaderless: bool
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Write ``consensus.track_step`` on one graph in matrix form.

    ``consensus.track_step`` on one graph in matrix form, for messages that all
    arrive: xi' = P_now Y + P_del Y_del + C [xi_d'; xi_d] with Y = [xi; xi'] now and
    Y_del the same ``delay`` ago (the neighbours' states and the own state they are
    compared with: Olfati-Saber and Murray's delayed coupling; without a delay Y_del =
    Y). The law is linear, so the matrices are its responses to unit inputs: one
    product per update instead of a dozen elementwise operations. Leaderless, xi stays 0
    (all zero).
    """
    n = len(adj)
    if leaderless:
        return np.zeros((n, 2 * n)), np.zeros((n, 2 * n)), np.zeros((n, 2))
    deg = adj.sum(axis=1)
    eye, nil, z1, col = np.eye(n), np.zeros((n, n)), np.zeros(1), np.zeros((n, 1))

    def law(xi, sum_xi, sum_dxi, own, ref=z1, dref=z1):
        return track_step(deg, lead, xi, sum_xi, sum_dxi, ref, dref, gamma, own)
    # the coupling deg xi_i - sum_j a_ij xi_j on delayed states: sum_xi = A xi_del +
    # D (xi_now - xi_del), so xi_now enters with D and xi_del with A - D
    p_now = np.hstack([law(eye, np.diag(deg), nil, nil), law(nil, nil, nil, eye)])
    p_del = np.hstack([law(nil, adj - np.diag(deg), nil, nil), law(nil, nil, adj, nil)])
    c_ref = np.column_stack([law(col, col, col, col, dref=np.ones(1))[:, 0],
                             law(col, col, col, col, ref=np.ones(1))[:, 0]])
    return p_now, p_del, c_ref


def _network(mission: Mission) -> Network:
    """Return the mission's network (``simulate_formation`` checked that there is one)."""
    if mission.network is None:
        raise StlplanError(f"mission {mission.name} has no `network` block")
    return mission.network


def _monitored(mission: Mission, r: FormationResult) -> FormationResult:
    """Return ``r`` monitored: each requirement's robustness and the formula's.

    ``r`` with each requirement's robustness and the formula's on its trace over
    [0, horizon]; a requirement the run is too short for is left out, with a note.
    """
    from dataclasses import replace

    from stlplan.control.coordination import requirement_robustness
    bad = np.flatnonzero(~np.isfinite(r.team_error))
    if len(bad):           # the sampled law diverged: nothing a monitor can judge
        th = r.theory
        raise StlplanError(
            f"the formation run of {mission.name} diverged: its errors overflow from t = "
            f"{r.times[bad[0]]:g} s at the control rate {1 / (r.times[1] - r.times[0]):g} Hz"
            + ("" if th.guaranteed else f" ({th.reason})"),
            hint="raise --rate or lower the formation's gains")
    notes = list(r.notes)
    out, rho = requirement_robustness(mission, r.trace(mission.horizon), notes, "the run")
    return replace(r, requirements=out, robustness=rho, notes=tuple(notes))
