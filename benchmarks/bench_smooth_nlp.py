"""Nonlinear smooth planning (issue 16, items 3-4 and the seed reproductions).

Usage::

    python benchmarks/bench_smooth_nlp.py [--sections ocp,seeds,teams,lgl] [--big 100]

Sections (each prints a table; times are wall-clock on a shared machine, so compare
columns of one run):

* ``ocp``   -- the seeds' nonsmooth OCP (stlplan.smooth.ocp): cost, state and input
  errors of the Bernstein solution against the analytic optimum, N = 10, 20, 50, 100.
* ``seeds`` -- specs/task2_car.stl (the seeds' car, Task 2) and
  specs/smooth_unicycle_seed.stl: the Bezier MILP (helper A's planner) then the
  nonlinear refinement on the car/unicycle; time, dense monitor, certified bound,
  open-loop simulation deviation.
* ``teams`` -- unicycles moving 3/4 of the way round a circle with 1 m separation in
  continuous time, simultaneous arrival: 2, 5 and 10 vehicles jointly, ``--big``
  vehicles sequentially; wall and CPU time, dense robustness, certified robustness
  and separation, pairs given separation rows, peak memory (ru_maxrss: the process,
  casadi and IPOPT included; ``--trace-memory``: also the Python heap's peak by
  tracemalloc, which slows the run), the guarantee. The first row includes imports.
* ``lgl``   -- the same team transcribed by Legendre-Gauss-Lobatto collocation (written
  here, the comparison of the seeds' slides) beside the Bernstein transcription, and
  the Bernstein transcription solved by SciPy SLSQP (BeBOT's approach) beside IPOPT:
  separation rows, time, and the worst separation violation between nodes measured on
  20000 dense instants.
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _mission(text: str):
    from stlplan.mission.loader import load_mission
    with tempfile.NamedTemporaryFile("w", suffix=".stl", delete=False) as f:
        f.write(text)
    return load_mission(f.name)


def swap_team(n: int, radius: float | None = None, d: float = 1.0,
              horizon: float | None = None, turn: float = 0.75):
    """n unicycles on a circle, each to the point ``turn`` pi further round (1: the
    antipodal point, every path through the centre), |v| <= 2, 1 m apart. The horizon
    (default) is the chord over half the speed bound, at least 40: twice the time the
    straight trip needs (a fixed 40 made the 100-vehicle team, radius 60, infeasible:
    its 111 m chords need 55 time units at |v| <= 2)."""
    radius = radius or max(5.0, 0.6 * n)
    chord = 2 * radius * math.sin(turn * math.pi / 2)
    horizon = horizon if horizon is not None else max(40.0, math.ceil(chord))
    w = radius + 3
    lines = [f"mission swap{n}", "dialect STL", f"time step 1 horizon {horizon:g}",
             f"workspace box({-w:g}, {w:g}, {-w:g}, {w:g})"]
    req, agents = [], []
    for i in range(n):
        a = 2 * math.pi * i / n
        sx, sy = radius * math.cos(a), radius * math.sin(a)
        b = a + turn * math.pi
        gx, gy = radius * math.cos(b), radius * math.sin(b)
        lines.append(f"region g{i} = circle(({gx:.4f}, {gy:.4f}), 0.5)")
        agents += [f"agent v{i} : unicycle {{", f"  start x = {sx:.4f}, y = {sy:.4f}, "
                   f"theta = {math.atan2(gy - sy, gx - sx):.4f}",
                   "  input |v| <= 2, |omega| <= 2", "}"]
        req.append(f"F G in(v{i}, g{i})")
    lines += agents
    lines.append("require arrive: " + " & ".join(req))
    pairs = [f"dist(v{i}, v{j}) >= {d:g}" for i in range(n) for j in range(i + 1, n)]
    lines.append("require separate: G (" + " & ".join(pairs) + ")")
    lines.append("minimize effort")
    return _mission("\n".join(lines) + "\n")


def section_ocp() -> None:
    from stlplan.smooth import ocp
    print(f"\n== seed OCP: J* = {ocp.optimal_cost():.5f}, t_s = {ocp.switch_time():.4f}")
    print(f"{'N':>4} {'J_N':>10} {'|J_N-J*|':>10} {'max|y-y*|':>10} {'int|u-u*|':>10} {'s':>6}")
    for r in ocp.error_table():
        print(f"{r.N:>4} {r.cost:>10.5f} {r.cost_error:>10.2e} {r.y_error:>10.2e} "
              f"{r.u_error_l1:>10.2e} {r.seconds:>6.2f}")


def section_seeds() -> None:
    from stlplan.mission.loader import load_mission
    from stlplan.smooth.nlp import RefineOptions, refine
    from stlplan.smooth.planner import BernsteinOptions, plan_bernstein
    print("\n== seed missions: Bezier MILP (A) + nonlinear refinement (B)")
    print(f"{'spec':<28} {'milp s':>7} {'nlp s':>7} {'total':>7} {'dense':>8} "
          f"{'certif.':>8} {'sim dev':>8} {'sim rho':>8}  guarantee")
    for spec in ("task2_car.stl", "smooth_unicycle_seed.stl"):
        m = load_mission(ROOT / "specs" / spec)
        t0 = time.perf_counter()
        ref = plan_bernstein(m, BernsteinOptions(time_limit=60))
        t1 = time.perf_counter()
        if not ref.trajectories:
            print(f"{spec:<28} bezier MILP: {ref.status}")
            continue
        out = refine(m, ref, RefineOptions())
        t2 = time.perf_counter()
        s = out.stats
        print(f"{spec:<28} {t1 - t0:>7.2f} {t2 - t1:>7.2f} {t2 - t0:>7.2f} "
              f"{out.robustness if out.robustness is not None else float('nan'):>8.4f} "
              f"{out.milp_robustness if out.milp_robustness is not None else float('nan'):>8.4f} "
              f"{s.get('sim_max_deviation', float('nan')):>8.2e} "
              f"{s.get('simulated_robustness', float('nan')):>8.4f}  {out.guarantee}")


def section_teams(big: int, trace_memory: bool = False) -> None:
    from stlplan.smooth.teams import TeamOptions, plan_team
    print("\n== teams: n unicycles on a circle, each 3/4 of the way round, 1 m separation, "
          "simultaneous arrival, degree 8")
    print(f"{'n':>4} {'mode':<10} {'wall s':>7} {'cpu s':>7} {'robust.':>8} {'certified':>9} "
          f"{'cert. sep':>9} {'pairs':>6} {'sep rows':>8} {'py peak MB':>10} {'maxrss MB':>9}"
          "  guarantee")
    for n, mode in ((2, "joint"), (5, "joint"), (10, "joint"), (big, "sequential")):
        m = swap_team(n)
        if trace_memory:                 # tracemalloc slows Python code about twofold
            tracemalloc.start()
        t0, c0 = time.perf_counter(), time.process_time()
        p = plan_team(m, TeamOptions(mode=mode, degree=8))
        secs, cpu = time.perf_counter() - t0, time.process_time() - c0
        peak = tracemalloc.get_traced_memory()[1] / 2**20 if trace_memory else float("nan")
        tracemalloc.stop()
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        sep = p.stats.get("certified_separation_margin", float("nan")) + 1.0
        cert = p.milp_robustness if p.milp_robustness is not None else float("nan")
        print(f"{n:>4} {mode:<10} {secs:>7.2f} {cpu:>7.2f} "
              f"{p.robustness if p.robustness is not None else float('nan'):>8.4f} "
              f"{cert:>9.4f} {sep:>9.4f} {p.stats.get('rows_separated_pairs', 0):>6} "
              f"{p.stats.get('rows_separation', 0):>8} {peak:>10.1f} {rss:>9.1f}  {p.guarantee}"
              + ("" if p.trajectories else f"  {p.status}: {p.notes[0]}"))


# ---------------------------------------------------------------- LGL collocation

def lgl_nodes(N: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LGL nodes on [-1, 1], quadrature weights and the differentiation matrix
    (Canuto et al., "Spectral methods", 2.3; Fahroo and Ross 2002)."""
    from numpy.polynomial import legendre as L
    PN = L.Legendre.basis(N)
    tau = np.concatenate([[-1.0], np.sort(PN.deriv().roots().real), [1.0]])
    P = PN(tau)
    w = 2.0 / (N * (N + 1) * P**2)
    D = np.zeros((N + 1, N + 1))
    for i in range(N + 1):
        for j in range(N + 1):
            if i != j:
                D[i, j] = P[i] / (P[j] * (tau[i] - tau[j]))
    D[0, 0], D[N, N] = -N * (N + 1) / 4.0, N * (N + 1) / 4.0
    return tau, w, D


def lgl_team(m, N: int):
    """The team OCP by LGL collocation: states/inputs at the nodes, dynamics, bounds
    and separation at the nodes only; one free arrival time. Returns (tf, {agent:
    node states}, separation rows, seconds)."""
    import casadi
    from stlplan.milp.halfplanes import halfplanes
    from stlplan.smooth.nlp import _distance_atoms
    from stlplan.smooth.teams import _goals, _initial
    from stlplan.smooth.vehicles import agent_vehicle
    tau, w, D = lgl_nodes(N)
    opti = casadi.Opti()
    tf = opti.variable()
    opti.subject_to(opti.bounded(0.1, tf, m.horizon))
    goals = _goals(m)
    X, cost = {}, 0.2 * tf
    for a in m.agents:
        v = agent_vehicle(a)
        x, u = opti.variable(N + 1, len(v.states)), opti.variable(N + 1, len(v.inputs))
        f = casadi.horzcat(*v.rhs([x[:, i] for i in range(len(v.states))],
                                  [u[:, i] for i in range(len(v.inputs))], v.params, casadi))
        opti.subject_to(casadi.mtimes(D, x) * 2 == tf * f)
        opti.subject_to(x[0, :].T == np.array([a.start.get(s, 0.0) for s in v.states]))
        ga, gb = halfplanes(m.regions[goals[a.name]].shape)
        opti.subject_to(casadi.mtimes(x[N, 0:2], ga.T).T <= gb - 0.05)
        for b in a.input_bounds:
            (c, name), = b.terms
            opti.subject_to(opti.bounded(b.lo, c * u[:, v.inputs.index(name)], b.hi))
        X0, U0 = _initial(m, a.name, goals[a.name], N, 10.0)
        from stlplan.smooth import bernstein as bz
        opti.set_initial(x, bz.evaluate(X0[0], (tau + 1) / 2))
        opti.set_initial(u, bz.evaluate(U0[0], (tau + 1) / 2))
        cost += tf / 2 * casadi.dot(w, casadi.sum2(u**2))
        X[a.name] = x
    rows = 0
    for p, q, d in _distance_atoms(m.formula):
        diff = X[p][:, 0:2] - X[q][:, 0:2]
        opti.subject_to(casadi.sum2(diff**2) >= d * d)
        rows += N + 1
    opti.set_initial(tf, 10.0)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False, "expand": True},
                {"print_level": 0, "sb": "yes", "max_iter": 3000})
    t0 = time.perf_counter()
    sol = opti.solve()
    return float(sol.value(tf)), {k: np.asarray(sol.value(x)) for k, x in X.items()}, rows, \
        time.perf_counter() - t0, tau


def worst_violation(positions: dict[str, np.ndarray], pairs) -> float:
    """max over pairs and dense instants of d - |p_a - p_b| (<= 0: no violation)."""
    return max(float(np.max(d - np.linalg.norm(positions[a] - positions[b], axis=1)))
               for a, b, d in pairs)


def slsqp(opti, x0: np.ndarray) -> tuple[np.ndarray, float, float, str]:
    """The NLP of a casadi Opti solved by SciPy SLSQP (BeBOT's solver) with casadi's
    exact gradients: (x, seconds, worst constraint violation, SLSQP's message)."""
    import casadi
    from scipy.optimize import minimize
    x, g = opti.x, opti.g
    lbg = np.asarray(casadi.evalf(opti.lbg)).ravel()
    ubg = np.asarray(casadi.evalf(opti.ubg)).ravel()
    p = opti.p
    F = casadi.Function("f", [x, p], [opti.f, casadi.gradient(opti.f, x)])
    G = casadi.Function("g", [x, p], [g, casadi.jacobian(g, x)])
    pv = np.zeros(p.shape[0]) if p.shape[0] else np.zeros(0)
    eq, lo, hi = lbg == ubg, np.isfinite(lbg) & (lbg != ubg), np.isfinite(ubg) & (lbg != ubg)

    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def gv(z):               # SLSQP asks for values and Jacobians at the same z
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            v, J = G(z, pv)
            cache[key] = (np.asarray(v).ravel(), np.asarray(J.full()))
        return cache[key]

    cons = [{"type": "eq", "fun": lambda z: gv(z)[0][eq] - lbg[eq],
             "jac": lambda z: gv(z)[1][eq]},
            {"type": "ineq", "fun": lambda z: np.concatenate([gv(z)[0][lo] - lbg[lo],
                                                              ubg[hi] - gv(z)[0][hi]]),
             "jac": lambda z: np.vstack([gv(z)[1][lo], -gv(z)[1][hi]])}]
    t0 = time.perf_counter()
    res = minimize(lambda z: float(F(z, pv)[0]), x0, jac=lambda z: np.asarray(F(z, pv)[1]).ravel(),
                   constraints=cons, method="SLSQP", options={"maxiter": 300, "ftol": 1e-8})
    secs = time.perf_counter() - t0
    gval = gv(res.x)[0]
    viol = float(max(np.max(np.abs(gval[eq] - lbg[eq]), initial=0.0),
                     np.max(lbg[lo] - gval[lo], initial=0.0),
                     np.max(gval[hi] - ubg[hi], initial=0.0)))
    return res.x, secs, viol, f"SLSQP: {res.message}, {res.nit} iterations"


def section_lgl(n: int = 3, N: int = 10) -> None:
    from scipy.interpolate import BarycentricInterpolator

    from stlplan.smooth import teams
    from stlplan.smooth.nlp import _distance_atoms
    m = swap_team(n, radius=4.0, horizon=20, turn=1.0)
    pairs = _distance_atoms(m.formula)
    print(f"\n== {n} unicycles swapping, degree/order N = {N}: Bernstein vs LGL, IPOPT vs SLSQP")
    print(f"{'method':<24} {'sep rows':>8} {'s':>7} {'worst dense violation (m)':>26} "
          f"{'NLP viol.':>9}")
    tf, Xn, rows, secs, tau = lgl_team(m, N)
    dense = np.linspace(-1, 1, 20000)
    pos = {k: BarycentricInterpolator(tau, x[:, 0:2])(dense) for k, x in Xn.items()}
    node_pos = {k: x[:, 0:2] for k, x in Xn.items()}
    print(f"{'LGL + IPOPT':<24} {rows:>8} {secs:>7.2f} {worst_violation(pos, pairs):>26.4f} "
          f"{worst_violation(node_pos, pairs):>9.1e}  (violation at the nodes)")
    t0 = time.perf_counter()
    p = teams.plan_team(m, teams.TeamOptions(mode="joint", degree=N))
    secs = time.perf_counter() - t0
    t = np.linspace(0, m.horizon, 20000)
    print(f"{'Bernstein + IPOPT':<24} {p.stats['rows_separation']:>8} {secs:>7.2f} "
          f"{worst_violation(p.evaluate(t), pairs):>26.4f} {'':>9}  certified sep. margin "
          f"{p.stats['certified_separation_margin']:.4f}")
    # BeBOT's approach: the same Bernstein transcription, SciPy SLSQP
    team = _bernstein_nlp(m, N)
    import casadi
    opti = team.tr.opti
    x0 = np.asarray(opti.debug.value(opti.x, opti.initial())).ravel()
    z, secs, viol, msg = slsqp(opti, x0)
    Pz = np.asarray(casadi.Function("P", [opti.x], [casadi.vertcat(*[
        team.tr.agents[a.name].X[0][:, 0:2] for a in m.agents])])(z))
    tfz = float(casadi.Function("tf", [opti.x], [team.tf[m.agents[0].name]])(z))
    from stlplan.smooth import bernstein as bz
    posz = {a.name: bz.evaluate(Pz[i * (N + 1):(i + 1) * (N + 1)], np.clip(t / tfz, 0, 1))
            for i, a in enumerate(m.agents)}
    print(f"{'Bernstein + SLSQP':<24} {team.tr.counts['separation']:>8} {secs:>7.2f} "
          f"{worst_violation(posz, pairs):>26.4f} {viol:>9.1e}  ({msg})")


def _bernstein_nlp(m, N: int):
    """The joint Bernstein team NLP of ``teams.plan_team``, built but not solved."""
    from stlplan.smooth import teams
    names = [a.name for a in m.agents]
    order = {n: i for i, n in enumerate(names)}
    opts = teams.TeamOptions(mode="joint", degree=N)
    goals, pairs = teams._goals(m), teams._separations(m)
    team = teams._Team(m, names, opts, {}, 0.0, order)
    teams._goal_rows(team, m, goals, names)
    teams._separation(team, m, pairs, names, {}, opts, True, order)
    guess = teams._tf_guess(m, goals, names, 0.0, order)
    initial = {n: teams._initial(m, n, goals[n], N, guess) for n in names}
    for n, (X0, U0) in initial.items():
        team.tr.opti.set_initial(team.tr.agents[n].X[0], X0[0])
        team.tr.opti.set_initial(team.tr.agents[n].U[0], U0[0])
    for Q, a, b, k in team.tr.lifted:          # the lifted differences p_a - p_b
        team.tr.opti.set_initial(Q, initial[a][0][k][:, 0:2] - initial[b][0][k][:, 0:2])
    team.tr.opti.minimize(team.tr.cost)
    return team


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sections", default="ocp,seeds,teams,lgl")
    ap.add_argument("--big", type=int, default=100, help="vehicles planned sequentially")
    ap.add_argument("--trace-memory", action="store_true",
                    help="teams: the Python heap's peak by tracemalloc (slower timings)")
    args = ap.parse_args(argv)
    for s in args.sections.split(","):
        {"ocp": section_ocp, "seeds": section_seeds, "lgl": section_lgl,
         "teams": lambda: section_teams(args.big, args.trace_memory)}[s]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
