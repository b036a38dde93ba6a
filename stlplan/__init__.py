"""stlplan: plans that provably satisfy timed temporal logic missions.

The Python API mirrors the ``stlplan`` command:

>>> import stlplan
>>> f = stlplan.parse_formula("G[0,2] x >= 0")
>>> stlplan.robustness(f, stlplan.Trace.from_arrays(dt=1, x=[1, 2, 0.5]))
0.5
"""

from stlplan.errors import SpecError, SpecSyntaxError, StlplanError, TraceError
from stlplan.logic import (Dialect, Policy, Result, Trace, Verdict, evaluate, horizon_steps,
                           horizon_time, nnf, parse_formula, robustify, robustness,
                           robustness_signal, to_text)

__version__ = "0.1.0"

__all__ = ["Dialect", "Policy", "Result", "SpecError", "SpecSyntaxError", "StlplanError", "Trace",
           "TraceError", "Verdict", "evaluate", "horizon_steps", "horizon_time", "nnf",
           "parse_formula", "robustify", "robustness", "robustness_signal", "to_text",
           "load_mission", "plan", "track"]


def __getattr__(name: str):
    # The mission loader and the planners pull in shapely and the solvers: import them
    # only when asked for.
    if name == "load_mission":
        from stlplan.mission.loader import load_mission as value
    elif name == "plan":
        from stlplan.backends import plan as value
    elif name == "track":
        from stlplan.control.track import track as value
    else:
        raise AttributeError(name)
    return value
