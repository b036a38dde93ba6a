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
    assert "product_states" in out and "no plan on this grid abstraction" in err
    assert "does not prove that no trajectory satisfies the formula" in err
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
    grid = Grid.over(m.workspace, 1.0)
    cells = {grid.cell_of(x, y) for x, y in xy[pre:pre + cyc]}
    assert {grid.cell_of(0.5, 3.5), grid.cell_of(2.5, 3.5)} <= cells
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
    # 1 m cells in 1 s steps need 1 m/s: the bound cannot be kept, the plan is not
    # satisfied (it used to say satisfied, exit 0)
    assert not p.satisfied and p.exit_code == 1
    assert p.robustness <= -0.5 + 1e-9
    assert any("exceeds the input bound" in n and "would need" in n for n in p.notes)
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


# ---------------------------------------------------------------- issue 13 / 14

def _corridor(formula: str, horizon: int = 4, bound: str = "") -> str:
    return ("mission c\ndialect MITL\ntime step 1 horizon " f"{horizon}\n"
            "workspace box(0, 3, 0, 1)\nregion A = box(2, 3, 0, 1)\n"
            "agent robot : unicycle {\n  start (0.5, 0.5)\n" f"{bound}" "}\n"
            f"require {formula}\n")


@pytest.mark.parametrize("formula", ["!A U[2,4] A", "!A U[0,4] A"])
def test_the_refined_path_enters_a_not_before_the_cell_path_does(tmp_path, formula, capsys):
    """Issue 13: the refined trajectory entered A before t = 2 (robustness -0.25), or
    sat on the cell edge (robustness -0), and the plan exited 70 or 1."""
    from stlplan.mission.loader import loads_mission
    m = loads_mission(_corridor(formula))
    p = plan_automata(m)
    assert p.status == "optimal" and p.stats["finish_time"] == 2
    tr = p.trajectories[0]
    inside = tr.states[:, 0] > 2                       # A is x in [2, 3]
    assert not inside[tr.times < 2].any() and inside[tr.times >= 2].all()
    assert p.robustness == robustness(m.formula, p.trace(), m.regions) > 0.1
    assert p.stats["refinement_margin"] > 0.1
    assert any("guarantee: at each of the plan's samples" in n for n in p.notes)
    spec = tmp_path / "c.stl"
    spec.write_text(_corridor(formula))
    assert main(["plan", str(spec), "--backend", "automata"]) == 0
    assert "internal error" not in capsys.readouterr().err


def test_every_sample_keeps_the_margin_inside_its_cell():
    from stlplan.automata.refine import default_margin, refine, sample_margins
    m = load_mission(REPO / "specs" / "rooms.stl")
    grid = Grid.over(m.workspace, 1.0)
    rng = np.random.default_rng(1)
    for S in (4, 6, 8):
        # a random walk of 4- and 8-neighbour moves and waits, from off-centre starts
        cells = [(1, 1)]
        for _ in range(30):
            dy, dx = rng.integers(-1, 2, 2)
            c = (int(np.clip(cells[-1][0] + dy, 0, grid.ny - 1)),
                 int(np.clip(cells[-1][1] + dx, 0, grid.nx - 1)))
            cells.append(c)
        start = (1.2, 1.9, float(rng.uniform(-3, 3)))
        times, states, inputs = refine(grid, tuple(cells), start, 1.0, S)
        marg = sample_margins(grid, tuple(cells), states[:, :2], S)
        assert marg[S:].min() >= default_margin(1.0, S) - 1e-9
        assert inside_cells(grid, tuple(cells), states[:, :2], S)
        # the inputs reproduce the states (exact integration of turn-then-drive)
        x, y, th = start
        h = times[1]
        for (v, w), s in zip(inputs, states[1:], strict=True):
            th += w * h
            x, y = x + v * h * np.cos(th), y + v * h * np.sin(th)
            assert np.allclose((x, y), s[:2], atol=1e-9)
            assert v == 0 or w == 0                    # turn in place, or drive straight
            x, y = s[:2]


def test_refine_rejects_bad_arguments_with_stlplan_errors():
    from stlplan.automata.refine import refine
    grid = Grid(0, 0, 1.0, 3, 1, np.ones((1, 3), bool))
    for kw in ({"substeps": 2}, {"substeps": 4.0}, {"margin": 0.5}, {"margin": -1.0}):
        with pytest.raises(stlplan.StlplanError):
            refine(grid, ((0, 0), (0, 1)), (0.5, 0.5, 0.0), 1.0, **kw)
    with pytest.raises(stlplan.StlplanError):
        refine(grid, ((0, 0), (0, 1)), (0.5, 0.5, 0.0), 0.0)
    with pytest.raises(stlplan.StlplanError, match="substeps"):
        plan_automata(load_mission(REPO / "specs" / "rooms.stl"), AutomataOptions(substeps=3))


def test_an_input_bound_the_refinement_cannot_keep_is_not_satisfied(tmp_path, capsys):
    """Issue 13: with |v| <= 1 and 8 neighbours the refined trajectory exceeded the
    bound by 0.886 and the plan said satisfied, exit 0."""
    text = _mission("F[0,8] A", 4, (3, 3), (3, 0), 8).replace(
        "  start (0.5, 0.5)\n", "  start (0.5, 0.5)\n  input |v| <= 1\n")
    spec = tmp_path / "v.stl"
    spec.write_text(text)
    m = load_mission(spec)
    p = plan_automata(m, AutomataOptions(neighbours=8))
    v = p.trajectories[0].inputs[:, 0]
    assert np.abs(v).max() > 1                         # a diagonal cell in 1 s needs 1.41 m/s
    assert not p.satisfied and p.robustness <= 1 - np.abs(v).max() + 1e-9
    assert any("would need" in n for n in p.notes)
    assert main(["plan", str(spec), "--backend", "automata", "--neighbours", "8"]) == 1
    # 4 neighbours: the staircase keeps |v| <= 1 (8 sub-steps, corners cut inside the
    # cells), the route and the sub-steps chosen for the bound
    p4 = plan_automata(m, AutomataOptions(neighbours=4))
    assert p4.satisfied and p4.stats["substeps"] == 8
    assert np.abs(p4.trajectories[0].inputs[:, 0]).max() <= 1 + 1e-9
    assert p4.robustness == robustness(m.formula, p4.trace(), m.regions)
    # a straight corridor keeps |v| <= 1 exactly: one speed, cell / dt
    q = plan_automata(load_mission(_write(tmp_path, _corridor("F[0,4] A", 4,
                                                              "  input |v| <= 1\n"))))
    assert q.satisfied and np.abs(q.trajectories[0].inputs[:, 0]).max() <= 1 + 1e-9
    # slower than cell / dt: the planner reports the step it would need
    r = plan_automata(load_mission(_write(tmp_path, _corridor("F[0,4] A", 4,
                                                              "  input |v| <= 0.5\n"))))
    assert not r.satisfied and any("would need 2 time units" in n for n in r.notes)


def test_an_epsilon_plan_keeps_the_input_bound_verdict(tmp_path):
    """--epsilon re-judges the plan against the original formula; a broken input bound
    must still make it not satisfied (the monitor alone would call it satisfied)."""
    text = _mission("F[0,8] A", 4, (3, 3), (3, 0), 8).replace(
        "  start (0.5, 0.5)\n", "  start (0.5, 0.5)\n  input |v| <= 0.6\n").replace(
        "region A = box(3, 4, 3, 4)", "region A = box(2, 4, 2, 4)")  # a cell inside A - eps
    spec = tmp_path / "v.stl"
    spec.write_text(text)
    m = load_mission(spec)
    assert not stlplan.plan(m, backend="automata", neighbours=8, cell=0.5).satisfied
    p = stlplan.plan(m, backend="automata", neighbours=8, cell=0.5, epsilon=0.05)
    assert p.trajectories
    assert robustness(m.formula, p.trace(), m.regions) > 0       # the samples alone pass
    assert not p.satisfied


def _write(tmp_path, text: str) -> Path:
    spec = tmp_path / "w.stl"
    spec.write_text(text)
    return spec


def test_a_huge_horizon_is_refused_before_the_search(tmp_path, capsys):
    """Issue 14: horizon 1e8 passed check and hung plan on the automata backend."""
    import time
    spec = _write(tmp_path, _corridor("F A", 100_000_000))
    m = load_mission(spec)
    t = time.perf_counter()
    with pytest.raises(stlplan.StlplanError, match="max-states"):
        plan_automata(m)
    assert time.perf_counter() - t < 1
    assert main(["plan", str(spec), "--backend", "automata"]) == 2
    assert "(cell, sample) states" in capsys.readouterr().err
    # the limit is the user's: a small one refuses a small mission, a raised one plans it
    small = load_mission(_write(tmp_path, _corridor("F A", 40)))
    with pytest.raises(stlplan.StlplanError):
        plan_automata(small, AutomataOptions(max_states=100))
    assert plan_automata(small, AutomataOptions(max_states=200)).satisfied
