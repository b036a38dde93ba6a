"""Obstacle avoidance modes, the diagnosis budget, and what a MILP plan records (issue 18).

- ``avoidance = auto`` (the default) against ``lazy`` and ``eager`` on the random
  missions of test_differential: the same verdict and optimum, and every plan passes
  the independent checks written there (re-simulated dynamics, bounds, obstacles kept
  clear at the samples and along the segments by shapely, naive robustness);
- the auto rule on missions whose measures are known;
- regions reaching beyond the workspace, whose robustness is the whole region's;
- the diagnosis of an infeasible mission within its own time budget;
- ``--stats`` and the plan JSON's ``stats`` and ``settings``.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from shapely.geometry import Point, box

from stlplan.backends import plan
from stlplan.errors import StlplanError
from stlplan.milp.planner import CROWDED, auto_avoidance, build
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.results import Plan
from tests.milp.test_differential import MARGIN, _accept, _random_mission

SPECS = Path(__file__).resolve().parents[2] / "specs"
#: seeds of _random_mission with an obstacle (odd seeds), small enough for three modes
OBSTACLE_SEEDS = (1, 3, 5, 7, 9, 11)


@pytest.mark.parametrize("seed", OBSTACLE_SEEDS)
def test_auto_lazy_and_eager_avoidance_reach_one_optimum(seed):
    text, reqs, shapes, _, _ = _random_mission(seed)
    assert "O" in shapes
    m = loads_mission(text)
    plans = {mode: plan(m, margin=MARGIN, threads=1, avoidance=mode)
             for mode in ("auto", "lazy", "eager")}
    statuses = {p.status for p in plans.values()}
    assert len(statuses) == 1, {k: p.status for k, p in plans.items()}
    if statuses == {"infeasible"}:
        return
    assert statuses == {"optimal"}
    objectives = [p.report.objective for p in plans.values()]
    assert max(objectives) - min(objectives) <= 1e-6 * max(1.0, abs(objectives[0]))
    for mode, p in plans.items():
        rho = _accept(p, reqs, shapes)            # samples and segments clear of O
        assert rho > 0 and rho == pytest.approx(p.robustness, abs=1e-6), mode
        assert p.settings["avoidance"] == mode
        assert p.settings["avoidance_used"] in ("eager", "lazy")
    assert plans["lazy"].settings["avoidance_used"] == "lazy"
    assert plans["eager"].settings["avoidance_used"] == "eager"


def _doors(crowded: bool) -> str:
    """A corridor mission: walls covering 48 % of the workspace (``crowded``) or one
    small block (4 %), an F G stay at the far end."""
    walls = (["obstacle w1 = box(2, 4, 0, 8)", "obstacle w2 = box(6, 8, 2, 10)",
              "obstacle w3 = box(0, 2, 9, 10)", "obstacle w4 = box(8, 10, 0, 1)"]
             if crowded else ["obstacle w1 = box(4, 6, 4, 6)"])
    names = [w.split()[1] for w in walls]
    return "\n".join([
        "mission doors", "time step 1 horizon 20", "workspace box(0, 10, 0, 10)",
        *walls, "region goal = box(8.5, 9.5, 8.5, 9.5)",
        "agent r : double_integrator {", "  start (1, 1)", "  input |ax| <= 1, |ay| <= 1",
        "  state |vx| <= 1.5, |vy| <= 1.5", "}",
        "require reach: F G[0,2] in(goal)",
        "require avoid: G (" + " & ".join(f"!in({n})" for n in names) + ")"]) + "\n"


def test_auto_goes_eager_in_a_crowded_workspace_and_lazy_on_task1():
    crowded = loads_mission(_doors(True))
    mode, pairs, crowd = auto_avoidance(crowded, build(crowded, 1e-3, lazy={}))
    walls = box(2, 0, 4, 8).union(box(6, 2, 8, 10)).union(box(0, 9, 2, 10)).union(
        box(8, 0, 10, 1))
    assert crowd == pytest.approx(walls.area / 100) and crowd >= CROWDED
    assert mode == "eager" and pairs == 4 * 4 * 21        # 4 walls x 4 faces x 21 samples
    sparse = loads_mission(_doors(False))
    mode, pairs, crowd = auto_avoidance(sparse, build(sparse, 1e-3, lazy={}))
    # one block, 84 pairs, beside one SOS1 set of 19 stay windows: 84 > 2 x 19
    assert (mode, pairs, crowd) == ("lazy", 84, pytest.approx(0.04))
    task1 = load_mission(SPECS / "task1.stl")     # stays are SOS1, obstacles bind nowhere
    assert auto_avoidance(task1, build(task1, 1e-3, lazy={}))[0] == "lazy"


def test_a_bad_avoidance_mode_is_refused():
    m = loads_mission(_doors(False))
    with pytest.raises(StlplanError, match="avoidance must be one of auto, eager, lazy"):
        plan(m, avoidance="sometimes")


BEYOND = """\
mission beyond
time step 1 horizon 6
workspace box(0, 10, 0, 10)
region A = box(8, 12, 0, 10)
obstacle W = box(4, 6, -1, 6)
agent r : double_integrator {
  start (1, 8)
  input |ax| <= 1, |ay| <= 1
  state |vx| <= 2, |vy| <= 2
}
require reach: F[0,6] in(A)
require avoid: G !in(W)
maximize robustness
"""


def test_a_region_beyond_the_workspace_counts_whole():
    """Region A reaches 2 m beyond the workspace (x <= 12): the best plan stands at
    x = 10 with robustness min(10 - 8, 12 - 10) = 2 by the whole region, where A cut at
    the workspace's edge would give 0 there; shapely's signed distance agrees."""
    m = loads_mission(BEYOND)
    p = plan(m, threads=1, margin=0.0)
    assert p.status == "optimal"
    assert p.milp_robustness == pytest.approx(2.0, abs=1e-6)
    tr = p.trajectories[0]
    xy = tr.states[:, :2]
    best = max(box(8, 0, 12, 10).exterior.distance(Point(q)) for q in xy
               if box(8, 0, 12, 10).contains(Point(q)))
    assert p.robustness == pytest.approx(min(best, p.robustness), abs=1e-9)
    assert best == pytest.approx(2.0, abs=1e-6)
    wall = box(4, -1, 6, 6)
    assert not any(wall.buffer(-1e-6).contains(Point(q)) for q in xy)


def test_a_region_wholly_outside_and_a_start_outside_are_refused_with_box_order():
    far = BEYOND.replace("region A = box(8, 12, 0, 10)", "region A = box(11, 12, 0, 10)")
    with pytest.raises(StlplanError, match="region A lies entirely outside the workspace"):
        loads_mission(far)
    tall = BEYOND.replace("workspace box(0, 10, 0, 10)", "workspace box(0, 10, 0, 20)")
    with pytest.raises(StlplanError) as exc:
        loads_mission(tall.replace("start (1, 8)", "start (11, 8)"))
    assert "starts outside the workspace" in exc.value.message
    assert exc.value.hint == "the workspace spans x in [0, 10], y in [0, 20]"


UNREACHABLE = BEYOND.replace("horizon 6", "horizon 3").replace("F[0,6]", "F[0,3]").replace(
    "region A = box(8, 12, 0, 10)", "region A = box(9, 10, 0, 10)")


def test_the_diagnosis_keeps_to_its_time_budget():
    """From x = 1 with |a| <= 1 the agent cannot reach x >= 9 in 3 steps: infeasible.
    A budget of 1 us runs at most one (cut-short) solve and says so; the default one runs the
    whole diagnosis (the relaxation and the three larger missions), and both report
    their time."""
    m = loads_mission(UNREACHABLE)
    t0 = time.perf_counter()
    short = plan(m, threads=1, diagnosis_time=1e-6)
    assert short.status == "infeasible"
    assert any("diagnosis stopped at its time budget of 1e-06 s" in n for n in short.notes)
    assert re.match(r"diagnosis: [01] solve\(s\) in [0-9.]+ s \(budget 1e-06 s\)$",
                    short.notes[-1]), short.notes[-1]
    assert time.perf_counter() - t0 < 30
    full = plan(m, threads=1)
    assert not any("stopped at its time budget" in n for n in full.notes)
    assert any("doubling the horizon only" in n for n in full.notes)
    assert full.notes[-1].startswith("diagnosis: ") and "(budget 30 s)" in full.notes[-1]
    assert full.stats["diagnosis_seconds"] > 0


def test_stats_and_settings_on_the_command_line_and_in_the_plan_file(tmp_path):
    spec = SPECS / "reach_avoid.stl"
    out = tmp_path / "plan.json"
    r = subprocess.run([sys.executable, "-m", "stlplan", "plan", str(spec), "--stats",
                        "--threads", "1", "--solver-seed", "2", "--time-limit", "60",
                        "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    shown = {line.split()[1]: line.split("= ")[1] for line in r.stdout.splitlines()
             if line.startswith("stats ")}
    for key in ("variables", "binaries", "rows", "sos1_sets", "lazy_rounds", "nodes",
                "lp_iterations", "root_bound", "build_seconds", "solve_seconds"):
        assert key in shown, key
    body = json.loads(out.read_text())
    assert int(shown["binaries"]) == body["stats"]["binaries"] == body["report"]["binaries"]
    s = body["settings"]
    assert s["solver"] == "scip" and s["solver_version"].startswith("SCIP ")
    assert (s["seed"], s["threads"], s["time_limit"]) == (2, 1, 60)
    assert s["avoidance"] == "auto" and s["intersample"] == "on"
    assert Plan.read(out).settings == s                  # the reader keeps them


def test_check_prints_every_start_coordinate(tmp_path):
    spec = tmp_path / "lti.stl"
    spec.write_text(BEYOND.replace(
        "agent r : double_integrator {\n  start (1, 8)",
        "agent r : lti(A = [[1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]], "
        "B = [[0, 0], [0, 0], [1, 0], [0, 1]], discrete = 1) {\n"
        "  start x = 1, y = 8, s2 = 0, s3 = -0.5").replace(
        "input |ax| <= 1, |ay| <= 1", "input |u0| <= 1, |u1| <= 1").replace(
        "state |vx| <= 2, |vy| <= 2", "state |s2| <= 2, |s3| <= 2"))
    r = subprocess.run([sys.executable, "-m", "stlplan", "check", str(spec)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "start x=1, y=8, s2=0, s3=-0.5;" in r.stdout


@pytest.mark.parametrize("value", ["0.5", "-1", "1e-9", "2"])
def test_lti_discrete_takes_zero_or_one_only(value):
    text = BEYOND.replace(
        "agent r : double_integrator {",
        f"agent r : lti(A = [[0, 0], [0, 0]], B = [[1, 0], [0, 1]], discrete = {value}) {{"
    ).replace("input |ax| <= 1, |ay| <= 1", "input |u0| <= 1, |u1| <= 1").replace(
        "  state |vx| <= 2, |vy| <= 2\n", "")
    with pytest.raises(StlplanError, match="'discrete' of lti must be 0 \\(no\\) or 1 \\(yes\\)"):
        loads_mission(text)
    assert loads_mission(text.replace(f"discrete = {value}", "discrete = 1")).agents[0]


@pytest.mark.parametrize("text", [_doors(True), _random_mission(1)[0],
                                  (SPECS / "reach_avoid.stl").read_text()])
def test_lazy_first_model_made_eager_in_place_is_the_eager_model(text):
    """``auto`` going eager appends the avoidance rows to the model it built first
    (``_all_avoided``) instead of building again: the same columns and rows (sizes,
    kinds, sorted bounds and coefficients) as the eager build, and the same optimum."""
    import numpy as np

    from stlplan.milp.planner import _all_avoided
    from stlplan.milp.solvers import SolveOptions, solve
    m = loads_mission(text)
    a = _all_avoided(build(m, MARGIN, lazy={})).model
    b = build(m, MARGIN).model
    assert (a.num_vars, a.num_rows, a.num_binaries, a.A.nnz) == (
        b.num_vars, b.num_rows, b.num_binaries, b.A.nnz)
    for x, y in ((a.row_lo, b.row_lo), (a.row_hi, b.row_hi), (a.lb, b.lb), (a.ub, b.ub),
                 (a.A.data, b.A.data), (a.c, b.c)):
        assert np.array_equal(np.sort(x), np.sort(y))
    ra, rb = (solve(mm, "scip", SolveOptions(threads=1)) for mm in (a, b))
    assert ra.status == rb.status
    if ra.objective is not None:
        assert ra.objective == pytest.approx(rb.objective, abs=1e-7)


def test_a_stopped_lazy_round_keeps_its_best_pooled_solution_that_avoids_every_region():
    """Ctrl-C or the time limit in a lazy round whose best solution enters an obstacle:
    the plan is the best of the solver's other solutions that enters none (real SCIP
    solutions of the first round's model), or no plan when none avoids them."""
    import numpy as np

    from stlplan.milp.planner import _all_avoided, _best_avoiding
    from stlplan.milp.solvers import SolveOptions, SolveResult, Status, solve
    m = loads_mission(_doors(False))
    first = build(m, MARGIN, lazy={})
    through = solve(first.model, "scip", SolveOptions(threads=1))
    assert through.status == Status.OPTIMAL and first.inverse.violations(through.x)
    around = solve(_all_avoided(build(m, MARGIN, lazy={})).model, "scip",
                   SolveOptions(threads=1))
    x = around.x[:first.model.num_vars]               # the first model's columns first
    assert not first.inverse.violations(x)
    stopped = SolveResult(Status.INTERRUPTED, through.x, through.objective, through.bound,
                          0.0, 1.0, "scip",
                          pool=((through.objective, through.x), (around.objective, x)))
    kept = _best_avoiding(stopped, first.inverse)
    assert kept.status == Status.INTERRUPTED and np.array_equal(kept.x, x)
    assert kept.objective == around.objective
    assert kept.gap is not None and kept.gap >= 0
    none = _best_avoiding(replace(stopped, status=Status.TIME_LIMIT,
                                  pool=stopped.pool[:1]), first.inverse)
    assert none.status == Status.TIME_LIMIT and none.x is None and none.objective is None
