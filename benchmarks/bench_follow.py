"""Path following and coordinated path following of underactuated AUVs (seed 003):
errors against time and simulation speed for the three specs, and the fixed-step
RK4 closed loop beside scipy's adaptive solve_ivp (RK45) on the same controller.

    python benchmarks/bench_follow.py            # the three specs + the RK4/RK45 peer
    python benchmarks/bench_follow.py --quick    # the peer comparison only

Per spec: the final path error (m, by geometry) and when it settles below 0.1 m, the
final coordination error (normalised along-path distance) and when it settles below
0.005, the tracking error for `track` agents, the monitor's verdict, and the
simulated seconds per wall-clock second (time.perf_counter, one run). The machine is
shared, so speeds are noisy: the peer's time is measured beside ours in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

SPECS = ("follow_parallel", "follow_shrunk_circle", "follow_tracking")


def bench_spec(name: str) -> dict:
    from stlplan.control.follow_command import follow_mission
    from stlplan.mission.loader import load_mission

    mission = load_mission(REPO / "specs" / f"{name}.stl")
    t0 = time.perf_counter()
    r = follow_mission(mission)
    wall = time.perf_counter() - t0
    st = r.settling()
    row = {"spec": name, "verdict": r.verdict, "wall_s": wall,
           "sim_per_wall": float(r.run.times[-1]) / wall,
           "path_final_m": float(r.path_error[-1].max()),
           "path_settle_s": max((t for t in st["path"].values() if t is not None),
                                default=None)}
    if r.coordination_error is not None:
        row["coord_final"] = float(r.coordination_error[-1])
        row["coord_settle_s"] = st["coordination"]
    for a, e in r.tracking_error.items():
        row[f"tracking_final_m({a})"] = float(e[-1])
    return row


def bench_peer(duration: float = 20.0) -> dict:
    """One AUV on a line: our RK4 (h = 0.1 s, controller at every stage) against
    solve_ivp RK45 (rtol 1e-9) integrating the same closed loop."""
    from scipy.integrate import solve_ivp

    from stlplan.control import paths as P
    from stlplan.control.coordinated_paths import Vehicle, simulate, stack_params
    from stlplan.control.path_following import FollowGains, control
    from stlplan.dynamics.auv import derivative

    path = P.line((0, 0), (100, 0))
    v = Vehicle("a", path, (0, -5, 0.3, 1.0, 0, 0), 1.5)
    t0 = time.perf_counter()
    run = simulate([v], duration, 0.1)
    ours = time.perf_counter() - t0
    p, g = stack_params([v]), FollowGains()

    def rhs(t, z):
        st, s = z[None, :6], z[6:7]
        c = control(p, g, st, s, np.array([1.5]), [path])
        return np.concatenate([derivative(st, c.tau, p)[0], c.frame.s_dot])

    z0 = np.concatenate([v.start, path.project(np.array([v.start[:2]]))])
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, duration), z0, rtol=1e-9, atol=1e-9)
    peer = time.perf_counter() - t0
    diff = float(np.abs(sol.y[:6, -1] - run.states[-1, 0]).max())
    return {"rk4_wall_s": ours, "rk45_wall_s": peer, "rk45_evaluations": int(sol.nfev),
            "rk4_evaluations": 4 * round(duration / 0.1), "max_state_difference": diff}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the peer comparison only")
    args = ap.parse_args(argv)
    if not args.quick:
        for name in SPECS:
            row = bench_spec(name)
            print("  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                            for k, v in row.items()), flush=True)
    peer = bench_peer()
    print("peer  " + "  ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                               for k, v in peer.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
