"""Planning backends behind one function: ``plan(mission, backend=...) -> Plan``.

A backend is chosen by name (the mission's ``option backend``, else ``milp``); each
takes a Mission and returns a Plan whose robustness the monitor has re-checked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

from stlplan.errors import StlplanError

if TYPE_CHECKING:       # the registry is read by `stlplan --help`: no heavy imports here
    from stlplan.milp.solvers import Progress
    from stlplan.mission.model import Mission
    from stlplan.results import Plan


@dataclass(frozen=True)
class PlanOptions:
    """Every option of the plan stage, as the caller gave it.

    None means not given: the mission's ``option`` or the backend's default applies,
    resolved once by the backend. One field per ``stlplan plan`` flag; ``progress``,
    ``verbose`` and ``epsilon`` are taken by every backend, any other field only by the
    backends whose ``Planner.options`` name it (``PLANNERS``).

    Parameters
    ----------
    solver : str, optional
        MILP solver, ``"scip"`` (default) or ``"highs"`` (milp, bernstein).
    margin : float, optional
        Robustness the plan must reach (atom units; default the mission's ``option
        margin``, else 1e-3) (milp, bernstein).
    time_limit : float, optional
        Wall-clock limit of the solve (s); default the mission's ``option time_limit``.
    gap : float, optional
        Relative optimality gap at which to stop (milp, bernstein).
    threads : int, optional
        Solver threads (milp, bernstein).
    verbose : bool, default False
        Print the solver's log.
    write_model : str, optional
        A ``.mps`` or ``.lp`` path to save the MILP to (milp).
    intersample : bool, optional
        Keep the segments between samples out of obstacles (milp; default the mission's
        ``option intersample``, else on).
    epsilon : float, optional
        Tube radius (metres): plan for ``robustify(formula, epsilon)``, so every
        trajectory whose positions stay within ``epsilon`` of the plan's satisfies the
        formula; the plan's robustness is still the monitor's against the original.
    cell : float, optional
        Grid cell side (metres) of the automata backend (default the mission's
        ``option cell``, else 1).
    neighbours : int, optional
        Grid moves of the automata backend, 4 or 8 (default the mission's option, else 4).
    progress : callable, optional
        ``progress(elapsed_s, incumbent, bound, gap)``, called during a MILP solve.
    solver_seed : int, optional
        The MILP solver's random seed (run times vary with it, optima do not).
    max_model_size : float, optional
        Largest MILP (matrix nonzeros) built; default the mission's ``option
        max_model_size``, else 1e7 (milp).
    max_states : float, optional
        Largest automata search, in (cell, sample) states (default
        ``stlplan.automata.planner.MAX_STATES``).
    avoidance : str, optional
        MILP obstacle avoidance, ``"auto"``, ``"eager"`` or ``"lazy"`` (default the
        mission's ``option avoidance``, else auto).
    diagnosis_time : float, optional
        Budget (s) of the whole diagnosis of an infeasible MILP (default the mission's
        ``option diagnosis_time``, else 30).
    degree : int, optional
        Bezier degree per segment (bernstein; default 5).
    segments : int, optional
        Bezier segments (bernstein; default one per 1-2 time units).
    refine : str, optional
        ``"none"`` or ``"nonlinear"``: the NLP on the vehicle's model after the Bezier
        MILP (bernstein; ``stlplan.smooth.nlp``).
    """

    solver: str | None = None
    margin: float | None = None
    time_limit: float | None = None
    gap: float | None = None
    threads: int | None = None
    verbose: bool = False
    write_model: str | None = None
    intersample: bool | None = None
    epsilon: float | None = None
    cell: float | None = None
    neighbours: int | None = None
    progress: Progress | None = None
    solver_seed: int | None = None
    max_model_size: float | None = None
    max_states: float | None = None
    avoidance: str | None = None
    diagnosis_time: float | None = None
    degree: int | None = None
    segments: int | None = None
    refine: str | None = None

    def given(self) -> frozenset[str]:
        """Return the names of the options the caller set (not their defaults).

        A value differing from the field's default is given: ``intersample=False``
        (``--no-intersample``) and ``gap=0`` are given (``0 == False``), ``verbose=False``
        is not.

        Returns
        -------
        frozenset of str
            Field names.
        """
        return frozenset(f.name for f in fields(self)
                         if getattr(self, f.name) is not None
                         and getattr(self, f.name) is not f.default)


@dataclass(frozen=True)
class Planner:
    """A planning backend, as registered in ``PLANNERS``.

    The CLI's ``--backend`` choices, the mission loader's ``option backend`` values and
    ``doctor`` all come from ``PLANNERS``.

    Parameters
    ----------
    name : str
        The backend's name (``--backend``).
    summary : str
        One line on what it plans and how.
    options : frozenset of str
        The ``PlanOptions`` fields it uses; any other option given is an error, not
        silently dropped.
    run : callable
        ``run(mission, options) -> Plan``.
    """

    name: str
    summary: str
    options: frozenset[str]
    run: Callable[[Mission, PlanOptions], Plan]

    def plan(self, mission: Mission, options: PlanOptions) -> Plan:
        """Plan ``mission`` after checking that every option given is one this backend uses.

        Parameters
        ----------
        mission : Mission
            The loaded mission.
        options : PlanOptions
            The caller's options.

        Returns
        -------
        Plan
            The backend's plan.

        Raises
        ------
        StlplanError
            If an option this backend does not use was given (naming its flag).
        """
        unused = sorted(options.given() - self.options - _EVERY_BACKEND)
        if unused:
            flags = ", ".join("--no-intersample" if n == "intersample" and not
                              options.intersample else "--" + n.replace("_", "-")
                              for n in unused)
            raise StlplanError(
                f"{flags} {'is not an option' if len(unused) == 1 else 'are not options'} "
                f"of the {self.name} backend (it takes: "
                + ", ".join("--" + n.replace("_", "-") for n in sorted(self.options)) + ")")
        return self.run(mission, options)


#: options every backend takes: reporting, and the epsilon-robust rewrite (done here)
_EVERY_BACKEND = frozenset({"progress", "verbose", "epsilon"})


def _solver(given: str | None, mission: Mission) -> str:
    """Resolve the solver: the caller's, else the mission's ``option solver``, else the default."""
    from stlplan.milp.registry import DEFAULT_SOLVER
    return given or str(mission.options.get("solver", DEFAULT_SOLVER))


def _time_limit(given: float | None, mission: Mission) -> float | None:
    """Resolve the time limit (s): the caller's, else the mission's ``option time_limit``."""
    if given is not None:
        return given
    value = mission.options.get("time_limit")
    return None if value is None else float(value)


def _run_milp(mission: Mission, o: PlanOptions) -> Plan:
    from stlplan.milp.planner import MilpOptions, plan_milp
    return plan_milp(mission, MilpOptions(
        solver=_solver(o.solver, mission), margin=o.margin,
        time_limit=_time_limit(o.time_limit, mission),
        gap=o.gap, threads=o.threads, verbose=o.verbose, write_model=o.write_model,
        intersample=o.intersample if o.intersample is not None
        else mission.options.get("intersample", "on") == "on", progress=o.progress,
        seed=o.solver_seed, max_model_size=o.max_model_size, avoidance=o.avoidance,
        diagnosis_time=o.diagnosis_time))


def _run_automata(mission: Mission, o: PlanOptions) -> Plan:
    from stlplan.automata.planner import AutomataOptions, plan_automata
    return plan_automata(mission, AutomataOptions(
        cell=float(o.cell if o.cell is not None else mission.options.get("cell", 1.0)),
        neighbours=int(o.neighbours if o.neighbours is not None
                       else mission.options.get("neighbours", 4)),
        time_limit=_time_limit(o.time_limit, mission), max_states=o.max_states))


def _run_bernstein(mission: Mission, o: PlanOptions) -> Plan:
    return _plan_bernstein(mission, o.degree, o.segments, o.refine, solver=o.solver,
                           margin=o.margin, time_limit=o.time_limit, gap=o.gap,
                           threads=o.threads, verbose=o.verbose)


PLANNERS: dict[str, Planner] = {p.name: p for p in (
    Planner("milp", "big-M MILP over sampled linear dynamics: integrators, quadrotor_hover, "
            "lti, the unicycle by headings (SCIP or HiGHS)",
            frozenset({"solver", "margin", "time_limit", "gap", "threads", "write_model",
                       "intersample", "solver_seed", "max_model_size", "avoidance",
                       "diagnosis_time"}), _run_milp),
    Planner("automata", "MITL -> timed automata, least-time path on a grid (one "
            "unicycle / single integrator, regions)",
            frozenset({"cell", "neighbours", "time_limit", "max_states"}), _run_automata),
    Planner("bernstein", "piecewise Bezier curves (planar integrators, unicycles, cars, "
            "fixed-wing), continuous-time STL by convex hulls (MILP), NLP refinement on the "
            "nonlinear model (IPOPT)",
            frozenset({"solver", "margin", "time_limit", "gap", "threads", "degree",
                       "segments", "refine"}), _run_bernstein),
)}


def plan(mission: Mission, backend: str | None = None, *, solver: str | None = None,
         margin: float | None = None, time_limit: float | None = None,
         gap: float | None = None, threads: int | None = None, verbose: bool = False,
         write_model: str | None = None, intersample: bool | None = None,
         epsilon: float | None = None, cell: float | None = None,
         neighbours: int | None = None, progress: Progress | None = None,
         solver_seed: int | None = None, max_model_size: float | None = None,
         max_states: float | None = None, avoidance: str | None = None,
         diagnosis_time: float | None = None, degree: int | None = None,
         segments: int | None = None, refine: str | None = None) -> Plan:
    """Plan ``mission`` with the backend ``backend``; the Python form of ``stlplan plan``.

    The plan's robustness and ``satisfied`` are the monitor's
    (``stlplan.logic.robustness``) on the plan's own samples, not the solver's.

    Parameters
    ----------
    mission : Mission
        The loaded mission (``load_mission``).
    backend : str, optional
        A name in ``PLANNERS`` (``"milp"``, ``"automata"``, ``"bernstein"``); default the
        mission's ``option backend``, else ``"milp"``.
    solver, margin, time_limit, gap, threads, verbose, write_model, intersample
        The fields of ``PlanOptions`` of the same names (meanings, units, defaults there).
    epsilon, cell, neighbours, progress, solver_seed, max_model_size, max_states
        Likewise.
    avoidance, diagnosis_time, degree, segments, refine
        Likewise.

    Returns
    -------
    Plan
        The plan, with its ``Status``, robustness and the mission's fingerprint.

    Raises
    ------
    StlplanError
        On an unknown backend, an option the backend does not use, or a mission no
        backend can plan.

    """
    options = PlanOptions(
        solver=solver, margin=margin, time_limit=time_limit, gap=gap, threads=threads,
        verbose=verbose, write_model=write_model, intersample=intersample, epsilon=epsilon,
        cell=cell, neighbours=neighbours, progress=progress, solver_seed=solver_seed,
        max_model_size=max_model_size, max_states=max_states, avoidance=avoidance,
        diagnosis_time=diagnosis_time, degree=degree, segments=segments, refine=refine)
    return plan_with(mission, backend, options)


def plan_with(mission: Mission, backend: str | None, options: PlanOptions) -> Plan:
    """Plan ``mission`` with the options as one ``PlanOptions`` value (see ``plan``).

    Parameters
    ----------
    mission : Mission
        The loaded mission.
    backend : str or None
        A name in ``PLANNERS``; None: the mission's ``option backend``, else ``"milp"``.
    options : PlanOptions
        The caller's options.

    Returns
    -------
    Plan
        The plan, carrying the mission's fingerprint.

    Raises
    ------
    StlplanError
        On an unknown backend, an option the backend does not use, or a mission that
        requires a signal no planner encodes (a formation run's).
    """
    from stlplan.mission.formation_block import formation_signal_in
    if (sig := formation_signal_in(mission.formula)) is not None:
        raise StlplanError(f"mission {mission.name} requires {sig}, a signal of the executed "
                           "formation run: no planner encodes it; run `stlplan formation "
                           "SPEC` instead")
    name = backend or str(mission.options.get("backend", "milp"))
    planner = PLANNERS.get(name)
    if planner is None:
        raise StlplanError(f"unknown backend {name!r}; expected one of: "
                           + ", ".join(PLANNERS))
    _check_magnitudes(mission, options)
    if options.epsilon:
        return _stamped(mission, _plan_robust(mission, options.epsilon, planner, options))
    return _stamped(mission, planner.plan(mission, options))


#: the largest --epsilon (metres) and margin (atom units) taken, the mission's own limit
#: on numbers: beyond it the solvers' numbers (SCIP's infinity is 1e20) lose every digit
#: of the workspace's coordinates
MAX_MAGNITUDE = 1e9     # = stlplan.mission.model.MAGNITUDE (not imported: start-up time)


def _check_magnitudes(mission: Mission, options: PlanOptions) -> None:
    """Refuse an epsilon or margin above ``MAX_MAGNITUDE`` (the option or ``option margin``)."""
    margin = options.margin
    where = "--margin"
    if margin is None and isinstance(mission.options.get("margin"), (int, float)):
        margin, where = float(mission.options["margin"]), f"option margin of {mission.name}"
    for what, value in (("--epsilon", options.epsilon), (where, margin)):
        if value is not None and not abs(value) <= MAX_MAGNITUDE:
            raise StlplanError(f"{what} {value:g} is above {MAX_MAGNITUDE:g}: the solvers' "
                               "numbers cannot represent the workspace beside it")


def _plan_bernstein(mission: Mission, degree: int | None, segments: int | None,
                    refine: str | None, **kw) -> Plan:
    """Run the bernstein backend: a team NLP, or the Bezier MILP and its refinement.

    A team mission (``wants_team``) goes to ``plan_team``; otherwise ``plan_bernstein``,
    then with ``refine = "nonlinear"`` the NLP ``stlplan.smooth.nlp.refine(mission,
    plan, options)``.
    """
    from stlplan.smooth.planner import DEFAULT_DEGREE, BernsteinOptions, plan_bernstein
    from stlplan.smooth.teams import TeamOptions, plan_team, wants_team
    if wants_team(mission):
        # separation between vehicles or coordinated arrival: the Bezier MILP encodes
        # neither; the team NLP does (jointly, or one vehicle at a time when large)
        if refine not in (None, "nonlinear") or segments is not None:
            raise StlplanError("a team mission (separation or coordinated arrival) is "
                               "planned by the team NLP: one Bezier curve per vehicle, "
                               "refined on its model; --segments and --refine none do "
                               "not apply")
        return plan_team(mission, TeamOptions(
            degree=10 if degree is None else int(degree),
            time_limit=_time_limit(kw["time_limit"], mission) or 60.0))
    refine = refine or "none"
    if refine not in ("none", "nonlinear"):
        raise StlplanError(f"refine must be none or nonlinear, got {refine!r}")
    opts = BernsteinOptions(
        degree=DEFAULT_DEGREE if degree is None else int(degree), segments=segments,
        solver=_solver(kw["solver"], mission), margin=kw["margin"],
        time_limit=_time_limit(kw["time_limit"], mission), gap=kw["gap"], threads=kw["threads"],
        verbose=kw["verbose"], refine=refine)
    p = plan_bernstein(mission, opts)
    if refine == "none" or not p.trajectories:
        return p
    try:
        from stlplan.smooth.nlp import refine as nlp_refine
    except ImportError:
        raise StlplanError("--refine nonlinear is not available yet (stlplan.smooth.nlp "
                           "has no refine)") from None
    return nlp_refine(mission, p, opts)


def _stamped(mission: Mission, p: Plan) -> Plan:
    """Stamp ``p`` with the fingerprint of ``mission``.

    That is the mission the caller asked for, not a robustified or otherwise rewritten
    one, so that verify and track can refuse the plan for another mission.
    """
    from stlplan.mission.fingerprint import fingerprint
    return replace(p, fingerprint=fingerprint(mission))


def _plan_robust(mission: Mission, epsilon: float, planner: Planner,
                 options: PlanOptions) -> Plan:
    from stlplan.logic.rewrite import promise, robustify
    from stlplan.logic.robustness import robustness
    robust = replace(mission, requirements=tuple(
        replace(r, formula=robustify(r.formula, epsilon)) for r in mission.requirements))
    p = planner.plan(robust, replace(options, epsilon=None))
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
