"""Coordinated path following and tracking for teams of underactuated AUVs (seed 003).

Coordinated paths following and tracking for teams of underactuated AUVs (seed 003:
Xiang, Lapierre, Jouvencel, "Coordinated motion control of underactuated AUVs").

Each vehicle i follows its own path P_i (length L_i) with the backstepping controller
of ``path_following``; its virtual target's arc length s_i gives the coordination
variable, the normalised along-path distance eta_i = s_i / L_i - o_i (o_i: the
vehicle's offset, so that eta_i = eta_j means "in formation"). The team coordinates
by adapting each vehicle's surge reference u_i^d:

- ``leader`` (coordinated paths following, leader-follower): the leader keeps its own
  speed u_L^d; follower F uses u_F^d = (L_F / L_L) u_L^d + (2/pi) k_c arctan(delta_s)
  with delta_s = L_F (eta_L - eta_F) (metres along F's path), bounded speed adaptation;
- ``reference`` (coordinated paths tracking, centralised): a formation reference point
  eta_ref(t) = eta_ref(0) + w t, known to every vehicle, with w the common normalised
  rate (1/s, the mean of speed_i / L_i) and eta_ref(0) the team's mean; vehicle i
  tracks s_i^d(t) = L_i (eta_ref(t) + o_i) by the temporal-assignment law;
- ``consensus`` (coordinated paths tracking, decentralised): each vehicle holds its own
  reference tau_i (started at eta_i(0)) and integrates tau_i' = w + v_tau_i with
  v_tau_i = -k_tau sum_j a_ij(t) (tau_i - tau_j) over the communication graph (the
  Laplacian term), a_ij from the mission's ``network`` (switching topologies, random
  drop-outs), tau_j as last received and extrapolated at the common rate w: the
  message j sent at t_j (delayed by j's delay) says tau_j(t) ~ tau_j(t_j) + w (t - t_j).
  With event-triggered broadcasting j sends only when its tau_j leaves that
  prediction by more than the threshold. The consensus term is held over each sample
  step (sampled-data communication). Vehicle i tracks s_i^d = L_i (tau_i + o_i).

The coordination error reported for the monitor is geometric, independent of the
controller: eta_i from the projection of the vehicle's actual position onto its path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from collections.abc import Callable, Sequence

import numpy as np

from stlplan.control.path_following import FollowGains, control, lyapunov, tracking_speed
from stlplan.control.paths import Path
from stlplan.dynamics.auv import AUVParams, derivative
from stlplan.errors import StlplanError

MODES = ("none", "leader", "reference", "consensus")
U_MIN = 0.05    #: m/s, the smallest surge reference (the course needs forward speed)
U_MAX = 2.0     #: the largest surge reference, as a multiple of the vehicle's own speed


@dataclass(frozen=True)
class Vehicle:
    """One AUV of a coordinated team.

    One AUV: its parameters, path, initial state [x, y, psi, u, v, r], along-path
    speed (m/s), and whether it tracks the temporal assignment s_d(t) = s0 + speed t
    (``track``) instead of following at that speed.
    """

    name: str
    path: Path
    start: tuple[float, ...]
    speed: float
    params: AUVParams = AUVParams()
    track: bool = False
    s0: float = 0.0
    offset: float = 0.0


@dataclass(frozen=True)
class Coordination:
    """How the team coordinates.

    ``mode`` in ``MODES``, the leader's name (mode
    ``leader``) and the consensus gain k_tau (1/s, mode ``consensus``).
    """

    mode: str = "none"
    leader: str | None = None
    k_tau: float = 0.5

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise StlplanError(f"unknown coordination {self.mode!r}; expected one of "
                               f"{', '.join(MODES)}")
        if (self.mode == "leader") != (self.leader is not None):
            raise StlplanError("leader-follower coordination names exactly one leader")
        if not 0 < self.k_tau < math.inf:
            raise StlplanError("the consensus gain k_tau must be a positive number")


@dataclass(frozen=True)
class Comms:
    """The communication of the consensus mode.

    ``adjacency(t)`` (n x n, a_ij = 1 when
    i receives j), per-vehicle delays (s), and the event-trigger threshold on tau
    (None: every vehicle broadcasts at every sample step).
    """

    adjacency: Callable[[float], np.ndarray]
    delays: tuple[float, ...] = ()
    trigger: float | None = None


@dataclass
class Run:
    """The executed team motion sampled every ``dt`` s (arrays: samples first)."""

    names: tuple[str, ...]
    times: np.ndarray
    states: np.ndarray        #: (K, n, 6) x, y, psi, u, v, r
    s: np.ndarray             #: (K, n) virtual-target arc lengths (m)
    reference: np.ndarray     #: (K, n) along-path references (normalised; NaN: none)
    inputs: np.ndarray        #: (K, n, 2 or 3)
    u_d: np.ndarray           #: (K, n) surge references (m/s)
    V: np.ndarray             #: (K, n) the path-following Lyapunov function
    cross_track: np.ndarray   #: (K, n) y_e (m), in the controller's frame
    messages: int = 0         #: broadcasts sent (consensus mode)
    interrupted: bool = False  #: Ctrl-C stopped the simulation; the arrays are cut there
    diverged: bool = False    #: the state left the numbers; the arrays are cut there

    def cut(self, k: int) -> None:
        """Keep samples 0 .. k-1 only.

        Parameters
        ----------
        k : int
            How many samples to keep.
        """
        for name in ("times", "states", "s", "reference", "inputs", "u_d", "V", "cross_track"):
            setattr(self, name, getattr(self, name)[:k])


NO_COORDINATION = Coordination()
GAINS = FollowGains()


def stack_params(vehicles: Sequence[Vehicle]) -> AUVParams:
    """One AUVParams whose fields are arrays over the vehicles (the model is elementwise).

    Parameters
    ----------
    vehicles : Sequence[Vehicle]
        The team.

    Returns
    -------
    AUVParams
        Each field an array of shape (n,), vehicle i's value at index i.
    """
    return AUVParams(**{f.name: np.array([getattr(v.params, f.name) for v in vehicles])
                        for f in fields(AUVParams)})


def normalised_rate(vehicles: Sequence[Vehicle]) -> float:
    """Return the team's common rate w (1/s) of the normalised along-path distance.

    Parameters
    ----------
    vehicles : Sequence[Vehicle]
        The team.

    Returns
    -------
    float
        w = mean over the vehicles of speed_i / L_i, 1/s.
    """
    return float(np.mean([v.speed / v.path.length for v in vehicles]))


#: the most integration steps a run simulates (its arrays grow with them)
MAX_STEPS = 1_000_000


def simulate(vehicles: Sequence[Vehicle], duration: float, dt: float,
             coordination: Coordination = NO_COORDINATION, gains: FollowGains = GAINS,
             comms: Comms | None = None, current: np.ndarray | None = None,
             substep: float = 0.1) -> Run:
    """Simulate the coordinated closed loop.

    Simulate the closed loop for ``duration`` s, sampled every ``dt`` s, integrated
    by RK4 with steps of at most ``substep`` s (the controller evaluated at every
    stage). ``current`` (n, 2), m/s, is a constant water current added to x', y' (the
    controller does not know it). Surge references are clipped to [U_MIN, U_MAX *
    speed_i] (the speed adaptation never asks for reversing or racing). A Ctrl-C
    (KeyboardInterrupt) after the first sample returns the run so far, marked
    ``interrupted``.

    Parameters
    ----------
    vehicles : Sequence[Vehicle]
        The team.
    duration : float
        Simulated time, s.
    dt : float
        Sample step, s (the controller's and the communication's step).
    coordination : Coordination
        How the team coordinates (default: not at all).
    gains : FollowGains
        The path-following controller's gains.
    comms : Comms or None
        The communication of the consensus mode (required there, else ignored).
    current : numpy.ndarray, shape (n, 2), or None
        Constant water current, m/s; None: still water.
    substep : float
        Largest RK4 step, s (default 0.1).

    Returns
    -------
    Run
        The samples every ``dt`` s, cut at an interrupt or a divergence (flagged).

    Raises
    ------
    StlplanError
        A vehicle with m_v <= m_u, or consensus coordination without ``comms``.
    """
    n = len(vehicles)
    names = tuple(v.name for v in vehicles)
    paths = [v.path for v in vehicles]
    L = np.array([p.length for p in paths])
    off = np.array([v.offset for v in vehicles])
    speed = np.array([v.speed for v in vehicles])
    p = stack_params(vehicles)
    if np.any(p.m_v <= p.m_u):
        raise StlplanError("the path-following law needs m_v > m_u (sway added mass "
                           "larger than surge's), as for a slender AUV")
    if coordination.mode == "consensus" and comms is None:
        raise StlplanError("consensus coordination needs a communication network")
    steps = round(duration / dt)
    sub = max(1, math.ceil(dt / substep - 1e-9))
    if steps * sub > MAX_STEPS:
        raise StlplanError(f"the duration {duration:g} s is {steps * sub:.3g} integration "
                           f"steps of {dt / sub:g} s; at most {MAX_STEPS:.0e} are simulated "
                           f"(a duration of at most {MAX_STEPS // sub * dt:g} s)")
    h = dt / sub
    w = normalised_rate(vehicles)
    state = np.array([v.start for v in vehicles], dtype=float)
    s = np.array([float(path.project(state[i:i + 1, :2])[0]) for i, path in enumerate(paths)])
    closed = np.array([path.closed for path in paths])
    s = np.where(closed & (s > L / 2), s - L, s)      # on a loop: the nearer way to start
    tau = s / L - off
    eta_ref0 = float(np.mean(tau))
    lead = names.index(coordination.leader) if coordination.leader else None
    track = np.array([v.track for v in vehicles])
    s0 = np.array([v.s0 for v in vehicles])
    drift = np.zeros((n, 6))
    if current is not None:
        drift[:, :2] = current

    def surge(t: float, s: np.ndarray, tau: np.ndarray, tau_dot: np.ndarray) -> np.ndarray:
        mode = coordination.mode
        if mode == "reference":
            return tracking_speed(s, L * (eta_ref0 + w * t + off), L * w, gains.k_c)
        if mode == "consensus":
            return tracking_speed(s, L * (tau + off), L * tau_dot, gains.k_c)
        u_d = np.where(track, tracking_speed(s, s0 + speed * t, speed, gains.k_c), speed)
        if mode == "leader":
            eta = s / L - off
            follow = (L / L[lead]) * u_d[lead] + (2 / np.pi) * gains.k_c * np.arctan(
                L * (eta[lead] - eta))
            u_d = np.where(np.arange(n) == lead, u_d, follow)
        return u_d

    def rhs(t, state, s, tau, tau_dot):
        u_d = np.clip(surge(t, s, tau, tau_dot), U_MIN, U_MAX * speed)
        ctl = control(p, gains, state, s, u_d, paths)
        return derivative(state, ctl.tau, p) + drift, ctl.frame.s_dot, tau_dot, ctl, u_d

    K = steps + 1
    width = 3 if gains.transition is not None else 2
    run = Run(names, dt * np.arange(K), np.zeros((K, n, 6)), np.zeros((K, n)),
              np.full((K, n), np.nan), np.zeros((K, n, width)), np.zeros((K, n)),
              np.zeros((K, n)), np.zeros((K, n)))
    sent = np.zeros((K, n))                     # what each vehicle last broadcast, by step
    stamp = np.zeros((K, n))                    # ... and when
    last, last_t = tau.copy(), np.zeros(n)
    delay_steps = np.array([round(d / dt) for d in (comms.delays if comms else ())] or [0] * n)
    k = 0
    try:
        for k in range(K):
            t = k * dt
            tau_dot = np.full(n, w)
            if coordination.mode == "consensus" and comms is not None:
                predicted = last + w * (t - last_t)      # what the neighbours assume
                fire = (np.abs(tau - predicted) > comms.trigger if comms.trigger
                        else np.ones(n, bool)) | (k == 0)
                last, last_t = np.where(fire, tau, last), np.where(fire, t, last_t)
                run.messages += int(fire.sum())
                sent[k], stamp[k] = last, last_t
                old = np.maximum(k - delay_steps, 0)
                heard = sent[old, np.arange(n)] + w * (t - stamp[old, np.arange(n)])
                A = comms.adjacency(t)
                tau_dot = w - coordination.k_tau * (A.sum(axis=1) * tau - A @ heard)
            _, _, _, ctl, u_d = rhs(t, state, s, tau, tau_dot)
            run.states[k], run.s[k], run.inputs[k], run.u_d[k] = state, s, ctl.tau, u_d
            run.V[k], run.cross_track[k] = lyapunov(ctl, gains), ctl.frame.y_e
            if coordination.mode == "consensus":
                run.reference[k] = tau
            elif coordination.mode == "reference":
                run.reference[k] = eta_ref0 + w * t
            if k == steps:
                break
            for j in range(sub):
                state, s, tau = _rk4(rhs, t + j * h, h, state, s, tau, tau_dot)
            if not np.isfinite(state).all():
                run.cut(k + 1)
                run.diverged = True
                break
    except KeyboardInterrupt:
        if k == 0:
            raise
        run.cut(k)
        run.interrupted = True
    return run


def _rk4(rhs, t: float, h: float, state: np.ndarray, s: np.ndarray, tau: np.ndarray,
         tau_dot: np.ndarray):
    """One RK4 step of the closed loop (state, s, tau) with the consensus term held."""
    def at(k, c):
        return state + c * k[0], s + c * k[1], tau + c * k[2]

    k1 = rhs(t, state, s, tau, tau_dot)
    k2 = rhs(t + h / 2, *at(k1, h / 2), tau_dot)
    k3 = rhs(t + h / 2, *at(k2, h / 2), tau_dot)
    k4 = rhs(t + h, *at(k3, h), tau_dot)
    return tuple(x + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
                 for i, x in enumerate((state, s, tau)))


def path_errors(run: Run, paths: Sequence[Path]) -> np.ndarray:
    """Return each vehicle's distance (K, n) to its path, by geometry.

    (K, n): the distance (m) of each vehicle's actual position to its path, by
    geometry (shapely), not from the controller.

    Parameters
    ----------
    run : Run
        The executed team motion.
    paths : Sequence[Path]
        Each vehicle's path, in the order of ``run.names``.

    Returns
    -------
    numpy.ndarray, shape (K, n)
        The distances to the paths, m.
    """
    return np.column_stack([path.distance(run.states[:, i, :2]) for i, path in enumerate(paths)])


def along_path(run: Run, paths: Sequence[Path], offsets: Sequence[float]) -> np.ndarray:
    """Return each vehicle's normalised along-path distance (K, n).

    (K, n): eta_i = s_i / L_i - o_i with s_i the arc length of the projection of the
    actual position onto path i (on closed paths unwrapped over time and counted from
    the start point the nearer way round at t = 0, as ``simulate`` places the targets).

    Parameters
    ----------
    run : Run
        The executed team motion.
    paths : Sequence[Path]
        Each vehicle's path, in the order of ``run.names``.
    offsets : Sequence[float]
        Each vehicle's offset o_i, a fraction of its path's length.

    Returns
    -------
    numpy.ndarray, shape (K, n)
        eta_i at every sample, dimensionless (path lengths).
    """
    cols = []
    for i, path in enumerate(paths):
        s = path.project(run.states[:, i, :2])
        if path.closed:      # unwrapped, starting on the nearer side of the start point
            s = np.unwrap(s * 2 * np.pi / path.length) * path.length / (2 * np.pi)
            s = s - path.length * (s[0] > path.length / 2)
        cols.append(s / path.length - offsets[i])
    return np.column_stack(cols)


def coordination_error(eta: np.ndarray) -> np.ndarray:
    """Return the team's coordination error (K,).

    (K,): max_i eta_i - min_i eta_i, the team's spread in normalised along-path
    distance (0: in formation).

    Parameters
    ----------
    eta : numpy.ndarray, shape (K, n)
        Normalised along-path distances (``along_path``).

    Returns
    -------
    numpy.ndarray, shape (K,)
        The spread at every sample, dimensionless.
    """
    return eta.max(axis=1) - eta.min(axis=1)


def settling_time(times: np.ndarray, error: np.ndarray, band: float) -> float | None:
    """Return the first time after which ``error`` stays within ``band`` (None: never).

    Parameters
    ----------
    times : numpy.ndarray, shape (K,)
        Sample times, s.
    error : numpy.ndarray, shape (K,)
        The error at those times (any unit; its absolute value is compared).
    band : float
        The band, in the error's unit.

    Returns
    -------
    float or None
        The settling time, s: ``times[0]`` when always within the band, None when the
        last sample is still outside.
    """
    outside = np.flatnonzero(np.abs(error) > band)
    if len(outside) == 0:
        return float(times[0])
    k = int(outside[-1]) + 1
    return None if k >= len(times) else float(times[k])


def current_of(magnitude: float, n: int, seed: int) -> np.ndarray:
    """Return a seeded constant water current (n, 2).

    A constant water current of ``magnitude`` m/s in a seeded random direction, the
    same for every vehicle (n, 2).

    Parameters
    ----------
    magnitude : float
        Current speed, m/s.
    n : int
        Number of vehicles.
    seed : int
        Seed of the direction.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        The current's velocity, m/s, one identical row per vehicle.
    """
    angle = np.random.default_rng(seed).uniform(-np.pi, np.pi)
    return np.tile(magnitude * np.array([np.cos(angle), np.sin(angle)]), (n, 1))
