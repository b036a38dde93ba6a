"""Obstacle avoidance under formation constraints: the formation frame follows a
trajectory planned by ``stlplan plan`` (``frame plan(agent = NAME)``, ``--frame-plan``)
around an obstacle grown by the formation's radius plus an allowance. The verdict on
``G !in(v, rock)`` is checked against shapely distances of the executed vehicles'
positions to the rock; planned with the rock NOT grown, the vehicles hit it and the
verdict says so."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Point

from stlplan.backends import plan as make_plan
from stlplan.control.formation import planned_frame, simulate_formation
from stlplan.errors import SpecError, StlplanError
from stlplan.mission.loader import load_mission, loads_mission

REPO = Path(__file__).resolve().parents[2]
SPEC = REPO / "specs" / "formation_obstacles.stl"
FRAME = REPO / "specs" / "formation_obstacles_frame.stl"
RADIUS = 1 / math.sqrt(3) + 0.2          # the triangle of side 1 plus the allowance


@pytest.fixture(scope="module")
def runs():
    m = load_mission(SPEC)
    out = {}
    for grow in (RADIUS, 0.0):
        p = make_plan(load_mission(FRAME, {"clearance": grow}), "milp", time_limit=60)
        assert p.satisfied
        out[grow] = (p, simulate_formation(m, rate=50, frame_plan=p))
    return m, out


def shapely_clearance(m, r) -> float:
    """min over vehicles and samples of the distance outside the rock (<= 0: inside)."""
    rock = m.regions["rock"].shape.polygon
    worst = math.inf
    for i in range(len(r.agents)):
        for x, y in r.states[:, i, :2]:
            p = Point(x, y)
            worst = min(worst, -rock.exterior.distance(p) if rock.contains(p)
                        else rock.distance(p))
    return worst


@pytest.mark.parametrize("grow", [RADIUS, 0.0])
def test_the_clearance_verdict_matches_shapely(runs, grow):
    m, out = runs
    _, r = out[grow]
    d = shapely_clearance(m, r)
    req = dict(r.requirements)
    assert req["clear"] == pytest.approx(d, abs=1e-6)
    assert (r.verdict == "satisfied") == (min(req.values()) > 0)
    if grow:                 # grown by radius + allowance: everyone keeps clear
        assert d > 0
        assert r.clearance >= r.radius - 1e-3 and r.radius == pytest.approx(RADIUS)
    else:                    # not grown: the frame hugs the rock and vehicles enter it
        assert d < 0 and r.verdict == "violated" and ("clear", req["clear"]) in r.failed
        assert r.clearance < r.radius and any("plan it with the obstacles grown" in n
                                              for n in r.notes)


def test_the_frame_follows_the_plan_with_heading_along_its_velocity(runs):
    _, out = runs
    p, r = out[RADIUS]
    t = r.times
    pos = p.evaluate(np.minimum(t, 30.0))["frame"]
    assert np.abs(r.frame[:, :2] - pos).max() < 1e-12
    v = np.diff(pos, axis=0)
    moving = np.hypot(v[:, 0], v[:, 1]) > 1e-9
    heading = np.arctan2(v[:, 1], v[:, 0])
    gap = np.angle(np.exp(1j * (r.frame[:-1, 2] - heading)))
    assert np.abs(gap[moving]).max() < 1e-9
    # the leader's estimate is the frame: the followers' converge to it between corners
    assert r.estimation_error[-1].max() < 1e-6


def test_a_plan_frame_needs_the_plan_and_its_agent():
    m = load_mission(SPEC)
    with pytest.raises(StlplanError, match="--frame-plan PLAN.json"):
        simulate_formation(m, rate=20)
    with pytest.raises(StlplanError, match="agent 'frame'"):
        planned_frame(make_plan(load_mission(FRAME), "milp").__class__(
            "other", "milp", "optimal"), "frame", np.arange(3.0))
    with pytest.raises(SpecError, match="frame plan needs agent = NAME") as exc:
        loads_mission(SPEC.read_text().replace("plan(agent = frame, allowance = 0.2)",
                                               "plan(allowance = 0.2)"))
    assert exc.value.loc.line == SPEC.read_text().splitlines().index(
        "  frame plan(agent = frame, allowance = 0.2)") + 1


def test_the_command_reads_the_plan(stlplan_cli, tmp_path):
    plan = tmp_path / "frame.json"
    r = stlplan_cli("plan", FRAME, "--set", f"clearance={RADIUS}", "-o", plan)
    assert r.returncode == 0, r.stdout + r.stderr
    r = stlplan_cli("formation", SPEC, "--frame-plan", plan)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "clearance  the desired frame path keeps" in r.stdout
    r = stlplan_cli("formation", SPEC, "--rate", "20")
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--frame-plan" in r.stderr
