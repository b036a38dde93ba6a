"""Formation control (stlplan.control.formation; seed 004): the square experiment, the
convergence rate predicted by consensus_theory against the one measured on the run for
several graphs, messages with event-triggered against periodic broadcasting, and the
simulation speed of a 20-vehicle formation for 600 s at 100 Hz beside a per-vehicle
Python loop of the same law (the peer; it must give the same trajectories).

    python benchmarks/bench_formation.py            # everything, about a minute
    python benchmarks/bench_formation.py --quick    # 60 s instead of 600 s for the speed run

Exit 1 if the per-vehicle loop and the vectorised simulation disagree, or a guaranteed
graph's measured rate is off its prediction by more than 25 %.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stlplan.control.consensus import RELAX  # noqa: E402
from stlplan.control.formation import simulate_formation  # noqa: E402
from stlplan.mission.loader import load_mission, loads_mission  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
STARTS = ["(1, -2)", "(-2, 0.5)", "(0.5, 2)", "(3, 1)", "(-1, -1.5)"]
GRAPHS = {
    "path (undirected)": ("undirected", "a1 - a2, a2 - a3, a3 - a4, a4 - a5"),
    "ring (undirected)": ("undirected", "a1 - a2, a2 - a3, a3 - a4, a4 - a5, a5 - a1"),
    "star (undirected)": ("undirected", "a1 - a2, a1 - a3, a1 - a4, a1 - a5"),
    "complete": ("undirected", ", ".join(f"a{i} - a{j}" for i in range(1, 6)
                                         for j in range(i + 1, 6))),
    "directed ring": ("directed", "a1 -> a2, a2 -> a3, a3 -> a4, a4 -> a5, a5 -> a1"),
    "directed tree": ("directed", "a1 -> a2, a1 -> a3, a3 -> a4, a3 -> a5"),
    "no spanning tree": ("directed", "a1 -> a2, a3 -> a4, a3 -> a5"),
}


def team(starts, network: str, formation: str, horizon: float, model="single_integrator"):
    agents = "\n".join(f"agent a{i + 1} : {model} {{ start {s} }}" for i, s in enumerate(starts))
    return loads_mission(f"time step 0.1 horizon {horizon:g}\nworkspace box(-50, 50, -50, 50)\n"
                         f"{agents}\nrequire F[0,{horizon:g}] formation_error <= 0.01\n"
                         f"{network}\n{formation}\n")


def square() -> None:
    m = load_mission(REPO / "specs" / "formation_square.stl")
    t0 = time.perf_counter()
    r = simulate_formation(m)
    wall = time.perf_counter() - t0
    print("## square experiment (specs/formation_square.stl, 100 Hz, 100 s)")
    print(f"final error {r.team_error[-1]:.3g} m, max {r.team_error.max():.3g} m, settles "
          f"below 0.05 m at {r.settling_time(0.05):.3g} s and 0.01 m at "
          f"{r.settling_time(0.01):.3g} s; rate predicted {r.theory.predicted_rate:.3g}/s, "
          f"measured {r.measured_rate:.3g}/s; estimation error final "
          f"{r.estimation_error[-1].max():.3g} m; verdict {r.verdict}; {wall:.2f} s wall\n")


def rates() -> bool:
    print("## convergence rate per graph (5 single integrators, leaderless pentagon, k = 1)")
    print("| graph | guaranteed | predicted (1/s) | measured (1/s) | final / initial |")
    print("|---|---|---|---|---|")
    ok = True
    shape = ("formation circle(radius = 1) { }")
    for name, (direction, edges) in GRAPHS.items():
        m = team(STARTS, f"network {direction} {{ edges {edges} }}", shape, 25)
        r = simulate_formation(m, rate=100)
        th = r.theory
        meas = r.measured_rate
        ratio = r.team_error[-1] / r.team_error[0]
        print(f"| {name} | {th.guaranteed} | {th.predicted_rate:.4g} | "
              + ("n/a" if meas is None else f"{meas:.4g}") + f" | {ratio:.2g} |")
        if th.guaranteed and (meas is None or abs(meas / th.predicted_rate - 1) > 0.25):
            ok = False
    print()
    return ok


def messages() -> None:
    m = load_mission(REPO / "specs" / "formation_square.stl")
    print("## messages: event-triggered against periodic (square experiment, 100 s)")
    print("| broadcast | messages | final error (m) | max error after 10 s (m) | verdict |")
    print("|---|---|---|---|---|")
    for trig in (None, 0.001, 0.005, 0.02):
        r = simulate_formation(m, trigger=trig)
        late = r.team_error[r.times >= 10].max()
        print(f"| {'periodic' if trig is None else f'trigger {trig:g}'} | {r.messages} | "
              f"{r.team_error[-1]:.3g} | {late:.3g} | {r.verdict} |")
    print()


def per_vehicle_loop(m, seconds: float, rate: float) -> np.ndarray:
    """The peer: the same two-level law for single integrators, one vehicle at a time
    in Python (periodic messages, no drop-outs), Euler steps as in the simulation."""
    f = m.formation
    names = [a.name for a in m.agents]
    n = len(names)
    nb = {i: [] for i in range(n)}
    for a, b in m.network.edges:
        nb[names.index(b)].append(names.index(a))
        if not m.network.directed:
            nb[names.index(a)].append(names.index(b))
    from stlplan.control.formation import frame_motion
    h = 1.0 / rate
    steps = round(seconds / h)
    ref, dref = frame_motion(f.frame, np.arange(steps + 1) * h)
    g = f.gains
    lead = [a in f.leaders for a in names]
    rf = [np.array(f.offsets[a]) for a in names]
    p = [np.array([a.start["x"], a.start["y"]]) for a in m.agents]
    xi = [ref[0].copy() if lead[i] else np.array([p[i][0], p[i][1], 0.0]) for i in range(n)]
    dxi = [np.zeros(3) for _ in range(n)]
    out = np.empty((steps + 1, n, 2))
    for k in range(steps + 1):
        out[k] = p
        if k == steps:
            break
        rot = [np.array([[np.cos(x[2]), -np.sin(x[2])], [np.sin(x[2]), np.cos(x[2])]]) @ r
               for x, r in zip(xi, rf, strict=True)]
        e = [p[i] - xi[i][:2] - rot[i] for i in range(n)]
        new_dxi, new_p = [], []
        for i in range(n):
            kappa = len(nb[i]) + lead[i]
            acc = sum((dxi[j] - g["gamma"] * (xi[i] - xi[j]) for j in nb[i]), np.zeros(3))
            if lead[i]:
                acc = acc + dref[k] - g["gamma"] * (xi[i] - ref[k])
            # the same damped Jacobi sweep as stlplan.control.consensus.track_step
            d = (1 - RELAX) * dxi[i] + RELAX * acc / kappa if kappa else dxi[i]
            rd_dot = d[:2] + d[2] * np.array([-rot[i][1], rot[i][0]])
            u = rd_dot - g["alpha"] * e[i] - g["k"] * sum((e[i] - e[j] for j in nb[i]),
                                                          np.zeros(2))
            new_dxi.append(d)
            new_p.append(p[i] + h * u)
        xi = [xi[i] + h * new_dxi[i] for i in range(n)]
        dxi, p = new_dxi, new_p
    return out


def speed(seconds: float) -> bool:
    n = 20
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    starts = [f"({4 * np.cos(a) + 0.3 * np.sin(3 * a):.3f}, {4 * np.sin(a):.3f})" for a in ang]
    ring = ", ".join(f"a{i + 1} - a{(i + 1) % n + 1}" for i in range(n))
    form = ("formation circle(radius = 3) { leader a1 "
            "frame circle(start = (0, 0), speed = 0.05, rate = 0.01) }")
    m = team(starts, f"network undirected {{ edges {ring} }}", form, seconds)
    t0 = time.perf_counter()
    r = simulate_formation(m, rate=100)
    vec = time.perf_counter() - t0
    peer_s = min(seconds, 20.0)
    mp = team(starts, f"network undirected {{ edges {ring} }}", form, peer_s)
    t0 = time.perf_counter()
    loop = per_vehicle_loop(mp, peer_s, 100)
    peer = time.perf_counter() - t0
    t0 = time.perf_counter()
    short = simulate_formation(mp, rate=100)
    vec_short = time.perf_counter() - t0
    gap = float(np.abs(short.points - loop).max())
    print(f"## speed: {n} single integrators, ring, {seconds:g} s at 100 Hz "
          f"({round(seconds * 100)} updates)")
    print(f"vectorised simulation + monitor: {vec:.2f} s wall (final error "
          f"{r.team_error[-1]:.3g} m); over {peer_s:g} s: vectorised {vec_short:.2f} s, "
          f"per-vehicle Python loop {peer:.2f} s (x{peer / vec_short:.1f}); max difference "
          f"of the two {gap:.2g} m")
    return gap < 1e-9


def op_cost_us() -> float:
    """Microseconds for one small numpy operation (20 x 2 complex times 20 reals): the
    machine's load in the same run, so the wall times can be read."""
    import timeit
    a, b = np.zeros((20, 2), complex), np.ones(20)
    return min(timeit.repeat(lambda: b[:, None] * a, number=2000, repeat=5)) / 2000 * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="60 s instead of 600 s for the "
                    "speed run")
    args = ap.parse_args()
    square()
    ok = rates()
    messages()
    ok &= speed(60.0 if args.quick else 600.0)
    print(f"machine: one small numpy operation takes {op_cost_us():.2f} us in this run "
          "(about 1 us on an idle core)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
