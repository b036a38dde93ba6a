"""Event triggers: when a tracking controller recomputes its (held) input.

Between updates the input computed at the last update instant t_k is held
(zero-order hold). Each trigger is checked at every simulation step, on the
measured state, and is vectorised over runs and agents: ``fire`` gets arrays
(R, A, ...) and returns a boolean mask (R, A).

Triggers
--------
periodic:T
    Every T seconds (the time-triggered baseline; ``continuous`` is every
    simulation step).
state:delta
    ||x(t) - x(t_k)|| > delta on the full measured state (metres; an angle counts in
    radians): Lindemann, Maity, Baras, Dimarogonas, "Event-triggered feedback
    control for signal temporal logic tasks", CDC 2018. Between events the state
    moves at most delta, so the inter-event time is at least delta / max ||x'||: no
    Zeno behaviour.
tube:epsilon
    The epsilon-tube trigger (Maity and Baras): keep the event-triggered trajectory
    within epsilon of the plan by keeping it close to the continuous-feedback one.
    The continuous-feedback closed loop on the nominal model (no disturbance, no
    noise) is simulated first, from the same initial state: a deterministic twin
    x_c(t) that the controller can compute ahead. Its largest distance from the plan,
    d_c = max_t ||p_c(t) - p_r(t)||, is known, so the trigger fires when
    g = ||p(t) - p_c(t)|| > delta (for the double integrator
    g = ||p - p_c|| + ||v - v_c|| / lambda: a velocity error still carries the
    position; for the omni robot, whose heading is a task of its own, the heading
    error counts too, one metre per radian) with
    delta = epsilon - d_c - w_max / lambda - 2 v_max h, where w_max / lambda bounds
    the error that a disturbance ||w|| <= w_max leaves under continuous feedback of
    rate lambda (input-to-state gain of e' = -lambda e + w) and 2 v_max h covers the
    motion during the step before an update takes effect. Then
    ||p(t) - p_r(t)|| <= ||p - p_c|| + d_c stays within epsilon as long as the
    updated law pulls p back to p_c as fast as that (exact for the omni law and
    the feedback-linearised point; the Lyapunov law's rate is its along-track one,
    an approximation, checked by the tests rather than proved). A tube narrower
    than d_c is refused: the controller cannot stay in it even with continuous
    feedback.

Every trigger also updates when ``max_interval`` seconds have passed since the last
update (default: the plan's sample period), so a robot at rest that a state
trigger never sees move still picks up a reference that has started to move.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stlplan.errors import StlplanError


@dataclass(frozen=True)
class Context:
    """What a trigger may read at step ``j``, time ``t`` (seconds): per run and agent
    the measured state ``x`` (R, A, n), its value at the last update ``x_k``, the last
    update times ``t_k`` (R, A) and the simulation step ``h``."""

    j: int
    t: float
    t_k: np.ndarray
    x: np.ndarray
    x_k: np.ndarray
    h: float


@dataclass(frozen=True)
class Periodic:
    period: float

    def __post_init__(self):
        if not self.period > 0:
            raise StlplanError(f"periodic trigger needs a period > 0, got {self.period}")

    def fire(self, c: Context) -> np.ndarray:
        return c.t - c.t_k >= self.period - 1e-9

    def __str__(self) -> str:
        return f"periodic:{self.period:g}"


@dataclass(frozen=True)
class StateDeviation:
    delta: float

    def __post_init__(self):
        if not self.delta > 0:
            raise StlplanError(f"state trigger needs delta > 0, got {self.delta}")

    def fire(self, c: Context) -> np.ndarray:
        return np.linalg.norm(c.x - c.x_k, axis=-1) > self.delta

    def __str__(self) -> str:
        return f"state:{self.delta:g}"


@dataclass(frozen=True)
class Tube:
    """The epsilon-tube trigger; ``bind`` it to the continuous-feedback twin first."""

    epsilon: float
    twin: np.ndarray | None = field(default=None, repr=False, compare=False)  # (K+1, A, n)
    delta: float | None = None
    velocity: tuple[int, ...] = ()      # velocity states, weighted by 1 / rate
    rate: float = 1.0
    angle: int | None = None            # a heading state, weighted 1 m per radian

    def __post_init__(self):
        if not self.epsilon > 0:
            raise StlplanError(f"tube trigger needs epsilon > 0, got {self.epsilon}")

    def bind(self, twin: np.ndarray, twin_deviation: float, slack: float,
             velocity: tuple[int, ...] = (), rate: float = 1.0,
             angle: int | None = None) -> Tube:
        """This trigger following the ``twin`` states (K+1, A, n) whose largest distance
        from the plan is ``twin_deviation``; ``slack`` (metres) the rest of the tube
        already spent (disturbance, one step's motion). For a second-order plant the
        ``velocity`` states count too, as ||v - v_c|| / ``rate``: the distance a
        velocity error still carries the position at the closed loop's rate. ``angle``:
        a heading that is a task of its own (the omni robot's) counts as well, one
        metre per radian, so a held turn rate cannot carry it away unseen."""
        delta = self.epsilon - twin_deviation - slack
        if delta <= 0:
            raise StlplanError(
                f"tube {self.epsilon:g} m is too narrow for this controller: even with "
                f"continuous feedback it deviates {twin_deviation:.3g} m from the plan; use "
                "a wider tube, higher gains, or a smoother plan")
        return Tube(self.epsilon, twin, delta, tuple(velocity), rate, angle)

    def fire(self, c: Context) -> np.ndarray:
        if self.twin is None:
            raise AssertionError("Tube.fire before bind")     # simulate() binds it
        twin = self.twin[c.j][None]
        gap = np.linalg.norm(c.x[..., :2] - twin[..., :2], axis=-1)
        if self.velocity:
            v = list(self.velocity)
            gap = gap + np.linalg.norm(c.x[..., v] - twin[..., v], axis=-1) / self.rate
        if self.angle is not None:
            d = c.x[..., self.angle] - twin[..., self.angle]
            gap = gap + np.abs(np.pi - np.mod(np.pi - d, 2 * np.pi))
        return gap > self.delta

    def __str__(self) -> str:
        return f"tube:{self.epsilon:g}"


Trigger = Periodic | StateDeviation | Tube


def parse_trigger(text: str, h: float | None = None) -> Trigger:
    """``periodic:T``, ``state:DELTA``, ``tube:EPS`` or ``continuous`` (every step of
    length ``h``)."""
    text = text.strip()
    if text == "continuous":
        if h is None:
            raise StlplanError("the continuous trigger needs the simulation step")
        return Periodic(h)
    kind, _, value = text.partition(":")
    kinds = {"periodic": Periodic, "state": StateDeviation, "tube": Tube}
    if kind not in kinds or not value:
        raise StlplanError(f"bad trigger {text!r}; expected periodic:T, state:DELTA, "
                           "tube:EPS or continuous")
    try:
        number = float(value)
    except ValueError:
        raise StlplanError(f"bad trigger {text!r}: {value!r} is not a number") from None
    if not np.isfinite(number):
        raise StlplanError(f"bad trigger {text!r}: the value must be finite")
    return kinds[kind](number)
