"""``stlplan verify`` refuses what it cannot verify (issues 13 and 14): plans of another
mission or of another version of it (the mission fingerprint), plans too short for the
mission or with non-finite numbers, uncertainty names that are no state or input,
bad counts; and Ctrl-C stops it with exit 130."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from stlplan.backends import plan as make_plan
from stlplan.cli import main
from stlplan.errors import StlplanError
from stlplan.mission.fingerprint import check_plan_matches, fingerprint
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.results import Plan

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "verify" / "disturbed_reach.stl"
OTHER = ROOT / "specs" / "reach_avoid.stl"        # another mission, the same agent r


def _exit(argv: list[str]) -> int:
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:                   # argparse's usage errors
        return int(exc.code)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    mission = load_mission(SPEC)
    p = make_plan(mission, "milp")
    d = tmp_path_factory.mktemp("match")
    path = d / "plan.json"
    path.write_text(p.to_json())
    return mission, p, path, d


def test_fingerprint_covers_what_a_plan_must_be_and_nothing_else():
    text = SPEC.read_text()
    base = fingerprint(loads_mission(text))
    assert base == fingerprint(load_mission(SPEC)) and base.startswith("sha256:")
    same = [text.replace("minimize effort", "maximize robustness"),
            text + "option time_limit = 30\n",
            text.replace("# A MILP plan", "# a comment changed")]
    for t in same:
        assert fingerprint(loads_mission(t)) == base
    changed = [text.replace("box(3, 6, 2, 6)", "box(3, 6, 2, 6.5)"),
               text.replace("time step 0.5", "time step 0.25"),
               text.replace("horizon 10", "horizon 12"),
               text.replace("size 0.1", "size 0.2"),
               text.replace("|ax| <= 1", "|ax| <= 2"),
               text.replace("F G[0,2] goal", "F G[0,1] goal")]
    for t in changed:
        assert fingerprint(loads_mission(t)) != base, t


def test_plans_carry_the_fingerprint_through_json(planned):
    mission, p, path, _ = planned
    assert p.fingerprint == fingerprint(mission)
    assert Plan.read(str(path)).fingerprint == p.fingerprint
    robust = make_plan(mission, "milp", epsilon=0.05)   # of the original mission
    assert robust.fingerprint == p.fingerprint


def test_a_plan_of_another_mission_with_the_same_agent_is_refused(planned, tmp_path, capsys):
    """reach_avoid and disturbed_reach both have one double integrator r: before, the
    reach_avoid plan was verified against disturbed_reach's wall (issue 13)."""
    other = make_plan(load_mission(OTHER), "milp")
    f = tmp_path / "ra.json"
    f.write_text(other.to_json())
    assert _exit(["verify", f, "--spec", SPEC]) == 2
    err = capsys.readouterr().err
    assert "ra.json is a plan of mission 'reach_avoid'" in err and "disturbed_reach" in err


def test_a_plan_of_an_edited_spec_is_refused(planned, tmp_path, capsys):
    _, _, path, _ = planned
    edited = tmp_path / "disturbed_reach.stl"
    edited.write_text(SPEC.read_text().replace("box(3, 6, 2, 6)", "box(3, 6, 2, 7)"))
    assert _exit(["verify", path, "--spec", edited]) == 2
    err = capsys.readouterr().err
    assert "another version of mission 'disturbed_reach'" in err and "plan the mission again" in err


def _write(tmp_path: Path, name: str, body: dict) -> Path:
    f = tmp_path / name
    f.write_text(json.dumps(body, allow_nan=True))
    return f


def test_old_plans_without_fingerprint_are_checked_by_their_samples(planned, tmp_path, capsys):
    """A plan file without a fingerprint (older files) is still refused when its agents,
    sample count or times do not fit the mission; one that fits is verified."""
    _, _, path, _ = planned
    body = json.loads(path.read_text())
    body.pop("fingerprint")
    ok = _write(tmp_path, "old.json", body)
    assert _exit(["verify", ok, "--spec", SPEC, "--disturbance", "0.02"]) == 0
    capsys.readouterr()
    short = json.loads(json.dumps(body))                 # one sample of a 20-step mission
    a = short["agents"]["r"]
    a["times"] = a["times"][:1]
    a["states"] = {k: v[:1] for k, v in a["states"].items()}
    a["inputs"] = {k: [] for k in a["inputs"]}
    assert _exit(["verify", _write(tmp_path, "short.json", short), "--spec", SPEC]) == 2
    assert "short.json: agent r has 1 samples" in capsys.readouterr().err
    shifted = json.loads(json.dumps(body))
    shifted["agents"]["r"]["times"] = [t + 0.25 for t in body["agents"]["r"]["times"]]
    assert _exit(["verify", _write(tmp_path, "shifted.json", shifted), "--spec", SPEC]) == 2
    assert "sample times are not k * 0.5" in capsys.readouterr().err
    renamed = json.loads(json.dumps(body))
    renamed["agents"] = {"q": body["agents"]["r"]}
    assert _exit(["verify", _write(tmp_path, "renamed.json", renamed), "--spec", SPEC]) == 2
    assert "has agents q" in capsys.readouterr().err


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_numbers_in_the_plan_are_exit_2_naming_the_file(planned, tmp_path, capsys,
                                                                  value):
    """Before: a GEOSException from shapely, exit 70 (issue 14)."""
    _, _, path, _ = planned
    body = json.loads(path.read_text())
    body["agents"]["r"]["states"]["x"][3] = value
    f = _write(tmp_path, "nan.json", body)
    assert _exit(["verify", f, "--spec", SPEC]) == 2
    err = capsys.readouterr().err
    assert "nan.json" in err and "Traceback" not in err and "internal error" not in err
    mission, p, _, _ = planned
    tr = p.trajectories[0]
    states = tr.states.copy()
    states[3, 0] = value
    bad = replace(p, trajectories=(replace(tr, states=states),))
    with pytest.raises(StlplanError, match="not finite"):
        check_plan_matches(mission, bad, "bad.json", "spec.stl")


@pytest.mark.parametrize("option, value, valid", [
    ("--x0-box", "X=0.5", "vx, vy, x, y"),
    ("--disturbance", "AX=5", "ax, ay"),
    ("--x0-box", "q.x=0.5", "agents: r"),
    ("--noise", "r.ax=0.1", "vx, vy, x, y"),
    ("--disturbance", "x=0.1", "ax, ay"),
])
def test_unknown_uncertainty_names_are_exit_2_naming_the_valid_ones(planned, option, value,
                                                                    valid, capsys):
    """Before: an unknown name meant a zero half-width, "width 0 m ... safe" (issue 13)."""
    _, _, path, _ = planned
    assert _exit(["verify", path, "--spec", SPEC, option, value]) == 2
    err = capsys.readouterr().err
    assert option in err and valid in err


def test_known_names_per_agent_still_work(planned, capsys):
    _, _, path, _ = planned
    assert _exit(["verify", path, "--spec", SPEC, "--x0-box", "r.x=0.5,y=0.02"]) in (0, 1)
    out = capsys.readouterr().out
    assert "largest position width 1" in out           # x's 0.5 half-width is used


def test_bad_counts_are_exit_2(planned, capsys):
    _, _, path, _ = planned
    assert _exit(["verify", path, "--spec", SPEC, "--samples", "-1"]) == 2
    assert "--samples" in capsys.readouterr().err
    spec = ROOT / "specs" / "verify" / "two_quadrotors.stl"
    assert _exit(["control-sets", spec, "--separation", "nan"]) == 2
    assert "--separation" in capsys.readouterr().err


def test_ctrl_c_stops_verify_quickly_with_130(planned):
    """SIGINT while the tubes are computed (a slow run: 4000 pieces per step, ~9 s on an
    idle machine, the signal 3 s in, after the imports) ends the
    command within a few seconds. Exit 130; a Python killed by the re-raised SIGINT
    reports -2 to its parent, which a shell shows as 130 too."""
    _, _, path, _ = planned
    p = subprocess.Popen([sys.executable, "-m", "stlplan", "verify", str(path), "--spec",
                          str(SPEC), "--disturbance", "0.02", "--substeps", "4000"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    assert p.poll() is None, "the run ended before it could be interrupted"
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert time.monotonic() - t0 < 5.0
    assert p.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err
