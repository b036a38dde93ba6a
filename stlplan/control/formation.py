"""Virtual-structure formation control with consensus-based formation-state estimation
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
acceleration, or the unicycle's exact arc), under an optional seeded bounded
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
from stlplan.errors import StlplanError
from stlplan.logic.trace import Trace
from stlplan.mission.model import Formation, FormationFrame, Mission, Network

SCHEMA = "stlplan.formation/1"
#: what the plant's states are called in the trace, per model
STATES = {"single_integrator": ("x", "y"), "double_integrator": ("x", "y", "vx", "vy"),
          "unicycle": ("x", "y", "theta")}
INPUTS = {"single_integrator": ("vx", "vy"), "double_integrator": ("ax", "ay"),
          "unicycle": ("v", "omega")}


def frame_motion(frame: FormationFrame, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """xi_d(t) and xi_d'(t), each (len(t), 3): [x, y, theta] in metres and radians."""
    t = np.asarray(t, float)
    x0, y0 = frame.start
    v, w, th0 = frame.speed, frame.rate, frame.heading
    if frame.kind == "waypoints":
        return _waypoints(frame, t)
    th = th0 + w * t
    if frame.kind == "circle":
        x = x0 + v / w * (np.sin(th) - np.sin(th0))
        y = y0 - v / w * (np.cos(th) - np.cos(th0))
    else:
        x, y = x0 + v * t * np.cos(th0), y0 + v * t * np.sin(th0)
    xi = np.column_stack([x, y, th])
    dxi = np.column_stack([v * np.cos(th), v * np.sin(th), np.full_like(t, w)])
    return xi, dxi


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
    """Per agent and input, the tightest bounds lo <= u_j <= hi written as one-term input
    bounds (``input |v| <= 0.3``); +-inf where none."""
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
    """What the team did: at every control update ``times`` (s), the controlled points
    ``points`` (K, n, 2), plant states ``states`` (K, n, s) and inputs (K, n, m; the
    last held), frame estimates ``estimates`` (K, n, 3), the desired frame ``frame``
    (K, 3; None leaderless), ``error`` (K, n) each agent's formation error (metres),
    ``estimation_error`` (K, n) ||position part of xi_i - xi_d|| (metres) and
    ``heading_error`` (K, n) |theta_i - theta_d| (rad). ``theory`` is the consensus
    report (guarantee, predicted rate); ``measured_rate`` the fitted decay rate of
    the team's error (None: nothing to fit). ``requirements`` each requirement's
    robustness and ``robustness`` the whole formula's on the executed trace over
    [0, horizon] (None: could not be evaluated)."""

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

    @property
    def team_error(self) -> np.ndarray:
        """The team's formation error: the largest agent's, at every update."""
        return self.error.max(axis=1)

    @property
    def verdict(self) -> str:
        """``interrupted``; ``unknown`` (the formula could not be evaluated on the run);
        ``violated`` (robustness <= 0 on the executed trace); ``not guaranteed`` (the
        network cannot guarantee the formation); else ``satisfied``."""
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
        return tuple((n, rho) for n, rho in self.requirements if not rho > 0)

    def settling_time(self, tol: float) -> float | None:
        """The first time after which the team's error stays <= ``tol`` metres."""
        above = self.team_error > tol
        if not above.any():
            return 0.0
        k = len(above) - 1 - int(np.argmax(above[::-1]))
        return None if k + 1 >= len(above) else float(self.times[k + 1])

    def trace(self, horizon: float | None = None) -> Trace:
        """The executed run as a monitorable trace over [0, horizon]: ``a.x``, ``a.y``,
        the model's other states and held inputs, ``a.formation_error`` and
        ``formation_error``."""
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
        """The JSON fragment, sampled every ``every`` updates."""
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
                         for t in changes[:200]],
            "theory": self.theory.to_dict(),
            "requirements": {n: num(r) for n, r in self.requirements},
            "robustness": num(self.robustness), "monitored_until": self.horizon,
            "notes": list(self.notes),
            "status": "interrupted" if self.interrupted else "complete",
            "verdict": self.verdict,
        }

    def to_json(self, every: int = 1) -> str:
        from stlplan.io import dumps_json
        return dumps_json(self.to_dict(every))


def decay_rate(times: np.ndarray, err: np.ndarray, lo: float = 1e-7) -> float | None:
    """The exponential decay rate (1/s) fitted to ``err`` by least squares on log(err)
    over the samples after the error first falls below half its peak, while it stays
    above the floor it settles to (30 times the median of its last tenth: disturbances,
    discretisation, round-off; at least ``lo`` times the peak); None when fewer than 10
    samples qualify."""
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


def simulate_formation(mission: Mission, *, duration: float | None = None,
                       rate: float = 100.0, disturbance: float = 0.0, seed: int = 0,
                       trigger: float | None = None) -> FormationResult:
    """Run the mission's formation for ``duration`` s (default: the horizon) with the
    control at ``rate`` Hz (rounded so that an update falls on every mission step),
    then monitor the mission's requirements on the executed trace."""
    form = mission.formation
    if form is None:
        raise StlplanError(f"mission {mission.name} has no `formation` block")
    if mission.network is None:
        raise StlplanError(f"mission {mission.name} has no `network` block")
    if not (math.isfinite(rate) and rate > 0):
        raise StlplanError(f"the control rate must be a positive number of Hz, got {rate}")
    if not (math.isfinite(disturbance) and disturbance >= 0):
        raise StlplanError(f"the disturbance bound must be finite and >= 0, got {disturbance}")
    duration = mission.horizon if duration is None else duration
    if not (math.isfinite(duration) and duration > 0):
        raise StlplanError(f"the duration must be a positive number of seconds, got {duration}")
    names = tuple(a.name for a in mission.agents)
    models = {a.model for a in mission.agents}
    if len(models) != 1:
        raise StlplanError("a formation simulates a team of one model; this one mixes "
                           + ", ".join(sorted(models)))
    model = models.pop()
    sub = max(1, round(mission.dt * rate))
    h = mission.dt / sub
    steps = max(1, round(duration / h))
    # the graph changes (switches, drop-outs) at the mission's steps; held in between
    top = realise(mission.network, names, mission.dt, math.ceil(steps / sub),
                  seed=None if mission.network.dropout == 0 or mission.network.seed else seed)
    return _run(mission, form, model, names, h, sub, steps, top, disturbance, seed, trigger)


def _run(mission: Mission, form: Formation, model: str, names: tuple[str, ...], h: float,
         sub: int, steps: int, top: Topology, disturbance: float, seed: int,
         trigger: float | None) -> FormationResult:
    """The two-level scheme, vectorised over vehicles. Planar vectors are complex
    numbers (x + i y): a rotation by theta is a product with exp(i theta). A message is
    the row [xi_p, xi_theta, xi_p', xi_theta', e] (complex; the angles real)."""
    n = len(names)
    rf = np.array([complex(*form.offsets[a]) for a in names])
    lead = np.array([1.0 if a in form.leaders else 0.0 for a in names])
    leaderless = not form.leaders
    g = form.gains
    alpha = 0.0 if leaderless else g["alpha"]
    k_gain, gamma, damp, d = g["k"], g["gamma"], g["damping"], form.lookahead
    times = np.arange(steps + 1) * h
    if leaderless or form.frame is None:
        ref = np.zeros((steps + 1, 2), complex)
        dref = ref
    else:
        r3, dr3 = frame_motion(form.frame, times)
        ref = np.column_stack([r3[:, 0] + 1j * r3[:, 1], r3[:, 2]])
        dref = np.column_stack([dr3[:, 0] + 1j * dr3[:, 1], dr3[:, 2]])
    lo, hi = _limits(mission, model)
    bounded = bool(np.isfinite(lo).any() or np.isfinite(hi).any())

    start = np.array([[a.start.get(s, 0.0) for s in STATES[model]] for a in mission.agents])
    z = start[:, 0] + 1j * start[:, 1]
    th = start[:, 2].copy() if model == "unicycle" else np.zeros(n)
    vz = start[:, 2] + 1j * start[:, 3] if model == "double_integrator" else np.zeros(n, complex)
    xi = np.zeros((n, 2), complex)
    if not leaderless:
        own = np.column_stack([z, th])
        xi = np.where(lead[:, None] > 0, ref[0], own)
    dxi = np.zeros((n, 2), complex)
    msg = np.zeros((n, 5), complex)
    held = np.zeros((n, n, 5), complex)      # what receiver i holds of sender j
    held_t = np.zeros((n, n))
    sent, sent_t = np.zeros((n, 5), complex), np.zeros(n)
    messages = 0
    draw = Disturbance(disturbance, seed, hold=max(1, round(1.0 / h))).sampler(n, 2)
    rd_dot_prev = None

    Z = np.empty((steps + 1, n), complex)        # controlled points
    TH = np.empty((steps + 1, n))
    VZ = np.empty((steps + 1, n), complex)
    U = np.zeros((steps + 1, n, 2))
    XI = np.empty((steps + 1, n, 2), complex)
    done = -1
    try:
        for k in range(steps + 1):
            t = k * h
            ph = np.exp(1j * th)
            pt = z + d * ph if model == "unicycle" else z
            Z[k], TH[k], VZ[k], XI[k] = pt, th, vz, xi
            done = k
            if k == steps:
                break
            if k % sub == 0:            # the graph of this mission step
                net_k = k // sub
                adj = top.adjacency[net_k]
                adjc, deg = adj.astype(complex), adj.sum(axis=1)
                before = top.adjacency[net_k - 1] if net_k else np.zeros_like(adj)
            rot_rf = np.exp(1j * xi[:, 1].real) * rf
            e = pt - xi[:, 0] - rot_rf
            msg[:, 0:2], msg[:, 2:4], msg[:, 4] = xi, dxi, e
            if trigger is None:          # every message arrives where a link is up
                messages += n
                sums = adjc @ msg
            else:
                if k == 0:
                    send = np.ones(n, bool)
                else:
                    pred = sent[:, 0:2] + sent[:, 2:4] * (t - sent_t)[:, None]
                    send = ((np.abs(xi - pred).max(axis=1) > trigger)
                            | (np.abs(dxi - sent[:, 2:4]).max(axis=1) > trigger)
                            | (np.abs(e - sent[:, 4]) > trigger))
                # a link that comes up brings the sender's current state (a handshake)
                fresh = (adj > 0) & (before == 0) if k % sub == 0 else np.zeros_like(adj, bool)
                messages += int(send.sum()) + int(fresh[:, ~send].sum())
                sent = np.where(send[:, None], msg, sent)
                sent_t = np.where(send, t, sent_t)
                got = ((adj > 0) & send[None, :]) | fresh
                held = np.where(got[:, :, None], msg[None, :, :], held)
                held_t = np.where(got, t, held_t)
                heard = held.copy()
                heard[:, :, 0:2] += held[:, :, 2:4] * (t - held_t)[:, :, None]
                sums = np.einsum("ij,ijc->ic", adj, heard)
            if not leaderless:
                dxi = track_step(deg, lead, xi, sums[:, 0:2], sums[:, 2:4], ref[k], dref[k],
                                 gamma, dxi)
            rd_dot = dxi[:, 0] + 1j * dxi[:, 1].real * rot_rf
            u = rd_dot - alpha * e - k_gain * (deg * e - sums[:, 4])
            w = draw(k)
            wz = w[:, 0] + 1j * w[:, 1] if disturbance else 0.0
            if model == "single_integrator":
                if bounded:
                    u = np.clip(u.real, lo[:, 0], hi[:, 0]) + 1j * np.clip(u.imag, lo[:, 1],
                                                                          hi[:, 1])
                z = z + h * (u + wz)
                U[k, :, 0], U[k, :, 1] = u.real, u.imag
            elif model == "double_integrator":
                rdd = 0.0 if rd_dot_prev is None else (rd_dot - rd_dot_prev) / h
                a = rdd + damp * (u - vz)
                if bounded:
                    a = np.clip(a.real, lo[:, 0], hi[:, 0]) + 1j * np.clip(a.imag, lo[:, 1],
                                                                          hi[:, 1])
                U[k, :, 0], U[k, :, 1] = a.real, a.imag
                a = a + wz
                z = z + h * vz + 0.5 * h * h * a
                vz = vz + h * a
            else:                       # unicycle: [v, omega] = M(th)^-1 u
                local = u * np.conj(ph)
                v, om = local.real, local.imag / d
                if bounded:
                    v, om = np.clip(v, lo[:, 0], hi[:, 0]), np.clip(om, lo[:, 1], hi[:, 1])
                U[k, :, 0], U[k, :, 1] = v, om
                a = om * h              # exact arc: z += v h e^{i th} (e^{i a} - 1) / (i a)
                small = np.abs(a) < 1e-6
                arc = np.where(small, 1 + 0.5j * a,
                               (np.exp(1j * a) - 1) / (1j * np.where(small, 1.0, a)))
                z = z + v * h * ph * arc + h * wz
                th = th + a
            rd_dot_prev = rd_dot
            xi = xi + h * dxi
    except KeyboardInterrupt:      # Ctrl-C: keep what was simulated, marked interrupted
        if done < 1:
            raise
    interrupted = done < steps
    K = done + 1
    times, Z, TH, VZ, U, XI = times[:K], Z[:K], TH[:K], VZ[:K], U[:K], XI[:K]
    if K > 1:
        U[-1] = U[-2]
    centre = Z - d * np.exp(1j * TH) if model == "unicycle" else Z
    cols = [centre.real, centre.imag]
    if model == "unicycle":
        cols.append(TH)
    elif model == "double_integrator":
        cols += [VZ.real, VZ.imag]
    states = np.stack(cols, axis=2)
    points = np.stack([Z.real, Z.imag], axis=2)
    estimates = np.stack([XI[:, :, 0].real, XI[:, :, 0].imag, XI[:, :, 1].real], axis=2)
    frame = None
    if leaderless:
        q = Z - rf[None]
        err = np.abs(q - q.mean(axis=1, keepdims=True))
        est = head = np.zeros((K, n))
    else:
        fz, fth = ref[:K, 0], ref[:K, 1].real
        err = np.abs(Z - (fz[:, None] + np.exp(1j * fth)[:, None] * rf[None]))
        est = np.abs(XI[:, :, 0] - fz[:, None])
        head = np.abs(XI[:, :, 1].real - fth[:, None])
        frame = np.column_stack([fz.real, fz.imag, fth])
    window = default_window(_network(mission), mission.dt)
    theory = guarantee(top.adjacency, lead, mission.dt, min(window, top.steps * mission.dt),
                       alpha, k_gain, gamma,
                       order=2 if model == "double_integrator" else 1, damping=damp,
                       leaderless=leaderless)
    notes = []
    if interrupted:
        notes.append(f"interrupted (Ctrl-C) at t = {times[-1]:g} of {steps * h:g} s")
    if disturbance:
        notes.append(f"with a disturbance of {disturbance:g} the errors converge to a "
                     "neighbourhood of 0, not to 0")
    if trigger is not None:
        notes.append(f"event-triggered broadcast (threshold {trigger:g}): {messages} "
                     f"messages instead of {n * steps}")
    offsets = np.column_stack([rf.real, rf.imag])
    result = FormationResult(
        mission.name, names, model, offsets, times, points, states, U, estimates, frame,
        err, est, head, messages, n * steps, top, theory,
        decay_rate(times, err.max(axis=1)), (), None,
        min(mission.horizon, float(times[-1])), tuple(notes), interrupted)
    return _monitored(mission, result)


def _network(mission: Mission) -> Network:
    """The mission's network (``simulate_formation`` checked that there is one)."""
    if mission.network is None:
        raise StlplanError(f"mission {mission.name} has no `network` block")
    return mission.network


def _monitored(mission: Mission, r: FormationResult) -> FormationResult:
    """``r`` with each requirement's robustness and the formula's on its trace over
    [0, horizon]; a requirement the run is too short for is left out, with a note."""
    from dataclasses import replace

    from stlplan.control.coordination import requirement_robustness
    notes = list(r.notes)
    out, rho = requirement_robustness(mission, r.trace(mission.horizon), notes, "the run")
    return replace(r, requirements=out, robustness=rho, notes=tuple(notes))
