"""Event-triggered tracking on the seed missions: control updates against samples,
smallest inter-event time, largest deviation, and the epsilon test in numbers.

Usage::

    nice python benchmarks/bench_tracking.py [--runs 40] [--disturbance 0.05]

1. specs/unicycle_seed.stl planned with and without the 0.25 margin (--epsilon),
   tracked on the unicycle (Lyapunov law) by each trigger, ``--runs`` seeded runs
   under a disturbance ||w|| <= --disturbance m/s: runs satisfying the ORIGINAL
   formula (offline monitor, 100 Hz), largest deviation, updates per run.
2. specs/omni_three.stl (planned with a 0.1 margin), the three omni robots tracked
   with heading 45 deg by the tube trigger: updates of samples, beside the seed's
   185 of 7725.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stlplan.backends import plan as make_plan  # noqa: E402
from stlplan.control.controllers import make_controller  # noqa: E402
from stlplan.control.plants import make_plant  # noqa: E402
from stlplan.control.reference import Reference  # noqa: E402
from stlplan.control.track import (SimulateOptions, initial_state,  # noqa: E402
                                   runs_robustness, simulate, track)
from stlplan.control.triggers import parse_trigger  # noqa: E402
from stlplan.mission.loader import load_mission  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--disturbance", type=float, default=0.05)
    args = ap.parse_args(argv)
    m = load_mission(ROOT / "specs/unicycle_seed.stl")
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    print(f"unicycle_seed, {args.runs} runs, |w| <= {args.disturbance} m/s, 100 Hz, tube 0.25")
    print(f"{'plan':8s} {'trigger':12s} {'satisfied':>10s} {'min rho':>8s} {'max dev':>8s} "
          f"{'updates/run':>12s} {'of samples':>10s} {'sim s':>6s}")
    for name, eps in (("eps 0.25", 0.25), ("no eps", None)):
        p = make_plan(m, solver="highs", epsilon=eps)
        ref = Reference.from_trajectories(p.trajectories)
        x0 = initial_state(plant, p.trajectories, ref)
        for trig in ("continuous", "periodic:0.1", "state:0.05", "tube:0.25"):
            t = time.perf_counter()
            runs = simulate(ref, plant, law, parse_trigger(trig, 0.01),
                            SimulateOptions(runs=args.runs, disturbance=args.disturbance,
                                            seed=11), x0=x0)
            sim = time.perf_counter() - t
            rho = runs_robustness(runs, ("uni",), plant, m)
            dev = runs.deviation().max()
            print(f"{name:8s} {trig:12s} {int((rho > 0).sum()):5d}/{args.runs:<4d} "
                  f"{rho.min():8.3f} {dev:8.3f} {runs.fired.sum() / args.runs:12.1f} "
                  f"{runs.X.shape[0]:10d} {sim:6.2f}")
    m3 = load_mission(ROOT / "specs/omni_three.stl")
    p3 = make_plan(m3, solver="highs", epsilon=0.1)
    for trig in ("tube:0.1", "state:0.05"):
        ex = track(p3, plant="omni", trigger=trig, mission=m3, heading=np.pi / 4, tube=0.1,
                   disturbance=0.01, seed=5)
        print(f"omni_three {trig:10s}: {ex.n_updates} updates of {ex.samples} samples "
              f"({100 * ex.n_updates / ex.samples:.2f} %; seed 185 of 7725 = 2.39 %), "
              f"min inter-event {ex.min_inter_event:.3g} s, max deviation "
              f"{ex.max_deviation:.3f} m, robustness {ex.robustness:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
