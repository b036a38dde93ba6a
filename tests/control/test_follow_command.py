"""``stlplan follow``: the verdict is the monitor's on the executed run, checked here
against an independent evaluation of the requirement on the JSON's states (distance
to the straight paths by hand); exit codes 0 / 1 / 2 / 3; JSON and plot written."""

from __future__ import annotations

import json

import numpy as np
import pytest

SPEC = """mission two_lines
time step 0.5 horizon 20
workspace box(-10, 80, -10, 20)
path P1 = line((0, 0), (60, 0))
path P2 = line((0, 8), (60, 8))
agent a1 : auv { start x = 4, y = -2, psi = 0.2, u = 1.5  follow P1 at 1.5 }
agent a2 : auv { start x = 0, y = 9, psi = 0, u = 1.5  follow P2 at 1.5 }
coordinate paths leader a1
require on_path: G[12,20] (path_error(a1) <= {tol} & path_error(a2) <= {tol})
require apart: G dist(a1, a2) >= 2
"""


@pytest.fixture(scope="module")
def satisfied(tmp_path_factory, stlplan_cli):
    d = tmp_path_factory.mktemp("follow")
    spec = d / "two_lines.stl"
    spec.write_text(SPEC.replace("{tol}", "0.2"))
    r = stlplan_cli("follow", spec, "-o", d / "out.json", "--plot", d / "out.png")
    return r, json.loads((d / "out.json").read_text()), d


def test_satisfied_run_exits_0_and_the_verdict_matches_an_independent_check(satisfied):
    r, out, d = satisfied
    assert r.returncode == 0, r.stdout + r.stderr
    assert "verdict    satisfied" in r.stdout
    assert out["schema"] == "stlplan.follow/1" and out["verdict"] == "satisfied"
    t = np.array(out["times"])
    window = (t >= 12 - 1e-9) & (t <= 20 + 1e-9)
    rho_by_hand = min(0.2 - np.abs(np.array(out["agents"][a]["states"])[window, 1] - y0).max()
                      for a, y0 in (("a1", 0.0), ("a2", 8.0)))
    reported = dict((q["name"], q["robustness"]) for q in out["requirements"])
    assert reported["on_path"] == pytest.approx(rho_by_hand, abs=1e-6)
    s1, s2 = (np.array(out["agents"][a]["states"]) for a in ("a1", "a2"))
    gap = np.hypot(s1[:, 0] - s2[:, 0], s1[:, 1] - s2[:, 1]).min() - 2
    assert reported["apart"] == pytest.approx(gap, abs=1e-9)
    # the coordination error is the spread of x / 60 once both are on their lines
    x = np.column_stack([s1[:, 0], s2[:, 0]]).clip(0, 60) / 60
    assert np.allclose(out["coordination_error"][-5:], np.ptp(x, axis=1)[-5:], atol=1e-4)
    assert (d / "out.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_violated_requirement_exits_1_naming_it(tmp_path, stlplan_cli):
    spec = tmp_path / "tight.stl"
    spec.write_text(SPEC.replace("{tol}", "1e-9").replace("G[12,20]", "G[0,20]"))
    r = stlplan_cli("follow", spec, "--duration", "20")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "requirement on_path fails" in r.stdout


def test_a_run_shorter_than_the_formula_cannot_be_judged_exit_3(tmp_path, stlplan_cli):
    spec = tmp_path / "short.stl"
    spec.write_text(SPEC.replace("{tol}", "0.2"))
    r = stlplan_cli("follow", spec, "--duration", "2")
    assert r.returncode == 3, r.stdout + r.stderr
    assert "cannot be monitored" in r.stdout and "Traceback" not in r.stderr


def test_a_mission_without_paths_is_bad_input(tmp_path, stlplan_cli):
    spec = tmp_path / "nopath.stl"
    spec.write_text("time step 1 horizon 5\nworkspace box(0, 10, 0, 10)\n"
                    "agent a : auv { start (1, 1) }\nrequire G a.x >= 0\n")
    r = stlplan_cli("follow", spec)
    assert r.returncode == 2 and "has no path following" in r.stderr
    assert "Traceback" not in r.stderr


def test_bad_options_are_refused(tmp_path, stlplan_cli):
    spec = tmp_path / "two_lines.stl"
    spec.write_text(SPEC.replace("{tol}", "0.2"))
    r = stlplan_cli("follow", spec, "--delay", "zz=1")
    assert r.returncode == 2 and "no agent 'zz'" in r.stderr
    r = stlplan_cli("follow", spec, "--duration", "-1")
    assert r.returncode == 2 and "Traceback" not in r.stderr


@pytest.mark.parametrize("name", ["follow_parallel", "follow_shrunk_circle", "follow_tracking"])
def test_fmt_round_trips_the_follow_specs(name):
    """`stlplan fmt` keeps paths, follow/track items and `coordinate paths`."""
    from dataclasses import replace
    from pathlib import Path

    from stlplan.mission.loader import load_mission, loads_mission
    from stlplan.mission.printer import mission_text

    m = load_mission(Path(__file__).resolve().parents[2] / "specs" / f"{name}.stl")
    text = mission_text(m)
    back = loads_mission(text, "fmt", m.name)
    assert replace(back, source=m.source) == m
    assert m.following is not None and back.following == m.following
    assert mission_text(back) == text
