"""The timed-automata planner (Zhou, Maity, Baras, ECC 2016): a Mission in, a Plan out.

MITL formula -> network of timed automata (``mitl``); workspace -> grid with
time-varying conservative labels (``grid``); least-time path in their product
(``search``; a lasso for a recurrence such as ``G F[0,2] A`` when the labels do not
vary in time); the cell path -> a unicycle trajectory that stays in the cells it
moves between (``refine``). The trajectory, sampled every dt / substeps, and the cell
path, sampled every dt, are both re-checked by the monitor against the ORIGINAL
formula; the plan's robustness is the trajectory's.

Every cell touching an obstacle (``obstacle`` regions, swept while they move, while
they exist) is blocked, whether or not the formula mentions it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.logic.rewrite import nnf
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace
from stlplan.mission.model import Mission
from stlplan.results import Plan, SolverReport, Trajectory

MODELS = ("unicycle", "single_integrator")


@dataclass(frozen=True)
class AutomataOptions:
    """``cell`` metres; ``neighbours`` 4 or 8; ``time_limit`` seconds for the search;
    ``substeps`` trajectory samples per time step (even); ``lasso`` None: a lasso for
    recurrence formulas when the labels are static, False: never."""

    cell: float = 1.0
    neighbours: int = 4
    time_limit: float | None = None
    substeps: int = 4
    lasso: bool | None = None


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
    if opts.substeps < 2 or opts.substeps % 2:
        raise StlplanError(f"substeps must be even and >= 2, got {opts.substeps}")
    for node in ast.walk(f):
        if isinstance(node, (ast.LinPred, ast.Dist)):
            raise StlplanError("the automata backend plans over region membership (MITL); "
                               "a predicate over real signals needs the milp backend", node.loc)
        if isinstance(node, ast.InRegion) and node.region not in mission.regions:
            raise StlplanError(f"region {node.region!r} is not defined", node.loc)
        if isinstance(node, ast.Prop):
            raise StlplanError(f"proposition {node.name!r} is not a region of the mission",
                               node.loc)


def _input_bound_notes(agent, traj: Trajectory) -> list[str]:
    """The agent's input bounds that the refined trajectory breaks (the grid does not
    know them: a smaller speed needs a larger time step or smaller cells)."""
    out = []
    for b in agent.input_bounds:
        try:
            val = sum(c * traj.inputs[:, traj.input_names.index(n)] for c, n in b.terms)
        except ValueError:
            continue
        worst = float(np.max(np.maximum(b.lo - val, val - b.hi))) if len(traj.inputs) else 0.0
        if worst > 1e-9:
            names = " + ".join(f"{c:g}*{n}" for c, n in b.terms)
            out.append(f"the refined trajectory exceeds the input bound {b.lo:g} <= {names} <= "
                       f"{b.hi:g} by {worst:.3g}: use a larger time step or smaller cells")
    return out


def is_recurrence(f: ast.Formula) -> bool:
    """An unbounded G (or R) over a temporal formula, and no unbounded eventuality: a
    safety formula whose infinite runs are lassos (``G F[0,2] A``)."""
    rec = any(isinstance(n, (ast.Always, ast.Release)) and not n.interval.bounded
              and any(isinstance(m, (*ast.TEMPORAL, ast.Next)) for c in ast.children(n)
                      for m in ast.walk(c)) for n in ast.walk(f))
    live = any(isinstance(n, (ast.Eventually, ast.Until)) and not n.interval.bounded
               for n in ast.walk(f))
    return rec and not live


def plan_automata(mission: Mission, options: AutomataOptions = AutomataOptions()) -> Plan:
    """Plan ``mission`` on the grid abstraction; least time, ties to fewer moves."""
    from stlplan.automata.grid import MOVES4, MOVES8, Grid, Labels
    from stlplan.automata.mitl import translate
    from stlplan.automata.product import Product
    from stlplan.automata.refine import inside_cells, refine
    from stlplan.automata.search import lasso, least_time

    f = nnf(mission.formula)
    _check(mission, f, options)
    agent = mission.agents[0]
    N, dt = mission.steps, mission.dt
    t0 = time.perf_counter()
    network = translate(f, dt)
    t_translate = time.perf_counter() - t0
    grid = Grid.over(mission.workspace, options.cell)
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
    if is_recurrence(f) and not use_lasso:
        notes.append("a recurrence over time-varying labels (moving obstacles, doors): "
                     "planned over the horizon, not as a lasso")
    backend_solver = "scc-lasso" if use_lasso else "layered-dijkstra"
    if res.status != "optimal":
        why = res.why
        if res.status == "infeasible":
            why += (f" on the {grid.nx}x{grid.ny} grid of {options.cell:g} m cells with "
                    f"{options.neighbours} neighbours (a conservative abstraction: a finer "
                    "--cell may find a plan)")
        report = SolverReport(backend_solver, res.status, None, None, None, t_translate,
                              t_search, 0, 0, 0)
        return Plan(mission.name, "automata", res.status, report=report,
                    notes=(why, *notes), stats=stats)
    t2 = time.perf_counter()
    start_state = (sx, sy, agent.start.get("theta", 0.0))
    times, states, inputs = refine(grid, res.cells, start_state, dt, options.substeps)
    in_cells = inside_cells(grid, res.cells, states[:, :2], options.substeps)
    if agent.model == "unicycle":
        traj = Trajectory(agent.name, times, ("x", "y", "theta"), states, ("v", "omega"), inputs)
    else:
        vel = np.diff(states[:, :2], axis=0) / (times[1] - times[0])
        traj = Trajectory(agent.name, times, ("x", "y"), states[:, :2], ("vx", "vy"), vel)
    stats["refine_seconds"] = time.perf_counter() - t2
    notes.extend(_input_bound_notes(agent, traj))
    stats["refinement_inside_cells"] = int(in_cells)
    stats["moves"] = res.moves or 0
    # the cell path itself: the trajectory at the mission's samples
    path = Trace(times[:: options.substeps], {f"{agent.name}.x": states[:: options.substeps, 0],
                                              f"{agent.name}.y": states[:: options.substeps, 1]},
                 dt)
    rho_path = robustness(mission.formula, path, mission.regions)
    stats["cell_path_robustness"] = rho_path
    if res.lasso:
        stats["lasso_prefix_steps"], stats["lasso_cycle_steps"] = res.lasso
        notes.append(f"lasso plan: a prefix of {res.lasso[0]} steps, then a cycle of "
                     f"{res.lasso[1]} steps repeated over the horizon (monitored unrolled)")
        objective = float((res.lasso[0] + res.lasso[1]) * dt)
    else:
        stats["finish_time"] = res.finish * dt
        notes.append(f"mission done at t = {res.finish * dt:g} (least time on the grid), "
                     f"{res.moves} moves")
        objective = float(res.finish * dt)
    if not in_cells:
        notes.append("refinement left the two cells of a step (a bug: please report it)")
    report = SolverReport(backend_solver, "optimal", objective, objective, 0.0, t_translate,
                          t_search, 0, 0, 0)
    plan = Plan(mission.name, "automata", "optimal", (traj,), report,
                milp_robustness=rho_path, notes=tuple(notes), stats=stats)
    return replace(plan, robustness=robustness(mission.formula, plan.trace(), mission.regions))
