"""The campaign store: rows appended atomically, truncated lines skipped, and a
campaign killed mid-run (SIGINT, then SIGKILL) finished by reruns with every job done
exactly once."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from stlplan.campaign.store import ROW_SCHEMA, Store, job_key

MISSION = """\
param gx = 3
mission reach
time step 1 horizon 6
workspace box(-5, 5, -5, 5)
region goal = box($gx, 4, -1, 1)
agent a : single_integrator { start (0, 0) input |vx| <= 1, |vy| <= 1 }
require F in(goal)
minimize effort
"""
CAMPAIGN = """\
[campaign]
missions = ["reach.stl"]
command = "plan"
seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]

[options]
solver = "highs"

[grid.params]
gx = [2, 2.5, 3, 3.5]
"""
#: enough jobs that neither interruption can come after the last one, even on an idle
#: machine where one job takes a few tens of milliseconds
JOBS = 40


def test_rows_round_trip_and_a_truncated_line_is_skipped(tmp_path):
    store = Store(tmp_path / "c")
    store.create()
    store.append({"key": "a", "error": None, "robustness": float("inf")})
    with open(store.path, "a") as fh:                 # a write cut short by a kill
        fh.write('{"schema": "' + ROW_SCHEMA + '", "key": "b", "err')
    store.append({"key": "c", "error": "boom"})
    store.append({"key": "a", "error": None, "robustness": 1.0})
    rows = list(store.rows())
    assert [r["key"] for r in rows] == ["a", "c", "a"]
    assert rows[0]["robustness"] == "inf"             # strict JSON
    assert store.latest()["a"]["robustness"] == 1.0
    assert store.done() == {"a"}                      # failed rows are not done
    for line in store.path.read_text().splitlines():
        if '"key":"b"' not in line and '"key": "b"' not in line:
            json.loads(line)                          # every other line is whole JSON


def test_job_key_depends_on_every_part():
    job = {"text": "m", "params": {"a": 1}, "command": "plan", "options": {"seed": 0}}
    keys = {job_key(job)}
    for part, value in (("text", "m2"), ("params", {"a": 2}), ("command", "run"),
                        ("options", {"seed": 1})):
        keys.add(job_key({**job, part: value}))
    assert len(keys) == 5


def _sweep(folder):
    return subprocess.Popen([sys.executable, "-m", "stlplan", "sweep", "c.toml", "--scheduler",
                             "serial", "--quiet"], cwd=folder, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_rows(store: Store, n: int, proc, limit: float = 120.0) -> None:
    t0 = time.time()
    while len(list(store.rows())) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.time() - t0 < limit
        time.sleep(0.05)


def test_killed_campaign_resumes_and_runs_every_job_exactly_once(tmp_path):
    (tmp_path / "reach.stl").write_text(MISSION)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    store = Store(tmp_path / "c.results")
    proc = _sweep(tmp_path)
    _wait_rows(store, 2, proc)
    proc.send_signal(signal.SIGINT)                          # Ctrl-C
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    first = len(store.done())
    assert 2 <= first < JOBS
    proc = _sweep(tmp_path)
    _wait_rows(store, first + 1, proc)
    os.kill(proc.pid, signal.SIGKILL)                         # no cleanup at all
    proc.communicate(timeout=60)
    second = len(store.done())
    proc = _sweep(tmp_path)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert f"{second} already done, {JOBS - second} run" in out
    rows = list(store.rows())
    keys = [r["key"] for r in rows]
    assert len(keys) == len(set(keys)) == JOBS                # each job exactly once
    assert all(r["error"] is None and r["verdict"] == "satisfied" for r in rows)
    assert {(r["params"]["gx"], r["seed"]) for r in rows} == {
        (g, s) for g in (2, 2.5, 3, 3.5) for s in range(10)}


@pytest.mark.slow
def test_ctrl_c_on_a_local_cluster_stops_cleanly(tmp_path):
    """Regression: a terminal's Ctrl-C reaches the whole process group; the Dask worker
    processes used to die with KeyboardInterrupt tracebacks. Now they ignore SIGINT and
    the campaign stops (exit 130), its finished rows kept."""
    (tmp_path / "reach.stl").write_text(MISSION)
    (tmp_path / "c.toml").write_text(CAMPAIGN)
    store = Store(tmp_path / "c.results")
    proc = subprocess.Popen([sys.executable, "-m", "stlplan", "sweep", "c.toml", "--workers",
                             "2", "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_rows(store, 1, proc, limit=400)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=200)
    assert proc.returncode == 130 and "interrupted" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert len(store.done()) >= 1
