"""The campaign engine's throughput (issue 19): what batching, workers and threads buy.

Usage::

    nice python benchmarks/bench_campaign.py [--tiny 4000] [--solves 8] [--long 8]

1. Tiny jobs (a 50-number seeded sum, ~20 us): jobs per second in this process
   (serial), on a 2-worker LocalCluster with one item per Dask task, and with the
   engine's automatic batching (about 0.25 s of work per task).
2. Solver-bound jobs (``--solves`` MILP plans of specs/reach_avoid.stl through
   ``stlplan.campaign.sweep.run_job``, SCIP): wall time on 1 worker and on 2 workers,
   the speed-up.
3. Scheduling overhead for 1 s jobs (``--long`` jobs that sleep 1 s, so that the
   measure is the engine's and not the CPU share other programs leave): wall time on
   2 workers against the ideal ``long / 2`` seconds; target < 5 %.
4. Threads or processes per worker for SCIP: the same solver-bound jobs on one worker
   process with 2 threads against 2 processes of 1 thread; and raw pyscipopt
   ``optimizeNogil`` on 2 threads against the two solves one after the other (does
   releasing the GIL let two SCIP solves overlap in one process?).

Timings on a shared machine are noisy; compare the ratios within one run.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stlplan.campaign.engine import Engine  # noqa: E402
from stlplan.campaign.sweep import run_job  # noqa: E402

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


def long_jobs(n: int) -> None:
    with Engine(workers=2) as eng:
        timed(eng, sleep_one, [0, 1], batch_size=1)
        wall = timed(eng, sleep_one, list(range(n)))
    ideal = n / 2
    print(f"1 s jobs       {n} jobs on 2 workers: {wall:.3f} s against the ideal {ideal:.1f} s: "
          f"overhead {100 * (wall - ideal) / ideal:.2f} % (target < 5 %)")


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
