"""The campaign engine's throughput (issue 19): what batching, workers and threads buy.

Usage::

    nice python benchmarks/bench_campaign.py [--tiny 4000] [--solves 8] [--long 8]

1. Tiny jobs (a 50-number seeded sum, ~20 us): jobs per second in this process
   (serial), on a 2-worker LocalCluster with one item per Dask task, and with the
   engine's automatic batching (about 0.25 s of work per task).
2. Solver-bound jobs (``--solves`` MILP plans of specs/reach_avoid.stl through
   ``stlplan.campaign.sweep.run_job``, SCIP): wall time on 1 worker and on 2 workers,
   the speed-up.
3. Scheduling overhead for 1 s jobs (6 and ``--long`` jobs that sleep 1 s, so that the
   measure is the engine's and not the CPU share other programs leave): wall time on
   2 warm workers against the ideal ``jobs / 2`` seconds, target < 5 %; beside it the
   peer, plain Dask (``client.map`` on a ``LocalCluster`` with Dask's defaults).
   Start-up is reported apart: our engine with stlplan.campaign.preload (fork server)
   against a default ``LocalCluster`` (spawn) whose workers then import the same
   modules; and the other fixed costs: one Dask round trip, one result row written
   (``Store.append``, fsync), one job pickled.
4. Threads or processes per worker for SCIP: the same solver-bound jobs on one worker
   process with 2 threads against 2 processes of 1 thread; and raw pyscipopt
   ``optimizeNogil`` on 2 threads against the two solves one after the other (does
   releasing the GIL let two SCIP solves overlap in one process?).

Timings on a shared machine are noisy; compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import logging
import pickle
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stlplan.campaign.engine import Engine  # noqa: E402
from stlplan.campaign.store import Store  # noqa: E402
from stlplan.campaign.sweep import run_job  # noqa: E402

PRELOAD = "stlplan.campaign.preload"

SPEC = ROOT / "specs" / "reach_avoid.stl"


def tiny(seed: int) -> float:
    return float(np.random.default_rng(seed).normal(size=50).sum())


def sleep_one(_: int) -> float:
    time.sleep(1.0)
    return 1.0


def plan_job(seed: int) -> dict:
    return {"mission": str(SPEC), "text": SPEC.read_text(), "params": {}, "command": "plan",
            "options": {"solver": "scip", "seed": seed}}


def timed(engine: Engine, fn, items, **kw) -> float:
    t0 = time.perf_counter()
    res = list(engine.map(fn, items, **kw))
    assert all(r.ok for r in res), [r.error for r in res if not r.ok][:3]
    return time.perf_counter() - t0


def tiny_jobs(n: int) -> None:
    items = list(range(n))
    with Engine("serial") as eng:
        serial = timed(eng, tiny, items)
    with Engine(workers=2) as eng:
        timed(eng, tiny, items[:50])                      # workers warm (imports done)
        few = items[:min(n, 300)]                           # one per task is slow: fewer
        single = timed(eng, tiny, few, batch_size=1)
        auto = timed(eng, tiny, items)
    print(f"tiny jobs      {n} jobs: serial {n / serial:9.0f} jobs/s | 2 workers, 1 per task "
          f"{len(few) / single:7.0f} jobs/s | 2 workers, automatic batches {n / auto:7.0f} "
          "jobs/s")


def solver_jobs(n: int) -> None:
    items = [plan_job(s) for s in range(n)]
    walls = {}
    for workers, threads in ((1, 1), (2, 1), (1, 2)):
        with Engine(workers=workers, threads_per_worker=threads) as eng:
            timed(eng, run_job, items[:workers * threads], batch_size=1)   # warm: grammar
            walls[(workers, threads)] = timed(eng, run_job, items, batch_size=1)
    one, two, threads2 = walls[(1, 1)], walls[(2, 1)], walls[(1, 2)]
    print(f"solver jobs    {n} SCIP plans of {SPEC.name}: 1 worker {one:.2f} s, 2 workers "
          f"{two:.2f} s (speed-up {one / two:.2f}x); 1 worker x 2 threads {threads2:.2f} s "
          f"(speed-up {one / threads2:.2f}x)")


def noop(x: int) -> int:
    return x


def import_preload() -> None:
    __import__(PRELOAD)


def _overhead(wall: float, n: int) -> str:
    ideal = n / 2
    return f"{wall:.3f} s against the ideal {ideal:.1f} s: {100 * (wall - ideal) / ideal:5.2f} %"


def long_jobs(n: int) -> None:
    """Our engine beside plain Dask, the same jobs on warm workers, then the fixed costs."""
    from distributed import Client, LocalCluster
    counts = sorted({6, n})
    t0 = time.perf_counter()
    with Engine(workers=2, preload=(PRELOAD,)) as eng:
        ours_start = time.perf_counter() - t0
        timed(eng, sleep_one, [0, 1], batch_size=1)
        ours = {k: timed(eng, sleep_one, list(range(k))) for k in counts}
        t0 = time.perf_counter()
        for i in range(20):
            eng.client.submit(noop, i, pure=False).result()
        trip = (time.perf_counter() - t0) / 20
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None,
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster) as client:
        client.run(import_preload)
        dask_start = time.perf_counter() - t0
        client.gather(client.map(sleep_one, [0, 1], pure=False))
        peer = {}
        for k in counts:
            t0 = time.perf_counter()
            client.gather(client.map(sleep_one, list(range(k)), pure=False))
            peer[k] = time.perf_counter() - t0
    for k in counts:
        print(f"1 s jobs       {k:3d} jobs on 2 workers: engine {_overhead(ours[k], k)} | "
              f"plain Dask {_overhead(peer[k], k)}  (target < 5 %)")
    job = plan_job(0)
    with tempfile.TemporaryDirectory() as d:
        store = Store(d)
        t0 = time.perf_counter()
        for i in range(50):
            store.append({"key": str(i), **job, "robustness": 0.1})
        row = (time.perf_counter() - t0) / 50
    t0 = time.perf_counter()
    for _ in range(1000):
        size = len(pickle.dumps(job))
    pickled = (time.perf_counter() - t0) / 1000
    print(f"fixed costs    start-up: engine (fork server, preloaded) {ours_start:.2f} s, "
          f"LocalCluster defaults + the same imports {dask_start:.2f} s | one round trip "
          f"{1000 * trip:.1f} ms | one row written {1000 * row:.2f} ms | one job pickled "
          f"{size} B in {1e6 * pickled:.0f} us")


def nogil() -> None:
    from stlplan.milp.planner import build
    from stlplan.milp.solvers import scip_model
    from stlplan.mission.loader import load_mission
    mission = load_mission(SPEC)
    milp = build(mission, 1e-3).model

    def solve() -> None:
        m, _ = scip_model(milp)
        m.hideOutput()
        m.optimizeNogil()

    t0 = time.perf_counter()
    solve()
    solve()
    sequential = time.perf_counter() - t0
    t0 = time.perf_counter()
    ths = [threading.Thread(target=solve) for _ in range(2)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    parallel = time.perf_counter() - t0
    print(f"optimizeNogil  two solves of {SPEC.name} in one process: one after the other "
          f"{sequential:.2f} s, on 2 threads {parallel:.2f} s (speed-up "
          f"{sequential / parallel:.2f}x)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiny", type=int, default=4000)
    ap.add_argument("--solves", type=int, default=8)
    ap.add_argument("--long", type=int, default=8)
    ap.add_argument("--only", nargs="+", choices=["tiny", "long", "solver", "nogil"],
                    help="run these parts only")
    args = ap.parse_args(argv)
    parts = {"tiny": lambda: tiny_jobs(args.tiny), "long": lambda: long_jobs(args.long),
             "solver": lambda: solver_jobs(args.solves), "nogil": nogil}
    for name in args.only or list(parts):
        parts[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
