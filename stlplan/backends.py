"""Planning backends behind one function: ``plan(mission, backend=...) -> Plan``.

A backend is chosen by name (the mission's ``option backend``, else ``milp``); each
takes a Mission and returns a Plan whose robustness the monitor has re-checked.
"""

from __future__ import annotations

from dataclasses import replace

from stlplan.errors import StlplanError
from stlplan.logic.rewrite import promise, robustify
from stlplan.logic.robustness import robustness
from stlplan.milp.solvers import Progress
from stlplan.mission.model import Mission
from stlplan.results import Plan

BACKENDS = ("milp", "automata")


def plan(mission: Mission, backend: str | None = None, *, solver: str | None = None,
         margin: float | None = None, time_limit: float | None = None,
         gap: float | None = None, threads: int | None = None, verbose: bool = False,
         write_model: str | None = None, intersample: bool | None = None,
         epsilon: float | None = None, cell: float | None = None,
         neighbours: int | None = None, progress: Progress | None = None,
         seed: int | None = None, max_model_size: float | None = None,
         max_states: float | None = None) -> Plan:
    """Plan ``mission``.

    ``solver`` is ``scip`` (default) or ``highs``; ``margin`` the robustness the plan
    must reach (default: the mission's ``option margin``, else 1e-3); ``time_limit`` in
    seconds; ``gap`` the relative optimality gap at which to stop; ``write_model`` a
    .mps or .lp path to save the MILP to; ``intersample`` (default: the mission's
    ``option intersample``, else on) keeps the segments between samples out of obstacles.
    ``epsilon`` (metres) plans for the epsilon-robust formula: every trajectory whose
    positions stay within ``epsilon`` of the plan's satisfies the original formula (the
    formula planned for is ``robustify(formula, epsilon)``, and the plan's robustness is
    still the monitor's against the original). ``cell`` (metres) and ``neighbours`` (4 or 8) set
    the automata backend's grid (default: the mission's options, else 1 and 4).
    ``progress(elapsed_s, incumbent, bound, gap)`` is called during a MILP solve;
    ``seed`` is the MILP solver's random seed (run times vary with it, optima do not).
    ``max_model_size`` (matrix nonzeros; default the mission's ``option
    max_model_size``, else 1e7): a larger MILP is refused before it is built;
    ``max_states`` the same for the automata search, in (cell, sample) states
    (default ``stlplan.automata.planner.MAX_STATES``).
    """
    if epsilon:
        return _stamped(mission, _plan_robust(
            mission, epsilon, backend, solver=solver, margin=margin, time_limit=time_limit,
            gap=gap, threads=threads, verbose=verbose, write_model=write_model,
            intersample=intersample, cell=cell, neighbours=neighbours, progress=progress,
            seed=seed, max_model_size=max_model_size, max_states=max_states))
    backend = backend or str(mission.options.get("backend", "milp"))
    if backend == "milp":
        from stlplan.milp.planner import MilpOptions, plan_milp
        return _stamped(mission, plan_milp(mission, MilpOptions(
            solver=solver or str(mission.options.get("solver", "scip")), margin=margin,
            time_limit=time_limit if time_limit is not None else mission.options.get("time_limit"),
            gap=gap, threads=threads, verbose=verbose, write_model=write_model,
            intersample=intersample if intersample is not None
            else mission.options.get("intersample", "on") == "on", progress=progress,
            seed=seed, max_model_size=max_model_size)))
    if backend == "automata":
        from stlplan.automata.planner import AutomataOptions, plan_automata
        return _stamped(mission, plan_automata(mission, AutomataOptions(
            cell=float(cell if cell is not None else mission.options.get("cell", 1.0)),
            neighbours=int(neighbours if neighbours is not None
                           else mission.options.get("neighbours", 4)),
            time_limit=time_limit, max_states=max_states)))
    raise StlplanError(f"unknown backend {backend!r}; expected one of: milp, automata")


def _stamped(mission: Mission, p: Plan) -> Plan:
    """``p`` carrying the fingerprint of ``mission`` (the mission the caller asked for,
    not a robustified or otherwise rewritten one), so that verify and track can refuse
    it for another mission."""
    from stlplan.mission.fingerprint import fingerprint
    return replace(p, fingerprint=fingerprint(mission))


def _plan_robust(mission: Mission, epsilon: float, backend: str | None, **kw) -> Plan:
    robust = replace(mission, requirements=tuple(
        replace(r, formula=robustify(r.formula, epsilon)) for r in mission.requirements))
    p = plan(robust, backend, **kw)
    if not p.trajectories:
        return p
    rho = robustness(mission.formula, p.trace(), mission.regions)
    if p.robustness is not None and p.robustness < robustness(robust.formula, p.trace(),
                                                              robust.regions):
        # the backend judged the plan below its monitor value (an input bound the
        # automata refinement breaks): keep that judgement, never report it satisfied
        rho = min(rho, p.robustness)
    return replace(p, robustness=rho, notes=p.notes + (
        f"planned for the {epsilon:g}-robust formula (robustness {p.robustness:.6g}); the "
        "robustness reported is against the original formula",
        promise(mission.formula, epsilon)))
