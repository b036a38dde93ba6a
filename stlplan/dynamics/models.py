"""The dynamics models a mission may name, with their parameters, states and inputs.

This is what the mission loader validates against: an agent's model name, its
parameters (with defaults), and the state and input names its bounds and formulas
may use. Matrices and discretisation are built from the same entries by the MILP
backend. State names double as trace columns (``<agent>.<state>``); the first two
states of every model are the planar position ``x``, ``y`` (metres).
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable, Mapping

import numpy as np

from stlplan.dynamics.auv import INPUTS as AUV_INPUTS
from stlplan.dynamics.auv import REMUS as AUV_DEFAULTS
from stlplan.dynamics.auv import STATES as AUV_STATES
from stlplan.dynamics.rigid_body import DEFAULTS as RIGID_DEFAULTS
from stlplan.dynamics.rigid_body import INPUTS as RIGID_INPUTS
from stlplan.dynamics.rigid_body import STATES as RIGID_STATES
from stlplan.dynamics.vehicles import DoubleIntegrator, Quadrotor, SingleIntegrator, Unicycle
from stlplan.errors import SpecError

ParamValue = float | tuple  # a number, or a matrix as nested tuples


@dataclass(frozen=True)
class Signature:
    """States, inputs and named constants (usable in bounds) of a parameterised model."""

    states: tuple[str, ...]
    inputs: tuple[str, ...]
    constants: Mapping[str, float]


Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, bool]   # A, B, c, discrete?


@dataclass(frozen=True)
class ModelSpec:
    """A model family: parameters with defaults, its signature, and its matrices.

    For models that are linear or linearised, the matrices of x' = A x + B u + c, or of
    x[k+1] = A x[k] + B u[k] + c when the last element is True.
    """

    name: str
    doc: str
    defaults: Mapping[str, ParamValue | None]   # None: the parameter is required
    signature: Callable[[Mapping[str, ParamValue]], Signature]
    matrices: Callable[[Mapping[str, ParamValue]], Matrices] | None = None
    positive: tuple[str, ...] = ()           # parameters that must be > 0
    #: a nonlinear model's linearisations about operating points: [(heading, A, B, c)]
    linearisations: Callable[[Mapping[str, ParamValue]], list] | None = None
    integer: tuple[str, ...] = ()            # parameters that must be whole numbers
    flags: tuple[str, ...] = ()              # parameters that must be 0 or 1 (no / yes)


def _scalar(p: Mapping[str, ParamValue], key: str) -> float:
    """Return parameter ``key`` of ``p``, a number.

    ``resolve_model`` checked that the model's scalar parameters are numbers, not
    matrices.
    """
    v = p[key]
    assert not isinstance(v, tuple), f"parameter {key} is a matrix"
    return float(v)


def _dim(p: Mapping[str, ParamValue]) -> int:
    d = p["dim"]
    if d not in (2, 3):
        raise SpecError(f"dim must be 2 or 3, got {d!r}")
    return int(d)


def _axes(d: int) -> tuple[str, ...]:
    return ("x", "y", "z")[:d]


def _integrator(p: Mapping[str, ParamValue], order: int) -> Matrices:
    model = (SingleIntegrator if order == 1 else DoubleIntegrator)(_dim(p))
    A, B = model.matrices()
    return A, B, np.zeros(A.shape[0]), False


def _quadrotor(p: Mapping[str, ParamValue]) -> Matrices:
    """Return the quadrotor's linearisation about hover (``vehicles.Quadrotor.hover``)."""
    A, B, c = Quadrotor(_scalar(p, "mass"), _scalar(p, "Ix"), _scalar(p, "Iy"),
                        _scalar(p, "g")).hover()
    return A, B, c, False


def _unicycle(p: Mapping[str, ParamValue]) -> list:
    """Linearise the unicycle (``vehicles.Unicycle``) about each of 2 H headings.

    The headings theta_h = 2 pi k / H, k = -H .. H-1 (two turns, so a plan may unwind through 0) at
    the forward speed v_h = ``speed`` (Zhou, Maity, Baras 2015, the car model):
    x' = cos(th) v - v_h sin(th) (theta - th), y' = sin(th) v + v_h cos(th)
    (theta - th). The MILP picks one linearisation per step by a binary.
    """
    H, v = int(_scalar(p, "headings")), _scalar(p, "speed")
    return [(th, *Unicycle().linearise(th, v))
            for th in (2 * np.pi * k / H for k in range(-H, H))]


def _lti_matrices(p: Mapping[str, ParamValue]) -> Matrices:
    A, B = np.array(p["A"], dtype=float), np.array(p["B"], dtype=float)
    return A, B, np.zeros(A.shape[0]), p["discrete"] == 1


def _lti(p: Mapping[str, ParamValue]) -> Signature:
    try:
        A = np.array(p["A"], dtype=float)
        B = np.array(p["B"], dtype=float)
    except (ValueError, TypeError):
        raise SpecError("A and B must be matrices of numbers, e.g. A = [[0, 1], [0, 0]]") from None
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 2:
        raise SpecError(f"A must be a square matrix of size >= 2, got shape {A.shape}")
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise SpecError(f"B must have {A.shape[0]} rows like A, got shape {B.shape}")
    n, m = A.shape[0], B.shape[1]
    return Signature(("x", "y", *(f"s{i}" for i in range(2, n))),
                     tuple(f"u{i}" for i in range(m)), {})


MODELS: dict[str, ModelSpec] = {m.name: m for m in [
    ModelSpec("single_integrator", "p' = u, in dim 2 or 3", {"dim": 2},
              lambda p: Signature(_axes(_dim(p)), tuple(f"v{a}" for a in _axes(_dim(p))), {}),
              lambda p: _integrator(p, 1)),
    ModelSpec("double_integrator", "p'' = u, in dim 2 or 3", {"dim": 2},
              lambda p: Signature(_axes(_dim(p)) + tuple(f"v{a}" for a in _axes(_dim(p))),
                                  tuple(f"a{a}" for a in _axes(_dim(p))), {}),
              lambda p: _integrator(p, 2)),
    ModelSpec("quadrotor_hover",
              "quadrotor linearised about hover (Zhou, Maity, Baras 2015): 10 states, "
              "inputs thrust, M1, M2", {"mass": 1.0, "Ix": 0.01, "Iy": 0.01, "g": 9.81},
              lambda p: Signature(("x", "y", "z", "phi", "theta", "u", "v", "w", "p", "q"),
                                  ("thrust", "M1", "M2"),
                                  {"weight": _scalar(p, "mass") * _scalar(p, "g")}),
              _quadrotor, positive=("mass", "Ix", "Iy", "g")),
    ModelSpec("unicycle", "unicycle / car; the MILP linearises it about `headings` discrete "
              "headings at forward speed `speed`", {"headings": 8, "speed": 1.0},
              lambda p: Signature(("x", "y", "theta"), ("v", "omega"), {}),
              positive=("headings", "speed"), integer=("headings",),
              linearisations=_unicycle),
    ModelSpec("omni", "three-wheel omnidirectional robot, wheel radius R, body radius L "
              "(Lindemann et al. 2018)", {"R": 0.02, "L": 0.2},
              lambda p: Signature(("x", "y", "theta"), ("w1", "w2", "w3"), {}),
              positive=("R", "L")),
    ModelSpec("fixed_wing", "fixed-wing UAV at constant airspeed `speed` with turn rate "
              "|omega| <= `max_turn_rate` (Cichella, Kaminer et al.); planned by the "
              "smooth backend (stlplan.smooth.vehicles)", {"speed": 1.0, "max_turn_rate": 0.5},
              lambda p: Signature(("x", "y", "theta"), ("omega",), {}),
              positive=("speed", "max_turn_rate")),
    ModelSpec("auv", "underactuated AUV with side-slip (seed 003; Prestero's REMUS "
              "defaults, stlplan.dynamics.auv): simulated by `stlplan follow`, not planned",
              dict(AUV_DEFAULTS),
              lambda p: Signature(AUV_STATES, AUV_INPUTS, {}), positive=("m_u", "m_v", "m_r")),
    ModelSpec("rigid_body", "rigid body rotating in place (unit quaternion q0..q3, body "
              "rate wx, wy, wz, principal inertia Jx, Jy, Jz; stlplan.dynamics.rigid_body): "
              "attitude consensus by `stlplan formation` (`formation attitude`), not planned",
              dict(RIGID_DEFAULTS), lambda p: Signature(RIGID_STATES, RIGID_INPUTS, {}),
              positive=("Jx", "Jy", "Jz")),
    ModelSpec("lti", "x' = A x + B u with user matrices (x[k+1] = A x[k] + B u[k] with "
              "discrete = 1); states x, y, s2, ..., inputs u0, ...",
              {"A": None, "B": None, "discrete": 0}, _lti, _lti_matrices, flags=("discrete",)),
]}


def resolve_model(name: str, params: Mapping[str, ParamValue]) -> tuple[dict, Signature]:
    """Check ``params`` against model ``name``; return (all parameters, signature).

    Parameters
    ----------
    name : str
        A key of ``MODELS``.
    params : mapping of str to number or matrix
        The parameters the mission gives (units in the vehicle's ``units``).

    Returns
    -------
    tuple of (dict, Signature)
        Every parameter (the given ones, the rest at their defaults) and the model's
        state and input names.

    Raises
    ------
    SpecError
        For an unknown model or parameter, a value of the wrong kind or range, or a
        missing required parameter (without a location; the loader adds it).
    """
    spec = MODELS.get(name)
    if spec is None:
        raise SpecError(f"unknown dynamics model {name!r}; known models: {', '.join(MODELS)}")
    for key, value in params.items():
        if key not in spec.defaults:
            known = ", ".join(spec.defaults) or "none"
            raise SpecError(f"model {name} has no parameter {key!r} (its parameters: {known})")
        default = spec.defaults[key]
        if isinstance(default, (int, float)) and not isinstance(value, (int, float)):
            raise SpecError(f"parameter {key} of {name} must be a number")
        if isinstance(value, (int, float)):
            if not np.isfinite(value):
                raise SpecError(f"parameter {key} of {name} must be finite")
            if key in spec.positive and value <= 0:
                raise SpecError(f"parameter {key} of {name} must be positive")
            if key in spec.integer and value != int(value):
                raise SpecError(f"parameter {key} of {name} must be a whole number")
            if key in spec.flags and value not in (0, 1):
                raise SpecError(f"parameter {key!r} of {name} must be 0 (no) or 1 (yes), "
                                f"got {value:g}")
    missing = [k for k, v in spec.defaults.items() if v is None and k not in params]
    if missing:
        raise SpecError(f"model {name} needs parameter(s) {', '.join(missing)}")
    full = {k: v for k, v in {**spec.defaults, **params}.items() if v is not None}
    return full, spec.signature(full)
