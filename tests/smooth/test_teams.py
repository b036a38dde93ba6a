"""Teams on Bezier curves (stlplan.smooth.teams.plan_team): certified separation against
dense sampling, arrival coordination, the mode recorded, dynamics by the test's own
integration of the fixed-wing model."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission
from stlplan.smooth.teams import TeamOptions, plan_team

SPEC = Path(__file__).resolve().parents[2] / "specs" / "smooth_uav_team.stl"


@pytest.fixture(scope="module")
def mission():
    return load_mission(SPEC)


@pytest.fixture(scope="module")
def joint(mission):
    return plan_team(mission, TeamOptions(mode="joint", degree=8))


def test_joint_team_separation_is_certified_and_below_dense_sampling(mission, joint):
    assert joint.status == "optimal" and joint.stats["team_mode"] == "joint"
    assert joint.satisfied
    t = np.linspace(0, mission.horizon, 20001)
    pos = joint.evaluate(t)
    names = [a.name for a in mission.agents]
    dense = min(np.min(np.linalg.norm(pos[a] - pos[b], axis=1))
                for i, a in enumerate(names) for b in names[i + 1:])
    certified = joint.stats["certified_separation_margin"] + 1.0    # required d = 1
    assert 1.0 <= certified <= dense + 1e-9


def test_simultaneous_arrival_in_the_goal(mission, joint):
    tfs = [joint.stats[f"arrival_{a.name}"] for a in mission.agents]
    assert max(tfs) - min(tfs) < 1e-6
    for a, tf in zip(mission.agents, tfs, strict=True):
        goal = mission.regions[{"u1": "G1", "u2": "G2", "u3": "G3"}[a.name]]
        p = joint.evaluate([tf])[a.name]
        assert goal.signed_distance(p, np.array([tf]))[0] > 0


def test_fixed_wing_dynamics_by_own_integration(mission, joint):
    for tr in joint.trajectories:
        tf = joint.stats[f"arrival_{tr.agent}"]
        fly = tr.times[:-1] < tf - 1e-9
        t, w = tr.times[:-1][fly], tr.inputs[fly, 0]
        assert np.all(np.abs(w) <= 0.5 + 1e-6)                         # turn-rate limit
        def rhs(s, x, t=t, w=w):
            return [1.5 * np.cos(x[2]), 1.5 * np.sin(x[2]), np.interp(s, t, w)]
        sol = solve_ivp(rhs, (0, t[-1]), tr.states[0], t_eval=t, rtol=1e-10, atol=1e-10)
        assert np.max(np.abs(sol.y.T[:, :2] - tr.states[:-1][fly, :2])) < 0.05


@pytest.mark.slow
def test_sequential_simultaneous(mission):
    seq = plan_team(mission, TeamOptions(mode="sequential", degree=8))
    assert seq.stats["team_mode"] == "sequential" and seq.satisfied
    assert seq.stats["certified_separation_margin"] >= -1e-6


@pytest.mark.slow
def test_staggered_arrivals_on_unicycles(tmp_path):
    # a unicycle may slow down; a constant-speed fixed wing must loop, which IPOPT does
    # not find from a straight-line guess (see the module's notes in the report)
    text = SPEC.read_text().replace("coordinate arrival simultaneous", "coordinate arrival every 2")
    text = text.replace("fixed_wing(speed = 1.5, max_turn_rate = 0.5)", "unicycle")
    p = tmp_path / "stagger.stl"
    p.write_text(text)
    m = load_mission(p)
    stag = plan_team(m, TeamOptions(mode="sequential", degree=8, separation_samples=20))
    tf = [stag.stats[f"arrival_u{i}"] for i in (1, 2, 3)]
    assert tf[1] - tf[0] == pytest.approx(2.0, abs=1e-6)
    assert tf[2] - tf[1] == pytest.approx(2.0, abs=1e-6)
    assert any("sampled instants" in n for n in stag.notes)
    # certified (hulls) never above the dense truth, and the plan keeps 1 m
    t = np.linspace(0, m.horizon, 20001)
    pos = stag.evaluate(t)
    dense = min(np.min(np.linalg.norm(pos[a] - pos[b], axis=1))
                for a, b in (("u1", "u2"), ("u2", "u3"), ("u1", "u3")))
    assert 1.0 - 1e-6 <= stag.stats["certified_separation_margin"] + 1.0 <= dense + 1e-9
    assert stag.satisfied


def test_agent_without_one_goal_is_refused(mission, tmp_path):
    text = SPEC.read_text().replace("F G in(u3, G3)", "F G in(u3, G3) & F in(u3, G1)")
    p = tmp_path / "two_goals.stl"
    p.write_text(text)
    with pytest.raises(StlplanError, match="exactly one goal region"):
        plan_team(load_mission(p))


def test_plan_backend_bernstein_plans_a_team_mission(tmp_path, capsys):
    """`stlplan plan SPEC --backend bernstein` on a team mission (separation, arrival)
    goes to the team NLP; the plan file keeps the verdict the monitor gives it."""
    import json

    from stlplan.cli import main
    out = tmp_path / "team.json"
    assert main(["plan", str(SPEC), "--backend", "bernstein", "--quiet", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "backend    bernstein-team" in text and "verdict    satisfied" in text
    assert json.loads(out.read_text())["robustness"] > 0
    assert main(["plan", str(SPEC), "--backend", "bernstein", "--segments", "4"]) == 2


# ---------------------------------------------------------------- certified guarantee

def _load(tmp_path, text, name="team.stl"):
    p = tmp_path / name
    p.write_text(text)
    return load_mission(p)


def _monitor_on(mission, positions, times):
    """The monitor's robustness of ``mission`` on positions {agent: (len(times), 2)}."""
    from stlplan.logic.robustness import robustness
    from stlplan.results import Plan, Trajectory
    trajs = tuple(Trajectory(n, times, ("x", "y"), xy, (), np.zeros((len(times) - 1, 0)))
                  for n, xy in positions.items())
    return robustness(mission.formula, Plan(mission.name, "t", "optimal", trajs).trace(),
                      mission.regions)


def _dense_robustness(mission, curves, tfs, h):
    """The monitor on the position curves {name: ctrl (N+1, 2)} (each on [0, tf], then
    held) sampled every ``h`` (the oracle's own evaluation, not the planner's pieces)."""
    from stlplan.smooth import bernstein as bz
    times = np.arange(round(mission.horizon / h) + 1) * h
    return _monitor_on(mission, {n: bz.evaluate(P, np.clip(times / tfs[n], 0, 1))
                                 for n, P in curves.items()}, times)


def _random_formula(rng, agents, regions, depth):
    if depth == 0 or rng.random() < 0.3:
        kind = rng.integers(3)
        a = str(rng.choice(agents))
        if kind == 0:
            return f"in({a}, {rng.choice(regions)})"
        if kind == 1:
            return f"!in({a}, {rng.choice(regions)})"
        b = str(rng.choice([x for x in agents if x != a]))
        return f"dist({a}, {b}) >= {rng.uniform(0.2, 2.0):.2f}"
    op = rng.integers(6)
    sub = _random_formula(rng, agents, regions, depth - 1)
    lo = int(rng.integers(0, 3))
    win = f"[{lo},{lo + int(rng.integers(0, 3))}]"
    if op == 0:
        return f"F{win} ({sub})"
    if op == 1:
        return f"G{win} ({sub})"
    if op == 2:
        return f"F G ({sub})"
    other = _random_formula(rng, agents, regions, depth - 1)
    return f"({sub}) {'&' if op < 4 else '|'} ({other})"


def test_certified_robustness_below_the_dense_monitor_on_random_curves(tmp_path):
    """Differential: random curves (held after random arrival times), random formulas of
    in / !in / dist under F, G, &, |: the certified bound never exceeds the monitor on
    the certifier's sample grid nor on a grid twice as fine (200+ samples per piece)."""
    from stlplan.smooth.teams import _pair_lower, _pieces, certified_robustness
    rng = np.random.default_rng(16)
    agents = ["a", "b", "c"]
    certified_seen = 0
    for trial in range(25):
        N = int(rng.integers(2, 7))
        regions = [f"R{i}" for i in range(3)]
        lines = ["mission rnd", "dialect STL", "time step 1 horizon 10",
                 "workspace box(-10, 10, -10, 10)"]
        for r in regions:
            cx, cy = rng.uniform(-5, 5, 2)
            if rng.random() < 0.5:
                lines.append(f"region {r} = circle(({cx:.2f}, {cy:.2f}), {rng.uniform(1, 4):.2f})")
            else:
                w, hgt = rng.uniform(1, 5, 2)
                lines.append(f"region {r} = box({cx - w:.2f}, {cx + w:.2f}, "
                             f"{cy - hgt:.2f}, {cy + hgt:.2f})")
        curves, tfs = {}, {}
        for a in agents:
            P = rng.uniform(-6, 6, (N + 1, 2))
            curves[a], tfs[a] = P, float(rng.choice([3.7, 5.0, 10.0, 7.25]))
            lines.append(f"agent {a} : unicycle {{ start x = {P[0, 0]:.6f}, "
                         f"y = {P[0, 1]:.6f}, theta = 0 }}")
        lines.append("require r: " + _random_formula(rng, agents, regions, 3))
        m = _load(tmp_path, "\n".join(lines) + "\n", f"rnd{trial}.stl")
        curves = {a: np.vstack([[m.agent(a).start["x"], m.agent(a).start["y"]], P[1:]])
                  for a, P in curves.items()}
        edges = np.unique([0.0, 10.0, *[min(t, 10.0) for t in tfs.values()]])
        coeffs = {a: _pieces(P, tfs[a], edges) for a, P in curves.items()}
        pairs = {(x, y): _pair_lower(coeffs[x], coeffs[y], edges, 0.0, True, 1e-3)
                 for i, x in enumerate(agents) for y in agents[i + 1:]}
        h = 0.01
        cert, why = certified_robustness(m, coeffs, edges, h, pairs)
        assert why == "" and cert is not None
        for grid in (h, h / 2):
            assert cert <= _dense_robustness(m, curves, tfs, grid) + 1e-9, (trial, m.formula)
        certified_seen += cert > 0
    assert certified_seen >= 2          # the test also exercises positive certificates


def test_pair_bound_below_shapely_on_dense_polylines():
    """The certified separation of two curves (held after different arrivals) is at
    most shapely's distance from the origin to the 2000-point polyline of their
    difference, and at most the distance at every dense sample."""
    import shapely

    from stlplan.smooth import bernstein as bz
    from stlplan.smooth.teams import _closest
    rng = np.random.default_rng(3)
    for _ in range(30):
        N = int(rng.integers(2, 9))
        A, B = rng.uniform(-3, 3, (N + 1, 2)), rng.uniform(-3, 3, (N + 1, 2))
        ta, tb = rng.uniform(1, 10, 2)
        low = _closest({"a": (A, ta), "b": (B, tb)}, {("a", "b"): 1.0}, 10.0, True, 1e-3)
        t = np.linspace(0, 10, 2000)
        q = bz.evaluate(A, np.clip(t / ta, 0, 1)) - bz.evaluate(B, np.clip(t / tb, 0, 1))
        assert low[("a", "b")] <= np.min(np.hypot(q[:, 0], q[:, 1])) + 1e-12
        # a chord cuts inside the curve by at most its sagitta, below |q''| dt^2 / 8;
        # the second differences of the samples are |q''| dt^2 (the bend at a hold too)
        sag = np.max(np.linalg.norm(q[2:] - 2 * q[1:-1] + q[:-2], axis=1))
        assert low[("a", "b")] <= shapely.LineString(q).distance(shapely.Point(0, 0)) + sag


TEAM = """mission rnd_team
dialect STL
time step 1 horizon {H}
workspace box(-12, 12, -12, 12)
{regions}
{agents}
require arrive: {arrive}
require apart: G ({apart})
minimize effort
"""


def _random_team(rng, tmp_path, i):
    n = int(rng.integers(2, 4))
    angles = rng.permutation(n) * 2 * np.pi / n + rng.uniform(0, 1)
    regions, agents, arrive = [], [], []
    for k in range(n):
        sx, sy = 6 * np.cos(angles[k]), 6 * np.sin(angles[k])
        gx, gy = -sx + rng.uniform(-1, 1), -sy + rng.uniform(-1, 1)
        regions.append(f"region g{k} = circle(({gx:.3f}, {gy:.3f}), 0.6)")
        if rng.random() < 0.5:
            agents.append(f"agent v{k} : unicycle {{ start x = {sx:.3f}, y = {sy:.3f}, "
                          f"theta = {np.arctan2(gy - sy, gx - sx):.3f}  input |v| <= 2, "
                          "|omega| <= 2 }")
        else:
            agents.append(f"agent v{k} : single_integrator {{ start ({sx:.3f}, {sy:.3f})  "
                          "input |vx| <= 1.5, |vy| <= 1.5 }")
        arrive.append(f"F G in(v{k}, g{k})")
    d = round(rng.uniform(0.5, 1.5), 2)
    apart = " & ".join(f"dist(v{a}, v{b}) >= {d:.2f}" for a in range(n) for b in range(a + 1, n))
    text = TEAM.format(H=20, regions="\n".join(regions), agents="\n".join(agents),
                       arrive=" & ".join(arrive), apart=apart)
    return _load(tmp_path, text, f"team{i}.stl"), d


def test_random_small_teams_certified_separation_and_monitor(tmp_path):
    """Random teams of 2-3 unicycles / integrators swapping sides: the certified
    separation is below shapely's distance of every pair's difference polyline (2000
    points), and a plan labelled certified is satisfied by the monitor on 200 samples
    per piece with robustness at least its certified bound."""
    import shapely
    rng = np.random.default_rng(7)
    labelled = 0
    for i in range(3):
        m, d = _random_team(rng, tmp_path, i)
        p = plan_team(m, TeamOptions(degree=6))
        assert p.status == "optimal", p.notes
        t = np.linspace(0, m.horizon, 2000)
        pos = p.evaluate(t)
        names = [a.name for a in m.agents]
        oracle = min(shapely.LineString(pos[a] - pos[b]).distance(shapely.Point(0, 0))
                     for k, a in enumerate(names) for b in names[k + 1:])
        bend = max(np.max(np.linalg.norm(np.diff(pos[n], 2, axis=0), axis=1)) for n in names)
        assert p.stats["certified_separation_margin"] + d <= oracle + 2 * bend   # sagitta
        if p.guarantee == "continuous-time certified":
            labelled += 1
            h = 1.0 / math.ceil(200 / min(p.durations))       # >= 200 samples per piece
            times = np.arange(round(m.horizon / h) + 1) * h
            rho = _monitor_on(m, p.evaluate(times), times)
            assert rho > 0 and rho >= p.milp_robustness - 1e-9
    assert labelled >= 2


CROSS = """mission cross
dialect STL
time step 1 horizon 10
workspace box(-8, 8, -8, 8)
region ga = circle((5, 0), 0.6)
region gb = circle((0, 5), 0.6)
agent a : unicycle { start x = -5, y = 0, theta = 0  input |v| <= 2, |omega| <= 2 }
agent b : unicycle { start x = 0, y = -5, theta = 1.5708  input |v| <= 2, |omega| <= 2 }
require arrive: F G in(a, ga) & F G in(b, gb)
require apart: G dist(a, b) >= 1
"""


def _line(start, end, N, tf):
    """A straight unicycle curve at constant speed: X (1, N+1, 3), U (1, N+1, 2)."""
    s = np.linspace(0, 1, N + 1)[:, None]
    pos = np.asarray(start) + s * (np.asarray(end) - np.asarray(start))
    d = np.asarray(end) - np.asarray(start)
    X = np.column_stack([pos, np.full(N + 1, np.arctan2(d[1], d[0]))])[None]
    U = np.column_stack([np.full(N + 1, np.linalg.norm(d) / tf), np.zeros(N + 1)])[None]
    return X, U


def _checked(mission, curves, tf=10.0):
    from stlplan.results import SolverReport
    from stlplan.smooth.teams import _check_team, _separations
    report = SolverReport("ipopt", "Solve_Succeeded", None, None, None, 0.0, 0.0, 0, 0, 0)
    return _check_team(mission, curves, {n: tf for n in curves}, _separations(mission),
                       TeamOptions(), "joint", "simultaneous", 0.0, report, {})


@pytest.mark.parametrize("case", ["collide", "miss goal"])
def test_a_violating_team_plan_is_labelled_sampled_and_not_satisfied(tmp_path, case):
    """The checker on curves that break the mission (the two cross the centre at the
    same time; or a collision-free pair where one stops short of its goal): the
    guarantee stays "sampled", the monitor rejects the plan, and the certified bound
    (negative) is still below the monitor."""
    if case == "collide":
        m = _load(tmp_path, CROSS)
        curves = {"a": _line((-5, 0), (5, 0), 6, 10.0), "b": _line((0, -5), (0, 5), 6, 10.0)}
    else:
        m = _load(tmp_path, CROSS.replace("circle((0, 5), 0.6)", "circle((0, -2), 0.6)"))
        curves = {"a": _line((-5, 0), (3, 0), 6, 10.0), "b": _line((0, -5), (0, -2), 6, 10.0)}
    p = _checked(m, curves)
    assert p.guarantee == "sampled" and not p.satisfied
    assert p.milp_robustness is not None and p.milp_robustness <= p.robustness + 1e-9
    assert p.milp_robustness < 0
    if case == "collide":
        assert p.stats["certified_separation_margin"] < 0
    else:
        assert p.stats["certified_separation_margin"] > 0     # apart, but a goal missed


def test_same_curves_apart_are_certified(tmp_path):
    """The control case of the test above: b arrives first and waits outside a's path
    (the checker, on collision-free curves that reach both goals, certifies)."""
    m = _load(tmp_path, CROSS.replace("circle((0, 5), 0.6)", "circle((0, -2), 0.6)"))
    curves = {"a": _line((-5, 0), (5, 0), 6, 10.0), "b": _line((0, -5), (0, -2), 6, 10.0)}
    p = _checked(m, curves)
    assert p.guarantee == "continuous-time certified" and p.satisfied
    assert 0 < p.milp_robustness <= p.robustness + 1e-9


def test_vehicle_that_cannot_reach_its_goal_is_proved_infeasible(tmp_path):
    """Regression (the 100-vehicle benchmark's vehicle 44: a 111 m chord at |v| <= 2
    in a 40 s horizon, which IPOPT reported as a local failure after minutes): distance
    over speed proves it before any NLP, and the plan names the vehicle."""
    m = _load(tmp_path, CROSS.replace("circle((5, 0), 0.6)", "circle((30, 0), 0.6)")
              .replace("box(-8, 8, -8, 8)", "box(-8, 40, -8, 8)"))
    p = plan_team(m)
    assert p.status == "infeasible" and not p.trajectories
    assert "vehicle a cannot reach ga" in p.notes[0] and "b " not in p.notes[0]


def test_pairs_without_rows_are_checked_and_given_rows(tmp_path):
    """With ``near`` so low that no pair gets separation rows up front, the crossing
    pair collides in the first solve; the certified check after it adds their rows
    and solves again: the plan keeps them apart, certified."""
    m = _load(tmp_path, CROSS)
    p = plan_team(m, TeamOptions(degree=6, near=-1e9))
    assert p.status == "optimal" and p.stats["rows_separated_pairs"] == 1
    assert p.stats["certified_separation_margin"] > 0
    assert p.guarantee == "continuous-time certified" and p.satisfied


@pytest.mark.slow
def test_benchmark_targets_ten_joint_and_hundred_sequential():
    """The issue's targets on this machine: 10 unicycles jointly < 10 s, 100
    sequentially < 60 s, both certified (CPU time: the machine is shared)."""
    import sys
    import time
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from bench_smooth_nlp import swap_team
    for n, mode, limit in ((10, "joint", 10.0), (100, "sequential", 60.0)):
        c0 = time.process_time()
        p = plan_team(swap_team(n), TeamOptions(mode=mode, degree=8))
        assert time.process_time() - c0 < limit
        assert p.guarantee == "continuous-time certified" and p.satisfied
