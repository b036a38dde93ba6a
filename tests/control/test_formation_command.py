"""``stlplan formation`` through the real CLI: verdicts and exit codes, the JSON and PNG
outputs, and bad input (exit 2, located messages, no traceback)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stlplan.errors import SpecError
from stlplan.mission.loader import loads_mission

REPO = Path(__file__).resolve().parents[2]
LINE = REPO / "specs" / "formation_line.stl"


def test_line_spec_satisfied_with_json_and_plot(stlplan_cli, tmp_path):
    out, png = tmp_path / "line.json", tmp_path / "line.png"
    r = stlplan_cli("formation", LINE, "-o", out, "--plot", png, "--rate", "20")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "verdict    satisfied" in r.stdout
    data = json.loads(out.read_text())
    assert data["schema"] == "stlplan.formation/1" and data["verdict"] == "satisfied"
    assert data["theory"]["guaranteed"] is True
    # the JSON's requirement value is the monitor's, recomputed here from its own series
    t = np.array(data["times"])
    err = np.max([data["formation_error"][a] for a in data["agents"]], axis=0)
    w = (t >= 10 - 1e-9) & (t <= 40 + 1e-9)
    assert data["requirements"]["form"] == pytest.approx(np.min(0.02 - err[w]), abs=1e-9)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_violated_requirement_exits_1(stlplan_cli, tmp_path):
    spec = tmp_path / "tight.stl"
    spec.write_text(LINE.read_text().replace("formation_error <= 0.02",
                                             "formation_error <= 0.00001"))
    r = stlplan_cli("formation", spec, "--rate", "20")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "VIOLATED: requirement form fails" in r.stdout


def test_switching_rendezvous_guaranteed_and_broken_union_not(stlplan_cli, tmp_path):
    spec = REPO / "specs" / "rendezvous_switching.stl"
    r = stlplan_cli("formation", spec, "--rate", "20")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "guarantee  yes" in r.stdout
    broken = tmp_path / "broken.stl"      # a4 -> a5 never scheduled: a5 never hears anyone
    broken.write_text(spec.read_text().replace("{a2 -> a3, a4 -> a5}", "{a2 -> a3}"))
    r = stlplan_cli("formation", broken, "--rate", "20")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "guarantee  NO" in r.stdout


def test_bad_input_exits_2_without_traceback(stlplan_cli, tmp_path):
    no_block = REPO / "specs" / "coop_switching.stl"
    r = stlplan_cli("formation", no_block)
    assert r.returncode == 2 and "has no `formation` block" in r.stderr
    r = stlplan_cli("formation", LINE, "--rate", "0")
    assert r.returncode == 2 and "--rate" in r.stderr
    r = stlplan_cli("formation", LINE, "-o", LINE)
    assert r.returncode == 2
    for res in (r,):
        assert "Traceback" not in res.stdout + res.stderr


def test_run_too_short_to_monitor_exits_3(stlplan_cli):
    r = stlplan_cli("formation", LINE, "--duration", "5", "--rate", "10")
    assert r.returncode == 3, r.stdout + r.stderr
    assert "requirement form was not evaluated" in r.stdout
    assert "verdict    unknown" in r.stdout


BASE = """time step 0.1 horizon 20
workspace box(-5, 5, -5, 5)
agent r1 : unicycle { start (0, 0) }
agent r2 : unicycle { start (1, 0) }
require G[5,10] formation_error <= 0.1
network undirected { edges r1 - r2 }
"""


@pytest.mark.parametrize("block, message, line, col", [
    ("formation line(spacing = -1) { }", "the line's spacing must be a positive", 7, 16),
    ("formation line(side = 1) { }", "formation line takes (spacing = ...), not 'side'", 7, 16),
    ("formation line { }", "formation line needs its spacing", 7, 11),
    ("formation point {\n  agents r1, r1 }", "agent r1 is listed twice", 8, 14),
    ("formation point {\n  agents r1 }", "every agent takes part in the formation; missing: r2",
     8, 3),
    ("formation point { leader r1\n  frame spiral(speed = 1) }", "unknown frame motion", 8, 9),
    ("formation point { leader r1\n  frame circle(speed = 1) }", "needs a nonzero rate", 8, 3),
    ("formation point { leader r1 frame line(speed = 1)\n  lookahead 0 }",
     "the lookahead d (metres) must be a positive number", 8, 3),
    ("formation point { leader r1\n  frame waypoints(points = [[0, 0]], speed = 1) }",
     "at least two points", 8, 19),
    ("formation square(side = 1) {\n  offset r1 (0, 0) }", "the shape square places", 8, 3),
])
def test_bad_blocks_are_located(block, message, line, col):
    with pytest.raises(SpecError) as info:
        loads_mission(BASE + block, "m.stl")
    assert message in info.value.message
    assert (info.value.loc.line, info.value.loc.column) == (line, col)


def test_per_agent_signal_of_unknown_agent_is_located():
    text = BASE.replace("require G[5,10] formation_error", "require G[5,10] r7.formation_error")
    with pytest.raises(SpecError) as info:
        loads_mission(text + "formation point { }", "m.stl")
    assert "undefined agent 'r7'" in info.value.message and info.value.loc.line == 5


def test_the_figure_draws_the_missions_regions_and_obstacles(monkeypatch):
    """The paths panel shows each region and obstacle of the mission (its polygon's
    corners, as declared), as the plan figure does."""
    import stlplan.plot
    from stlplan.control.formation import simulate_formation
    from stlplan.control.formation_plot import formation_figure
    text = LINE.read_text().replace("workspace box(-2, 12, -3, 3)",
                                    "workspace box(-2, 12, -3, 3)\n"
                                    "region dock = box(8, 9, -1, 1)\n"
                                    "obstacle rock = box(4, 5, 1.5, 2.5)")
    m = loads_mission(text)
    seen = []
    real = stlplan.plot.png
    monkeypatch.setattr(stlplan.plot, "png", lambda fig, dpi=110: seen.append(fig)
                        or real(fig, dpi))
    formation_figure(simulate_formation(m, duration=5.0, rate=20), m)
    paths = seen[0].axes[0]
    corners = [sorted(map(tuple, np.round(p.get_xy(), 9).tolist())) for p in paths.patches]
    for name in ("dock", "rock"):
        want = sorted(set(m.regions[name].shape.polygon.exterior.coords))
        assert any(sorted(set(c)) == want for c in corners), name
