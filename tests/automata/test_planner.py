"""The timed-automata planner: plans satisfy their formulas by the monitor, least
time equals an independent brute-force search, infeasible missions are reported."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import stlplan
import stlplan.mission.geometry
from stlplan.automata.grid import Grid, Labels
from stlplan.automata.planner import AutomataOptions, plan_automata
from stlplan.automata.refine import inside_cells
from stlplan.cli import main
from stlplan.logic.robustness import Policy, robustness
from stlplan.logic.trace import Trace
from stlplan.mission.loader import load_mission

REPO = Path(__file__).resolve().parents[2]
SPECS = sorted((REPO / "specs" / "automata").glob("*.stl")) + [REPO / "specs" / "rooms.stl"]
FEASIBLE = [p for p in SPECS if p.stem != "door_never_opens"]


def _cell_path(plan, substeps=4) -> Trace:
    tr = plan.trajectories[0]
    xy = tr.states[::substeps, :2]
    return Trace(tr.times[::substeps], {f"{tr.agent}.x": xy[:, 0], f"{tr.agent}.y": xy[:, 1]})


@pytest.mark.parametrize("path,neighbours", [(p, 4) for p in FEASIBLE] + [
    (REPO / "specs" / "rooms.stl", 8), (REPO / "specs" / "automata" / "until_window.stl", 8),
    (REPO / "specs" / "automata" / "recurrence.stl", 8)], ids=lambda v: getattr(v, "stem", v))
def test_every_plan_satisfies_its_formula_by_the_monitor(path, neighbours):
    m = load_mission(path)
    p = stlplan.plan(m, backend="automata", neighbours=neighbours)
    assert p.status == "optimal"
    trace = p.trace()
    assert trace.dt == pytest.approx(m.dt / 4)                    # the continuous trajectory
    assert robustness(m.formula, trace, m.regions) > 0
    assert p.robustness == robustness(m.formula, trace, m.regions)
    assert robustness(m.formula, _cell_path(p), m.regions) > 0    # the cell path
    grid = Grid.over(m.workspace, 1.0)
    cells = tuple(grid.cell_of(x, y) for x, y in p.trajectories[0].states[::4, :2])
    assert inside_cells(grid, cells, p.trajectories[0].states[:, :2], 4)
    assert trace.times[-1] == pytest.approx(m.horizon)


def test_rooms_plan_is_least_time_and_avoids_the_moving_obstacle():
    m = load_mission(REPO / "specs" / "rooms.stl")
    p = stlplan.plan(m)
    assert p.stats["finish_time"] == 25 and p.satisfied
    tr = p.trajectories[0]
    patrol = m.regions["patrol"]
    d = patrol.signed_distance(tr.states[:, :2], tr.times)
    assert (d < 0).all()                                          # never touches it
    for key in ("automaton_locations", "automaton_edges", "product_states",
                "product_transitions", "translation_seconds", "search_seconds"):
        assert key in p.stats


def test_door_that_never_opens_is_infeasible_and_exits_1(capsys):
    spec = REPO / "specs" / "automata" / "door_never_opens.stl"
    m = load_mission(spec)
    p = plan_automata(m)
    assert p.status == "infeasible" and not p.trajectories
    assert "no path in the product" in p.notes[0]
    assert p.stats["product_states"] > 0
    assert main(["plan", str(spec), "--stats"]) == 1
    out, err = capsys.readouterr()
    assert "product_states" in out and "no trajectory within the horizon" in err
    # the same mission with the door open from t = 6 on is feasible
    door = replace(m.regions["door"], closed=((0.0, 5.0),))
    opened = replace(m, regions={**m.regions, "door": door})
    q = plan_automata(opened)
    assert q.status == "optimal" and q.satisfied
    assert q.stats["finish_time"] >= 7           # waits for the door


def test_recurrence_plan_is_a_lasso_checked_unrolled():
    m = load_mission(REPO / "specs" / "automata" / "recurrence.stl")
    p = plan_automata(m)
    assert p.satisfied and "lasso" in p.notes[0]
    pre, cyc = p.stats["lasso_prefix_steps"], p.stats["lasso_cycle_steps"]
    xy = p.trajectories[0].states[::4, :2]
    assert np.allclose(xy[pre:pre + cyc], xy[pre + cyc:pre + 2 * cyc])
    # the cycle visits A and B; the 4-step cycle A, mid, B, mid needs a longer prefix
    # to get in phase (its clocks differ in the first steps), so 3 + 5 is least
    cells = {tuple(c) for c in xy[pre:pre + cyc]}
    assert {(0.5, 3.5), (2.5, 3.5)} <= cells
    assert (pre, cyc) == (3, 5)


def test_cli_plan_rooms_exits_0_with_stats(capsys):
    assert main(["plan", str(REPO / "specs" / "rooms.stl"), "--stats"]) == 0
    out = capsys.readouterr().out
    assert "verdict    satisfied" in out and "product_transitions" in out


# ---------------------------------------------------------------- brute force

def _mission(formula: str, n: int, a: tuple[int, int], b: tuple[int, int], horizon: int):
    text = (f"mission bf\ndialect MITL\ntime step 1 horizon {horizon}\n"
            f"workspace box(0, {n}, 0, {n})\n"
            f"region A = box({a[0]}, {a[0] + 1}, {a[1]}, {a[1] + 1})\n"
            f"region B = box({b[0]}, {b[0] + 1}, {b[1]}, {b[1] + 1})\n"
            "agent robot : unicycle {\n  start (0.5, 0.5)\n}\n"
            f"require {formula}\nminimize time\n")
    return text


def _brute_force(m, n: int, max_len: int) -> int | None:
    """The least L such that some walk of L steps on the n x n grid (moves to the 4
    neighbours or waiting, from the start cell) already satisfies the formula
    whatever happens after it (the monitor's pessimistic STRONG bound > 0)."""
    dirs = [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)]
    for L in range(max_len + 1):
        for seq in itertools.product(dirs, repeat=L):
            x = y = 0
            xs, ys = [0.5], [0.5]
            ok = True
            for dx, dy in seq:
                x, y = x + dx, y + dy
                if not (0 <= x < n and 0 <= y < n):
                    ok = False
                    break
                xs.append(x + 0.5)
                ys.append(y + 0.5)
            if not ok:
                continue
            tr = Trace.from_arrays(dt=1, **{"robot.x": xs, "robot.y": ys})
            if robustness(m.formula, tr, m.regions, Policy.STRONG) > 0:
                return L
    return None


@pytest.mark.parametrize("formula,n,a,b", [
    ("F[0,4] A & F[0,4] B", 3, (2, 2), (2, 0)),
    ("F[2,4] A & F[0,2] B", 3, (1, 1), (1, 0)),
    ("(!A U B) & F A", 3, (1, 0), (0, 2)),
    ("(!B U A) & F[3,5] B", 2, (0, 1), (1, 0)),
    ("F[0,6] (A & F[1,2] B)", 3, (2, 1), (2, 2)),
])
def test_least_time_equals_brute_force(tmp_path, formula, n, a, b):
    spec = tmp_path / "bf.stl"
    spec.write_text(_mission(formula, n, a, b, 8))
    m = load_mission(spec)
    p = plan_automata(m, AutomataOptions())
    expected = _brute_force(m, n, 5)
    assert expected is not None
    assert p.status == "optimal" and p.satisfied
    assert p.stats["finish_time"] == expected


def test_infeasible_when_brute_force_finds_nothing(tmp_path):
    spec = tmp_path / "bf.stl"
    spec.write_text(_mission("F[0,2] A & F[0,2] B", 3, (2, 2), (0, 2), 4))
    m = load_mission(spec)
    assert _brute_force(m, 3, 2) is None
    assert plan_automata(m).status == "infeasible"


# ---------------------------------------------------------------- labels

def test_labels_are_conservative_and_time_varying():
    text = ("mission l\ndialect MITL\ntime step 1 horizon 10\nworkspace box(0, 6, 0, 2)\n"
            "region A = polygon((0, 0), (2.5, 0), (2.5, 2), (0, 2))\n"
            "obstacle cart = box(0, 1, 0, 1) moving (0.5, 0)\n"
            "obstacle door = box(5, 6, 0, 2) closed during [2, 3]\n"
            "agent robot : unicycle {\n  start (0.5, 1.5)\n}\nrequire F A\n")
    from stlplan.mission.loader import loads_mission
    m = loads_mission(text)
    grid = Grid.over(m.workspace, 1.0)
    lab = Labels(grid, m.regions, m.dt, m.steps)
    from stlplan.automata.timed import Lit
    from stlplan.logic import ast
    inside = lab.literal(Lit(ast.InRegion("A", "robot"), True), 5)
    assert inside[:, :2].all() and not inside[:, 2:].any()       # cell 2 is only half in A
    for k in range(m.steps):
        free = lab.free(k)
        for iy in range(grid.ny):
            for ix in range(grid.nx):
                cell = grid.cell_box(iy, ix)
                hit = False
                for t in np.linspace(k, k + 1, 41):                 # independent sampling
                    for name in ("cart", "door"):
                        poly = m.regions[name].at(t)
                        if poly is not None and poly.intersection(cell).area > 1e-9:
                            hit = True
                if hit:
                    assert not free[iy, ix], (k, iy, ix)
    # the door blocks its cells only while it is closed
    assert lab.free(0)[:, 5].all() and not lab.free(2)[:, 5].any() and lab.free(5)[:, 5].all()
    # a static region is labelled once, not once per step
    n = lab.patterns
    for k in range(m.steps):
        lab.literal(Lit(ast.InRegion("A", "robot"), True), k)
    assert lab.patterns == n


def test_epsilon_shrinks_the_regions_the_labels_use(tmp_path):
    spec = tmp_path / "e.stl"
    spec.write_text("mission e\ndialect MITL\ntime step 1 horizon 8\nworkspace box(0, 4, 0, 4)\n"
                    "region A = box(1, 3, 1, 3)\nagent robot : unicycle {\n  start (0.5, 0.5)\n}\n"
                    "require F[0,6] A\n")
    m = load_mission(spec)
    assert stlplan.plan(m, backend="automata").satisfied
    p = stlplan.plan(m, backend="automata", epsilon=0.2)   # A shrunk: no 1 m cell inside
    assert p.status == "infeasible"
    p = stlplan.plan(m, backend="automata", epsilon=0.2, cell=0.4)
    assert p.satisfied and p.robustness >= 0.2


def test_bad_options_are_errors(tmp_path):
    spec = tmp_path / "e.stl"
    spec.write_text(_mission("F[0,6] A", 4, (2, 2), (0, 3), 8))
    m = load_mission(spec)
    with pytest.raises(stlplan.StlplanError):
        plan_automata(m, AutomataOptions(cell=-1))
    with pytest.raises(stlplan.StlplanError):
        plan_automata(m, AutomataOptions(cell=100))
    with pytest.raises(stlplan.StlplanError):
        plan_automata(m, AutomataOptions(neighbours=6))


def test_eight_neighbours_move_diagonally_and_stay_in_the_cells(tmp_path):
    spec = tmp_path / "d.stl"
    spec.write_text(_mission("F[0,8] A & G !B", 4, (3, 3), (3, 0), 8))
    m = load_mission(spec)
    p4 = plan_automata(m, AutomataOptions(neighbours=4))
    p8 = plan_automata(m, AutomataOptions(neighbours=8))
    assert p8.satisfied and p8.stats["refinement_inside_cells"] == 1
    assert p8.stats["finish_time"] == 3 and p4.stats["finish_time"] == 6


def test_a_diagonal_move_needs_the_corner_clear(tmp_path):
    """An obstacle in a cell beside a diagonal move touches the corner the robot would
    pass through: the move is not taken, the robot goes around."""
    text = _mission("F[0,8] A & G !B", 3, (1, 1), (1, 0), 8)
    spec = tmp_path / "c.stl"
    spec.write_text(text)
    p = plan_automata(load_mission(spec), AutomataOptions(neighbours=8))
    assert p.satisfied
    assert p.stats["finish_time"] == 2          # up, then right: not diagonally past B


def test_plan_json_round_trip_and_input_bound_note(tmp_path):
    from stlplan.results import Plan
    spec = tmp_path / "b.stl"
    spec.write_text("mission b\ndialect MITL\ntime step 1 horizon 6\nworkspace box(0, 4, 0, 1)\n"
                    "region A = box(3, 4, 0, 1)\nagent robot : unicycle {\n  start (0.5, 0.5)\n"
                    "  input |v| <= 0.5\n}\nrequire F[0,5] A\n")
    p = plan_automata(load_mission(spec))
    assert p.satisfied
    assert any("exceeds the input bound" in n for n in p.notes)
    q = Plan.from_json(p.to_json())
    assert q.stats == dict(p.stats) and q.robustness == p.robustness


def test_recurrence_with_a_door_is_planned_over_the_horizon():
    m = load_mission(REPO / "specs" / "automata" / "recurrence.stl")
    door = stlplan.mission.geometry.Region("door", m.regions["pillar"].shape, True,
                                           closed=((30.0, 40.0),))
    timed = replace(m, regions={**m.regions, "door": door})
    p = plan_automata(timed)
    assert p.satisfied and "lasso_prefix_steps" not in p.stats
    assert any("not as a lasso" in n for n in p.notes)


def test_a_moving_obstacle_drives_the_robot_out_of_the_goal_after_the_finish(tmp_path):
    """Done at t = 2 in A, the robot cannot wait there: a cart comes down through A from
    t = 4 on, so the completion to the horizon moves it aside (and the plan says so)."""
    spec = tmp_path / "m.stl"
    spec.write_text("mission m\ndialect MITL\ntime step 1 horizon 12\nworkspace box(0, 5, 0, 3)\n"
                    "region A = box(2, 3, 0, 1)\n"
                    "obstacle cart = box(2, 3, 2, 3) moving (0, -0.25)\n"
                    "agent robot : unicycle {\n  start (0.5, 0.5)\n}\n"
                    "require F[0,4] A & G !cart\n")
    m = load_mission(spec)
    p = plan_automata(m)
    assert p.satisfied and p.stats["finish_time"] == 2
    assert p.stats["moves"] > 2
    tr = p.trajectories[0]
    assert (m.regions["cart"].signed_distance(tr.states[:, :2], tr.times) < 0).all()
