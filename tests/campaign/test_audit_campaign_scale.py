"""Audit r2c: a campaign folder at scale. One writer per folder (a second sweep is
refused, not run beside the first), never the rows of two campaigns mixed in one folder,
a rerun after a kill mid-write runs each job once; the report's figures recomputed here
from results.jsonl; the same seeds give the same rows on a Dask cluster as serially.

One Dask local cluster for the whole module (``cluster`` fixture)."""

from __future__ import annotations

import fcntl
import json
import math
import os
from collections import defaultdict

import pytest

from stlplan.campaign.campaign_file import loads_campaign
from stlplan.campaign.report import render
from stlplan.campaign.store import Store
from stlplan.campaign.sweep import run_campaign
from stlplan.errors import StlplanError
from tests.campaign.test_store import MISSION

RUN = """\
[campaign]
name = "runs"
missions = ["reach.stl"]
command = "run"
seed = 0
repetitions = 4

[options]
rate = 10
epsilon = 0.1

[grid.options]
disturbance = [0.0, 0.6]
"""
PLAN = """\
[campaign]
name = "plans"
missions = ["reach.stl"]
command = "plan"

[options]
solver = "highs"

[grid.params]
gx = [2, 3.5]
"""
TIMING = {"seconds", "attempts", "build_seconds", "solve_seconds"}
Z = 1.959963984540054


@pytest.fixture(scope="module")
def cluster():
    """One local Dask cluster of two workers for the module (its address)."""
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as c:
        yield c.scheduler_address


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "reach.stl").write_text(MISSION)
    (tmp_path / "run.toml").write_text(RUN)
    (tmp_path / "plan.toml").write_text(PLAN)
    return tmp_path


def _lines(path) -> list[dict]:
    """Every complete JSON line of a results file (a truncated one left out)."""
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def cli(capsys, *argv) -> tuple[int, str, str]:
    from stlplan.cli import main
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_rows_of_another_campaign_refused_not_mixed(folder, capsys):
    """Regression: a second campaign given the folder of a first one ran and appended its
    rows to the first one's results.jsonl, and its report pooled both campaigns' rows."""
    code, _, err = cli(capsys, "sweep", folder / "run.toml", "--out", folder / "out",
                       "--scheduler", "serial", "--quiet")
    assert code == 0, err
    before = (folder / "out" / "results.jsonl").read_bytes()
    code, out, err = cli(capsys, "sweep", folder / "plan.toml", "--out", folder / "out",
                         "--scheduler", "serial", "--quiet")
    assert code == 2 and "Traceback" not in err
    assert "'runs'" in err and "'plans'" in err and "--out" in err
    assert (folder / "out" / "results.jsonl").read_bytes() == before    # nothing appended
    # the same campaign again: every job already done
    code, out, err = cli(capsys, "sweep", folder / "run.toml", "--out", folder / "out",
                         "--scheduler", "serial", "--quiet")
    assert code == 0 and "8 already done, 0 run" in out


def test_a_second_sweep_on_a_busy_folder_is_refused(folder, capsys):
    """Regression: two sweeps on one folder at once both ran every job: each row twice."""
    camp = loads_campaign(PLAN, folder / "plan.toml")
    store = Store(folder / "out")
    store.create()
    fd = os.open(store.folder / ".sweep.lock", os.O_WRONLY | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)          # as a running sweep holds it
    try:
        with pytest.raises(StlplanError, match="another sweep"):
            run_campaign(camp, folder / "out", scheduler="serial")
        code, _, err = cli(capsys, "sweep", folder / "plan.toml", "--out", folder / "out",
                           "--scheduler", "serial", "--quiet")
        assert code == 2 and "another sweep" in err and "Traceback" not in err
        assert not store.path.exists()
    finally:
        os.close(fd)
    counts = run_campaign(camp, folder / "out", scheduler="serial")     # lock released
    assert counts["ran"] == 2
    with store.lock():                      # and released again after the run
        pass


def test_truncated_last_row_rerun_runs_each_job_once(folder):
    camp = loads_campaign(RUN, folder / "run.toml")
    run_campaign(camp, folder / "out", scheduler="serial")
    path = folder / "out" / "results.jsonl"
    data = path.read_bytes()
    last = data[:-1].rfind(b"\n") + 1
    path.write_bytes(data[:last + 40])      # killed in the middle of the last write
    counts = run_campaign(camp, folder / "out", scheduler="serial")
    assert (counts["skipped"], counts["ran"]) == (7, 1)
    rows = _lines(path)
    assert len(rows) == 8 and len({r["key"] for r in rows}) == 8
    assert path.read_bytes().endswith(b"\n")


def test_cluster_rows_equal_serial_and_report_recomputed(folder, cluster):
    camp = loads_campaign(RUN, folder / "run.toml")
    run_campaign(camp, folder / "serial", scheduler="serial")
    run_campaign(camp, folder / "dask", scheduler=cluster)
    serial = {r["key"]: r for r in _lines(folder / "serial" / "results.jsonl")}
    dask = {r["key"]: r for r in _lines(folder / "dask" / "results.jsonl")}
    assert set(serial) == set(dask) and len(serial) == 8
    for key, row in serial.items():         # same seed, same row (timings aside)
        assert ({k: v for k, v in row.items() if k not in TIMING}
                == {k: v for k, v in dask[key].items() if k not in TIMING})
    # the report's summary against its figures recomputed from the file
    render(Store(folder / "dask"), folder / "rep", camp.swept)
    text = (folder / "rep" / "summary.csv").read_text().splitlines()
    header = text[0].split(",")
    groups = defaultdict(list)
    for r in dask.values():
        groups[r["options"]["disturbance"]].append(r)
    assert len(text) - 1 == len(groups) == 2
    for line in text[1:]:
        got = dict(zip(header, line.split(","), strict=True))
        g = groups[float(got["options.disturbance"])]
        ok = [r for r in g if r["error"] is None]
        k = sum(r["verdict"] == "satisfied" for r in ok)
        n = len(ok)
        p = k / n
        lo = (p + Z * Z / (2 * n) - Z * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n))) \
            / (1 + Z * Z / n)
        rho = [r["robustness"] for r in ok]
        assert int(got["jobs"]) == len(g) == 4 and int(got["failed"]) == len(g) - n
        assert int(got["successes"]) == k
        assert float(got["rate"]) == pytest.approx(p, abs=1e-12)
        assert float(got["rate_lo"]) == pytest.approx(min(max(lo, 0.0), p), abs=1e-12)
        assert float(got["min_robustness"]) == pytest.approx(min(rho), abs=1e-12)
        assert float(got["mean_robustness"]) == pytest.approx(sum(rho) / n, abs=1e-12)
        for r in ok:                        # satisfied exactly when robustness > 0
            assert (r["verdict"] == "satisfied") == (r["robustness"] > 0)


def test_report_after_an_edited_campaign_covers_its_jobs_only(folder, capsys):
    """Regression: after the grid or the seeds of a campaign were cut, its report still
    pooled the rows of the jobs it no longer has ("2 job(s)", then a table of 8)."""
    code, _, err = cli(capsys, "sweep", folder / "run.toml", "--out", folder / "out",
                       "--scheduler", "serial", "--quiet")
    assert code == 0, err
    (folder / "run.toml").write_text(RUN.replace("repetitions = 4", "repetitions = 2")
                                     .replace("[0.0, 0.6]", "[0.0]"))
    code, out, err = cli(capsys, "sweep", folder / "run.toml", "--out", folder / "out",
                         "--scheduler", "serial", "--quiet", "--report", folder / "rep")
    assert code == 0 and "2 job(s), 2 already done, 0 run" in out, err
    assert "6 row(s)" in out
    summary = (folder / "rep" / "summary.csv").read_text().splitlines()
    assert len(summary) == 2 and summary[1].split(",")[1] == "2"       # jobs
    assert len((folder / "rep" / "rows.csv").read_text().splitlines()) == 1 + 2
    assert len(_lines(folder / "out" / "results.jsonl")) == 8            # all kept
    # re-rendered from the folder alone: every row
    code, out, _ = cli(capsys, "sweep", "--out", folder / "out", "--report", folder / "all")
    assert code == 0
    assert len((folder / "all" / "rows.csv").read_text().splitlines()) == 1 + 8


@pytest.mark.parametrize("text", [b'{"user": "my own data", "x": 1}\n', b"[1, 2, 3]\n",
                                  b"\xff\xfe not text\n", b"time,x\n0,1\n"])
def test_a_results_file_of_another_kind_is_refused_not_appended_to(folder, capsys, text):
    """Regression: a results.jsonl that was not a campaign's (complete JSON lines of
    another kind) was read as having no rows and the campaign's rows appended to it;
    an undecodable one was a UnicodeDecodeError traceback."""
    (folder / "out").mkdir()
    (folder / "out" / "results.jsonl").write_bytes(text)
    code, _, err = cli(capsys, "sweep", folder / "plan.toml", "--out", folder / "out",
                       "--scheduler", "serial", "--quiet")
    assert code == 2 and "results.jsonl:1" in err and "Traceback" not in err
    assert (folder / "out" / "results.jsonl").read_bytes() == text       # untouched
    code, _, err = cli(capsys, "sweep", "--out", folder / "out", "--report", folder / "rep")
    assert code == 2 and "results.jsonl:1" in err


def test_a_row_cut_short_in_the_middle_is_still_skipped(folder):
    camp = loads_campaign(PLAN, folder / "plan.toml")
    store = Store(folder / "out")
    store.create()
    with open(store.path, "w") as fh:
        fh.write('{"attempts":1,"campaign":"plans","comm')      # killed mid-write
    counts = run_campaign(camp, folder / "out", scheduler="serial")
    assert counts["ran"] == 2 and len(list(store.rows())) == 2
    assert run_campaign(camp, folder / "out", scheduler="serial")["skipped"] == 2
