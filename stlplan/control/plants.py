"""Nonlinear plants that a plan is tracked on: continuous-time dx/dt = f(x, u).

The equations are the vehicles' (``stlplan.dynamics.vehicles``, one definition per
vehicle); a plant adds what simulation needs: where the disturbance enters and the
input bounds the actuators saturate at.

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

from stlplan.dynamics import vehicles
from stlplan.dynamics.vehicles import VehicleModel
from stlplan.dynamics.vehicles import omni_geometry as omni_geometry   # re-exported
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
        """Number of states."""
        return len(self.state_names)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return len(self.input_names)

    @property
    def vehicle(self) -> VehicleModel:
        """The vehicle model (``stlplan.dynamics.vehicles``) whose equations this is."""
        raise NotImplementedError

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """dx/dt for states ``x`` (..., n) and inputs ``u`` (..., m): the vehicle's f."""
        return self.vehicle.f(x, u)

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """``u`` clipped to ``input_bounds`` (unchanged when there are none)."""
        if self.input_bounds is None:
            return u
        b = np.asarray(self.input_bounds, float)
        return np.clip(u, -b, b)


@dataclass(frozen=True)
class Unicycle(Plant):
    """x' = v cos(theta), y' = v sin(theta), theta' = omega (``vehicles.Unicycle``)."""

    name: str = "unicycle"
    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("v", "omega")

    @property
    def vehicle(self) -> VehicleModel:
        """The vehicle model (``stlplan.dynamics.vehicles``) this plant simulates."""
        return _UNICYCLE


@dataclass(frozen=True)
class Omni(Plant):
    """Three-wheel omnidirectional robot: q' = Rot(theta) (B^T)^{-1} R w.

    Three-wheel omnidirectional robot: q' = Rot(theta) (B^T)^{-1} R w
    (Lindemann, Maity, Baras, Dimarogonas, CDC 2018; ``vehicles.Omni``). ``R`` wheel
    radius, ``L`` body radius, metres.
    """

    name: str = "omni"
    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("w1", "w2", "w3")
    R: float = 0.02
    L: float = 0.2
    _model: vehicles.Omni = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_model", vehicles.Omni(self.R, self.L))

    @property
    def vehicle(self) -> VehicleModel:
        """The vehicle model (``stlplan.dynamics.vehicles``) this plant simulates."""
        return self._model

    def wheels(self, theta: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Return the wheel speeds (..., 3) that give a world-frame velocity (..., 3).

        Wheel speeds (..., 3) that give the world-frame velocity (..., 3) =
        (x', y', theta') at heading ``theta`` (``vehicles.Omni.wheels``).
        """
        return self._model.wheels(theta, velocity)


@dataclass(frozen=True)
class DoubleIntegrator(Plant):
    """x'' = ax, y'' = ay (states x, y, vx, vy; ``vehicles.DoubleIntegrator``)."""

    name: str = "double_integrator"
    state_names: tuple[str, ...] = ("x", "y", "vx", "vy")
    input_names: tuple[str, ...] = ("ax", "ay")
    disturbed: tuple[int, ...] = (2, 3)

    @property
    def vehicle(self) -> VehicleModel:
        """The vehicle model (``stlplan.dynamics.vehicles``) this plant simulates."""
        return _DOUBLE


@dataclass(frozen=True)
class SingleIntegrator(Plant):
    """The single integrator p' = v (``vehicles.SingleIntegrator``).

    p' = v (states x, y; inputs vx, vy in m/s; ``vehicles.SingleIntegrator``): the
    kinematic follower of ``single_integrator`` agents in ``stlplan coordinate``.
    """

    name: str = "single_integrator"
    state_names: tuple[str, ...] = ("x", "y")
    input_names: tuple[str, ...] = ("vx", "vy")
    disturbed: tuple[int, ...] = (0, 1)

    @property
    def vehicle(self) -> VehicleModel:
        """The vehicle model (``stlplan.dynamics.vehicles``) this plant simulates."""
        return _SINGLE


_UNICYCLE = vehicles.Unicycle()
_DOUBLE = vehicles.DoubleIntegrator(2)
_SINGLE = vehicles.SingleIntegrator(2)


def _bounds(bounds) -> tuple[float, ...] | None:
    return None if bounds is None else tuple(float(b) for b in bounds)


def unicycle(input_bounds=None) -> Unicycle:
    """Build a unicycle; ``input_bounds`` = (|v| max m/s, |omega| max rad/s) or None."""
    return Unicycle(input_bounds=_bounds(input_bounds))


def omni(R: float = 0.02, L: float = 0.2, input_bounds=None) -> Omni:
    """Build the seed's omnidirectional robot (R, L in metres; wheel-speed bounds rad/s)."""
    return Omni(R=float(R), L=float(L), input_bounds=_bounds(input_bounds))


def double_integrator(input_bounds=None) -> DoubleIntegrator:
    """Build a planar double integrator; ``input_bounds`` = (|ax|, |ay|) max in m/s^2."""
    return DoubleIntegrator(input_bounds=_bounds(input_bounds))


PLANTS: dict[str, Callable[..., Plant]] = {
    "unicycle": unicycle,
    "omni": omni,
    "double_integrator": double_integrator,
}


def make_plant(name: str, **params) -> Plant:
    """Build the plant ``name`` with ``params``.

    Parameters
    ----------
    name : str
        A key of ``PLANTS``.
    **params
        The plant's keyword parameters, e.g. ``R``, ``L`` (m) of ``omni`` or
        ``input_bounds``.

    Returns
    -------
    Plant
        The simulated plant (its equations from ``stlplan.dynamics.vehicles``).

    Raises
    ------
    StlplanError
        For an unknown name (listing the known plants) or parameter.
    """
    factory = PLANTS.get(name)
    if factory is None:
        raise StlplanError(f"unknown plant {name!r}; known plants: {', '.join(PLANTS)}")
    try:
        return factory(**params)
    except TypeError as exc:
        raise StlplanError(f"plant {name}: {exc}") from None
