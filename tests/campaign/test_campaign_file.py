"""Campaign files: valid ones expand to the right jobs; bad ones give located errors
(file:line:col of the offending key, the line quoted)."""

from __future__ import annotations

import itertools

import pytest

from stlplan.campaign.campaign_file import load_campaign, loads_campaign, locate
from stlplan.errors import SpecError, StlplanError

MISSION = """\
param T = 6
param gx = 3
mission reach
time step 1 horizon $T
workspace box(-5, 5, -5, 5)
region goal = box($gx, 4, -1, 1)
agent a : single_integrator { start (0, 0) input |vx| <= 1, |vy| <= 1 }
require F in(goal)
"""

GOOD = """\
[campaign]
missions = ["*.stl"]
command = "plan"
seed = 5
repetitions = 3

[options]
solver = "highs"

[grid.params]
gx = [1, 2, 3]

[grid.options]
margin = [0.001, 0.01]

[random]
samples = 4
seed = 2

[random.params]
T = {low = 4, high = 9, integer = true}
"""


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "reach.stl").write_text(MISSION)
    (tmp_path / "reach2.stl").write_text(MISSION.replace("mission reach", "mission reach2"))
    return tmp_path


def test_good_campaign_expands_to_every_combination(folder):
    camp = loads_campaign(GOOD, folder / "c.toml")
    jobs = camp.jobs()
    assert len(jobs) == 2 * 3 * 2 * 4 * 3         # missions x gx x margin x samples x seeds
    assert {j["options"]["seed"] for j in jobs} == {5, 6, 7}
    assert all(j["options"]["solver"] == "highs" for j in jobs)
    combos = {(j["params"]["gx"], j["options"]["margin"]) for j in jobs}
    assert combos == set(itertools.product([1, 2, 3], [0.001, 0.01]))
    ts = [j["params"]["T"] for j in jobs]
    assert all(isinstance(t, int) and 4 <= t <= 9 for t in ts)
    again = loads_campaign(GOOD, folder / "c.toml").jobs()      # the sample is seeded
    assert [j["params"] for j in again] == [j["params"] for j in jobs]
    assert camp.swept == ("params.gx", "params.T", "options.margin", "seed")


def test_locate_finds_keys_in_their_table():
    text = '[a]\nx = 1\n[grid.options]\n  "x" = 2\n[ b . c ]\nx=3\n'
    assert (locate(text, "f", "grid.options", "x").line,
            locate(text, "f", "grid.options", "x").column) == (4, 4)
    assert locate(text, "f", "b.c", "x").line == 6
    assert locate(text, "f", "a").line == 1
    assert locate(text, "f", "zzz", "x") is None


def edit(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


BAD = [
    (edit(GOOD, "command = \"plan\"", "command = plan"), 3, ["not valid TOML"]),
    (edit(GOOD, "[options]", "[optoins]"), 7, ["unknown table or key 'optoins'"]),
    (edit(GOOD, "[grid.options]", "[grid.option]"), 13, ["unknown key 'option' in [grid]"]),
    (edit(GOOD, "command =", "comand ="), 3, ["unknown key 'comand'"]),
    (edit(GOOD, "\"plan\"", "\"fly\""), 3, ["command must be one of"]),
    (edit(GOOD, "*.stl", "nothere/*.stl"), 2, ["no mission file matches"]),
    (edit(GOOD, "gx = [1", "gy = [1"), 11, ["parameter 'gy' is not declared", "T, gx"]),
    (edit(GOOD, "margin = [0.001, 0.01]", "margin = [0.001, -1]"), 14, ["--margin"]),
    (edit(GOOD, "solver = \"highs\"", "solver = \"gurobi\""), 8, ["invalid choice"]),
    (edit(GOOD, "solver = \"highs\"", "sovler = \"highs\""), 8, ["unrecognized"]),
    (edit(GOOD, "solver = \"highs\"", "output = \"p.json\""), 8, ["cannot be set by a campaign"]),
    (edit(GOOD, "repetitions = 3", "repetitions = 3\nseeds = [1]"), 6, ["not both"]),
    (edit(GOOD, "samples = 4\n", ""), 16, ["needs samples"]),
    (edit(GOOD, "low = 4, high = 9", "low = 9, high = 4"), 21, ["low <= high"]),
    (edit(GOOD, "gx = [1, 2, 3]", "gx = 3"), 11, ["non-empty list"]),
    (edit(GOOD, "seed = 5", "seed = -5"), 4, ["seed must be >= 0"]),
    (edit(GOOD, "[options]\n", "[options]\nseed = 3\n"), 8, ["do not also give it"]),
]


@pytest.mark.parametrize("text, line, words", BAD)
def test_bad_campaigns_are_located(folder, text, line, words):
    with pytest.raises(StlplanError) as err:
        loads_campaign(text, folder / "c.toml")
    msg = str(err.value)
    assert err.value.loc is not None and err.value.loc.line == line, msg
    assert msg.startswith(f"{folder / 'c.toml'}:{line}:"), msg
    for w in words:
        assert w in msg, msg


def test_a_parameter_value_that_breaks_a_mission_is_located_in_the_mission(folder):
    with pytest.raises(SpecError) as err:
        loads_campaign(edit(GOOD, "gx = [1, 2, 3]", "gx = [1, 4.5]"), folder / "c.toml")
    assert err.value.loc.line == 6 and "gx=4.5" in str(err.value)


def test_missing_campaign_file(tmp_path):
    with pytest.raises(StlplanError, match="no such campaign file"):
        load_campaign(tmp_path / "none.toml")


def test_track_plan_path_is_relative_to_the_campaign(folder):
    text = '[campaign]\nmissions = ["reach.stl"]\ncommand = "track"\n[options]\nplan = "p.json"\n'
    camp = loads_campaign(text, folder / "c.toml")
    assert camp.options["plan"] == str(folder / "p.json")
    with pytest.raises(StlplanError, match="track needs plan"):
        loads_campaign(text.replace('plan = "p.json"', "rate = 20"), folder / "c.toml")
