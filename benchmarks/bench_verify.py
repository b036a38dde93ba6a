"""Reachable tubes and pairwise collision checks (stlplan verify), beside a peer.

1. Tube of the 10-state quadrotor (quadrotor_hover, dt = 0.1, LQR closed loop, input
   disturbance, sensor noise, initial-state box) over 100 steps: stlplan's iterative
   (A_i, S_i, V_i) and recursive schemes at zonotope order 20; the peer pypolycontain 1.4
   (PyPI; its zonotope objects, affine_map and boxing_order_reduction, the same recursive
   scheme and order); and a naive baseline: explicit Minkowski sums with no reduction.
   Each tube's looseness is reported too, so speed is not bought with it: the x-width of
   the last set, and its support in 200 random directions over the exact set's (mean and
   max ratio; the naive tube is exact).
2. Pairwise checks of 2 .. 20 agents over 100 steps: each agent a double integrator on
   its own straight plan with a tube; occupancies at the samples (101 cells per agent)
   and with the inter-sample enclosure (4 pieces per step: 501 cells), all pairs.

Run:  nice python benchmarks/bench_verify.py   (median of repeated runs, seconds)
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from stlplan.dynamics.lti import zoh
from stlplan.dynamics.models import MODELS
from stlplan.verify import check, reach
from stlplan.verify.zonotope import Zonotope


def timed(fn, repeat=7):
    out, ts = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def quad_case():
    spec = MODELS["quadrotor_hover"]
    A, B, c, _ = spec.matrices(spec.defaults)
    model = zoh(A, B, c, 0.1)
    K = reach.lqr_gain(model)
    unc = reach.Uncertainty(np.full(10, 0.01), np.array([0.2, 0.005, 0.005]), np.full(10, 0.002))
    Phi = reach.closed_loop(model, K)
    return Phi, Zonotope.box(np.zeros(10), unc.x0), reach.error_disturbance(model, K, unc)


def naive(Phi, X0, W, steps):
    c, g = X0.center, X0.generators
    out = [(c, g)]
    for _ in range(steps):
        c, g = Phi @ c + W.center, np.hstack([Phi @ g, W.generators])
        out.append((c, g))
    return out


def peer(Phi, X0, W, steps, order):
    import pypolycontain as pp
    Z = pp.zonotope(x=X0.center.reshape(-1, 1), G=X0.generators)
    out = [Z]
    for _ in range(steps):
        M = pp.operations.affine_map(Phi, Z)
        Z = pp.zonotope(x=M.x + W.center.reshape(-1, 1), G=np.hstack([M.G, W.generators]))
        Z = pp.operations.boxing_order_reduction(Z, order)
        out.append(Z)
    return out


def tubes() -> None:
    Phi, X0, W = quad_case()
    steps, order = 100, 20
    print("## Tube: quadrotor_hover, 10 states, 100 steps, order 20\n")
    print("| method | seconds (median of 7) | x-width of the last set (m) | "
          "support / exact: mean, max |")
    print("|---|---|---|---|")
    t_nv, nv = timed(lambda: naive(Phi, X0, W, steps), 3)
    c, g = nv[-1]
    L = np.random.default_rng(0).normal(size=(200, 10))
    exact = Zonotope(c, g).support(L) - L @ c

    def ratio(cz, gz) -> str:
        r = (Zonotope(cz, gz).support(L) - L @ cz) / exact
        return f"{r.mean():.3f}, {r.max():.3f}"
    for scheme in reach.SCHEMES:
        t, tb = timed(lambda s=scheme: reach.discrete_tube(Phi, X0, W, steps, 0.1, order, s))
        lo, hi = tb.interval_hull()
        print(f"| stlplan {scheme} | {t:.4f} | {hi[-1, 0] - lo[-1, 0]:.5f} | "
              f"{ratio(tb.centers[-1], tb.generators[-1])} |")
    print(f"| naive (no reduction, {g.shape[1]} generators at the end) | {t_nv:.4f} | "
          f"{2 * np.abs(g[0]).sum():.5f} | 1, 1 |")
    try:
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import pypolycontain  # noqa: F401
    except ImportError:
        print("| pypolycontain | not installed | | |")
    else:
        t, pz = timed(lambda: peer(Phi, X0, W, steps, order), 3)
        print(f"| pypolycontain 1.4 recursive + boxing reduction | {t:.4f} | "
              f"{2 * np.abs(pz[-1].G[0]).sum():.5f} | "
              f"{ratio(pz[-1].x.ravel(), pz[-1].G)} |")
    print()


def agents_case(n_agents: int, steps: int = 100, intersample: bool = False):
    spec = MODELS["double_integrator"]
    A, B, c, _ = spec.matrices(spec.defaults)
    model = zoh(A, B, c, 0.1)
    K = reach.lqr_gain(model)
    unc = reach.Uncertainty(np.full(4, 0.02), np.full(2, 0.05), np.full(4, 0.005))
    rng = np.random.default_rng(n_agents)
    occs = []
    times = np.arange(steps + 1) * 0.1
    for i in range(n_agents):
        start, goal = rng.uniform(0, 50, 2), rng.uniform(0, 50, 2)
        v = (goal - start) / (steps * 0.1)
        x_ref = np.column_stack([start[0] + v[0] * times, start[1] + v[1] * times,
                                 np.full_like(times, v[0]), np.full_like(times, v[1])])
        u_ref = np.zeros((steps, 2))
        tb = reach.tracking_tube(x_ref, model, K, unc)
        xy = tb.project((0, 1))
        occ = check.sample_occupancy(f"a{i}", times, xy.centers, xy.generators, 0.2)
        if intersample:
            cs, gs = reach.intersample_xy(x_ref, u_ref, A, B, c, K, unc, tb, (0, 1), 4)
            t0 = times[:steps, None] + 0.025 * np.arange(4)[None]
            pieces = check.Occupancy.of_cells(f"a{i}", t0.ravel(), (t0 + 0.025).ravel(),
                                              np.repeat(np.arange(steps), 4),
                                              cs.reshape(-1, 2), gs.reshape(steps * 4, 2, -1), 0.2)
            occ = check.merge(occ, pieces)
        occs.append(occ)
    return occs, times


def pairwise() -> None:
    print("## Pairwise checks, 100 steps (double integrators, order-12 planar polygons)\n")
    print("| agents | pairs | cells per agent | tubes + occupancies (s) | pairwise check (s) |")
    print("|---|---|---|---|---|")
    for inter in (False, True):
        for n in (2, 5, 10, 20):
            tb, (occs, times) = timed(lambda n=n, i=inter: agents_case(n, intersample=i), 3)
            tc, rep = timed(lambda o=occs, t=times: check.check_occupancies(o, (), t), 3)
            print(f"| {n} | {n * (n - 1) // 2} | {len(occs[0].t0)} | {tb:.3f} | {tc:.3f} |")
    print()


if __name__ == "__main__":
    tubes()
    pairwise()
