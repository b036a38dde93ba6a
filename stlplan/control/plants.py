"""Nonlinear plants that a plan is tracked on: continuous-time dx/dt = f(x, u).

A plant is plain data (a frozen dataclass) with one method, ``f``, vectorised over
leading axes: ``x`` of shape (..., n) and ``u`` of shape (..., m) give dx/dt of shape
(..., n), so N simulated runs integrate at once with arrays of shape (N, n). The first
two states of every plant are the planar position ``x``, ``y`` (metres); angles are
in radians, time in seconds (the mission's time unit).

An additive bounded disturbance enters the states listed in ``disturbed``:
dx/dt = f(x, u) + E w with E the selection of those states (see
``stlplan.control.simulate``). For the kinematic plants (unicycle, omni) it is a
velocity (m/s) on x, y; for the double integrator an acceleration (m/s^2) on vx, vy.

Plants
------
unicycle
    x' = v cos(theta), y' = v sin(theta), theta' = omega; inputs v (m/s), omega (rad/s).
omni
    Three-wheel omnidirectional robot of Lindemann, Maity, Baras, Dimarogonas (CDC
    2018): [x', y', theta']^T = Rot(theta) (B^T)^{-1} R w with wheel speeds w1..w3
    (rad/s), wheel radius R = 0.02 m, body radius L = 0.2 m and
    B = [[0, cos(pi/6), -cos(pi/6)], [-1, sin(pi/6), sin(pi/6)], [L, L, L]].
double_integrator
    x'' = ax, y'' = ay; states x, y, vx, vy; inputs ax, ay (m/s^2), the names of
    ``stlplan.dynamics.models`` so a plan of that model is tracked as it is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from stlplan.errors import StlplanError


@dataclass(frozen=True)
class Plant:
    """A continuous-time plant dx/dt = f(x, u).

    ``state_names[:2]`` are always ``("x", "y")`` (metres). ``disturbed`` are the
    indices of the states an additive disturbance enters. ``input_bounds`` (one
    magnitude per input, or None) is what ``saturate`` clips to.
    """

    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    disturbed: tuple[int, ...] = (0, 1)
    input_bounds: tuple[float, ...] | None = None

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.input_names)

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dx/dt for states ``x`` (..., n) and inputs ``u`` (..., m)."""
        raise NotImplementedError

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """``u`` clipped to ``input_bounds`` (unchanged when there are none)."""
        if self.input_bounds is None:
            return u
        b = np.asarray(self.input_bounds, float)
        return np.clip(u, -b, b)


@dataclass(frozen=True)
class Unicycle(Plant):
    """x' = v cos(theta), y' = v sin(theta), theta' = omega."""

    name: str = "unicycle"
    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("v", "omega")

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        x, u = np.asarray(x, float), np.asarray(u, float)
        th, v = x[..., 2], u[..., 0]
        return np.stack([v * np.cos(th), v * np.sin(th), u[..., 1]], axis=-1)


def omni_geometry(L: float) -> np.ndarray:
    """The seed's B matrix of the three-wheel robot (body radius ``L`` metres): row
    i of B^T is wheel i's rolling direction in the body frame and its lever arm L."""
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    return np.array([[0.0, c, -c], [-1.0, s, s], [L, L, L]])


@dataclass(frozen=True)
class Omni(Plant):
    """Three-wheel omnidirectional robot: q' = Rot(theta) (B^T)^{-1} R w
    (Lindemann, Maity, Baras, Dimarogonas, CDC 2018). ``R`` wheel radius, ``L`` body
    radius, metres."""

    name: str = "omni"
    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("w1", "w2", "w3")
    R: float = 0.02
    L: float = 0.2
    _body: np.ndarray = field(init=False, repr=False, compare=False)   # R (B^T)^{-1}

    def __post_init__(self) -> None:
        if not (self.R > 0 and self.L > 0):
            raise StlplanError(f"omni plant needs R > 0 and L > 0, got R={self.R}, L={self.L}")
        body = self.R * np.linalg.inv(omni_geometry(self.L).T)
        object.__setattr__(self, "_body", body)

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        vb = np.asarray(u, float) @ self._body.T          # body-frame (vx, vy, omega)
        th = np.asarray(x, float)[..., 2]
        c, s = np.cos(th), np.sin(th)
        out = np.empty(np.broadcast_shapes(th.shape, vb.shape[:-1]) + (3,))
        out[..., 0] = c * vb[..., 0] - s * vb[..., 1]
        out[..., 1] = s * vb[..., 0] + c * vb[..., 1]
        out[..., 2] = vb[..., 2]
        return out

    def wheels(self, theta: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Wheel speeds (..., 3) that give the world-frame velocity (..., 3) =
        (x', y', theta') at heading ``theta``: w = R^{-1} B^T Rot(theta)^T q'."""
        theta, velocity = np.asarray(theta, float), np.asarray(velocity, float)
        c, s = np.cos(theta), np.sin(theta)
        vb = np.stack([c * velocity[..., 0] + s * velocity[..., 1],
                       -s * velocity[..., 0] + c * velocity[..., 1], velocity[..., 2]], axis=-1)
        return vb @ (omni_geometry(self.L) / self.R)      # (B^T vb^T)^T = vb B


@dataclass(frozen=True)
class DoubleIntegrator(Plant):
    """x'' = ax, y'' = ay (states x, y, vx, vy)."""

    name: str = "double_integrator"
    state_names: tuple[str, ...] = ("x", "y", "vx", "vy")
    input_names: tuple[str, ...] = ("ax", "ay")
    disturbed: tuple[int, ...] = (2, 3)

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        x, u = np.asarray(x, float), np.asarray(u, float)
        return np.concatenate([x[..., 2:4], u[..., 0:2]], axis=-1)


def _bounds(bounds) -> tuple[float, ...] | None:
    return None if bounds is None else tuple(float(b) for b in bounds)


def unicycle(input_bounds=None) -> Unicycle:
    """A unicycle; ``input_bounds`` = (|v| max m/s, |omega| max rad/s) or None."""
    return Unicycle(input_bounds=_bounds(input_bounds))


def omni(R: float = 0.02, L: float = 0.2, input_bounds=None) -> Omni:
    """The seed's omnidirectional robot (R, L in metres; wheel-speed bounds rad/s)."""
    return Omni(R=float(R), L=float(L), input_bounds=_bounds(input_bounds))


def double_integrator(input_bounds=None) -> DoubleIntegrator:
    """A planar double integrator; ``input_bounds`` = (|ax|, |ay|) max in m/s^2."""
    return DoubleIntegrator(input_bounds=_bounds(input_bounds))


PLANTS: dict[str, Callable[..., Plant]] = {
    "unicycle": unicycle,
    "omni": omni,
    "double_integrator": double_integrator,
}


def make_plant(name: str, **params) -> Plant:
    """The plant ``name`` built with ``params``; an unknown name or parameter raises
    StlplanError listing what is known."""
    factory = PLANTS.get(name)
    if factory is None:
        raise StlplanError(f"unknown plant {name!r}; known plants: {', '.join(PLANTS)}")
    try:
        return factory(**params)
    except TypeError as exc:
        raise StlplanError(f"plant {name}: {exc}") from None
