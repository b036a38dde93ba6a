"""``stlplan verify`` end to end: a MILP plan safe under a small disturbance, unsafe
under a larger one, and bad input as exit 2."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from stlplan.backends import plan as make_plan
from stlplan.cli import main
from stlplan.mission.loader import load_mission
from stlplan.results import Plan
from stlplan.verify import reach
from stlplan.verify.tubes import UncertaintySpec, agent_model, verify_plan
from tests.conftest import planned as plan_file

SPEC = Path(__file__).resolve().parents[2] / "specs" / "verify" / "disturbed_reach.stl"


def _exit(argv: list[str]) -> int:
    """The exit code of ``stlplan ARGV`` run in-process (argparse's usage errors exit
    by SystemExit; every other error returns its code)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    mission, p, path = plan_file(SPEC, tmp_path_factory, "milp")
    assert p.satisfied
    return mission, p, path


@pytest.mark.parametrize("spec", sorted((SPEC.parent).glob("*.stl")))
def test_specs_are_valid_missions(spec, capsys):
    assert main(["check", str(spec)]) == 0, capsys.readouterr().err


def test_safe_under_the_stated_disturbance(stlplan_cli, planned, tmp_path):
    _, _, path = planned
    ok = stlplan_cli("verify", path, "--spec", SPEC, "--x0-box", "0.02", "--disturbance", "0.02",
                     "--plot", tmp_path / "tube.png")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "verdict    safe" in ok.stdout
    assert (tmp_path / "tube.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"



def test_unsafe_under_a_larger_disturbance(planned, capsys, tmp_path):
    _, _, path = planned
    report = tmp_path / "report.json"
    assert main(["verify", str(path), "--spec", str(SPEC), "--x0-box", "0.02",
                 "--disturbance", "0.3", "--steps", "-o", str(report)]) == 1
    out = capsys.readouterr().out
    assert "UNSAFE: first at step" in out and "obstacle wall" in out
    body = json.loads(report.read_text())
    assert body["schema"] == "stlplan.verify/1" and body["verdict"] == "unsafe"
    assert f"UNSAFE: first at step {body['first_unsafe']} " in out
    assert min(body["clearance"]) == pytest.approx(body["min_clearance"])
    assert body["conflicts"][0]["other"] == "obstacle wall"


def _runs_clearance(mission, p, v, runs=4000):
    """Clearance (metres) of simulated disturbed runs of the closed loop from the wall
    at the samples: distance minus the vehicle's radius, negative on a collision."""
    agent = mission.agents[0]
    tr = p.trajectories[0]
    _, model = agent_model(agent, mission.dt)
    t = v.tubes[0]
    errs = reach.simulate_errors(reach.closed_loop(model, t.gain), model.B, t.gain,
                                 t.uncertainty, len(tr.times) - 1, runs,
                                 np.random.default_rng(0), True)
    xy = tr.states[:, None, :2] + errs[:, :, :2]
    wall = mission.regions["wall"]
    return -wall.signed_distance(xy.reshape(-1, 2), np.repeat(tr.times, runs)) - agent.size


def test_verdicts_match_simulated_runs(planned):
    """Under the larger disturbance a concrete disturbed run hits the wall (the unsafe
    verdict is not an artefact of over-approximation); under the stated one no run
    comes closer than the tube's minimum clearance."""
    mission, p, _ = planned
    large = verify_plan(mission, p, UncertaintySpec(0.02, 0.3, 0.0), intersample=False)
    assert not large.report.safe
    assert _runs_clearance(mission, p, large).min() < 0
    small = verify_plan(mission, p, UncertaintySpec(0.02, 0.02, 0.0), intersample=False)
    assert small.report.safe
    assert _runs_clearance(mission, p, small).min() >= small.report.min_clearance - 1e-9


def test_tubes_and_verdict_agree_with_the_python_api(planned):
    mission, p, _ = planned
    small = verify_plan(mission, p, UncertaintySpec(0.02, 0.02, 0.0))
    large = verify_plan(mission, p, UncertaintySpec(0.02, 0.3, 0.0))
    assert small.report.safe and not large.report.safe
    assert small.report.min_clearance > large.report.min_clearance
    # the inter-sample enclosure never reports more clearance than the samples alone
    samples = verify_plan(mission, p, UncertaintySpec(0.02, 0.02, 0.0), intersample=False)
    assert small.report.min_clearance <= samples.report.min_clearance + 1e-12


@pytest.mark.parametrize("extra, message", [
    (["--disturbance", "lots"], "--disturbance: expected a bound >= 0"),
    (["--noise", "x=-1"], ">= 0"),
    (["--x0-box", "x"], "--x0-box: expected a bound >= 0"),
    (["--order", "0"], "--order"),
])
def test_bad_options_exit_2(planned, extra, message, capsys):
    _, _, path = planned
    assert _exit(["verify", str(path), "--spec", str(SPEC), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_bad_files_exit_2(planned, tmp_path, capsys):
    _, p, path = planned
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")

    def verify(*args) -> tuple[int, str]:
        code = main(["verify", *map(str, args)])
        return code, capsys.readouterr().err
    code, err = verify(junk, "--spec", SPEC)
    assert code == 2 and "not JSON" in err
    code, err = verify(tmp_path / "missing.json", "--spec", SPEC)
    assert code == 2 and "no such plan file" in err
    gain = tmp_path / "gain.json"
    gain.write_text(json.dumps([[1.0, 2.0]]))
    code, err = verify(path, "--spec", SPEC, "--gain", gain)
    assert code == 2 and "must be 2 x 4" in err
    code, err = verify(path, "--spec", SPEC.parent / "fixed_wing.stl")
    assert code == 2 and "is a plan of mission 'disturbed_reach'" in err
    assert Plan.from_json(path.read_text()).mission == p.mission


def test_a_user_gain_is_used(planned, tmp_path, capsys):
    _, _, path = planned
    gain = tmp_path / "gain.json"
    gain.write_text(json.dumps({"r": [[0.5, 0, 1.0, 0], [0, 0.5, 0, 1.0]]}))
    assert main(["verify", str(path), "--spec", str(SPEC), "--gain", str(gain),
                 "--disturbance", "0.02"]) == 0
    assert re.search(r"gain \|K\| 1 \(linear;", capsys.readouterr().out, re.M)


@pytest.mark.parametrize("name", ["two_quadrotors", "fixed_wing"])
def test_control_sets_command(name, capsys, tmp_path):
    spec = SPEC.parent / f"{name}.stl"
    assert main(["control-sets", str(spec), "--plot", str(tmp_path / "sets.png")]) == 0
    out = capsys.readouterr().out
    assert "verdict    verified" in out and out.count("set        ") == 2
    assert (tmp_path / "sets.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["control-sets", str(spec), "--separation", "1000"]) == 1
    assert "infeasible" in capsys.readouterr().out


def test_control_sets_bad_input(capsys):
    assert main(["control-sets", str(SPEC)]) == 2
    assert "no requirement G[a,b] dist" in capsys.readouterr().err
    spec = SPEC.parent / "fixed_wing.stl"
    assert main(["control-sets", str(spec), "--direction", "0,0"]) == 2
    assert "not both zero" in capsys.readouterr().err


def test_agent_separation_between_samples_is_caught():
    """specs/two_agents.stl asks dist(a, b) >= 1. Planned with separation enforced at the
    samples only (--no-intersample), the agents cross between samples, closer than 1 m:
    the tube check with --separation 1 finds it; the samples alone do not. The default
    plan (the separating face held over each step) passes the same check."""
    from stlplan.dynamics.lti import zoh
    spec = SPEC.parents[1] / "two_agents.stl"
    mission = load_mission(spec)
    unc = UncertaintySpec(0.0, 0.001, 0.0)
    assert verify_plan(mission, make_plan(mission, "milp"), unc, separation=1.0).report.safe
    p = make_plan(mission, "milp", intersample=False)
    assert verify_plan(mission, p, unc, intersample=False, separation=0.9).report.safe
    rep = verify_plan(mission, p, unc, separation=1.0).report
    assert not rep.safe
    # the nominal motion itself, finely sampled (held inputs), comes closer than 1 m
    A, B, c, _ = agent_model(mission.agents[0], mission.dt)[0] + (None,)
    fine = zoh(A, B, c, mission.dt / 50)
    xs = []
    for tr in p.trajectories:
        us = np.repeat(tr.inputs, 50, axis=0)
        xs.append(fine.rollout(tr.states[0], us)[:, :2])
    gap = np.hypot(*(xs[0] - xs[1]).T)
    assert gap.min() < 1.0 and gap[::50].min() >= 1.0 - 1e-6
