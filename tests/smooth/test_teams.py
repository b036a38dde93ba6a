"""Teams on Bezier curves (stlplan.smooth.teams.plan_team): certified separation against
dense sampling, arrival coordination, the mode recorded, dynamics by the test's own
integration of the fixed-wing model."""

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission
from stlplan.smooth.teams import TeamOptions, plan_team

SPEC = Path(__file__).resolve().parents[2] / "specs" / "smooth_uav_team.stl"


@pytest.fixture(scope="module")
def mission():
    return load_mission(SPEC)


@pytest.fixture(scope="module")
def joint(mission):
    return plan_team(mission, TeamOptions(mode="joint", degree=8))


def test_joint_team_separation_is_certified_and_below_dense_sampling(mission, joint):
    assert joint.status == "optimal" and joint.stats["team_mode"] == "joint"
    assert joint.satisfied
    t = np.linspace(0, mission.horizon, 20001)
    pos = joint.evaluate(t)
    names = [a.name for a in mission.agents]
    dense = min(np.min(np.linalg.norm(pos[a] - pos[b], axis=1))
                for i, a in enumerate(names) for b in names[i + 1:])
    certified = joint.stats["certified_separation_margin"] + 1.0    # required d = 1
    assert 1.0 <= certified <= dense + 1e-9


def test_simultaneous_arrival_in_the_goal(mission, joint):
    tfs = [joint.stats[f"arrival_{a.name}"] for a in mission.agents]
    assert max(tfs) - min(tfs) < 1e-6
    for a, tf in zip(mission.agents, tfs, strict=True):
        goal = mission.regions[{"u1": "G1", "u2": "G2", "u3": "G3"}[a.name]]
        p = joint.evaluate([tf])[a.name]
        assert goal.signed_distance(p, np.array([tf]))[0] > 0


def test_fixed_wing_dynamics_by_own_integration(mission, joint):
    for tr in joint.trajectories:
        tf = joint.stats[f"arrival_{tr.agent}"]
        fly = tr.times[:-1] < tf - 1e-9
        t, w = tr.times[:-1][fly], tr.inputs[fly, 0]
        assert np.all(np.abs(w) <= 0.5 + 1e-6)                         # turn-rate limit
        def rhs(s, x, t=t, w=w):
            return [1.5 * np.cos(x[2]), 1.5 * np.sin(x[2]), np.interp(s, t, w)]
        sol = solve_ivp(rhs, (0, t[-1]), tr.states[0], t_eval=t, rtol=1e-10, atol=1e-10)
        assert np.max(np.abs(sol.y.T[:, :2] - tr.states[:-1][fly, :2])) < 0.05


@pytest.mark.slow
def test_sequential_simultaneous(mission):
    seq = plan_team(mission, TeamOptions(mode="sequential", degree=8))
    assert seq.stats["team_mode"] == "sequential" and seq.satisfied
    assert seq.stats["certified_separation_margin"] >= -1e-6


@pytest.mark.slow
def test_staggered_arrivals_on_unicycles(tmp_path):
    # a unicycle may slow down; a constant-speed fixed wing must loop, which IPOPT does
    # not find from a straight-line guess (see the module's notes in the report)
    text = SPEC.read_text().replace("coordinate arrival simultaneous", "coordinate arrival every 2")
    text = text.replace("fixed_wing(speed = 1.5, max_turn_rate = 0.5)", "unicycle")
    p = tmp_path / "stagger.stl"
    p.write_text(text)
    m = load_mission(p)
    stag = plan_team(m, TeamOptions(mode="sequential", degree=8, separation_samples=20))
    tf = [stag.stats[f"arrival_u{i}"] for i in (1, 2, 3)]
    assert tf[1] - tf[0] == pytest.approx(2.0, abs=1e-6)
    assert tf[2] - tf[1] == pytest.approx(2.0, abs=1e-6)
    assert any("sampled instants" in n for n in stag.notes)
    # certified (hulls) never above the dense truth, and the plan keeps 1 m
    t = np.linspace(0, m.horizon, 20001)
    pos = stag.evaluate(t)
    dense = min(np.min(np.linalg.norm(pos[a] - pos[b], axis=1))
                for a, b in (("u1", "u2"), ("u2", "u3"), ("u1", "u3")))
    assert 1.0 - 1e-6 <= stag.stats["certified_separation_margin"] + 1.0 <= dense + 1e-9
    assert stag.satisfied


def test_agent_without_one_goal_is_refused(mission, tmp_path):
    text = SPEC.read_text().replace("F G in(u3, G3)", "F G in(u3, G3) & F in(u3, G1)")
    p = tmp_path / "two_goals.stl"
    p.write_text(text)
    with pytest.raises(StlplanError, match="exactly one goal region"):
        plan_team(load_mission(p))


def test_plan_backend_bernstein_plans_a_team_mission(tmp_path, capsys):
    """`stlplan plan SPEC --backend bernstein` on a team mission (separation, arrival)
    goes to the team NLP; the plan file keeps the verdict the monitor gives it."""
    import json

    from stlplan.cli import main
    out = tmp_path / "team.json"
    assert main(["plan", str(SPEC), "--backend", "bernstein", "--quiet", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "backend    bernstein-team" in text and "verdict    satisfied" in text
    assert json.loads(out.read_text())["robustness"] > 0
    assert main(["plan", str(SPEC), "--backend", "bernstein", "--segments", "4"]) == 2
