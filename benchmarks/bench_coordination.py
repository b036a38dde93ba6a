"""Time-critical coordination: arrival spread, coordination error and messages on the
cooperative specs, coordinated against uncoordinated, periodic against event-triggered.

Usage::

    nice python benchmarks/bench_coordination.py [--seeds 5] [--disturbances 0,0.3,0.6]

For each specs/coop_*.stl the MILP plans once (timed); then for each disturbance
bound (m/s^2, seeded 0..seeds-1) and with the second agent starting 2 s late, the
team is run until 4 s after the last target arrival: (a) coordinated with periodic
broadcast, (b) coordinated with event-triggered broadcast (threshold 0.02), (c)
uncoordinated (a = 0, k_alpha = 0: each agent on its own clock).

Printed: mean and max arrival spread (time units; arrival minus scheduled offset),
max final coordination error, messages per run, the smallest separation robustness
(monitor, executed trajectories) and the CPU seconds (``time.process_time``) of the
plan and of each coordinated run. No peer tool
is compared: none of the STL tools we know (stlpy, rtamt) coordinates vehicles over
a network.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan.backends import plan  # noqa: E402
from stlplan.control.coordination import Gains, coordinate  # noqa: E402
from stlplan.mission.loader import load_mission  # noqa: E402

SPECS = Path(__file__).resolve().parents[1] / "specs"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--disturbances", default="0,0.3,0.6")
    args = ap.parse_args(argv)
    levels = [float(v) for v in args.disturbances.split(",")]
    print("| spec | plan cpu s | D | mode | spread mean | spread max | final error max "
          "| messages | min separation rho | cpu s/run |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in sorted(SPECS.glob("coop_*.stl")):
        m = load_mission(spec)
        t0 = time.process_time()
        p = plan(m)
        t_plan = time.process_time() - t0
        late = np.zeros(len(m.agents))
        late[1] = -2.0
        for d in levels:
            modes = {"coordinated": {}, "event 0.02": {"trigger": 0.02},
                     "uncoordinated": {"gains": Gains(a=0.0, k_alpha=0.0)}}
            for mode, kw in modes.items():
                spreads, errs, msgs, seps, secs = [], [], [], [], []
                for seed in range(args.seeds):
                    t0 = time.process_time()
                    r = coordinate(m, p, seed=seed, disturbance=d, gamma0=late, settle=4.0, **kw)
                    secs.append(time.process_time() - t0)
                    spreads.append(r.arrival_spread)
                    errs.append(r.error[-1])
                    msgs.append(r.messages)
                    seps.append(min(rho for _, rho in r.separation))
                print(f"| {spec.stem} | {t_plan:.2f} | {d:g} | {mode} | {np.mean(spreads):.3f} "
                      f"| {np.max(spreads):.3f} | {np.max(errs):.3g} | {np.mean(msgs):.0f} "
                      f"| {np.min(seps):.3f} | {np.mean(secs):.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
