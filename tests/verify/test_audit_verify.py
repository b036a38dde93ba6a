"""Audit regressions for ``verify``: a plan whose samples do not follow its own inputs
through the agent's model, or that starts elsewhere than the mission's start, is
refused (exit 2), not certified around states the tracked vehicle does not follow.

The oracle is written here: the closed loop verify defines (u = clip(u_ref - K (x -
x_ref), bounds), the double integrator integrated exactly between samples) and shapely
distances to the wall: on the edited plan it hits the wall, which the old code called
"safe" with 0.37 m to spare."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import shapely
from scipy.linalg import expm

from stlplan.cli import main
from stlplan.errors import StlplanError
from stlplan.results import Plan, Trajectory
from stlplan.verify.tubes import UncertaintySpec, agent_model, verify_plan
from tests.conftest import REPO, planned

REACH = REPO / "specs" / "verify" / "disturbed_reach.stl"


@pytest.fixture(scope="module")
def reach(tmp_path_factory):
    return planned(REACH, tmp_path_factory)


def _with(plan: Plan, states: np.ndarray | None = None,
          inputs: np.ndarray | None = None) -> Plan:
    tr = plan.trajectories[0]
    new = Trajectory(tr.agent, tr.times, tr.state_names,
                     tr.states if states is None else states, tr.input_names,
                     tr.inputs if inputs is None else inputs)
    return replace(plan, trajectories=(new,))


def _closed_loop_clearance(mission, plan: Plan, K: np.ndarray, fine: int = 20) -> float:
    """Least clearance (m, minus the vehicle's size) of verify's undisturbed loop."""
    tr, agent = plan.trajectories[0], mission.agents[0]
    A, B, _ = agent_model(agent, mission.dt)[0]
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    flows = [expm(M * mission.dt * j / fine) for j in range(1, fine + 1)]
    wall = mission.regions["wall"].shape.polygon
    x, pts = tr.states[0].copy(), [tr.states[0, :2]]
    for k in range(len(tr.inputs)):
        u = np.clip(tr.inputs[k] - K @ (x - tr.states[k]), -1.0, 1.0)
        for E in flows:
            pts.append((E[:n, :n] @ x + E[:n, n:] @ u)[:2])
        x = E[:n, :n] @ x + E[:n, n:] @ u
    P = np.array(pts)
    d = shapely.distance(wall.boundary, shapely.points(P[:, 0], P[:, 1]))
    d = np.where(shapely.contains_xy(wall, P[:, 0], P[:, 1]), -d, d)
    return float(d.min() - agent.size)


def test_plan_whose_states_do_not_follow_its_inputs_is_refused(reach):
    mission, plan, _ = reach
    v = verify_plan(mission, plan)
    assert v.report.safe                                # the real plan: safe
    assert _closed_loop_clearance(mission, plan, v.tubes[0].gain) > 0
    edited_inputs = plan.trajectories[0].inputs.copy()
    edited_inputs[:4] = (1.0, -1.0)                     # drive toward the wall, states kept
    edited = _with(plan, inputs=edited_inputs)
    # the oracle: the loop verify models does hit the wall
    assert _closed_loop_clearance(mission, edited, v.tubes[0].gain) < -0.1
    with pytest.raises(StlplanError, match="do not follow its inputs"):
        verify_plan(mission, edited, UncertaintySpec())


def test_plan_with_solver_tolerance_defects_still_verified(reach):
    mission, plan, _ = reach
    rng = np.random.default_rng(0)
    X = plan.trajectories[0].states + rng.uniform(-1e-7, 1e-7, plan.trajectories[0].states.shape)
    X[0] = plan.trajectories[0].states[0]
    assert verify_plan(mission, _with(plan, states=X)).report.safe


def test_plan_starting_elsewhere_is_refused_by_the_cli(reach, tmp_path, capsys):
    mission, plan, _ = reach
    body = json.loads(plan.to_json())
    body["agents"]["r"]["states"]["x"][0] = 4.5         # inside the wall's x range
    bad = tmp_path / "moved.json"
    bad.write_text(json.dumps(body))
    assert main(["verify", str(REACH), "--plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "moved.json" in err and "starts at x = 4.5" in err and "Traceback" not in err


def test_huge_substeps_refused_at_once(reach, capsys):
    """--substeps 100000000 computed for minutes (no answer in 120 s) before the fix."""
    _, _, path = reach
    assert main(["verify", str(REACH), "--plan", str(path), "--substeps", "100000000"]) == 2
    err = capsys.readouterr().err
    assert "--substeps must be in 1..10000" in err and "Traceback" not in err


def test_plan_with_a_duplicated_key_is_refused(reach, tmp_path, capsys):
    """A plan whose object repeats a key (the last one silently won, e.g. a second
    "schema" or an edited "x" pasted beside the old) is not JSON stlplan reads."""
    _, plan, _ = reach
    text = plan.to_json().replace('"schema": "stlplan.plan/2",',
                                  '"schema": "stlplan.plan/2", "schema": "stlplan.plan/1",', 1)
    bad = tmp_path / "dup.json"
    bad.write_text(text)
    assert main(["verify", str(REACH), "--plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "dup.json: not JSON: the key 'schema' appears twice" in err
