"""The campaign engine (stlplan.campaign.engine): serial and a real 2-worker
LocalCluster; retries after errors, time limits and a worker killed mid-job; results
identical to a serial run with the same seeds."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from stlplan.campaign.engine import Engine, auto_batch_size
from stlplan.errors import StlplanError


def seeded(seed: int) -> float:
    """A job whose value depends only on its seed (an independent oracle: recompute)."""
    return float(np.random.default_rng(seed).normal(size=50).sum())


def flaky(item: tuple[str, int]) -> int:
    """Raises on the first attempt (a marker file remembers), succeeds on the second."""
    marker, value = item
    if not os.path.exists(marker):
        Path(marker).write_text("tried")
        raise RuntimeError("first attempt fails")
    return value


def killer(item: tuple[str, int]) -> int:
    """Kills its own worker process on the first attempt of item 3 (SIGKILL: no
    cleanup, exactly what an out-of-memory kill does)."""
    marker, value = item
    if value == 3 and not os.path.exists(marker):
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return value * 10


def sleeper(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def always_fails(x):
    raise ValueError(f"bad item {x}")


def by_index(results):
    out = sorted(results, key=lambda r: r.index)
    assert [r.index for r in out] == list(range(len(out)))       # each exactly once
    return out


def test_serial_values_errors_and_retries(tmp_path):
    with Engine("serial") as eng:
        res = by_index(eng.map(seeded, range(20)))
        assert [r.value for r in res] == [seeded(i) for i in range(20)]
        assert all(r.ok and r.attempts == 1 for r in res)
        bad = by_index(eng.map(always_fails, [1, 2], retries=2))
        assert all(r.attempts == 3 and r.value is None and "ValueError: bad item" in r.error
                   for r in bad)
        ok = by_index(eng.map(flaky, [(str(tmp_path / "m"), 7)], retries=1))
        assert ok[0].value == 7 and ok[0].attempts == 2 and ok[0].error is None


def test_serial_time_limit_stops_the_job():
    t0 = time.perf_counter()
    with Engine("serial") as eng:
        res = by_index(eng.map(sleeper, [0.0, 5.0], timeout=0.3, retries=1))
    assert res[0].ok and res[0].value == 0.0
    assert res[1].error.startswith("timed out") and res[1].attempts == 2
    assert time.perf_counter() - t0 < 3.0               # the 5 s jobs were cut off


def test_bad_engine_settings_are_user_errors():
    for kw in ({"workers": 0}, {"cluster": "condor"}, {"scheduler": "localhost:8786"},
               {"scheduler": "tcp://h:1", "cluster": "slurm"}):
        with pytest.raises(StlplanError):
            Engine(**kw)
    with pytest.raises(StlplanError, match="stlplan\\[cluster\\]"):
        try:
            import dask_jobqueue  # noqa: F401
            pytest.skip("dask-jobqueue is installed here")
        except ImportError:
            Engine(cluster="slurm").__enter__()


def test_auto_batch_size_targets_a_quarter_second_and_keeps_workers_busy():
    assert auto_batch_size(0.001, 100_000, 2) == 250             # 0.25 s of 1 ms jobs
    assert auto_batch_size(0.01, 100_000, 2) == 25
    assert auto_batch_size(5.0, 1000, 2) == 1                    # long jobs: one per task
    assert auto_batch_size(1e-6, 40, 2) == 5                     # 40 / (4 * 2)


@pytest.fixture(scope="module")
def cluster():
    with Engine(workers=2) as eng:
        yield eng


def test_local_cluster_matches_serial_with_the_same_seeds(cluster):
    items = list(range(300))                   # tiny jobs: batched automatically
    res = by_index(cluster.map(seeded, items))
    with Engine("serial") as eng:
        serial = by_index(eng.map(seeded, items))
    assert [r.value for r in res] == [r.value for r in serial]
    assert all(r.ok and r.attempts == 1 for r in res)


def test_worker_killed_mid_job_is_retried_and_nothing_is_lost(cluster, tmp_path):
    marker = str(tmp_path / "killed")
    items = [(marker, v) for v in range(8)]
    seen = []
    res = by_index(cluster.map(killer, items, batch_size=1, retries=2, on_result=seen.append))
    assert Path(marker).exists()                          # a worker really died
    assert [r.value for r in res] == [v * 10 for v in range(8)]
    assert all(r.ok for r in res)
    assert res[3].attempts == 2                           # the killed job, once more
    assert sorted(r.index for r in seen) == list(range(8))     # on_result saw each once


def test_cluster_records_errors_after_bounded_retries(cluster):
    res = by_index(cluster.map(always_fails, [1, 2, 3], retries=1))
    assert all(r.attempts == 2 and "ValueError" in r.error for r in res)


_FIRST_CALL_DONE: list[bool] = []


def slow_first_call(seed: int) -> float:
    """1 s on its first call in a process (a cache fill: a plan made once per worker),
    then a ~20 us job."""
    if not _FIRST_CALL_DONE:
        _FIRST_CALL_DONE.append(True)
        time.sleep(1.0)
    return seeded(seed)


def test_batch_size_follows_the_jobs_not_the_first_one(cluster):
    """Regression: the first finished job fixed the batch size for good, so a slow first
    job (imports, a plan cached per worker) sent 600 tiny jobs one per Dask task. Now
    the size follows the median of the jobs measured so far."""
    from distributed import get_task_stream
    items = list(range(600))
    with get_task_stream(cluster.client) as ts:
        res = by_index(cluster.map(slow_first_call, items))
    assert [r.value for r in res] == [seeded(i) for i in items]
    tasks = [t for t in ts.data if t["key"].startswith("run_batch")]
    assert len(tasks) < 100, len(tasks)                # one per job would be 600


def workers_imported(names: tuple[str, ...]) -> bool:
    import sys
    return all(n in sys.modules for n in names)


def test_local_workers_are_preloaded():
    """Regression: a worker imported the planners, the simulation and the parsers on
    its first job (1-5 s on this machine), which inflated that job's time (and with it
    the batch size). Now the preload is imported on every worker before any job."""
    module = "stlplan.campaign.preload"
    with Engine(workers=2, preload=(module,)) as eng:
        assert eng.startup_seconds > 0
        assert all(eng.client.run(workers_imported, (module,)).values())
        first = by_index(eng.map(workers_imported, [(module, "stlplan.milp.planner")] * 2,
                                 batch_size=1))
        assert all(r.value is True for r in first)


def test_workers_that_cannot_import_the_preload_are_a_user_error():
    """A remote cluster's workers without stlplan: a StlplanError that says so (exit 2),
    not a traceback, and the cluster is closed."""
    eng = Engine(workers=1, preload=("no_such_module_for_the_test",))
    with pytest.raises(StlplanError, match="cannot import no_such_module_for_the_test"):
        eng.__enter__()
    assert eng.client is None and eng._cluster is None
