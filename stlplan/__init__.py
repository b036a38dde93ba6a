"""stlplan: plans that provably satisfy timed temporal logic missions.

The Python API mirrors the ``stlplan`` command:

>>> import stlplan
>>> f = stlplan.parse_formula("G[0,2] x >= 0")
>>> stlplan.robustness(f, stlplan.Trace.from_arrays(dt=1, x=[1, 2, 0.5]))
0.5
"""

__version__ = "0.1.0"

#: names imported on first use (PEP 562), so that ``import stlplan`` (and the ``stlplan``
#: command's start, where a Ctrl-C must not meet half-done imports) stays cheap: even
#: the errors, whose ``Loc`` is a dataclass (``dataclasses`` imports ``inspect``, 15 ms,
#: a sixth of ``stlplan --help``)
_LAZY = {**dict.fromkeys(("SpecError", "SpecSyntaxError", "StlplanError", "TraceError"),
                         "stlplan.errors"),
         **dict.fromkeys(("Dialect", "Policy", "Result", "Trace", "Verdict", "evaluate",
                          "horizon_steps", "horizon_time", "nnf", "parse_formula",
                          "robustify", "robustness", "robustness_signal", "to_text"),
                         "stlplan.logic"),
         "load_mission": "stlplan.mission.loader", "plan": "stlplan.backends",
         "track": "stlplan.control.track", "Status": "stlplan.status",
         **dict.fromkeys(("TrackOptions", "SimulateOptions"), "stlplan.control.track"),
         **dict.fromkeys(("PlanOptions", "plan_with"), "stlplan.backends"),
         **dict.fromkeys(("simulate_formation", "FormationResult"), "stlplan.control.formation"),
         **dict.fromkeys(("follow_mission", "FollowResult"), "stlplan.control.follow_command"),
         **dict.fromkeys(("plan_bernstein", "BernsteinOptions"), "stlplan.smooth.planner"),
         **dict.fromkeys(("refine", "RefineOptions"), "stlplan.smooth.nlp"),
         **dict.fromkeys(("plan_team", "TeamOptions"), "stlplan.smooth.teams"),
         **dict.fromkeys(("Engine", "JobResult"), "stlplan.campaign.engine"),
         **dict.fromkeys(("falsify", "TrackLoop", "VerifyLoop", "CoopLoop"),
                         "stlplan.campaign.falsify"),
         **dict.fromkeys(("load_campaign", "loads_campaign"), "stlplan.campaign.campaign_file"),
         **dict.fromkeys(("vehicle_model", "VehicleModel"), "stlplan.dynamics.vehicles"),
         "run_campaign": "stlplan.campaign.sweep"}

__all__ = list(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'stlplan' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
