"""``stlplan falsify`` on cooperative missions (issue 19): the loop of ``stlplan
coordinate`` searched over link drop-outs, start delays and the disturbance. The
violation found when the only link drops is confirmed by an independent evaluation of
the separation on the executed trajectories and replays bit for bit; drop-outs alone
cannot falsify an undisturbed team (the network then carries nothing: every virtual
time is t), and an intact network keeps the team coordinated under start delays."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from stlplan.campaign.falsify import (COOP_SCHEMA, NOT_A_PROOF, CoopLoop, falsify,
                                      read_coop_replay)
from stlplan.cli import main
from stlplan.control.network import drop_links, mission_topology, network_links
from stlplan.mission.loader import load_mission
from tests.conftest import REPO

COOP = REPO / "specs" / "falsify_coop.stl"


@pytest.fixture(scope="module")
def coop(tmp_path_factory):
    """(mission, plan, plan file) of specs/falsify_coop.stl, planned as coordinate does."""
    import contextlib
    import io

    from stlplan.control.coordination_command import plan_with_margin
    mission = load_mission(COOP)
    with contextlib.redirect_stdout(io.StringIO()):
        p = plan_with_margin(mission, None, None, 0.0)
    path = tmp_path_factory.mktemp("coop") / "plan.json"
    path.write_text(p.to_json())
    return mission, p, path


def naive_separation(result, horizon: float) -> float:
    """min over the integration steps in [0, horizon] of |p1 - p2| - 1 (metres), from
    the executed trajectories, written out from `dist(v1, v2) >= 1`."""
    a, b = result.fine
    keep = a.times <= horizon + 1e-9
    xy = [tr.states[keep][:, [tr.state_names.index("x"), tr.state_names.index("y")]]
          for tr in (a, b)]
    return float((np.linalg.norm(xy[0] - xy[1], axis=1) - 1.0).min())


def test_dropping_the_only_link_is_found_and_replays_exactly(coop, tmp_path, capsys):
    mission, _, plan = coop
    found = tmp_path / "found.json"
    code = main(["falsify", str(COOP), "--plan", str(plan), "--start-delay", "1",
                 "--dropouts", "4", "--budget", "16", "--batch", "8", "-o", str(found)])
    out = capsys.readouterr()
    assert code == 1, out.err
    assert re.search(r"verdict +falsified after \d+ simulations", out.out)
    assert f"stlplan falsify {COOP} --replay {found}" in out.out
    assert not re.search(r"\bsafe\b", out.out + out.err)
    body = json.loads(found.read_text())
    assert body["schema"] == COOP_SCHEMA and body["falsified"] and body["robustness"] < 0
    # the input found: the only link down somewhere, within the search's bounds
    assert body["dropouts"] and all(d["link"] == ["v1", "v2"] for d in body["dropouts"])
    assert all(0 <= d <= 1 for d in body["start_delays"].values())
    loop, cands = read_coop_replay(str(found), mission)
    r = loop.coordinate(cands, 0)
    assert r.robustness == body["robustness"]                  # bit for bit
    sep = naive_separation(r, mission.horizon)
    assert dict(r.requirements)["separate"] == pytest.approx(sep, abs=1e-12)
    assert r.robustness <= sep + 1e-12
    assert sep < 0 or dict(r.requirements)["arrive"] < 0       # some requirement fails
    # the replay command says what `stlplan coordinate` says, and exits as it does
    assert main(["falsify", str(COOP), "--replay", str(found)]) == 1
    out = capsys.readouterr().out
    assert "verdict    VIOLATED" in out and f"robustness {r.robustness:.4g}" in out


def test_drop_outs_alone_cannot_falsify_an_undisturbed_team(coop):
    """Equal starts, no disturbance: every agent's virtual time is t whatever the
    network (the consensus term is a sum of gamma_i - gamma_j), so no drop-out
    schedule moves the execution beyond the integration error: every simulation keeps
    the nominal robustness, and nothing is falsified."""
    mission, p, _ = coop
    loop = CoopLoop(p, mission)
    nominal = loop.coordinate(loop.space(0.0).decode(np.zeros((1, 0))), 0)
    assert nominal.verdict == "coordinated" and nominal.robustness > 0.04
    space = loop.space(0.0, dropouts=4)
    assert space.size == 4
    res = falsify(loop, space, "cmaes", budget=8, seed=3)
    assert not res.falsified and res.verdict() == NOT_A_PROOF and res.simulations == 8
    assert np.allclose(res.robustness_history, nominal.robustness, atol=1e-4)
    # the link down over the whole horizon: still the nominal execution
    always = space.decode(np.ones((1, 4)))
    assert [(s, e) for _, _, s, e in always.dropouts[0]] == [(0, 3.5), (3.5, 7), (7, 10.5),
                                                             (10.5, 14)]
    r = loop.coordinate(always, 0)
    assert not r.guaranteed                    # coordinate: the network guarantees nothing
    assert abs(r.robustness - nominal.robustness) < 1e-4


def test_an_intact_network_keeps_the_team_coordinated_under_start_delays(coop, capsys):
    """No drop-out: coordinate proves the network coordinated (mu > 0), and the late
    vehicle is waited for; the falsifier does not find a violation, exit 3, and says
    that proves nothing."""
    _, _, plan = coop
    code = main(["falsify", str(COOP), "--plan", str(plan), "--start-delay", "1",
                 "--budget", "8", "--batch", "8", "--optimizer", "lhs"])
    out = capsys.readouterr().out
    assert code == 3 and NOT_A_PROOF in out
    assert not re.search(r"\bsafe\b", out)


def test_drop_links_against_an_independent_schedule(coop):
    """network.drop_links: the link is absent exactly on the steps whose start lies in
    a drop-out interval (both ways: the network is undirected)."""
    mission = coop[0]
    top = mission_topology(mission, steps=14)
    assert network_links(mission.network) == (("v1", "v2"),)
    down = drop_links(top, (("v1", "v2", 2.0, 4.5), ("v2", "v1", 9.0, 9.5)))
    t = np.arange(14) * mission.dt
    expect = ~(((t >= 2.0) & (t < 4.5)) | ((t >= 9.0) & (t < 9.5)))
    assert down.adjacency[:, 0, 1].tolist() == expect.astype(float).tolist()
    assert down.adjacency[:, 1, 0].tolist() == expect.astype(float).tolist()
    assert top.adjacency.all() or top.adjacency[:, 0, 1].sum() == 14  # untouched input


@pytest.mark.parametrize("args, message", [
    (["--initial-box", "0.1"], "--initial-box: not searched on a cooperative mission"),
    (["--max-down", "0"], "--max-down"),
    (["--dropouts", "-1"], "--dropouts"),
])
def test_bad_cooperative_options_exit_2(coop, capsys, args, message):
    _, _, plan = coop
    assert main(["falsify", str(COOP), "--plan", str(plan), "--budget", "2", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_bad_replays_and_non_cooperative_options_exit_2(coop, tmp_path, capsys):
    reach = REPO / "specs" / "verify" / "disturbed_reach.stl"
    assert main(["falsify", str(reach), "--disturbance", "0.1", "--dropouts", "2",
                 "--plan", str(coop[2])]) == 2
    assert "plan" in capsys.readouterr().err          # the plan is not of this mission
    track_found = tmp_path / "track.json"
    track_found.write_text('{"schema": "stlplan.falsification/1"}')
    assert main(["falsify", str(COOP), "--replay", str(track_found)]) == 2
    err = capsys.readouterr().err
    assert str(track_found) in err and "Traceback" not in err
    assert main(["falsify"]) == 2
    assert "needs SPEC" in capsys.readouterr().err


def test_ctrl_c_inside_a_coordination_run_stops_the_search_130(coop, tmp_path, capsys,
                                                                 monkeypatch):
    """``coordinate`` keeps the partial run of a Ctrl-C (marked interrupted); the search
    must stop there, not score the partial run and go on: exit 130, not judged."""
    import stlplan.control.coordination as coordination
    _, _, plan = coop
    calls = [0]
    step = coordination.rk4_step

    def ctrl_c_in_the_second_run(*a, **kw):
        calls[0] += 1
        if calls[0] == 2 * 700 + 300:          # nominal run (scale), first run, then here
            raise KeyboardInterrupt
        return step(*a, **kw)

    monkeypatch.setattr(coordination, "rk4_step", ctrl_c_in_the_second_run)
    found = tmp_path / "found.json"
    code = main(["falsify", str(COOP), "--plan", str(plan), "--start-delay", "1",
                 "--budget", "8", "--batch", "1", "--optimizer", "random", "-o", str(found)])
    out = capsys.readouterr().out
    assert code == 130 and "not judged: interrupted" in out
    body = json.loads(found.read_text())
    assert body["stopped"] == "interrupted" and body["simulations"] == 1
    assert not body["falsified"]


def test_a_disturbance_signal_is_applied_and_replayed(coop, tmp_path):
    """The cooperative loop's disturbance: a zero signal is the undisturbed run bit for
    bit; a signal on the bound moves the execution, and found.json's record of it
    replays to the same robustness."""
    from stlplan.campaign.falsify import Objective
    from stlplan.campaign.optimisers import Trace
    from stlplan.control.coordination import coordinate
    mission, p, _ = coop
    loop = CoopLoop(p, mission)
    space = loop.space(0.3, pieces=2)
    assert space.size == 2 * 2 * 2                 # agents x pieces x (ax, ay)
    zero = space.decode(np.full((1, space.size), 0.5))
    assert np.all(zero.signal.values == 0)
    assert loop.coordinate(zero, 0).robustness == coordinate(mission, p).robustness
    pushed = space.decode(np.array([[1, 0.5, 1, 0.5, 0, 0.5, 0, 0.5]]))
    r = loop.coordinate(pushed, 0)
    assert abs(r.robustness - coordinate(mission, p).robustness) > 1e-3
    from stlplan.campaign.falsify import Falsification, Replay
    res = Falsification(loop, space, "random", Objective(), 1, Trace([0.0]), [r.robustness],
                        pushed, Replay(r.robustness, False, r))
    (tmp_path / "found.json").write_text(res.to_json())
    again, cands = read_coop_replay(str(tmp_path / "found.json"), mission)
    assert np.array_equal(cands.signal.values, pushed.signal.values)
    assert again.coordinate(cands, 0).robustness == r.robustness
