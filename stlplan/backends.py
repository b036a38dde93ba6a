"""Planning backends behind one function: ``plan(mission, backend=...) -> Plan``.

A backend is chosen by name (the mission's ``option backend``, else ``milp``); each
takes a Mission and returns a Plan whose robustness the monitor has re-checked.
"""

from __future__ import annotations

from stlplan.errors import StlplanError
from stlplan.mission.model import Mission
from stlplan.results import Plan

BACKENDS = ("milp",)


def plan(mission: Mission, backend: str | None = None, *, solver: str | None = None,
         margin: float | None = None, time_limit: float | None = None,
         gap: float | None = None, threads: int | None = None, verbose: bool = False,
         write_model: str | None = None, intersample: bool | None = None) -> Plan:
    """Plan ``mission``.

    ``solver`` is ``scip`` (default) or ``highs``; ``margin`` the robustness the plan
    must reach (default: the mission's ``option margin``, else 1e-3); ``time_limit`` in
    seconds; ``gap`` the relative optimality gap at which to stop; ``write_model`` a
    .mps or .lp path to save the MILP to; ``intersample`` (default: the mission's
    ``option intersample``, else on) keeps the segments between samples out of obstacles.
    """
    backend = backend or str(mission.options.get("backend", "milp"))
    if backend == "milp":
        from stlplan.milp.planner import MilpOptions, plan_milp
        return plan_milp(mission, MilpOptions(
            solver=solver or str(mission.options.get("solver", "scip")), margin=margin,
            time_limit=time_limit if time_limit is not None else mission.options.get("time_limit"),
            gap=gap, threads=threads, verbose=verbose, write_model=write_model,
            intersample=intersample if intersample is not None
            else mission.options.get("intersample", "on") == "on"))
    if backend == "automata":
        raise StlplanError("the automata backend is not in this version yet; use --backend milp")
    raise StlplanError(f"unknown backend {backend!r}; expected one of: milp, automata")
