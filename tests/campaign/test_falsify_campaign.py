"""``stlplan falsify --campaign`` (issue 19, "and --campaign for many"): falsifications
as the jobs of a campaign, rows in the campaign store, the same on 2 Dask workers as in
this process and as a direct ``falsify`` call, resumable, bad campaigns located."""

from __future__ import annotations

import pytest

from stlplan.campaign.campaign_file import load_campaign, loads_campaign
from stlplan.campaign.falsify import TrackLoop, falsify
from stlplan.campaign.store import Store
from stlplan.campaign.sweep import run_campaign
from stlplan.cli import main
from stlplan.control.command import TrackOptions
from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission
from tests.conftest import REPO

MISSION = """\
mission reach
time step 1 horizon 6
workspace box(-5, 5, -5, 5)
region goal = box(3, 4, -1, 1)
agent a : single_integrator { start (0, 0) input |vx| <= 1, |vy| <= 1 }
require F in(goal)
minimize effort
"""
CAMPAIGN = """\
[campaign]
missions = ["reach.stl"]
command = "falsify"
seeds = [0]

[options]
rate = 20
epsilon = 0.1
budget = 8

[grid.options]
disturbance = [0.05, 1.0]
"""


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "reach.stl").write_text(MISSION)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    return tmp_path


def _rows(folder) -> dict[float, dict]:
    return {r["options"]["disturbance"]: r for r in Store(folder).latest().values()}


def test_falsify_campaign_on_two_workers_equals_serial_and_a_direct_call(folder):
    camp = load_campaign(folder / "c.toml")
    run_campaign(camp, folder / "serial", scheduler="serial")
    run_campaign(camp, folder / "dask", workers=2)
    serial, dask = _rows(folder / "serial"), _rows(folder / "dask")
    key = ("verdict", "robustness", "simulations", "simulations_to_falsify")
    assert {d: [r[k] for k in key] for d, r in serial.items()} == \
        {d: [r[k] for k in key] for d, r in dask.items()}
    # each row is what falsify() itself finds on the same plan and loop
    from stlplan.backends import plan
    mission = load_mission(folder / "reach.stl")
    p = plan(mission, epsilon=0.1)
    loop = TrackLoop(p, mission, TrackOptions(rate=20.0))
    for d, row in serial.items():
        res = falsify(loop, loop.space(d), "cmaes", budget=8, seed=0)
        assert row["robustness"] == res.robustness and row["error"] is None
        assert row["verdict"] == ("falsified" if res.falsified else "not falsified")
    assert serial[1.0]["verdict"] == "falsified" and serial[1.0]["robustness"] < 0
    assert serial[0.05]["verdict"] == "not falsified" and serial[0.05]["robustness"] > 0
    # resumable: a rerun finds both jobs done
    again = run_campaign(camp, folder / "serial", scheduler="serial")
    assert {k: again[k] for k in ("jobs", "skipped", "ran", "failed")} == {
        "jobs": 2, "skipped": 2, "ran": 0, "failed": 0}


def test_falsify_campaign_command_and_its_table(folder, capsys):
    out = folder / "out"
    assert main(["falsify", "--campaign", str(folder / "c.toml"), "--scheduler", "serial",
                 "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "2 job(s), 0 already done, 2 run, 0 failed" in text
    assert "options.disturbance" in text and "successes" in text
    assert len(list(Store(out).rows())) == 2


@pytest.mark.parametrize("edit, message", [
    ((CAMPAIGN, "[campaign]\nmissions = [\"reach.stl\"]\ncommand = \"plan\"\n"),
     "its command is 'plan'"),
    (("disturbance = [0.05, 1.0]", "budget2 = [1]"), "needs a disturbance bound"),
    (("budget = 8", "workers = 2"), "option 'workers' cannot be set by a campaign"),
    (("budget = 8", "budget = 0"), "--budget"),
])
def test_bad_falsify_campaigns_exit_2_with_a_message(folder, capsys, edit, message):
    bad = folder / "bad.toml"
    bad.write_text(CAMPAIGN.replace(*edit).replace("[grid.options]\nbudget2 = [1]\n", ""))
    assert main(["falsify", "--campaign", str(bad), "--scheduler", "serial", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_campaign_excludes_spec_and_a_located_error(folder):
    assert main(["falsify", str(folder / "reach.stl"), "--campaign",
                 str(folder / "c.toml")]) == 2
    text = CAMPAIGN.replace("disturbance = [0.05, 1.0]", "")
    with pytest.raises(StlplanError) as exc:
        loads_campaign(text.replace("[grid.options]\n", ""), folder / "c.toml")
    assert exc.value.loc is not None and "disturbance" in exc.value.message


def test_shipped_falsify_campaigns_load_with_their_job_counts():
    uni = load_campaign(REPO / "specs" / "campaigns" / "falsify_unicycle.toml")
    assert uni.command == "falsify" and len(uni.jobs()) == 2 * 3 * 2
    coop = load_campaign(REPO / "specs" / "campaigns" / "falsify_coop.toml")
    assert coop.swept == ("options.start_delay", "options.dropouts", "seed")
    assert len(coop.jobs()) == 2 * 2 * 3
