"""Event-triggered tracking of a plan on a nonlinear plant: ``track(plan, ...) -> Execution``.

The loop (at the simulation rate, default 100 Hz, RK4, ``stlplan.control.simulate``):
at every step the state is measured (with seeded noise), the trigger decides per
agent whether the tracking law recomputes its input (else the last input is held),
and the plant moves one RK4 step under a seeded bounded disturbance. Runs are
vectorised: ``simulate(..., SimulateOptions(runs=N))`` integrates N independent runs at
once (state arrays (N, agents, n)), which is what the epsilon tests use.

At every plan sample instant (period dt of the plan) the online monitor
(``stlplan.logic.online``) gets the executed sample of run 0 and bounds the
robustness of the ORIGINAL formula; an alarm is recorded when the chosen bound
(``alarm_bound``: ``upper``, the best value still possible, by default; ``lower``, the
worst) falls below ``alarm``, and with ``replan`` the mission is planned again from
the current state (a fresh plan over the remaining horizon, tracked from then on).
The executed trajectory's robustness is the offline monitor's on the whole
simulation-rate trace, always.

Ctrl-C (issue 14) during the simulation, or during a replan's solve, ends it after
the last step completed: the execution so far is returned with ``interrupted`` set and
is not judged (no robustness, no verdict; the online bounds say what is still possible).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace

import numpy as np

from stlplan.control.controllers import make_controller
from stlplan.control.plants import Plant, make_plant
from stlplan.control.reference import Reference, tracking_error
from stlplan.control.simulate import Disturbance, DisturbanceSignal, rk4_step
from stlplan.control.triggers import Context, Periodic, Trigger, Tube, parse_trigger
from stlplan.errors import StlplanError
from stlplan.results import Execution, Plan, Trajectory, trajectories_trace
from stlplan.status import Status

#: the plant used for a plan's model when none is named
DEFAULT_PLANT = {"unicycle": "unicycle", "omni": "omni", "double_integrator": "double_integrator",
                 "single_integrator": "omni"}


#: a bound as ``cli_types.bounds`` gives it: one number for every entry, or per name
Bounds = float | Mapping[str, float]


def _bounds(value, name: str) -> Bounds:
    """``value`` checked: a finite number >= 0, or {name: finite number >= 0}."""
    items = value.items() if isinstance(value, Mapping) else (
        value if isinstance(value, tuple) else None)
    if items is None:
        return _number(value, name, lo=0.0)
    return {str(k): _number(v, f"{name} {k}", lo=0.0) for k, v in items}


def _number(value, name: str, lo: float | None = None, strict: bool = False) -> float:
    """Return ``value`` as a finite float, else raise StlplanError naming the option.

    ``value`` as a finite float (>= ``lo``, or > with ``strict``), else StlplanError
    naming the option ``name``.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not math.isfinite(v) or (lo is not None and (v <= lo if strict else v < lo)):
        want = ("a finite number" if lo is None
                else f"a finite number {'>' if strict else '>='} {lo:g}")
        raise StlplanError(f"track option {name}: expected {want}, got {value!r}")
    return v


def _bound_max(value: Bounds) -> float:
    """Return the largest entry of a bound.

    The largest entry of a bound (the radius of a ball holding the whole box or
    ellipsoid): what the tube trigger is bound with.
    """
    return max(value.values(), default=0.0) if isinstance(value, Mapping) else float(value)


@dataclass(frozen=True)
class SimulateOptions:
    """The options of one closed-loop simulation (``simulate``), validated once.

    Parameters
    ----------
    rate : float, default 100.0
        The simulation rate (Hz, > 0): one RK4 step and one trigger check per 1/rate s.
    duration : float, optional
        How long to simulate (s, >= 0); None: until the reference's end.
    runs : int, default 1
        Independent seeded runs integrated at once (>= 1).
    disturbance : float or numpy.ndarray, default 0.0
        The bound on the disturbance ||w|| on the plant's disturbed states (m/s; m/s^2
        for the double integrator): a number is the ball of that radius; an array
        (agents, dim) gives per-agent half-axes of an ellipsoid (see ``Disturbance``).
    noise : float or numpy.ndarray, default 0.0
        The bound of the uniform measurement noise per state (m, rad): a number, or an
        array (agents, states).
    seed : int, default 0
        Seeds both the disturbance and the noise (>= 0).
    hold : int, default 1
        Simulation steps each disturbance draw is held for (>= 1).
    keep_on_interrupt : bool, default False
        Ctrl-C ends the simulation with the steps done instead of propagating.

    Raises
    ------
    StlplanError
        If a value is out of range (naming the option).
    """

    rate: float = 100.0
    duration: float | None = None
    runs: int = 1
    disturbance: float | np.ndarray = 0.0
    noise: float | np.ndarray = 0.0
    seed: int = 0
    hold: int = 1
    keep_on_interrupt: bool = False

    def __post_init__(self) -> None:
        _number(self.rate, "rate", 0.0, strict=True)
        if self.duration is not None:
            _number(self.duration, "duration", 0.0)
        for name in ("runs", "hold"):
            if not isinstance(getattr(self, name), (int, np.integer)) or getattr(self, name) < 1:
                raise StlplanError(f"simulate option {name}: expected a whole number >= 1, "
                                   f"got {getattr(self, name)!r}")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise StlplanError(f"simulate option seed: expected a whole number >= 0, got "
                               f"{self.seed!r}")
        for name in ("disturbance", "noise"):
            v = np.asarray(getattr(self, name), float)
            if not (np.all(np.isfinite(v)) and np.all(v >= 0)):
                raise StlplanError(f"simulate option {name}: bounds must be finite and >= 0")


@dataclass(frozen=True)
class TrackOptions:
    """Every option of the tracking stage (``track``; ``stlplan track``/``run``).

    The options as the caller gave them, validated once here. Precedence, resolved
    once by ``resolved``: the caller's value, else the mission's (``option tube``; the
    plant of the agent's model), else the default. None: not given.

    Parameters
    ----------
    plant : str or Plant, optional
        A name in ``PLANTS`` or a Plant; default: the plan model's plant (see
        ``DEFAULT_PLANT``), else unicycle.
    controller : str, optional
        The tracking law (a name the plant offers); default: the plant's first law.
    gains : mapping of str to float, optional
        The law's gains by name (finite numbers).
    trigger : str or Trigger, default "state:0.05"
        When the law recomputes its input: ``state:DELTA``, ``periodic:T`` (s),
        ``tube:EPS`` (m), ``continuous``, or a Trigger.
    rate : float, default 100.0
        The simulation rate (Hz); the plan's dt must be a whole number of steps.
    disturbance : float or mapping of str to float, default 0.0
        The bound of the seeded disturbance on the plant's disturbed states (m/s; m/s^2
        for the double integrator): a number (||w|| <= it) or per state name,
        ``AGENT.NAME`` for one agent (the ellipsoid of those half-axes).
    noise : float or mapping of str to float, default 0.0
        The bound of the uniform measurement noise per state (m, rad), a number or per
        name as ``disturbance``.
    seed : int, default 0
        Seeds the disturbance and the noise (>= 0).
    hold : int, default 1
        Simulation steps per disturbance draw (>= 1).
    tube : float, optional
        The radius (m) the deviation from the plan is judged by; default: the
        mission's ``option tube``.
    alarm : float, optional
        A threshold on the online robustness bound ``alarm_bound``; an alarm is
        recorded when the bound falls below it.
    alarm_bound : {"upper", "lower"}, default "upper"
        The online bound the alarm watches: the best value still possible, or the
        worst.
    replan : bool, default False
        Plan again from the current state on an alarm (needs the mission).
    monitor : bool, default True
        Run the online monitor at every plan sample.
    heading : float, optional
        A constant heading reference (rad).
    epsilon : float, optional
        The margin (m) a replan plans with; default: ``tube``.
    plant_params : mapping of str to float, optional
        Parameters the plant is built with (finite numbers).
    disturbance_signal : DisturbanceSignal, optional
        An explicit disturbance (one run) instead of the seeded draws; its bound is
        then the disturbance bound.
    initial_offset : numpy.ndarray, optional
        (agents, plant states) added to the initial state (what ``stlplan falsify``
        searches).

    Raises
    ------
    StlplanError
        If a value is out of range or malformed (naming the option), e.g. a negative
        bound, a non-positive rate, an unknown ``alarm_bound`` or a bad trigger text.
    """

    plant: str | Plant | None = None
    controller: str | None = None
    gains: Mapping[str, float] = field(default_factory=dict)
    trigger: str | Trigger = "state:0.05"
    rate: float = 100.0
    disturbance: Bounds = 0.0
    noise: Bounds = 0.0
    seed: int = 0
    hold: int = 1
    tube: float | None = None
    alarm: float | None = None
    alarm_bound: str = "upper"
    replan: bool = False
    monitor: bool = True
    heading: float | None = None
    epsilon: float | None = None
    plant_params: Mapping[str, float] = field(default_factory=dict)
    disturbance_signal: DisturbanceSignal | None = None
    initial_offset: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "gains", {str(k): _number(v, f"gains {k}") for k, v in
                             dict(self.gains or {}).items()})
        set_(self, "plant_params", {str(k): _number(v, f"plant_params {k}") for k, v in
                                    dict(self.plant_params or {}).items()})
        set_(self, "disturbance", _bounds(self.disturbance, "disturbance"))
        set_(self, "noise", _bounds(self.noise, "noise"))
        SimulateOptions(rate=self.rate, seed=self.seed, hold=self.hold)
        for name in ("tube", "epsilon"):
            if getattr(self, name) is not None:
                _number(getattr(self, name), name, 0.0)
        for name in ("alarm", "heading"):
            if getattr(self, name) is not None:
                _number(getattr(self, name), name)
        if self.alarm_bound not in ("upper", "lower"):
            raise StlplanError(f"track option alarm_bound: expected upper or lower, got "
                               f"{self.alarm_bound!r}")
        if isinstance(self.trigger, str):
            _whole_period(parse_trigger(self.trigger, 1.0 / self.rate), self.rate)

    def with_(self, **changes) -> TrackOptions:
        """Return these options with ``changes``.

        These options with ``changes``; an unknown option name is a StlplanError
        naming it and the known ones (not silently dropped).

        Parameters
        ----------
        **changes
            Fields of ``TrackOptions`` and their new values (validated again).

        Returns
        -------
        TrackOptions
            A new options object.

        Raises
        ------
        StlplanError
            An unknown option name, or a new value out of range.
        """
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            what = "an option" if len(unknown) == 1 else "options"
            raise StlplanError(f"{', '.join(unknown)}: not {what} of track; its options: "
                               f"{', '.join(sorted(known))}")
        return replace(self, **changes)

    def resolved(self, plan: Plan, mission=None) -> TrackOptions:
        """Return the options with every "not given" settled, once.

        The options with every "not given" settled, once: the caller's value, else
        the mission's, else the default (``plant``: the mission agent's model, else the
        plan's states; ``tube``: the mission's ``option tube``; ``epsilon``: ``tube``).

        Parameters
        ----------
        plan : Plan
            The plan to track (its states choose the plant without a mission).
        mission : Mission or None
            The mission, whose agents' model and ``option tube`` apply when given.

        Returns
        -------
        TrackOptions
            A copy with ``plant`` set and ``tube``/``epsilon`` settled (None when nobody gives
            them).

        Raises
        ------
        StlplanError
            The mission's ``option tube`` is not a finite number >= 0.
        """
        plant = self.plant if self.plant is not None else _default_plant(plan, mission)
        tube = self.tube
        if tube is None and mission is not None and "tube" in mission.options:
            tube = _number(mission.options["tube"], "tube (the mission's option)", 0.0)
        return replace(self, plant=plant, tube=tube,
                       epsilon=self.epsilon if self.epsilon is not None else tube)


@dataclass(frozen=True)
class Runs:
    """N simulated runs of a closed loop.

    N simulated runs: ``times`` (K+1,), true states ``X`` (K+1, N, A, n), held inputs
    ``U`` (K, N, A, m), ``fired`` (K, N, A): the input of step j was recomputed at t_j.
    """

    times: np.ndarray
    X: np.ndarray
    U: np.ndarray
    fired: np.ndarray
    reference: Reference
    notes: tuple[str, ...] = ()
    trigger: Trigger | None = None      # as used (a tube trigger bound: level, dwell)

    #: (first step, reference) of every reference tracked (more than one after a replan)
    segments: tuple[tuple[int, Reference], ...] = ()
    #: Ctrl-C stopped the simulation: the arrays end at the last step completed
    interrupted: bool = False

    def deviation(self) -> np.ndarray:
        """Position distance to the reference tracked at each instant, (K+1, N, A) metres.

        Returns
        -------
        numpy.ndarray, shape (K+1, N, A)
            The deviation of every run and agent, m.
        """
        segs = self.segments or ((0, self.reference),)
        ref = np.empty((len(self.times),) + self.X.shape[2:3] + (2,))
        for i, (start, r) in enumerate(segs):
            stop = segs[i + 1][0] if i + 1 < len(segs) else len(self.times)
            ref[start:stop] = r.positions(self.times[start:stop])
        return np.linalg.norm(self.X[..., :2] - ref[:, None], axis=-1)

    def updates(self, run: int = 0) -> list[np.ndarray]:
        """Return, per agent, the times (s) at which run ``run`` recomputed the input.

        Parameters
        ----------
        run : int
            The run, 0 to N-1.

        Returns
        -------
        list of numpy.ndarray
            One array of update times (s) per agent, increasing.
        """
        return [self.times[:-1][self.fired[:, run, a]] for a in range(self.fired.shape[2])]


def initial_state(plant: Plant, trajs: tuple[Trajectory, ...], ref: Reference) -> np.ndarray:
    """Return the initial states (A, n) of a plan's agents on ``plant``.

    (A, n): the plan's first sample for every plant state the plan has (by name);
    theta from the reference heading, other states 0.

    Parameters
    ----------
    plant : Plant
        The plant tracked on.
    trajs : tuple of Trajectory
        The plan's trajectories, one per agent.
    ref : Reference
        Their reference (its heading at t0).

    Returns
    -------
    numpy.ndarray, shape (A, n)
        The initial states in the plant's units.
    """
    x0 = np.zeros((len(trajs), plant.n))
    for i, tr in enumerate(trajs):
        for j, name in enumerate(plant.state_names):
            if name in tr.state_names:
                x0[i, j] = tr.states[0, tr.state_names.index(name)]
            elif name == "theta":
                x0[i, j] = ref.theta[i, 0]
    return x0


def simulate(reference: Reference, plant: Plant, law, trigger: Trigger,
             options: SimulateOptions = SimulateOptions(), *, x0: np.ndarray,
             on_sample: Callable[[int, float, np.ndarray], Reference | None] | None = None,
             sample_every: int = 0, signal: DisturbanceSignal | None = None,
             **settings) -> Runs:
    """Simulate the closed loop: track ``reference`` with ``law`` on ``plant``.

    The input is computed at the first step and again on a new reference, otherwise
    when the trigger fires; no update comes sooner than ``trigger.dwell`` after the
    previous one (those two included). The plant moves by RK4 steps of 1/rate s.

    Parameters
    ----------
    reference : Reference
        The reference to track (positions in m, times in s).
    plant : Plant
        The simulated plant.
    law : callable
        The tracking law ``law(x, ref) -> u`` (``make_controller``).
    trigger : Trigger
        When the input is recomputed; an unbound ``Tube`` is bound to this loop first.
    options : SimulateOptions, optional
        Rate, duration, runs, disturbance, noise, seed, hold, keep_on_interrupt.
    x0 : numpy.ndarray
        The initial states (agents, n), shared by every run.
    on_sample : callable, optional
        ``on_sample(j, t, X_j)``, called every ``sample_every`` steps with the true
        states (N, A, n); it may return a new reference, tracked from then on.
    sample_every : int, default 0
        Steps between calls of ``on_sample`` (0: never).
    signal : DisturbanceSignal, optional
        An explicit disturbance (runs, agents) instead of the seeded draws; its bound
        is then the disturbance bound (the tube trigger is bound with it).
    **settings
        Fields of ``options`` to replace (``rate=200``), as in ``track``.

    Returns
    -------
    Runs
        The runs' times, true states, held inputs and update flags. With
        ``options.keep_on_interrupt``, Ctrl-C (KeyboardInterrupt) during the steps ends
        the simulation with the steps completed so far (``Runs.interrupted``; issue
        14); it propagates when not even one step is complete, or without it.

    Raises
    ------
    StlplanError
        If a tube trigger cannot be bound to this loop, or per-agent disturbance
        half-axes do not have one row per agent.
    """
    o = replace(options, **settings) if settings else options
    rate, runs, noise, seed = o.rate, o.runs, o.noise, o.seed
    disturbance = (signal.bound if signal is not None
                   else float(np.max(o.disturbance, initial=0.0)))
    axes = None if signal is not None or np.ndim(o.disturbance) == 0 \
        or np.all(np.asarray(o.disturbance) == disturbance) else np.asarray(o.disturbance)
    h = 1.0 / rate
    duration = reference.end - reference.t0 if o.duration is None else o.duration
    notes: list[str] = []
    if isinstance(trigger, Tube) and trigger.level is None:
        trigger = bind_tube(trigger, reference, plant, law, rate, duration, x0, disturbance)
        notes.append(tube_note(trigger))
    K = int(round(duration * rate))
    times = reference.t0 + h * np.arange(K + 1)
    A = reference.agents
    x = np.broadcast_to(x0, (runs, A, plant.n)).astype(float).copy()
    draw = Disturbance(disturbance, seed, o.hold, axes).sampler(runs * A, len(plant.disturbed),
                                                                A)
    rng = np.random.default_rng(seed + 1)
    X = np.empty((K + 1, runs, A, plant.n))
    U = np.empty((K, runs, A, plant.m))
    fired = np.zeros((K, runs, A), bool)
    X[0] = x
    u = np.zeros((runs, A, plant.m))
    e_k = np.zeros_like(x)
    t_k = np.full((runs, A), -np.inf)
    stale = np.ones((runs, A), bool)          # no input computed for this reference yet
    ref_all = reference.sample(times)
    offset = 0
    segments = [(0, reference)]
    done = 0                                # steps completed: X[:done + 1] is the trajectory
    try:
        for j in range(K):
            t = times[j]
            r = _index(ref_all, j - offset)
            y = x + rng.uniform(-noise, noise, x.shape) if np.any(noise) else x
            e = tracking_error(y, r, plant.state_names)
            c = Context(j, t, t_k, y, h, e, e_k, u, plant, ref_all.p[j + 1 - offset])
            mask = (stale | trigger.fire(c)) & (t - t_k >= trigger.dwell - 1e-9)
            if mask.any():
                new = law(y, r)
                u = np.where(mask[..., None], new, u)
                e_k = np.where(mask[..., None], e, e_k)
                t_k = np.where(mask, t, t_k)
                stale &= ~mask
                fired[j] = mask
            U[j] = u
            w = (signal.at(t) if signal is not None
                 else draw(j).reshape(runs, A, -1) if disturbance > 0 else None)
            x = rk4_step(plant, x, u, h, w)
            X[j + 1] = x
            done = j + 1
            if on_sample is not None and sample_every and (j + 1) % sample_every == 0:
                new_ref = on_sample(j + 1, float(times[j + 1]), x)
                if new_ref is not None and j + 1 < K:
                    reference = new_ref
                    ref_all = reference.sample(times[j + 1:])
                    offset = j + 1
                    segments.append((j + 1, reference))
                    stale[:] = True             # recompute the input on the new plan
                    if isinstance(trigger, Tube):     # bound again, from run 0's state now
                        try:
                            rest = times[-1] - times[j + 1]
                            trigger = bind_tube(Tube(trigger.epsilon), reference, plant, law,
                                                rate, rest, x[0], disturbance)
                            notes.append(tube_note(trigger))
                        except StlplanError as exc:
                            notes.append(f"after the replan the tube trigger keeps its old "
                                         f"level and dwell: {exc}")
    except KeyboardInterrupt:
        if not o.keep_on_interrupt or done == 0:
            raise
        return Runs(times[:done + 1], X[:done + 1], U[:done], fired[:done], reference,
                    tuple(notes), trigger, tuple(seg for seg in segments if seg[0] <= done),
                    interrupted=True)
    return Runs(times, X, U, fired, reference, tuple(notes), trigger, tuple(segments))


def continuous_deviation(reference: Reference, plant: Plant, law, rate: float,
                         duration: float, x0: np.ndarray) -> float:
    """Return d_c (m), the deviation of the continuous-feedback closed loop.

    d_c (m): the largest position deviation from ``reference`` of the continuous-
    feedback closed loop (an update every step) on the nominal plant (no disturbance,
    no noise) from ``x0`` over ``duration`` seconds.

    Parameters
    ----------
    reference : Reference
        The reference tracked.
    plant : Plant
        The simulated plant.
    law : callable
        The tracking law ``law(x, ref) -> u`` with its ``rate`` (1/s).
    rate : float
        The simulation rate, Hz.
    duration : float
        Simulated time, s.
    x0 : numpy.ndarray, shape (A, n)
        The initial states.

    Returns
    -------
    float
        d_c, m.
    """
    twin = simulate(reference, plant, law, Periodic(1.0 / rate),
                    SimulateOptions(rate=rate, duration=duration), x0=x0)
    return float(twin.deviation().max())


def bind_tube(trigger: Tube, reference: Reference, plant: Plant, law, rate: float,
              duration: float, x0: np.ndarray, disturbance: float) -> Tube:
    """Return the tube ``trigger`` bound to this loop.

    ``trigger`` with its level and dwell (``Tube.bind``) for this loop: d_c from the
    continuous-feedback twin, s_1 = w h (kinematic plants) or w h^2 / 2 (a disturbance
    on the velocity), L = 2 v_r + lambda epsilon + w (see ``stlplan.control.triggers``).

    Parameters
    ----------
    trigger : Tube
        The tube trigger (its epsilon, m).
    reference : Reference
        The reference tracked.
    plant : Plant
        The simulated plant.
    law : callable
        The tracking law ``law(x, ref) -> u`` with its ``rate`` (1/s).
    rate : float
        The simulation rate, Hz.
    duration : float
        Simulated time, s.
    x0 : numpy.ndarray, shape (A, n)
        The initial states.
    disturbance : float
        Bound on ||w||, m/s (m/s^2 for the double integrator).

    Returns
    -------
    Tube
        The bound trigger.

    Raises
    ------
    StlplanError
        The tube leaves no room: epsilon <= d_c + s_1.
    """
    h = 1.0 / rate
    d_c = continuous_deviation(reference, plant, law, rate, duration, x0)
    kinematic = plant.disturbed == (0, 1)
    s_1 = disturbance * (h if kinematic else h * h / 2)
    growth = 2 * reference.max_speed + law.rate * trigger.epsilon + disturbance
    return trigger.bind(d_c, s_1, growth)


def tube_note(trigger: Tube) -> str:
    """Describe what the tube trigger was bound to, for the execution's notes.

    Parameters
    ----------
    trigger : Tube
        A bound tube trigger.

    Returns
    -------
    str
        The note: d_c, delta, level (m) and dwell (s).
    """
    return (f"tube trigger: continuous-feedback deviation {trigger.twin_deviation:.4g} m; "
            f"fires when the error changes by {trigger.delta:.4g} or the one-step "
            f"prediction leaves {trigger.level:.4g} m of the plan; dwell {trigger.dwell:.4g} s "
            "(no two updates closer)")


def _index(r, j: int):
    from stlplan.control.reference import RefPoint
    return RefPoint(r.p[j], r.v[j], r.a[j], r.theta[j], r.omega[j])


def track(plan: Plan, options: TrackOptions | str | Plant | None = None, *, mission=None,
          **changes) -> Execution:
    """Track ``plan`` on a plant with an event-triggered law and monitor the result.

    The loop and its conventions are those of this module's docstring; the verdict
    comes from the offline monitor (``stlplan.logic.robustness``) on the executed
    simulation-rate trace, never from the plan.

    Parameters
    ----------
    plan : Plan
        The plan to track; it must have trajectories.
    options : TrackOptions or str or Plant, optional
        The tracking options (default ``TrackOptions()``); a plant name or Plant in
        their place means ``plant=`` (the older call ``track(plan, "unicycle")``).
    mission : Mission, optional
        Supplies the formula and regions to monitor against, and its options
        (``TrackOptions.resolved``); without it the execution is not monitored
        (robustness None). Needed for ``replan``.
    **changes
        Fields of ``TrackOptions`` to replace, e.g.
        ``track(plan, mission=m, plant="omni", tube=0.1)``.

    Returns
    -------
    Execution
        Run 0's executed trajectories (simulation rate), input updates, events and
        alarms, the online bounds at the plan samples, the offline robustness (None
        without a mission or when interrupted) and the largest deviation from the
        reference (m). Ctrl-C during the simulation returns the execution so far,
        ``interrupted`` and not judged; before the first step (or during the tube
        trigger's binding) it propagates: nothing to keep.

    Raises
    ------
    StlplanError
        If an option is invalid or unknown, the plan has no trajectory, ``replan`` is
        asked without a mission, or the plan's dt is not a whole number of simulation
        steps at ``rate``.
    """
    if isinstance(options, (str, Plant)):      # the older call track(plan, "unicycle", ...)
        options, changes = None, {"plant": options, **changes}
    o = (options or TrackOptions()).with_(**changes).resolved(plan, mission)
    if not plan.trajectories:
        raise StlplanError(f"plan of mission {plan.mission!r} has no trajectory "
                           f"(status {plan.status}); nothing to track")
    if o.replan and mission is None:
        raise StlplanError("replanning needs the mission (give the spec)")
    assert o.plant is not None              # resolved() settles the plant
    p = o.plant if isinstance(o.plant, Plant) else make_plant(o.plant, **o.plant_params)
    law = make_controller(p, o.controller, **o.gains)
    trig = parse_trigger(o.trigger, 1.0 / o.rate) if isinstance(o.trigger, str) else o.trigger
    ref = Reference.from_trajectories(plan.trajectories)
    x0 = initial_state(p, plan.trajectories, ref)
    if o.heading is not None:
        ref = ref.with_heading(o.heading)
        if "theta" in p.state_names and not any("theta" in tr.state_names
                                                for tr in plan.trajectories):
            x0[:, p.state_names.index("theta")] = 0.0      # start at heading 0, turn to it
    if o.initial_offset is not None:
        x0 = x0 + np.asarray(o.initial_offset, float).reshape(x0.shape)
    agents = tuple(tr.agent for tr in plan.trajectories)
    rate, tube, alarm, alarm_bound = o.rate, o.tube, o.alarm, o.alarm_bound
    steps_per_sample = ref.dt * rate
    if abs(steps_per_sample - round(steps_per_sample)) > 1e-6:
        raise StlplanError(f"the plan's time step {ref.dt:g} is not a whole number of "
                           f"simulation steps at {rate:g} Hz")
    every = int(round(steps_per_sample))

    mon = None
    names: list[str] = []
    #: (t, lower, upper) after each monitored sample: one append each, so that a Ctrl-C
    #: never leaves a half-recorded sample
    bounds: list[tuple[float, float, float]] = []
    events: list[tuple[float, str, str]] = []
    notes: list[str] = []
    alarmed = [False]
    if mission is not None and o.monitor:
        from stlplan.logic.online import OnlineMonitor
        mon = OnlineMonitor(mission.formula, ref.dt, mission.regions, ref.t0)
        names = [f"{a}.{s}" for a in agents for s in p.state_names]

        def feed(xs: np.ndarray, t: float) -> None:
            b = mon.update(dict(zip(names, xs.ravel().tolist(), strict=True)))
            bounds.append((t, b.lower, b.upper))
            alarmed[0] = alarmed[0] or _first_alarm(bounds[-1:], alarm, alarm_bound) is not None

        feed(x0, ref.t0)

    def on_sample(j: int, t: float, X: np.ndarray) -> Reference | None:
        if mon is not None and mon.samples < mission.steps + 1:
            feed(X[0], t)
        if o.replan and alarmed[0] and not any(w.startswith("replan") for _, _, w in events):
            try:
                new = _replan(mission, agents, p, X[0], t, notes, o.epsilon)
            except KeyboardInterrupt:
                events.append((t, "*", "replan interrupted (Ctrl-C)"))
                raise
            events.append((t, "*", "replan" if new is not None else "replan failed"))
            return new
        return None

    sim = SimulateOptions(rate=rate, seed=o.seed, hold=o.hold, keep_on_interrupt=True,
                          disturbance=_per_agent(o.disturbance, agents, p, "disturbance"),
                          noise=_per_agent(o.noise, agents, p, "noise"))
    runs = simulate(ref, p, law, trig, sim, x0=x0, on_sample=on_sample,
                    sample_every=every if mon is not None else 0, signal=o.disturbance_signal)
    trajs = tuple(Trajectory(a, runs.times, p.state_names, runs.X[:, 0, i], p.input_names,
                             runs.U[:, 0, i]) for i, a in enumerate(agents))
    updates = tuple(runs.updates(0))
    first = _first_alarm(bounds, alarm, alarm_bound)
    alarms = () if first is None else (first,)
    events[:0] = [(t, "*", f"alarm: {alarm_bound} bound {hi if alarm_bound == 'upper' else lo:.4g}"
                   f" < {alarm:g}") for t, lo, hi in alarms]      # before a replan at t
    for a, ups in zip(agents, updates, strict=True):
        events.extend((float(t), a, "update") for t in ups)
    events.sort(key=lambda e: e[0])
    rho = online = None
    if mission is None:
        notes.append("no mission given: the execution was not monitored")
    elif runs.interrupted:
        notes.append(_interrupted_note(float(runs.times[-1]), ref.end, bounds))
    else:
        from stlplan.logic.robustness import robustness
        rho = robustness(mission.formula, trajectories_trace(trajs), mission.regions)
        if mon is not None and mon.samples == mission.steps + 1:
            online = mon.finish()
    dev = float(np.max(runs.deviation()[:, 0]))
    mtimes, lows, highs = np.array(bounds, float).reshape(-1, 3).T
    return Execution(plan.mission, p.name, law.name, str(trig), rate, trajs, updates,
                     tuple(events), alarms, mtimes, lows, highs, rho, online, dev, tube,
                     o.disturbance_signal.bound if o.disturbance_signal is not None
                     else _bound_max(o.disturbance), _bound_max(o.noise), o.seed,
                     tuple(notes) + _bound_notes(o) + runs.notes, runs.interrupted)


def _whole_period(trig: Trigger, rate: float) -> None:
    """Refuse a periodic trigger whose period is not a whole number of simulation steps.

    The trigger is checked once per step of 1 / ``rate`` s, so such a period would
    silently become the next whole number of steps (periodic:0.013 at 100 Hz updated
    every 0.02 s).
    """
    if not isinstance(trig, Periodic):
        return
    steps = trig.period * rate
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        actual = max(1, math.ceil(steps - 1e-6)) / rate
        raise StlplanError(f"trigger {trig}: the period {trig.period:g} s is not a whole "
                           f"number of simulation steps of {1 / rate:g} s (at {rate:g} Hz); "
                           f"it would update every {actual:g} s",
                           hint=f"periodic:{actual:g}, or a --rate that divides it")


def _per_agent(value: Bounds, agents: tuple[str, ...], plant: Plant, which: str):
    """Convert a disturbance or noise bound to the form SimulateOptions takes.

    A disturbance bound (on the plant's disturbed states) or a noise bound (on its
    states) as SimulateOptions takes it: the number, or (agents, names) per name, the
    names checked against the plant's (``cli_types.per_name``).
    """
    if not isinstance(value, Mapping):
        return float(value)
    from stlplan.cli_types import per_name
    names = (tuple(plant.state_names[i] for i in plant.disturbed) if which == "disturbance"
             else tuple(plant.state_names))
    kind = "disturbed states" if which == "disturbance" else "states"
    return per_name(dict(value), {a: names for a in agents}, f"--{which}",
                    f"{kind} of the {plant.name} plant")


def check_bound_names(o: TrackOptions, mission) -> None:
    """Check the per-name bounds of ``o`` against the plant of the mission's agents.

    The per-name ``disturbance`` and ``noise`` of ``o`` checked against the plant the
    mission's agents will be tracked on, before any planning (``stlplan run``); a
    StlplanError names the option and the valid names. Nothing to check while the
    plant is known only from the plan.

    Parameters
    ----------
    o : TrackOptions
        The tracking options.
    mission : Mission
        The mission (its first agent's model chooses the default plant).

    Raises
    ------
    StlplanError
        A per-name bound that names no agent or state of the plant, or a plant that
        cannot be built with ``o.plant_params``.
    """
    name = o.plant if o.plant is not None else DEFAULT_PLANT.get(mission.agents[0].model)
    if name is None or isinstance(name, Plant):
        return
    plant = make_plant(name, **o.plant_params)
    agents = tuple(a.name for a in mission.agents)
    _per_agent(o.disturbance, agents, plant, "disturbance")
    _per_agent(o.noise, agents, plant, "noise")


def _bound_notes(o: TrackOptions) -> tuple[str, ...]:
    """Return a note for each bound given per name (the execution records the largest)."""
    return tuple(f"{which} per name: " + ", ".join(f"{k}={v:g}" for k, v in value.items())
                 for which, value in (("disturbance", o.disturbance), ("noise", o.noise))
                 if isinstance(value, Mapping))


def _first_alarm(bounds: list[tuple[float, float, float]], alarm: float | None,
                 which: str) -> tuple[float, float, float] | None:
    """Return the first monitored sample whose bound is below the alarm threshold.

    The first (t, lower, upper) of ``bounds`` whose ``which`` bound (``lower`` or
    ``upper``) is below ``alarm``; None without an alarm threshold or when none is.
    """
    if alarm is None:
        return None
    k = 1 if which == "lower" else 2
    return next((b for b in bounds if b[k] < alarm), None)


def _interrupted_note(stop: float, end: float, bounds: list[tuple[float, float, float]]) -> str:
    """Describe what a Ctrl-C during the simulation left.

    What a Ctrl-C at time ``stop`` of a simulation to ``end`` left: the online
    monitor's last bounds (every completion of the monitored samples has a robustness
    within them).
    """
    note = (f"interrupted (Ctrl-C) at t = {stop:g} of {end:g}: the partial execution is "
            "not judged")
    if bounds:
        t, lo, hi = bounds[-1]
        note += (f"; the online monitor's bounds after the sample at t = {t:g}: "
                 f"[{lo:.4g}, {hi:.4g}] (plan rate)")
    return note


def _default_plant(plan: Plan, mission) -> str:
    if mission is not None:
        model = mission.agents[0].model
        if model in DEFAULT_PLANT:
            return DEFAULT_PLANT[model]
    names = set(plan.trajectories[0].state_names)
    if {"vx", "vy"} <= names:
        return "double_integrator"
    if "theta" in names:
        return "unicycle"
    return "omni"


def _replan(mission, agents, plant: Plant, X: np.ndarray, t: float, notes: list[str],
            epsilon: float | None) -> Reference | None:
    """Plan ``mission`` again from the current states over the remaining horizon.

    A fresh plan of ``mission`` from the current states over the remaining horizon;
    None (with a note) when none is found.
    """
    from stlplan.backends import plan as make_plan
    remaining = math.floor((mission.horizon - t) / mission.dt + 1e-9) * mission.dt
    if remaining <= 0:
        notes.append(f"replan at t={t:g}: no horizon left")
        return None
    new_agents = []
    for ag in mission.agents:
        start = dict(ag.start)
        for j, s in enumerate(plant.state_names):
            if s in ag.states:
                start[s] = float(X[agents.index(ag.name), j]) if ag.name in agents else start[s]
        new_agents.append(replace(ag, start=start))
    changed = replace(mission, agents=tuple(new_agents), horizon=remaining)
    try:
        new = make_plan(changed, epsilon=epsilon or None)
    except StlplanError as exc:
        notes.append(f"replan at t={t:g} failed: {exc}")
        return None
    if new.status is Status.INTERRUPTED:    # Ctrl-C during its solve: stop, as anywhere else
        notes.append(f"replan at t={t:g} interrupted (Ctrl-C) during its solve")
        raise KeyboardInterrupt
    if not new.trajectories:
        notes.append(f"replan at t={t:g}: {new.status}")
        return None
    notes.append(f"replanned at t={t:g} over the remaining {remaining:g} time units "
                 f"(new plan robustness {new.robustness})")
    shifted = tuple(replace(tr, times=tr.times + t) for tr in new.trajectories)
    return Reference.from_trajectories(shifted)


def runs_robustness(runs: Runs, agents: tuple[str, ...], plant: Plant, mission) -> np.ndarray:
    """Return the offline monitor's robustness of each run, (N,).

    The offline monitor's robustness of each run against the mission's (original)
    formula, at the simulation rate: shape (N,).

    Parameters
    ----------
    runs : Runs
        The simulated runs.
    agents : tuple of str
        The agents' names, in the runs' agent order.
    plant : Plant
        The simulated plant (its state and input names).
    mission : Mission
        The mission whose formula and regions are monitored.

    Returns
    -------
    numpy.ndarray, shape (N,)
        The robustness of each run.
    """
    from stlplan.logic.robustness import robustness
    out = np.empty(runs.X.shape[1])
    for r in range(len(out)):
        trajs = tuple(Trajectory(a, runs.times, plant.state_names, runs.X[:, r, i],
                                 plant.input_names, runs.U[:, r, i])
                      for i, a in enumerate(agents))
        out[r] = robustness(mission.formula, trajectories_trace(trajs), mission.regions)
    return out
