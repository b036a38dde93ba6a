"""Satisfaction checks for MILP plans: each plan is judged by the monitor and by
geometry and dynamics computed here, independently of the encoder."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import LineString, Point

import stlplan
from stlplan.backends import plan
from stlplan.mission.loader import load_mission
from stlplan.results import SCHEMA

SPECS = Path(__file__).resolve().parents[2] / "specs"


def _positions(p, agent):
    tr = next(t for t in p.trajectories if t.agent == agent)
    return tr.states[:, [tr.state_names.index("x"), tr.state_names.index("y")]]


def check_plan(m, p, segments=True, status=("optimal",)):
    """The promises of a plan: monitor satisfaction, no sample (and no segment) in an
    obstacle, inputs within bounds, the double-integrator dynamics hold; its status one
    of ``status``."""
    assert p.status in status
    rho = stlplan.robustness(m.formula, p.trace(), m.regions)
    assert rho > 0 and rho == pytest.approx(p.robustness)
    for tr in p.trajectories:
        agent = m.agent(tr.agent)
        xy = _positions(p, tr.agent)
        for ob in m.obstacles:
            for k, t in enumerate(tr.times):
                shape = ob.at(float(t))
                if shape is not None:
                    assert not shape.buffer(-1e-6).contains(Point(xy[k])), (ob.name, t)
                if segments and k + 1 < len(xy) and shape is not None and ob.velocity is None:
                    seg = LineString([xy[k], xy[k + 1]])
                    assert not shape.buffer(-1e-6).intersects(seg), (ob.name, t)
        for b in agent.input_bounds:
            (c, name), = b.terms
            u = c * tr.inputs[:, tr.input_names.index(name)]
            assert np.all(u >= b.lo - 1e-6) and np.all(u <= b.hi + 1e-6)
        if agent.model == "double_integrator":
            dt = m.dt
            pos, vel, acc = tr.states[:, :2], tr.states[:, 2:4], tr.inputs
            np.testing.assert_allclose(pos[1:], pos[:-1] + dt * vel[:-1] + 0.5 * dt**2 * acc,
                                       atol=1e-6)
            np.testing.assert_allclose(vel[1:], vel[:-1] + dt * acc, atol=1e-6)
        start = np.array([agent.start[s] for s in agent.states])
        np.testing.assert_allclose(tr.states[0], start, atol=1e-9)


@pytest.mark.parametrize("spec", ["reach_avoid", "either_or", "two_agents"])
@pytest.mark.parametrize("solver", ["scip", "highs"])
def test_plans_satisfy_their_missions(spec, solver):
    m = load_mission(SPECS / f"{spec}.stl")
    p = plan(m, solver=solver, time_limit=60)
    check_plan(m, p)
    if spec == "two_agents":
        gap = np.linalg.norm(_positions(p, "a") - _positions(p, "b"), axis=1)
        assert gap.min() >= 1 - 1e-6


def test_scip_and_highs_agree_on_the_optimum():
    m = load_mission(SPECS / "reach_avoid.stl")
    a, b = plan(m, solver="scip"), plan(m, solver="highs")
    assert a.report.objective == pytest.approx(b.report.objective, rel=1e-4)


def test_maximize_robustness_reaches_the_bound_of_the_regions():
    m = load_mission(SPECS / "either_or.stl")
    p = plan(m)
    # each region is 1 m wide: a robustness of 0.5 means dead centre, the best possible
    assert p.robustness == pytest.approx(0.5, abs=1e-6)


def test_intersample_safety_keeps_segments_out_of_obstacles():
    m = load_mission(SPECS / "reach_avoid.stl")
    wall = m.regions["wall"].shape.polygon.buffer(-1e-6)

    def cuts(p):
        xy = _positions(p, "r")
        return any(wall.intersects(LineString([xy[k], xy[k + 1]])) for k in range(len(xy) - 1))

    assert cuts(plan(m, intersample=False))       # sampled-only: the corner is cut
    assert not cuts(plan(m))                      # the default is safe between samples


def test_unreachable_goal_is_proved_infeasible():
    m = load_mission(SPECS / "unreachable.stl")
    p = plan(m)
    assert p.status == "infeasible" and not p.trajectories
    out = subprocess.run([sys.executable, "-m", "stlplan", "plan", str(SPECS / "unreachable.stl")],
                         capture_output=True, text=True)
    assert out.returncode == 1
    assert "no trajectory within the horizon" in out.stderr


def test_cli_writes_json_csv_plot_and_model(tmp_path):
    files = {k: tmp_path / n for k, n in
             [("json", "p.json"), ("csv", "p.csv"), ("png", "p.png"), ("mps", "m.mps"),
              ("time", "t.png")]}
    out = subprocess.run([sys.executable, "-m", "stlplan", "plan", str(SPECS / "reach_avoid.stl"),
                          "-o", files["json"], "--csv", files["csv"], "--plot", files["png"],
                          "--write-model", files["mps"], "--plot-time", files["time"]],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    body = json.loads(files["json"].read_text())
    assert body["schema"] == SCHEMA and body["satisfied"] is True
    assert len(body["agents"]["r"]["times"]) == 16
    assert body["report"]["binaries"] > 0
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert files["time"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the file is the whole (eager) model, SOS1 sets as binaries: another solver given
    # it alone finds the plan's optimum
    from stlplan.milp.solvers import new_highs
    h = new_highs()
    h.readModel(str(files["mps"]))
    h.run()
    assert h.getInfo().objective_function_value == pytest.approx(body["report"]["objective"],
                                                                 rel=1e-6)
    # the CSV is a trace the monitor accepts, and it satisfies the mission
    mon = subprocess.run([sys.executable, "-m", "stlplan", "monitor",
                          str(SPECS / "reach_avoid.stl"), files["csv"]],
                         capture_output=True, text=True)
    assert mon.returncode == 0 and "satisfied" in mon.stdout


def test_nonlinear_model_is_refused_clearly():
    m = load_mission(SPECS / "omni_team.stl")
    with pytest.raises(stlplan.StlplanError, match="does not support model omni"):
        plan(m, backend="milp")


def test_infeasibility_diagnosis_names_a_conflicting_requirement():
    m = load_mission(SPECS / "conflict.stl")
    p = plan(m)
    assert p.status == "infeasible"
    dropped = next(n for n in p.notes if n.startswith("smallest set"))
    named = dropped.split(": ")[1].split(", ")
    assert len(named) == 1 and named[0] in ("stay_west", "go_east")
    # dropping the named requirement really leaves a satisfiable mission
    from dataclasses import replace
    rest = replace(m, requirements=tuple(r for r in m.requirements if r.name != named[0]))
    check_plan(rest, plan(rest))


def test_diagnosis_says_a_longer_horizon_would_help():
    p = plan(load_mission(SPECS / "unreachable.stl"))
    assert ("doubling the horizon only (to 8, the formula's time windows kept) would make "
            "the mission satisfiable") in p.notes


def test_car_plan_follows_one_heading_linearisation_per_step():
    m = load_mission(SPECS / "car_reach.stl")
    p = plan(m)
    check_plan(m, p, segments=False)
    from stlplan.milp.planner import discretise
    tr = p.trajectories[0]
    theta = tr.states[:, tr.state_names.index("theta")]
    sector = 2 * np.pi / 8
    models = discretise(m.agents[0], m.dt)
    for k in range(len(tr.inputs)):
        # some linearisation whose heading sector holds theta[k] maps x[k] to x[k+1]
        assert any(abs(theta[k] - th) <= sector / 2 + 1e-6 and np.allclose(
            d.step(tr.states[k], tr.inputs[k]), tr.states[k + 1], atol=1e-6)
            for th, d in models), k


def test_minimize_time_equals_the_earliest_feasible_completion():
    """``minimize time`` against brute force: the least K for which the deadlines
    ``F[0,K-1] G[0,1] ...`` (both stays over by K) are feasible, found by solving one
    feasibility MILP per K."""
    m = load_mission(SPECS / "reach_soon.stl")
    p = plan(m)
    check_plan(m, p)
    text = (SPECS / "reach_soon.stl").read_text().replace("minimize time", "")
    earliest = None
    for K in range(2, m.steps + 1):
        mk = stlplan.mission.loader.loads_mission(text.replace(
            "F G[0,1] A & F G[0,1] B", f"F[0,{K - 1}] G[0,1] A & F[0,{K - 1}] G[0,1] B"))
        if plan(mk).status == "optimal":
            earliest = K
            break
    assert earliest is not None and p.report.objective == pytest.approx(earliest * m.dt)


def test_quadratic_effort_is_the_squared_cost_and_beats_the_l1_plan_on_it():
    m = load_mission(SPECS / "smooth_reach.stl")
    p = plan(m)
    check_plan(m, p)
    l1 = plan(replace(m, options={k: v for k, v in m.options.items() if k != "effort"}))

    def cost(q, power):
        return sum(float(np.sum(np.abs(t.inputs) ** power)) * m.dt for t in q.trajectories)
    assert p.report.objective == pytest.approx(cost(p, 2), rel=1e-4)   # SCIP feasibility tol.
    assert cost(p, 2) <= cost(l1, 2) + 1e-9 and cost(l1, 1) <= cost(p, 1) + 1e-9
    assert cost(p, 2) < cost(l1, 2) - 1e-3      # the two optima differ on this mission
    with pytest.raises(stlplan.StlplanError, match="HiGHS cannot solve mixed-integer quadratic"):
        plan(m, solver="highs")


@pytest.mark.parametrize("solver", ["scip", "highs"])
def test_progress_reports_elapsed_incumbent_and_bound(solver):
    m = load_mission(SPECS / "task1.stl")
    seen = []
    p = plan(m, solver=solver, time_limit=3, progress=lambda *a: seen.append(a))
    assert seen                     # SCIP reports per LP round and node: rare at the root
    elapsed = [s[0] for s in seen]
    assert elapsed == sorted(elapsed) and elapsed[-1] <= 3 + 2    # 3 s limit, loaded machine
    assert all(inc is None or inc >= bound - 1e-9 for _, inc, bound, _ in seen)
    if p.trajectories and p.status == "optimal":
        assert seen[-1][1] is None or seen[-1][1] >= p.report.bound - 1e-9


def test_progress_line_rewrites_in_place_on_a_terminal_and_logs_elsewhere():
    import io

    from stlplan.cli import ProgressLine

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty, log = Tty(), io.StringIO()
    for stream in (tty, log):
        line = ProgressLine(stream)
        for t in (0.5, 1.0, 10.5, 11.0, 21.0):
            line(t, 2.5, 1.0, 0.6)
        line.close()
    assert tty.getvalue().count("\r") == 5 + 2 and "\n" not in tty.getvalue()
    assert "incumbent 2.5  bound 1  gap 60.00%" in tty.getvalue()
    assert log.getvalue().count("\n") == 2        # at 10.5 s and 21 s


def test_formula_windows_slide_nested_intervals_and_stop_at_the_horizon():
    from stlplan.plot import formula_windows
    f = stlplan.parse_formula("G[0,10] F[1,2] a & (b U[3,5] F c)")
    got = [(a, b) for _, a, b in formula_windows(f, horizon=20.0)]
    assert got == [(0, 10), (1, 12), (3, 5), (3, 20)]


@pytest.mark.parametrize("spec", ["reach_avoid", "either_or"])
def test_log_disjunctions_keep_the_optimum_with_fewer_binaries(spec):
    """Kurtz and Lin's logarithmic disjunctions: the same optimal plan value, fewer
    binaries, and the plan still satisfies the mission by the monitor."""
    m = load_mission(SPECS / f"{spec}.stl")
    base = plan(m)
    for mode in ("log-obstacles", "log"):
        mm = replace(m, options={**m.options, "disjunctions": mode})
        p = plan(mm)
        check_plan(mm, p)
        assert p.report.objective == pytest.approx(base.report.objective, rel=1e-6, abs=1e-6)
        assert p.report.binaries < base.report.binaries


def test_agents_keep_their_separation_between_samples_too():
    """Found by `stlplan verify`: separation held at the samples while the agents crossed
    between them. With inter-sample safety the straight segments keep dist >= 1 too."""
    m = load_mission(SPECS / "two_agents.stl")
    p = plan(m)
    a, b = _positions(p, "a"), _positions(p, "b")
    s = np.linspace(0, 1, 21)[:, None, None]
    rel = (a[:-1] - b[:-1])[None] * (1 - s) + (a[1:] - b[1:])[None] * s
    assert np.linalg.norm(rel, axis=2).min() >= 1 - 1e-6
    q = plan(m, intersample=False)     # without it this plan does cross (the test can fail)
    a, b = _positions(q, "a"), _positions(q, "b")
    rel = (a[:-1] - b[:-1])[None] * (1 - s) + (a[1:] - b[1:])[None] * s
    assert np.linalg.norm(rel, axis=2).min() < 1 - 1e-3


def _exact_path(m, p, agent, per_step=40):
    """The double integrator's true positions between samples (held accelerations)."""
    tr = next(t for t in p.trajectories if t.agent == agent)
    tau = np.linspace(0, m.dt, per_step)[None, :, None]
    pos, vel, acc = tr.states[:-1, None, :2], tr.states[:-1, None, 2:4], tr.inputs[:, None, :2]
    return (pos + vel * tau + 0.5 * acc * tau**2).reshape(-1, 2)


def test_true_path_between_samples_avoids_obstacles_not_just_the_segment():
    """The exact parabola between samples strays up to |a| dt^2 / 8 from the straight
    segment: the encoder keeps both samples that much further out, so the true path of
    the plan clears the wall by at least the margin."""
    m = load_mission(SPECS / "reach_avoid.stl")
    wall = m.regions["wall"].shape.polygon
    pts = _exact_path(m, plan(m), "r", 200)
    clearance = min(wall.exterior.distance(Point(q)) for q in pts)
    assert not wall.contains(LineString(pts)) and clearance >= 1e-3


def test_path_bulge_is_the_largest_distance_of_the_parabola_from_its_chord():
    from stlplan.milp.planner import path_bulge
    m = load_mission(SPECS / "reach_avoid.stl")       # |ax|, |ay| <= 1
    agent, dt = m.agents[0], 0.7
    bulge = path_bulge(agent, -np.ones(2), np.ones(2), dt)
    rng = np.random.default_rng(3)
    t = np.linspace(0, dt, 401)[:, None]
    worst = np.zeros(2)
    for _ in range(200):
        v, a = rng.normal(size=2), rng.uniform(-1, 1, size=2)
        a[rng.integers(2)] = rng.choice([-1.0, 1.0])      # some at the bound
        path = v * t + 0.5 * a * t**2
        chord = path[-1] * t / dt
        worst = np.maximum(worst, np.abs(path - chord).max(axis=0))
    assert np.all(worst <= bulge + 1e-12) and np.allclose(worst, bulge, rtol=1e-3)
    assert np.all(path_bulge(replace(agent, model="single_integrator"), -np.ones(2),
                             np.ones(2), dt) == 0)


def _integrated_successors(m, tr):
    """x(t_k + dt) from x(t_k) under the held input u_k, by numerical integration of the
    model's continuous equations (RK45, tight tolerances): independent of the encoder's
    matrix-exponential discretisation."""
    from scipy.integrate import solve_ivp

    from stlplan.dynamics.models import MODELS
    agent = m.agent(tr.agent)
    A, B, c, _ = MODELS[agent.model].matrices(agent.params)
    return np.array([solve_ivp(lambda t, x, u=u: A @ x + B @ u + c, (0.0, m.dt), x,
                               rtol=1e-11, atol=1e-12).y[:, -1]
                     for x, u in zip(tr.states[:-1], tr.inputs, strict=True)])


@pytest.mark.parametrize("spec", ["task1", pytest.param("task1_ordered", marks=pytest.mark.slow)])
def test_seed_quadrotor_missions_are_planned_optimally_and_satisfied(spec):
    """Seed Task 1 (about 3 s) and its ordered variant (about 20 s, slow) of Zhou, Maity
    and Baras (2015) on the 10-state quadrotor: proved optimal, satisfied by the monitor,
    clear of every obstacle at the samples and on the segments between, within the
    input bounds, and true to the continuous dynamics."""
    m = load_mission(SPECS / f"{spec}.stl")
    p = plan(m, threads=1, time_limit=600)
    check_plan(m, p)
    assert p.report.gap == pytest.approx(0.0, abs=1e-9)
    tr = p.trajectories[0]
    np.testing.assert_allclose(_integrated_successors(m, tr), tr.states[1:], atol=1e-6)


@pytest.mark.slow
def test_seed_task2_quadrotor_gets_a_satisfying_plan_at_the_time_limit():
    """Seed Task 2 (four stays between four walls, 60 steps): within 90 s SCIP returns a
    plan (found in 20-35 s; optimality is not proved: the LP bound stays near 0) that
    the monitor, the obstacles, the input bounds and the continuous dynamics accept,
    and the report says honestly that the gap is open."""
    m = load_mission(SPECS / "task2.stl")
    p = plan(m, threads=1, time_limit=90, solver_seed=0)
    check_plan(m, p, status=("optimal", "feasible"))
    assert p.status == "optimal" or p.report.gap > 0
    tr = p.trajectories[0]
    np.testing.assert_allclose(_integrated_successors(m, tr), tr.states[1:], atol=1e-6)


def test_lazy_avoidance_out_of_time_points_to_eager_avoidance():
    """Task 2 with lazy avoidance: its first round (no walls) is not settled in 5 s, so
    there is no plan, and the notes say which option plans such missions sooner."""
    m = load_mission(SPECS / "task2.stl")
    p = plan(replace(m, options={**m.options, "avoidance": "lazy"}), threads=1, time_limit=5)
    assert p.status == "time-limit" and not p.trajectories
    assert any("`option avoidance = eager`" in n for n in p.notes)


@pytest.mark.parametrize("spec", ["reach_avoid", "either_or", "reach_soon", "smooth_reach"])
def test_lazy_avoidance_reaches_the_eager_optimum(spec):
    """Lazy avoidance adds the rows of avoided regions only where a solution enters
    one, and re-solves: the final plan is the eager model's optimum, and it keeps every
    sample and segment out of the obstacles. On reach_avoid the wall is in the way, so
    the first solution crosses it and a second round is needed."""
    m = load_mission(SPECS / f"{spec}.stl")
    eager = replace(m, options={**m.options, "avoidance": "eager"})
    p, q = plan(m, threads=1, avoidance="lazy"), plan(eager, threads=1)
    check_plan(m, p)
    assert p.report.objective == pytest.approx(q.report.objective, rel=1e-6, abs=1e-9)
    rounds = int(p.notes[0].split("lazy avoidance: ")[1].split(" ")[0])
    assert rounds >= 1 and (spec != "reach_avoid" or rounds >= 2)
    assert p.report.rows <= q.report.rows


def test_a_mission_without_regions_to_avoid_has_no_lazy_note():
    p = plan(load_mission(SPECS / "two_agents.stl"))
    assert p.status == "optimal" and not any("lazy" in n for n in p.notes)


def test_highs_plans_again_with_another_thread_count():
    """HiGHS sizes one task scheduler per process at its first run; a later run with
    another ``threads`` used to fail with a solver error (found by the test suite's
    order: a default-threads plan, then ``threads=1``)."""
    m = load_mission(SPECS / "reach_avoid.stl")
    plans = [plan(m, solver="highs", threads=t) for t in (None, 1, 2, 1)]
    assert {p.status for p in plans} == {"optimal"}
    assert len({round(p.report.objective, 6) for p in plans}) == 1


# ------------------------------------------------- issue 13: diagnosis, bounds, sizes

def _mission(body: str, horizon: float = 5, model: str = "single_integrator",
             lines: str = "input |vx| <= 1, |vy| <= 1", workspace: str = "box(0, 10, 0, 10)",
             region: str = "region"):
    """A one-agent mission with region (or ``region = "obstacle"``) A = box(2, 4, 2, 4),
    the agent's block ``lines`` and the requirements ``body``."""
    from stlplan.mission.loader import loads_mission
    return loads_mission(f"mission t\ntime step 1 horizon {horizon:g}\n"
                         f"workspace {workspace}\n{region} A = box(2, 4, 2, 4)\n"
                         f"agent r : {model} {{\n  start (1, 1)\n  {lines}\n}}\n{body}\n")


def test_diagnosis_names_a_requirement_whose_bound_is_below_the_margin():
    """Issue 13: `far` (x >= 20 in a 10 m workspace) cannot reach any margin; the
    relaxation used to bound rho by the whole formula and blamed the start state."""
    m = _mission("require ok: F[0,5] in(A)\nrequire far: F[0,5] r.x >= 20")
    p = plan(m)
    assert p.status == "infeasible"
    assert "smallest set of requirements that cannot hold with the others: far" in p.notes
    assert not any("start" in n for n in p.notes)
    rest = replace(m, requirements=m.requirements[:1])
    assert plan(rest).satisfied


def test_an_unbounded_velocity_is_refused_not_silently_bounded():
    """Issue 13: with no input bound, vx >= 1500 used to be "proved infeasible" by a
    hidden bound of +-1000. Now the predicate is refused, naming what to add; with an
    input bound (or a state bound) the velocity bound is derived and the plan exists."""
    body = "require fast: F[0,5] r.vx >= 1500"
    ws = "box(-1e6, 1e6, -1e6, 1e6)"
    with pytest.raises(stlplan.StlplanError, match=r"needs a bound on r\.vx") as e:
        plan(_mission(body, model="double_integrator", lines="", workspace=ws))
    assert "state |vx| <= ..." in str(e.value)
    for limit in ("input |ax| <= 400, |ay| <= 400", "state |vx| <= 2000"):
        p = plan(_mission(body, model="double_integrator", lines=limit, workspace=ws))
        assert p.satisfied and p.status == "optimal", limit
        assert p.trajectories[0].states[:, 2].max() >= 1500


def test_intersample_safety_without_acceleration_bounds_is_refused():
    m = _mission("require avoid: G !in(A)\nrequire go: F[0,5] r.x >= 8",
                 model="double_integrator", lines="", region="obstacle")
    with pytest.raises(stlplan.StlplanError, match="accelerations") as e:
        plan(m)
    assert "--no-intersample" in str(e.value)
    p = plan(m, intersample=False)          # at the samples only: no bound needed
    assert p.satisfied


def test_unicycle_without_input_bounds_is_refused_naming_them():
    m = _mission("require go: F[0,5] in(A)", model="unicycle", lines="")
    with pytest.raises(stlplan.StlplanError, match=r"bounds on input\(s\) v, omega"):
        plan(m)


def test_diagnosis_says_whether_it_doubled_the_windows_too():
    """Issue 13: a deadline F[0,4] that is too short is not helped by a longer horizon
    alone, only by a longer deadline; the notes say which was tried."""
    m = _mission("require late: F[0,4] r.x >= 8.5", horizon=4)
    p = plan(m)
    assert p.status == "infeasible"
    assert ("doubling the horizon only (to 8, the formula's time windows kept) would not "
            "help") in p.notes
    assert ("doubling the horizon (to 8) and every time window of the formula would make "
            "the mission satisfiable") in p.notes
    assert "input bounds twice as wide would make the mission satisfiable" in p.notes


def test_continuous_lti_given_discrete_matrices_is_diagnosed_as_such():
    """Issue 13: stlpy's discrete double integrator passed to `lti` without
    `discrete = 1` is x' = A x + B u, which leaves the bounds within a step whatever the
    input; the diagnosis says so (not that the start violates the bounds)."""
    text = (Path(__file__).resolve().parents[2] / "benchmarks" / "specs"
            / "reach_avoid_T15_raw.stl").read_text()
    from stlplan.mission.loader import loads_mission
    cont = loads_mission(text.replace(", discrete = 1)", ")"))
    p = plan(cont)
    assert p.status == "infeasible"
    note, = [n for n in p.notes if "every requirement dropped" in n]
    assert "agent r cannot stay within the workspace and its state bounds past t = " in note
    assert "add `discrete = 1`" in note
    last = float(note.split("past t = ")[1].split(" ")[0])
    # independent check (scipy: expm and linprog): the continuous model's trajectories
    # that keep the bounds exist up to `last` and not one step further
    assert _bounded_lp_feasible(cont, round(last)) and not _bounded_lp_feasible(
        cont, round(last) + 1)
    assert plan(loads_mission(text)).satisfied      # with `discrete = 1` it plans


def _input_box(a) -> list[tuple[float, float]]:
    box = [(None, None)] * len(a.inputs)
    for b in a.input_bounds:
        (c, name), = b.terms
        box[a.inputs.index(name)] = (b.lo / c, b.hi / c)
    return box


def _bounded_lp_feasible(m, steps: int) -> bool:
    """Whether the lti agent of ``m`` (continuous, zero-order hold) has inputs within
    bounds keeping every state within its bound box for ``steps`` steps (an LP in the
    inputs alone, states written out as x_k = Ad^k x0 + sum Ad^(k-1-j) Bd u_j)."""
    from scipy.linalg import expm
    from scipy.optimize import linprog
    a = m.agents[0]
    A, B = np.array(a.params["A"], float), np.array(a.params["B"], float)
    n, k = B.shape
    E = expm(np.block([[A, B], [np.zeros((k, n + k))]]) * m.dt)
    Ad, Bd = E[:n, :n], E[:n, n:]
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    lo[:2], hi[:2] = m.workspace.bounds()[:2], m.workspace.bounds()[2:]
    for b in a.state_bounds:
        (c, name), = b.terms
        lo[a.states.index(name)], hi[a.states.index(name)] = b.lo / c, b.hi / c
    x0 = np.array([a.start[s] for s in a.states])
    rows, rhs_lo, rhs_hi = [], [], []
    for t in range(1, steps + 1):
        G = np.zeros((n, k * steps))
        for j in range(t):
            G[:, j * k:(j + 1) * k] = np.linalg.matrix_power(Ad, t - 1 - j) @ Bd
        free = np.linalg.matrix_power(Ad, t) @ x0
        rows.append(G)
        rhs_lo.append(lo - free)
        rhs_hi.append(hi - free)
    G, L, H = np.vstack(rows), np.concatenate(rhs_lo), np.concatenate(rhs_hi)
    keep_hi, keep_lo = np.isfinite(H), np.isfinite(L)
    res = linprog(np.zeros(k * steps), A_ub=np.vstack([G[keep_hi], -G[keep_lo]]),
                  b_ub=np.concatenate([H[keep_hi], -L[keep_lo]]),
                  bounds=_input_box(a) * steps, method="highs")
    return res.status == 0


def test_gap_limited_plan_is_feasible_with_its_gap_never_optimal(tmp_path):
    """Issue 13: with --gap 0.5 SCIP stops at its gap limit on either_or (maximise
    robustness); the plan is "feasible" with its gap, and the command exits 3. (Asked
    first for rho at its bound, the planner finds a plan there, optimal: so the
    issue's case is posed with `option bound_first = off`.)"""
    from stlplan.cli import main
    spec = tmp_path / "either_or.stl"
    spec.write_text((SPECS / "either_or.stl").read_text() + "\noption bound_first = off\n")
    m = load_mission(spec)
    for solver in ("scip", "highs"):
        p = plan(m, solver=solver, gap=0.5)
        r = p.report
        assert p.satisfied
        if p.status == "optimal":         # only when the gap is really closed
            assert r.objective == pytest.approx(r.bound, abs=1e-6)
        else:
            assert p.status == "feasible" and r.gap > 1e-6
            assert r.gap == pytest.approx(abs(r.bound - r.objective) / abs(r.objective),
                                          rel=1e-3)
    assert plan(m, solver="scip", gap=0.5).status == "feasible"   # the case
    assert main(["plan", str(spec), "--gap", "0.5", "--quiet"]) == 3
    on = plan(load_mission(SPECS / "either_or.stl"), solver="scip", gap=0.5)
    assert on.status == "optimal" and on.stats["pin_attained"] == 1
    assert on.report.objective == pytest.approx(on.report.bound, abs=1e-9)


def test_a_huge_horizon_is_refused_at_once_with_the_option_to_raise_the_limit():
    """Issue 14: `horizon 100000000` used to hang `plan`; the size is estimated from the
    mission before anything is built and the mission is refused in well under 1 s."""
    import importlib
    import time
    importlib.import_module("stlplan.milp.planner")   # time the refusal, not the import
    m = _mission("require ok: F[0,5] in(A)", horizon=100_000_000)
    t0 = time.perf_counter()
    with pytest.raises(stlplan.StlplanError, match="max_model_size") as e:
        plan(m)
    assert time.perf_counter() - t0 < 1.0
    assert "1e+08 samples" in str(e.value) or "100000000 samples" in str(e.value)
    small = load_mission(SPECS / "reach_avoid.stl")
    with pytest.raises(stlplan.StlplanError, match="above the limit of 100 nonzeros"):
        plan(small, max_model_size=100)
    capped = replace(small, options={**small.options, "max_model_size": 100.0})
    with pytest.raises(stlplan.StlplanError, match="limit of 100 nonzeros"):
        plan(capped)
    assert plan(capped, max_model_size=1e6).satisfied       # the flag raises it


@pytest.mark.parametrize("spec", ["reach_avoid", "either_or", "two_agents", "car_reach",
                                  "task1", "formation", "unicycle_tube"])
def test_size_estimate_is_an_upper_bound_of_the_same_order_as_the_model(spec):
    from stlplan.milp.planner import build, estimate_size
    m = load_mission(SPECS / f"{spec}.stl")
    model, est = build(m, 1e-3).model, estimate_size(m)
    assert model.A.nnz <= est.nonzeros <= 4 * model.A.nnz
    assert model.num_vars <= est.variables <= 5 * model.num_vars
    assert model.num_rows <= est.rows <= 4 * model.num_rows


def test_an_epsilon_that_makes_regions_vanish_is_diagnosed_so():
    """Issue 14: --epsilon 1e9 used to blame the start state; the notes now say that
    the goal shrinks to nothing and the wall covers the workspace."""
    p = plan(load_mission(SPECS / "reach_avoid.stl"), epsilon=1e9)
    assert p.status == "infeasible"
    assert "region goal shrunk by 1e+09 m (an epsilon-robust or buffered `in`) is empty: " \
           "nothing is inside it" in p.notes
    assert any(n.startswith("region wall grown by 1e+09 m") for n in p.notes)
    assert not any("start" in n for n in p.notes)


def test_epsilon_plan_states_the_predicates_its_promise_covers():
    m = _mission("require go: F[0,5] (r.x >= 3 & r.y >= 2)\nrequire slow: G r.vx <= 1",
                 model="double_integrator", lines="input |ax| <= 1, |ay| <= 1")
    p = plan(m, epsilon=0.25)
    assert p.satisfied
    promise = next(n for n in p.notes if "NOT covered" in n)
    assert promise.endswith("NOT covered (kept as written): r.vx <= 1")
    xy = p.trajectories[0].states[:, :2]
    assert np.any((xy[:, 0] >= 3.25 - 1e-6) & (xy[:, 1] >= 2.25 - 1e-6))   # tightened
