"""Audit regressions for the control commands: a ``--duration`` far beyond what can be
simulated is refused at once (exit 2, the limit named) instead of hanging while the
simulation's arrays and the network's topology are built for it."""

from __future__ import annotations

import time

import pytest

from stlplan.cli import main
from tests.conftest import REPO


@pytest.mark.parametrize("command, spec", [
    ("formation", "formation_square.stl"),       # unicycles, virtual structure
    ("formation", "attitude_consensus.stl"),     # rigid bodies
    ("follow", "follow_parallel.stl"),           # AUVs, leader coordination
    ("follow", "follow_shrunk_circle.stl"),      # AUVs, consensus over the network
])
def test_huge_duration_refused_quickly(command, spec, capsys):
    start = time.perf_counter()
    assert main([command, str(REPO / "specs" / spec), "--duration", "1e9"]) == 2
    assert time.perf_counter() - start < 10
    err = capsys.readouterr().err
    assert "at most 1e+06 are simulated" in err and "Traceback" not in err



@pytest.mark.parametrize("extra, flag", [
    (["--tube", "0.0001"], "--tube"),          # was "coordinated", exit 0: never checked
    (["--noise", "0.5"], "--noise"),
    (["--plant", "unicycle"], "--plant"),
    (["--alarm", "5", "--replan"], "--alarm, --replan"),
])
def test_run_on_a_network_mission_refuses_tracking_options(extra, flag, capsys):
    start = time.perf_counter()
    assert main(["run", str(REPO / "specs" / "coop_simultaneous.stl"), *extra,
                 "--quiet"]) == 2
    assert time.perf_counter() - start < 10          # refused before planning
    out = capsys.readouterr()
    assert f"{flag} " in out.err and "not used there" in out.err
    assert "coordinated" not in out.out and "Traceback" not in out.err


def test_coordinate_refuses_a_plan_of_another_mission(tmp_path, capsys):
    """coop_disconnected has the same agents as coop_simultaneous: its plan was
    coordinated over the other network and called "coordinated", exit 0."""
    from stlplan.backends import plan
    from stlplan.mission.loader import load_mission
    other = tmp_path / "other.json"
    other.write_text(plan(load_mission(REPO / "specs" / "coop_disconnected.stl")).to_json())
    assert main(["coordinate", str(REPO / "specs" / "coop_simultaneous.stl"),
                 "--plan", str(other)]) == 2
    out = capsys.readouterr()
    assert "other.json is a plan of mission 'coop_disconnected'" in out.err
    assert "coordinated" not in out.out
