"""The timed-automata planner (Zhou, Maity, Baras, ECC 2016): a Mission in, a Plan out.

MITL formula -> network of timed automata (``mitl``); workspace -> grid with
time-varying conservative labels (``grid``); least-time path in their product
(``search``; a lasso for a recurrence such as ``G F[0,2] A`` when the labels do not
vary in time, and when no lasso exists the search over the horizon, which the monitor
reads the recurrence up to); the cell path -> a unicycle trajectory whose samples lie
inside the cells of the path by a margin and which enters a cell only in the last sub-step before
the cell path does (``refine``). The trajectory, sampled every dt / substeps, and the
cell path, sampled every dt, are both re-checked by the monitor against the ORIGINAL
formula; the plan's robustness is the trajectory's (at most minus the excess if the
refinement breaks an input bound: such a plan is not satisfied). The search's size is
estimated and refused above ``max_states`` before it starts.

Every cell touching an obstacle (``obstacle`` regions, swept while they move, while
they exist) is blocked, whether or not the formula mentions it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from stlplan.automata.refine import MIN_SUBSTEPS
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.rewrite import nnf
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace
from stlplan.mission.model import Mission
from stlplan.results import Plan, SolverReport, Trajectory
from stlplan.status import Status

MODELS = ("unicycle", "single_integrator")


#: the largest layered search, in (cell, sample) states, estimated before it starts
#: (``estimate_states``); raise it with ``AutomataOptions.max_states`` (--max-states)
MAX_STATES = 5e7
#: bytes the layered search holds per (cell, sample, automaton state): an int32 entry
BYTES_PER_STATE = 4
#: sub-steps tried, in order, when the mission's input bounds need slower motion
AUTO_SUBSTEPS = (4, 8, 16, 32)


@dataclass(frozen=True)
class AutomataOptions:
    """Options of the timed-automata planner (``plan_automata``; ``--backend automata``).

    Parameters
    ----------
    cell : float, default 1.0
        Grid cell side (metres).
    neighbours : int, default 4
        Grid moves, 4 or 8.
    time_limit : float, optional
        Wall-clock limit (s) of the search.
    substeps : int, optional
        Trajectory samples per time step (>= 4; None: 4, or more when the agent's input
        bounds need them).
    lasso : bool, optional
        None: a lasso for recurrence formulas when the labels are static; False: never.
    max_states : float, optional
        The largest layered search, in (cell, sample) states (None: ``MAX_STATES``).
    """

    cell: float = 1.0
    neighbours: int = 4
    time_limit: float | None = None
    substeps: int | None = None
    lasso: bool | None = None
    max_states: float | None = None


def _check(mission: Mission, f: ast.Formula, opts: AutomataOptions) -> None:
    if len(mission.agents) != 1:
        raise StlplanError(f"the automata backend plans for one agent; mission {mission.name} "
                           f"has {len(mission.agents)}")
    agent = mission.agents[0]
    if agent.model not in MODELS:
        raise StlplanError(f"the automata backend refines plans for the models "
                           f"{', '.join(MODELS)}; agent {agent.name} is {agent.model}", agent.loc)
    if opts.neighbours not in (4, 8):
        raise StlplanError(f"neighbours must be 4 or 8, got {opts.neighbours}")
    if opts.substeps is not None and (not isinstance(opts.substeps, int)
                                      or opts.substeps < MIN_SUBSTEPS):
        raise StlplanError(f"substeps must be an integer >= {MIN_SUBSTEPS}, got "
                           f"{opts.substeps!r}")
    if opts.max_states is not None and not opts.max_states > 0:
        raise StlplanError(f"--max-states must be a positive number, got {opts.max_states!r}")
    for node in ast.walk(f):
        if isinstance(node, (ast.LinPred, ast.Dist)):
            raise StlplanError("the automata backend plans over region membership (MITL); "
                               "a predicate over real signals needs the milp backend", node.loc)
        if isinstance(node, ast.InRegion) and node.region not in mission.regions:
            raise StlplanError(f"region {node.region!r} is not defined", node.loc)
        if isinstance(node, ast.Prop):
            raise StlplanError(f"proposition {node.name!r} is not a region of the mission",
                               node.loc)


def _bound_excess(agent, traj: Trajectory, dt: float) -> list[tuple[float, str, float]]:
    """List the agent's input bounds that the refined trajectory breaks.

    As (excess, the bound, the step duration it needs); the grid does not know them: a
    smaller speed needs a larger time step or smaller cells. By the time-scaling lemma
    (``refine``) a step of duration lambda scales the inputs by dt / lambda, so a bound
    lo <= u <= hi with hi > 0 exceeded by a peak u_max needs lambda = dt u_max / hi
    (infinite if the bound excludes what the trajectory does at any speed).
    """
    out = []
    for b in agent.input_bounds:
        try:
            val = sum(c * traj.inputs[:, traj.input_names.index(n)] for c, n in b.terms)
        except ValueError:
            continue
        if not len(traj.inputs):
            continue
        over, under = float(np.max(val - b.hi)), float(np.max(b.lo - val))
        if max(over, under) <= 1e-9:
            continue
        need = 0.0
        if over > 1e-9:
            need = dt * float(np.max(val)) / b.hi if b.hi > 0 else math.inf
        if under > 1e-9:
            need = max(need, dt * float(np.min(val)) / b.lo if b.lo < 0 else math.inf)
        names = " + ".join(f"{c:g}*{n}" for c, n in b.terms)
        out.append((max(over, under), f"{b.lo:g} <= {names} <= {b.hi:g}", need))
    return out


def estimate_states(grid, steps: int) -> tuple[float, float]:
    """Estimate the (states, bytes) the layered search holds at least, before building it.

    Every (cell, sample) pair of the horizon for one automaton state, kept for the
    backtrack (an int32 per cell of the grid per sample).

    Parameters
    ----------
    grid : Grid
        The grid.
    steps : int
        The mission's steps N.

    Returns
    -------
    float
        States.
    float
        Bytes.
    """
    states = float(grid.nx * grid.ny) * (steps + 2)
    return states, states * BYTES_PER_STATE


def _check_size(mission: Mission, grid, opts: AutomataOptions) -> None:
    """Refuse (StlplanError) a search ``estimate_states`` puts above the limit."""
    limit = MAX_STATES if opts.max_states is None else float(opts.max_states)
    states, nbytes = estimate_states(grid, mission.steps)
    if states > limit:
        raise StlplanError(
            f"the automata search of mission {mission.name} would hold at least "
            f"{states:.3g} (cell, sample) states ({grid.nx}x{grid.ny} cells x "
            f"{mission.steps + 2} samples, at least {nbytes / 1e9:.3g} GB), above the "
            f"limit of {limit:.3g} (horizon {mission.horizon:g} / time step {mission.dt:g})",
            hint="shorten the horizon, lengthen the time step, use a larger --cell, or "
                 "raise the limit with stlplan plan --max-states N")


def _trajectory(agent, times: np.ndarray, states: np.ndarray, inputs: np.ndarray
                ) -> Trajectory:
    if agent.model == "unicycle":
        return Trajectory(agent.name, times, ("x", "y", "theta"), states, ("v", "omega"), inputs)
    vel = np.diff(states[:, :2], axis=0) / (times[1] - times[0])
    return Trajectory(agent.name, times, ("x", "y"), states[:, :2], ("vx", "vy"), vel)


def _speed_limits(agent) -> tuple[float, float]:
    """Return the (|v|, |omega|) bounds implied by the agent's one-input bounds.

    For a single integrator, the tighter of its vx, vy bounds stands for |v|; infinite
    if none.
    """
    lim = {"v": math.inf, "omega": math.inf}
    for b in agent.input_bounds:
        if len(b.terms) != 1 or not b.lo <= 0 <= b.hi:
            continue
        c, name = b.terms[0]
        key = "omega" if name == "omega" else "v"
        lim[key] = min(lim[key], min(b.hi, -b.lo) / abs(c))
    return lim["v"], lim["omega"]


def _refined(grid, cells, agent, dt: float, substeps: int | None
             ) -> tuple[Trajectory, int, list[tuple[float, str, float]]]:
    """Refine ``cells`` to a trajectory that keeps the agent's input bounds if it can.

    With ``substeps`` sub-steps per step, or (None) the fewest of ``AUTO_SUBSTEPS`` that
    keep the agent's input bounds (if none does, the one that breaks them least); returns
    the trajectory, its sub-steps and the bounds it breaks.
    """
    from stlplan.automata.refine import refine
    start = (agent.start["x"], agent.start["y"], agent.start.get("theta", 0.0))
    tried = []
    limits = _speed_limits(agent)
    for S in (substeps,) if substeps is not None else AUTO_SUBSTEPS:
        traj = _trajectory(agent, *refine(grid, cells, start, dt, S, limits=limits))
        tried.append((traj, S, _bound_excess(agent, traj, dt)))
        if not tried[-1][2]:
            return tried[-1]
    return min(tried, key=lambda t: max(e for e, _, _ in t[2]))


def is_recurrence(f: ast.Formula) -> bool:
    """Whether ``f`` is a recurrence: a safety formula whose infinite runs are lassos.

    An unbounded G (or R) over a temporal formula, and no unbounded eventuality
    (``G F[0,2] A``).

    Parameters
    ----------
    f : Formula
        The mission's formula.

    Returns
    -------
    bool
        True when ``f`` has an unbounded ``G``/``R`` over a temporal operand and no
        unbounded ``F``/``U``.
    """
    rec = any(isinstance(n, (ast.Always, ast.Release)) and not n.interval.bounded
              and any(isinstance(m, (*ast.TEMPORAL, ast.Next)) for c in ast.children(n)
                      for m in ast.walk(c)) for n in ast.walk(f))
    live = any(isinstance(n, (ast.Eventually, ast.Until)) and not n.interval.bounded
               for n in ast.walk(f))
    return rec and not live


def plan_automata(mission: Mission, options: AutomataOptions = AutomataOptions()) -> Plan:
    """Plan ``mission`` on the grid abstraction: least time, ties to fewer moves.

    The cell path and the refined unicycle trajectory are both re-checked by the monitor
    against the ORIGINAL formula (module docstring).

    Parameters
    ----------
    mission : Mission
        One agent (unicycle or single integrator), a formula over region membership and
        propositions (MITL).
    options : AutomataOptions, optional
        Grid, search and refinement options.

    Returns
    -------
    Plan
        Backend ``"automata"``: the trajectory (sampled every dt / substeps), the
        monitor's robustness, the search's sizes in ``stats``; status infeasible when no
        path of the product exists within the horizon, time-limit when the search ran out
        of time.

    Raises
    ------
    StlplanError
        On several agents, another model, predicates over real signals, undefined
        regions, bad options, a start outside the grid, or a search estimated larger than
        ``max_states``.

    References
    ----------
    Zhou, Maity, Baras, "Timed automata approach for motion planning using metric
    interval temporal logic", ECC 2016.
    """
    from stlplan.automata.grid import MOVES4, MOVES8, Grid, Labels
    from stlplan.automata.mitl import translate
    from stlplan.automata.product import Product
    from stlplan.automata.search import lasso, least_time

    f = nnf(mission.formula)
    _check(mission, f, options)
    agent = mission.agents[0]
    N, dt = mission.steps, mission.dt
    grid = Grid.over(mission.workspace, options.cell)
    _check_size(mission, grid, options)
    t0 = time.perf_counter()
    network = translate(f, dt)
    t_translate = time.perf_counter() - t0
    labels = Labels(grid, mission.regions, dt, N)
    sx, sy = agent.start["x"], agent.start["y"]
    start = grid.cell_of(sx, sy)
    if not grid.valid[start]:
        raise StlplanError(f"the start ({sx:g}, {sy:g}) is in a cell that is not inside the "
                           f"workspace at cell size {options.cell:g}")
    moves = MOVES8 if options.neighbours == 8 else MOVES4
    use_lasso = options.lasso is not False and is_recurrence(f) and labels.static
    product = Product(network, math.inf if use_lasso else N)
    t1 = time.perf_counter()
    search = lasso if use_lasso else least_time
    res = search(product, labels, start, N, moves, options.time_limit)
    lasso_failed = use_lasso and res.status is Status.INFEASIBLE
    if lasso_failed:
        # no infinite run, but the monitor reads the horizon only: a G cut short by it
        # may still hold on a finite path, so the horizon's least-time search decides
        left = None if options.time_limit is None else max(
            options.time_limit - (time.perf_counter() - t1), 0.0)
        use_lasso = False
        product = Product(network, N)
        res = least_time(product, labels, start, N, moves, left)
    t_search = time.perf_counter() - t1
    stats: dict[str, float] = {
        "automaton_components": len(network.components),
        "automaton_locations": network.locations, "automaton_edges": network.edges,
        "automaton_clocks": network.clocks, "grid_cells": int(grid.valid.sum()),
        "grid_nx": grid.nx, "grid_ny": grid.ny, "label_patterns": labels.patterns,
        "automaton_states_expanded": product.expanded,
        "product_states": res.product_states, "product_transitions": res.transitions,
        "translation_seconds": t_translate, "search_seconds": t_search}
    notes = []
    if any(t != "time" for _, t in mission.objective.terms):
        notes.append("the automata backend minimises time (then moves); the mission's "
                     "other objective terms are not optimised")
    if lasso_failed:
        notes.append("a recurrence with no infinite plan on the grid (no reachable cycle of "
                     "the product): planned over the horizon, not as a lasso")
    elif is_recurrence(f) and not use_lasso:
        notes.append("a recurrence over time-varying labels (moving obstacles, doors): "
                     "planned over the horizon, not as a lasso")
    backend_solver = "scc-lasso" if use_lasso else "layered-dijkstra"
    if res.status is not Status.OPTIMAL:
        why = res.why
        if res.status is Status.INFEASIBLE:
            why += (f" on the {grid.nx}x{grid.ny} grid of {options.cell:g} m cells with "
                    f"{options.neighbours} neighbours (a conservative abstraction: a finer "
                    "--cell may find a plan)")
        report = SolverReport(backend_solver, res.status.value, None, None, None, t_translate,
                              t_search, 0, 0, 0)
        return Plan(mission.name, "automata", res.status, report=report,
                    notes=(why, *notes), stats=stats)
    t2 = time.perf_counter()
    traj, S, excess = _refined(grid, res.cells, agent, dt, options.substeps)
    stats["refine_seconds"] = time.perf_counter() - t2
    stats["substeps"] = S
    objective = _objective(res, dt)
    report = SolverReport(backend_solver, "optimal", objective, objective, 0.0, t_translate,
                          t_search, 0, 0, 0)
    return _judged(mission, grid, res, traj, S, excess, stats, notes, report)


def _objective(res, dt: float) -> float:
    """Least time on the grid (a lasso: its prefix plus one cycle)."""
    return float((res.lasso[0] + res.lasso[1]) * dt if res.lasso else res.finish * dt)


def _judged(mission: Mission, grid, res, traj: Trajectory, S: int,
            excess: list[tuple[float, str, float]], stats: dict, notes: list[str],
            report: SolverReport) -> Plan:
    """Build the plan of the cell path ``res`` refined to ``traj``, judged by the monitor.

    Judged on the trajectory's own samples (every dt / S) against the ORIGINAL formula;
    the cell path (the samples every dt) is judged too and reported as certified.
    """
    from stlplan.automata.refine import default_margin, inside_cells, sample_margins
    dt, name = mission.dt, traj.agent
    xy = traj.states[:, :2]
    in_cells = inside_cells(grid, res.cells, xy, S)
    stats["refinement_inside_cells"] = int(in_cells)
    stats["refinement_margin"] = float(sample_margins(grid, res.cells, xy, S)[S:].min()) \
        if len(xy) > S else float(sample_margins(grid, res.cells, xy, S).min())
    stats["moves"] = res.moves or 0
    path = Trace(traj.times[::S], {f"{name}.x": xy[::S, 0], f"{name}.y": xy[::S, 1]}, dt)
    rho_path = robustness(mission.formula, path, mission.regions)
    stats["cell_path_robustness"] = rho_path
    if res.lasso:
        stats["lasso_prefix_steps"], stats["lasso_cycle_steps"] = res.lasso
        notes.append(f"lasso plan: a prefix of {res.lasso[0]} steps, then a cycle of "
                     f"{res.lasso[1]} steps repeated over the horizon (monitored unrolled)")
    else:
        stats["finish_time"] = res.finish * dt
        notes.append(f"mission done at t = {res.finish * dt:g} (least time on the grid), "
                     f"{res.moves} moves")
    notes.append(f"guarantee: at each of the plan's samples (every dt/{S} = {dt / S:g}) the "
                 f"robot is at least {default_margin(grid.cell, S):.3g} m inside the cell of "
                 "the cell path at that step (the first step: as far as the start is), so the "
                 "cells' labels hold there; it enters the next cell only in the last sub-step "
                 "of a step, and between samples it stays in the two cells of the step, "
                 "which are free of obstacles during it. The verdict is the monitor's on the "
                 "samples")
    if not in_cells:
        notes.append("refinement left the two cells of a step (a bug: please report it)")
    plan = Plan(mission.name, "automata", Status.OPTIMAL, (traj,), report,
                milp_robustness=rho_path, notes=tuple(notes), stats=stats)
    from stlplan.logic.rewrite import next_as_shift
    # X is one mission step dt, not one sample of the trajectory's dt / S
    rho = robustness(next_as_shift(mission.formula, dt), plan.trace(), mission.regions)
    if rho <= 0 < rho_path:
        notes.append(f"the refined trajectory fails the formula at its samples (robustness "
                     f"{rho:.3g}) although the cell path satisfies it ({rho_path:.3g}): the "
                     "cell path is an optimal plan of the abstraction, the trajectory is not "
                     "a plan of the mission")
    if excess:
        notes.extend(f"the refined trajectory exceeds the input bound {b} by {e:.3g}, so the "
                     "plan is reported as not satisfied (its robustness is at most minus the "
                     f"excess); by the time-scaling lemma its steps would need {need:.3g} time "
                     f"units instead of {dt:g}: use a larger time step or a smaller --cell"
                     for e, b, need in excess)
        rho = min(rho, -max(e for e, _, _ in excess))
    return replace(plan, robustness=rho, notes=tuple(notes))
