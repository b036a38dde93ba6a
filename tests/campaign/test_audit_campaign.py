"""Audit regressions for ``stlplan track --disturbance-file found.json``: a found.json
whose disturbance or initial offset does not fit the replayed plant is refused (exit 2,
the file named), never a traceback (exit 70) or a replay of something else."""

from __future__ import annotations

import copy
import json

import pytest

from stlplan.cli import main
from tests.conftest import REPO, planned

SPEC = REPO / "specs" / "falsify_unicycle.stl"


@pytest.fixture(scope="module")
def found(tmp_path_factory):
    """(plan file, found.json body) of a real falsification of the unicycle mission."""
    _, _, plan = planned(SPEC, tmp_path_factory)
    out = tmp_path_factory.mktemp("found") / "found.json"
    code = main(["falsify", str(SPEC), "--plan", str(plan), "--plant", "unicycle",
                 "--disturbance", "0.05", "--budget", "8", "-o", str(out)])
    assert code in (1, 3)
    return plan, json.loads(out.read_text())


def _replay(plan, body, tmp_path) -> int:
    path = tmp_path / "mutated.json"
    path.write_text(json.dumps(body))
    return main(["track", str(SPEC), "--plan", str(plan), "--plant", "unicycle",
                 "--disturbance-file", str(path)])


def test_unmutated_found_json_still_replays(found, tmp_path, capsys):
    plan, body = found
    code = _replay(plan, body, tmp_path)
    assert code == (1 if body["falsified"] else 0)
    assert f"robustness {body['robustness']:.6g} " in capsys.readouterr().out


@pytest.mark.parametrize("mutate, message", [
    # three components for the unicycle's two disturbed states: was exit 70 (ValueError)
    (lambda b: b["disturbance"].__setitem__(
        "values", [[[0.01, 0.01, 0.01]] * len(b["disturbance"]["values"][0])]),
     "disturbed in 2 state(s)"),
    # two agents' values for a one-agent plan
    (lambda b: b["disturbance"].__setitem__("values", b["disturbance"]["values"] * 2),
     "disturbance.values has 2 agent(s)"),
    # the pieces recorded disagree with the values (was replayed silently)
    (lambda b: b["disturbance"].__setitem__("pieces", b["disturbance"]["pieces"] + 3),
     "disturbance.pieces is"),
    # an offset named by states the plant does not have (was ignored silently)
    (lambda b: b["initial_offset"].__setitem__("states", ["q"]), "initial_offset must name"),
    (lambda b: b["initial_offset"].__setitem__("values", [[0.0, 0.0]]),
     "initial_offset must name"),
])
def test_mutated_found_json_refused(found, tmp_path, capsys, mutate, message):
    plan, body = found
    bad = copy.deepcopy(body)
    mutate(bad)
    assert _replay(plan, bad, tmp_path) == 2
    err = capsys.readouterr().err
    assert message in err and "mutated.json" in err and "Traceback" not in err


# --- campaign files too large to list, seeds out of range ----------------------------

_BASE = """[campaign]
name = "t"
missions = ["{spec}"]
command = "run"
out = "t.results"
{seeds}

[options]
plant = "unicycle"
"""


def _campaign(tmp_path, seeds: str, extra: str = "") -> str:
    path = tmp_path / "c.toml"
    path.write_text(_BASE.format(spec=REPO / "specs" / "unicycle_seed.stl", seeds=seeds)
                    + extra)
    return str(path)


@pytest.mark.parametrize("seeds, extra, message", [
    # 10^7 grid points: listing them hung for minutes before anything ran
    ("seeds = [0]", "[grid.options]\n" + "".join(
        f"{k} = [{', '.join(str(0.01 * i) for i in range(10))}]\n"
        for k in ("epsilon", "disturbance", "noise", "tube", "alarm", "gap", "margin")),
     "c.toml:10:1: error: the campaign lists 1e+07 jobs"),
    ("seeds = [0]", "[random]\nsamples = 1000000000000\n[random.options]\n"
     "epsilon = { low = 0.0, high = 0.1 }\n", "1e+12 jobs"),
    ("seed = 0\nrepetitions = 1000000000000", "", "repetitions must be at most 1e+06"),
    ("seeds = [99999999999]", "", "seeds must be at most 2147483647"),
    ("seed = 2147483640\nrepetitions = 100", "", "go past the largest seed 2147483647"),
])
def test_campaign_too_large_or_seed_out_of_range_refused(tmp_path, capsys, seeds, extra,
                                                          message):
    import time
    start = time.perf_counter()
    assert main(["sweep", _campaign(tmp_path, seeds, extra), "--quiet", "--workers", "1",
                 "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - start < 20
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_more_pieces_than_simulation_steps_refused(found, capsys):
    """--pieces 100000000 built a 2e8-dimensional search and hung (no answer in 60 s)."""
    plan, _ = found
    assert main(["falsify", str(SPEC), "--plan", str(plan), "--plant", "unicycle",
                 "--disturbance", "0.05", "--pieces", "100000000"]) == 2
    err = capsys.readouterr().err
    assert "--pieces 100000000: more pieces than the 2400 simulation steps" in err


# --- cooperative found.json (falsify --replay) ---------------------------------------

COOP = REPO / "specs" / "falsify_coop.stl"


@pytest.fixture(scope="module")
def coop_found(tmp_path_factory):
    """The body of a real cooperative found.json (falsify_coop, one drop-out)."""
    out = tmp_path_factory.mktemp("coop") / "found.json"
    code = main(["falsify", str(COOP), "--disturbance", "0.3", "--dropouts", "1",
                 "--budget", "3", "-o", str(out)])
    assert code in (1, 3)
    return json.loads(out.read_text())


def _coop_replay(body, tmp_path) -> int:
    path = tmp_path / "mutated.json"
    path.write_text(json.dumps(body))
    return main(["falsify", str(COOP), "--replay", str(path)])


def test_unmutated_coop_found_json_replays(coop_found, tmp_path, capsys):
    assert _coop_replay(coop_found, tmp_path) in (0, 1)
    assert f"robustness {coop_found['robustness']:.4g} " in capsys.readouterr().out


@pytest.mark.parametrize("mutate, message", [
    # a drop-out ending before it starts: was replayed (exit 0, "coordinated")
    (lambda b: b.__setitem__("dropouts", [{"link": ["v1", "v2"], "start": 5.0, "end": 1.0}]),
     "dropouts[0] (link v1 - v2) ends at 1 before it starts at 5"),
    (lambda b: b["disturbance"].__setitem__("pieces", b["disturbance"]["pieces"] + 5),
     "disturbance.pieces is"),
    # the embedded plan of another mission: was tracked as if it were this one's
    (lambda b: b["plan"].__setitem__("mission", "another"),
     "its plan is a plan of mission 'another'"),
    (lambda b: b["loop"].__setitem__("trigger", -1.0), "loop.trigger must be a threshold > 0"),
    (lambda b: b.__setitem__("start_delays", {"v9": 1.0}), "start_delays names ['v9']"),
])
def test_mutated_coop_found_json_refused(coop_found, tmp_path, capsys, mutate, message):
    bad = copy.deepcopy(coop_found)
    mutate(bad)
    assert _coop_replay(bad, tmp_path) == 2
    err = capsys.readouterr().err
    assert message in err and "mutated.json" in err and "Traceback" not in err
