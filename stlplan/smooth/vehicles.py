"""Nonlinear vehicle models for the smooth planner, written once for numpy and casadi.

Each model's right-hand side ``x' = f(x, u)`` is one Python function of the state and
input *rows* and of a math module (``numpy`` or ``casadi``), so the NLP
(``stlplan.smooth.nlp``, casadi expressions) and the independent check (scipy's
``solve_ivp`` on numpy arrays) integrate literally the same equations.

Models (state names are those of ``stlplan.dynamics.models``, so a mission's bounds and
formulas name them):

* ``unicycle`` -- the seeds' car (Zhou, Maity, Baras, ECC 2015; seed 002):
  x' = v cos(theta), y' = v sin(theta), theta' = omega; inputs v (m per time unit),
  omega (rad per time unit), bounded by the agent's ``input`` lines.
* ``fixed_wing`` -- the seeds' UAV at constant airspeed (Cichella, Kaminer et al.,
  "Optimal planning strategies for multiple UAV missions"; seed 000):
  x' = V cos(theta), y' = V sin(theta), theta' = omega, |omega| <= max_turn_rate.
* ``quadrotor_hover`` -- the quadrotor of Zhou, Maity, Baras 2015 without the
  small-angle linearisation: u' = (F/m) cos(phi) sin(theta), v' = -(F/m) sin(phi),
  w' = (F/m) cos(phi) cos(theta) - g, p' = M1/Ix, q' = M2/Iy (at hover F = m g this
  linearises to the matrices of ``stlplan.dynamics.models._quadrotor``).
* ``single_integrator`` / ``double_integrator`` -- linear, so that a team may mix them.

The AUV of the formation issue (``stlplan.dynamics.auv``, helper D's model with
side-slip) goes into ``VEHICLES`` the same way: a ``Vehicle`` whose ``rhs`` is written
with ``m.sin``/``m.cos`` (its ``abs`` damping needs ``m.fabs``, which casadi has).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlplan.errors import StlplanError

#: rhs(x, u, params, m) -> list of the n state derivatives; m is numpy or casadi
Rhs = Callable[[Sequence[Any], Sequence[Any], Mapping[str, float], Any], list]


@dataclass(frozen=True)
class Vehicle:
    """A nonlinear model x' = f(x, u): state and input names, parameters, the rhs."""

    model: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    params: Mapping[str, float]
    rhs: Rhs
    #: bounds the model itself imposes (besides the mission's): name -> (lo, hi)
    builtin_bounds: Mapping[str, tuple[float, float]]

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """numpy: states (n, ...) and inputs (m, ...) -> derivatives (n, ...)."""
        return np.array(self.rhs(x, u, self.params, np), dtype=float)

    def f_casadi(self, x: Any, u: Any) -> Any:
        """casadi: column (n, 1) and (m, 1) expressions -> (n, 1) expression."""
        import casadi
        return casadi.vertcat(*self.rhs([x[i] for i in range(len(self.states))],
                                        [u[i] for i in range(len(self.inputs))],
                                        self.params, casadi))


def _unicycle(x, u, p, m) -> list:
    return [u[0] * m.cos(x[2]), u[0] * m.sin(x[2]), u[1]]


def _fixed_wing(x, u, p, m) -> list:
    V = p["speed"]
    return [V * m.cos(x[2]), V * m.sin(x[2]), u[0]]


def _quadrotor(x, u, p, m) -> list:
    g, mass = p["g"], p["mass"]
    phi, theta = x[3], x[4]
    acc = u[0] / mass
    return [x[5], x[6], x[7], x[8], x[9],
            acc * m.cos(phi) * m.sin(theta), -acc * m.sin(phi),
            acc * m.cos(phi) * m.cos(theta) - g, u[1] / p["Ix"], u[2] / p["Iy"]]


def _integrator(order: int, d: int) -> Rhs:
    def rhs(x, u, p, m) -> list:
        return list(u[:d]) if order == 1 else [*x[d:2 * d], *u[:d]]
    return rhs


def vehicle(model: str, params: Mapping[str, Any], states: Sequence[str],
            inputs: Sequence[str]) -> Vehicle:
    """The nonlinear model of a mission agent's ``model`` (with its resolved ``params``
    and the signature's state and input names); StlplanError for a model the smooth
    planner has no nonlinear equations for."""
    p = {k: float(v) for k, v in params.items() if isinstance(v, (int, float))}
    states, inputs = tuple(states), tuple(inputs)
    if model == "unicycle":
        return Vehicle(model, states, inputs, p, _unicycle, {})
    if model == "fixed_wing":
        w = p["max_turn_rate"]
        return Vehicle(model, states, inputs, p, _fixed_wing, {"omega": (-w, w)})
    if model == "quadrotor_hover":
        return Vehicle(model, states, inputs, p, _quadrotor, {})
    if model in ("single_integrator", "double_integrator"):
        order = 1 if model == "single_integrator" else 2
        return Vehicle(model, states, inputs, p, _integrator(order, len(inputs)), {})
    raise StlplanError(f"the smooth planner has no nonlinear model for {model!r}; it plans "
                       f"{', '.join(VEHICLES)}")


#: the models ``vehicle`` knows (the AUV joins here, see the module docstring)
VEHICLES = ("unicycle", "fixed_wing", "quadrotor_hover", "single_integrator",
            "double_integrator")


def agent_vehicle(agent) -> Vehicle:
    """The nonlinear model of a mission ``Agent``."""
    return vehicle(agent.model, agent.params, agent.states, agent.inputs)
