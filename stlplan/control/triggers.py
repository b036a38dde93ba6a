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
    within epsilon of the continuous-feedback one. Under continuous feedback the
    position error of the tracking laws obeys e' = -lambda e (exactly for the omni
    law and the feedback-linearised point, lambda = k), so from the last update the
    continuous-feedback error would be e_hat(t) = e(t_k) exp(-lambda (t - t_k)). The
    trigger fires when ||e(t) - e_hat(t)|| > delta with delta = epsilon: the
    event-triggered position differs from the continuous-feedback one started at
    the same state at t_k by ||e - e_hat|| <= epsilon (both follow the same
    reference). The tracking error then stays within
    ||e(t_k)|| exp(-lambda (t - t_k)) + epsilon. For the Lyapunov and PD laws the
    exponential prediction is that of their dominant rate, an approximation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stlplan.errors import StlplanError


@dataclass(frozen=True)
class Context:
    """What a trigger may read at time ``t`` (seconds): per run and agent the measured
    state ``x`` (R, A, n) and position error ``e`` (R, A, 2), their values at the last
    update ``x_k``, ``e_k``, the last update times ``t_k`` (R, A), the controller's
    convergence rate ``rate`` (1/s) and the simulation step ``h``."""

    t: float
    t_k: np.ndarray
    x: np.ndarray
    x_k: np.ndarray
    e: np.ndarray
    e_k: np.ndarray
    rate: float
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
    epsilon: float

    def __post_init__(self):
        if not self.epsilon > 0:
            raise StlplanError(f"tube trigger needs epsilon > 0, got {self.epsilon}")

    @property
    def delta(self) -> float:
        """The threshold on ||e - e_hat|| (metres): epsilon itself (see the module)."""
        return self.epsilon

    def fire(self, c: Context) -> np.ndarray:
        decay = np.exp(-c.rate * (c.t - c.t_k))[..., None]
        return np.linalg.norm(c.e - c.e_k * decay, axis=-1) > self.delta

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
