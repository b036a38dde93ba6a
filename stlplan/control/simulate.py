"""Fixed-step simulation of plants: classical RK4, bounded disturbance, measurement noise.

Inputs and disturbances are held constant over each integration step (zero-order
hold), so one step of length ``h`` seconds is the classical fourth-order Runge-Kutta
step of dx/dt = f(x, u) + E w. Everything is vectorised over leading axes: ``x`` of
shape (N, n) integrates N runs at once.

Disturbances are seeded and reproducible: ``Disturbance(bound, seed)`` draws, per run
and per step, a vector uniformly in the ball of radius ``bound`` (units of the
disturbed states' rates: m/s for kinematic plants, m/s^2 for the double integrator),
so ||w(t)|| <= bound always. Measurement noise is uniform in [-noise, noise] per
measured state (metres / radians) and also seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stlplan.control.plants import Plant


def rk4_step(plant: Plant, x: np.ndarray, u: np.ndarray, h: float,
             w: np.ndarray | None = None) -> np.ndarray:
    """One classical RK4 step of length ``h`` seconds from state ``x`` (..., n) with the
    input ``u`` (..., m) and the additive disturbance ``w`` (..., len(plant.disturbed))
    held over the step. Returns the state at t + h, same shape as ``x``."""
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    if w is None:
        def rhs(z):
            return plant.f(z, u)
    else:
        extra = np.zeros(np.broadcast_shapes(x.shape[:-1], np.shape(w)[:-1]) + (x.shape[-1],))
        extra[..., list(plant.disturbed)] = w

        def rhs(z):
            return plant.f(z, u) + extra
    k1 = rhs(x)
    k2 = rhs(x + 0.5 * h * k1)
    k3 = rhs(x + 0.5 * h * k2)
    k4 = rhs(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@dataclass(frozen=True)
class Disturbance:
    """Bounded additive disturbance: each step, per run, w uniform in the ball
    ||w|| <= ``bound``; ``hold`` steps share one draw (a slowly varying gust). Seeded."""

    bound: float = 0.0
    seed: int = 0
    hold: int = 1

    def sampler(self, runs: int, dim: int):
        """A function step -> w of shape (runs, dim) (zeros when bound is 0)."""
        rng = np.random.default_rng(self.seed)
        state = {"k": -1, "w": np.zeros((runs, dim))}

        def draw(k: int) -> np.ndarray:
            if self.bound <= 0:
                return state["w"]
            if k // max(self.hold, 1) != state["k"]:
                state["k"] = k // max(self.hold, 1)
                d = rng.normal(size=(runs, dim))
                d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
                r = self.bound * rng.random((runs, 1)) ** (1.0 / dim)
                state["w"] = d * r
            return state["w"]
        return draw


def simulate_open_loop(plant: Plant, x0: np.ndarray, inputs: np.ndarray, h: float,
                       disturbance: Disturbance | None = None) -> np.ndarray:
    """States (K+1, ..., n) from ``x0`` (..., n) under ``inputs`` (K, ..., m), each held
    for ``h`` seconds. A plain reference integrator for checks and open-loop replay."""
    x = np.asarray(x0, float)
    lead = x.shape[:-1]
    runs = int(np.prod(lead)) if lead else 1
    draw = (disturbance or Disturbance()).sampler(runs, len(plant.disturbed))
    out = [x]
    for k, u in enumerate(np.asarray(inputs, float)):
        w = draw(k).reshape(lead + (len(plant.disturbed),))
        x = rk4_step(plant, x, u, h, w)
        out.append(x)
    return np.stack(out)
