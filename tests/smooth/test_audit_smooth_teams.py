"""Audit (r2a) of the team NLP of ``plan --backend bernstein`` (stlplan.smooth.teams).

- the distance-over-speed proof of infeasibility counted a goal that only one side of
  an ``|`` asks for (``F in(a, G1) | F in(b, G2)``: "infeasible" for a mission b alone
  satisfies), and measured the distance to the region without the atom's buffer
  (``in(a, G1 + 8)``): false ``infeasible`` verdicts; now only goals every satisfying
  run must enter count, at the monitor's (buffered) region;
- a unicycle whose speed bound is 0 (``|v| <= 0``) crashed the proof
  (ZeroDivisionError, exit 70);
- the note "the vehicles' robustness is then >= ..." was computed from the deviation
  up to the arrivals only, while the plan holds each vehicle at its arrival state to
  the horizon: a fixed wing cannot (it flies on at its airspeed), so the bound was
  false for the vehicles; the simulation now goes on to the horizon under the plan's
  inputs there (zero), and the bound is stated only when it is positive;
- an impossible ``coordinate arrival every D`` schedule was reported as an infeasible
  formula (now ``error``: the schedule, not the formula);
- ``!(dist(a, b) >= d)`` was taken as a separation (rows keeping a and b apart);
- ``--refine nonlinear`` dropped predicates on velocities without a word (now a note
  names the atoms the NLP does not encode), and its bound for the simulated vehicles
  counted a distance's deviation once (both agents move: twice) and was stated for
  predicates on velocities, which the position deviation does not bound.

Oracles written here: straight-line reachability of the (grown) regions with shapely
and a boolean evaluation of the formula; the fixed-wing model integrated by scipy
under the plan's own input samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.integrate import solve_ivp
from shapely.geometry import Point, box

from stlplan.logic.rewrite import nnf
from stlplan.mission.loader import loads_mission
from stlplan.smooth.teams import TeamOptions, _goals, _unreachable, plan_team
from tests.conftest import REPO

HEAD = """mission audit
dialect STL
time step 1 horizon {H}
workspace box(-60, 60, -60, 60)
"""

AGENT = """agent {name} : unicycle {{
  start x = {x:.3f}, y = {y:.3f}, theta = 0
  input |v| <= {v:g}, |omega| <= 1
}}
"""


def _region_text(rng, name):
    cx, cy = rng.uniform(-40, 40, size=2)
    if rng.random() < 0.5:
        r = rng.uniform(0.5, 3)
        return f"region {name} = circle(({cx:.3f}, {cy:.3f}), {r:.3f})\n", Point(cx, cy), r
    w, h = rng.uniform(1, 5, size=2)
    return (f"region {name} = box({cx:.3f}, {cx + w:.3f}, {cy:.3f}, {cy + h:.3f})\n",
            box(cx, cy, cx + w, cy + h), None)


def _random_formula(rng, atoms, depth=0):
    """An & / | tree over the atoms (each ``F in(a, G_a + b)`` or ``G[0,H]``-wrapped)."""
    if depth >= 2 or rng.random() < 0.35:
        return atoms[int(rng.integers(len(atoms)))]
    op = " & " if rng.random() < 0.5 else " | "
    k = int(rng.integers(2, 4))
    return "(" + op.join(_random_formula(rng, atoms, depth + 1) for _ in range(k)) + ")"


def _reachable(geom, radius, start, buffer, reach):
    """Can a point at ``start`` moving at most ``reach`` metres be strictly inside the
    region grown by ``buffer`` (the monitor's: boxes mitred, circles exact)?"""
    p = Point(*start)
    if radius is not None:
        gap = geom.distance(p) - (radius + buffer)
    else:
        xmin, ymin, xmax, ymax = geom.bounds
        grown = box(xmin - buffer, ymin - buffer, xmax + buffer, ymax + buffer) \
            if xmin - buffer < xmax + buffer and ymin - buffer < ymax + buffer else None
        if grown is None:
            return False
        gap = grown.distance(p) if not grown.contains(p) else -1.0
    return gap < reach - 1e-6


def _truth(text, values):
    """Boolean value of an & / | formula text whose atoms are keys of ``values``."""
    expr = text
    for key in sorted(values, key=len, reverse=True):
        expr = expr.replace(key, str(values[key]))
    return eval(expr.replace("&", " and ").replace("|", " or "))   # noqa: S307


def test_unreachable_proves_only_what_the_formula_requires():
    """Random reach missions (one goal per vehicle, buffered atoms, & / | trees): every
    vehicle the proof names makes the mission unsatisfiable by the oracle (straight-line
    reachability within speed x horizon, shapely), so an ``infeasible`` from the team
    planner is never false; and the proof does fire on plain conjunctions."""
    rng = np.random.default_rng(20261217)
    fired = 0
    for _ in range(150):
        H = int(rng.integers(5, 20))
        n = int(rng.integers(2, 4))
        text = HEAD.format(H=H)
        geo, atoms, values = {}, [], {}
        starts = {}
        for i in range(n):
            rt, g, r = _region_text(rng, f"G{i}")
            text += rt
            geo[f"G{i}"] = (g, r)
        for i in range(n):
            x, y = rng.uniform(-40, 40, size=2)
            v = float(rng.choice([0.0, 0.5, 1.0, 2.0, 4.0]))
            starts[f"a{i}"] = ((x, y), v)
            text += AGENT.format(name=f"a{i}", x=x, y=y, v=v)
            for b in rng.choice([-0.4, 0.0, 0.0, 1.5, 6.0], size=2, replace=False):
                buf = "" if b == 0 else (f" + {b:g}" if b > 0 else f" - {-b:g}")
                atom = f"F in(a{i}, G{i}{buf})"
                if rng.random() < 0.3:
                    atom = f"F[0,{H}] in(a{i}, G{i}{buf})"
                if atom in values:
                    continue
                g, r = geo[f"G{i}"]
                values[atom] = _reachable(g, r, (x, y), float(b), v * H)
                atoms.append(atom)
        formula = _random_formula(rng, atoms)
        while not all(f"(a{i}," in formula for i in range(n)):   # one goal per vehicle
            formula = _random_formula(rng, atoms)
        text += f"require goal: {formula}\n"
        m = loads_mission(text)
        goals = _goals(m)
        order = {a.name: k for k, a in enumerate(m.agents)}
        named = _unreachable(m, goals, 0.0, order)
        if named:
            fired += 1
            assert not _truth(formula, values), (formula, named)
    assert fired >= 10


def test_unreachable_on_one_side_of_or_is_not_a_proof():
    text = HEAD.format(H=10) + """region G1 = box(35, 38, 35, 38)
region G2 = box(3, 5, 3, 5)
""" + AGENT.format(name="a", x=1, y=1, v=1) + AGENT.format(name="b", x=1, y=10, v=1) + \
        "require either: F in(a, G1) | F in(b, G2)\nrequire apart: G dist(a, b) >= 1\n"
    m = loads_mission(text)
    assert _unreachable(m, _goals(m), 0.0, {"a": 0, "b": 1}) == []
    both = loads_mission(text.replace("F in(a, G1) | F in(b, G2)", "F in(a, G1) & F in(b, G2)"))
    assert "vehicle a cannot reach G1" in _unreachable(both, _goals(both), 0.0,
                                                       {"a": 0, "b": 1})[0]


def test_unreachable_measures_the_buffered_region():
    text = HEAD.format(H=10) + """region G1 = circle((18, 1), 0.5)
region G2 = box(3, 5, 3, 5)
""" + AGENT.format(name="a", x=1, y=1, v=1) + AGENT.format(name="b", x=1, y=10, v=1) + \
        "require reach: F in(a, G1 + 8) & F in(b, G2)\nrequire apart: G dist(a, b) >= 1\n"
    m = loads_mission(text)
    assert _unreachable(m, _goals(m), 0.0, {"a": 0, "b": 1}) == []    # 8.5 m < 10 m
    p = plan_team(m, TeamOptions(degree=6, time_limit=20))
    assert p.status != "infeasible"


def test_zero_speed_unicycle_is_proved_infeasible_without_crashing():
    text = HEAD.format(H=10) + """region G1 = box(8, 10, 0, 2)
region G2 = box(8, 10, 8, 10)
""" + AGENT.format(name="a", x=1, y=1, v=0) + AGENT.format(name="b", x=1, y=9, v=1) + \
        "require reach: F G in(a, G1) & F G in(b, G2)\nrequire apart: G dist(a, b) >= 1\n"
    p = plan_team(loads_mission(text))
    assert p.status == "infeasible" and not p.trajectories
    assert "vehicle a cannot reach G1" in p.notes[0] and "cannot move" in p.notes[0]


@pytest.fixture(scope="module")
def uav():
    m = loads_mission((REPO / "specs" / "smooth_uav_team.stl").read_text())
    return m, plan_team(m, TeamOptions(mode="joint", degree=8))


def test_fixed_wing_team_claims_no_vehicle_bound_it_does_not_have(uav):
    """The fixed wings fly on at 1.5 m/s after arriving (the test integrates their model
    under the plan's own input samples, zero after the arrival): they leave their goal
    circles, so F G in(u, G) fails for the vehicles and no positive robustness bound for
    them may be printed; the reported deviation covers the whole horizon."""
    m, p = uav
    assert p.satisfied
    worst_goal, worst_dev = math.inf, 0.0
    goals = {"u1": "G1", "u2": "G2", "u3": "G3"}
    for tr in p.trajectories:
        t, w = tr.times, tr.inputs[:, 0]

        def rhs(s, x, t=t, w=w):
            k = min(int(np.searchsorted(t, s, side="right")) - 1, len(w) - 1)
            return [1.5 * np.cos(x[2]), 1.5 * np.sin(x[2]), w[k]]
        sol = solve_ivp(rhs, (0, t[-1]), tr.states[0], t_eval=t, rtol=1e-9, atol=1e-9,
                        max_step=0.02)
        xy = sol.y.T[:, :2]
        worst_dev = max(worst_dev, float(np.max(np.hypot(*(xy - tr.states[:, :2]).T))))
        cx, cy, r = m.regions[goals[tr.agent]].shape.data
        worst_goal = min(worst_goal, r - float(np.hypot(xy[-1, 0] - cx, xy[-1, 1] - cy)))
    assert worst_goal < 0 and worst_dev > 5             # the vehicles leave their goals
    assert p.stats["sim_max_deviation"] > 0.5 * worst_dev
    assert p.stats["sim_max_deviation_flight"] < 0.05
    for note in p.notes:
        if "vehicles' robustness is then >=" in note:
            bound = float(note.split("vehicles' robustness is then >= ")[1].split()[0])
            assert bound <= worst_goal + 1e-9, note
    assert any("no bound for the vehicles themselves" in n for n in p.notes)


def test_unicycle_team_keeps_its_vehicle_bound():
    """Unicycles stop under zero inputs: the deviation over the horizon is that of the
    flight, and the bound for the vehicles is stated."""
    text = HEAD.format(H=10).replace("box(-60, 60, -60, 60)", "box(-8, 8, -8, 8)") + """\
region ga = circle((5, 0), 0.6)
region gb = circle((0, 5), 0.6)
agent a : unicycle { start x = -5, y = 0, theta = 0  input |v| <= 2, |omega| <= 2 }
agent b : unicycle { start x = 0, y = -5, theta = 1.5708  input |v| <= 2, |omega| <= 2 }
require arrive: F G in(a, ga) & F G in(b, gb)
require apart: G dist(a, b) >= 1
"""
    p = plan_team(loads_mission(text), TeamOptions(degree=6))
    assert p.status == "optimal"
    assert p.stats["sim_max_deviation"] == pytest.approx(p.stats["sim_max_deviation_flight"],
                                                         abs=1e-6)
    assert any("vehicles' robustness is then >=" in n for n in p.notes)
    assert shapely is not None and nnf is not None


def test_negated_dist_is_not_a_separation():
    """``!(dist(a, b) >= 2)`` asks a and b to be CLOSER than 2 m: no separation rows (the
    old code walked the formula before negation normal form and kept them apart)."""
    from stlplan.logic import parse_formula
    from stlplan.smooth.nlp import _distance_atoms
    f = parse_formula("G !(dist(a, b) >= 2) & G dist(a, c) >= 1")
    assert _distance_atoms(f) == [("a", "c", 1.0)]


def test_refine_names_the_predicates_its_nlp_does_not_encode():
    """The NLP has rows for regions and separations only: a refined plan may lose a
    velocity requirement the reference met; the plan says which atoms are left to chance,
    and the monitor (naive check here: the samples' vx) judges them."""
    from stlplan.backends import plan
    m = loads_mission("""mission vel
dialect STL
time step 1 horizon 10
workspace box(0, 10, 0, 10)
region goal = box(7, 9, 7, 9)
agent r : double_integrator {
  start x = 1, y = 1, vx = 0, vy = 0
  input |ax| <= 1, |ay| <= 1
}
require reach: F[0,10] in(goal)
require slow: G r.vx <= 0.9
""")
    p = plan(m, backend="bernstein", refine="nonlinear")
    assert any("the NLP does not encode r.vx <= 0.9" in n for n in p.notes)
    tr = p.trajectories[0]
    vx = tr.states[:, tr.state_names.index("vx")]
    if p.satisfied:
        assert np.max(vx) < 0.9


def _straight(start, end, K, N, T):
    """Single-integrator curves along a straight line at constant velocity."""
    s = (np.arange(K)[:, None] + np.linspace(0, 1, N + 1)[None, :]) / K      # (K, N+1)
    a, b = np.asarray(start, float), np.asarray(end, float)
    X = a + s[..., None] * (b - a)
    U = np.broadcast_to((b - a) / (K * T), (K, N + 1, 2)).copy()
    return X, U


@pytest.mark.parametrize("extra, factor", [("", "twice the deviation"),
                                           ("require slow: G a.vx <= 5\n", None)])
def test_refined_vehicle_bound_counts_both_agents_of_a_distance(extra, factor):
    """A distance moves with both agents' deviations (2:1), and a predicate on a velocity
    by an amount the position deviation does not bound: the refined plan's bound for the
    simulated vehicles says "twice", or is not stated (it said "certified minus
    deviation" for both)."""
    from stlplan.results import SolverReport
    from stlplan.smooth.nlp import RefineOptions, check_refined
    m = loads_mission("""mission pair
dialect STL
time step 1 horizon 10
workspace box(0, 10, 0, 10)
region G1 = box(7, 9, 1, 3)
region G2 = box(7, 9, 7, 9)
agent a : single_integrator { start (1, 1) input |vx| <= 2, |vy| <= 2 }
agent b : single_integrator { start (1, 9) input |vx| <= 2, |vy| <= 2 }
require reach: F[0,10] in(a, G1) & F[0,10] in(b, G2)
require apart: G dist(a, b) >= 1
""" + extra)
    K, N, T = 2, 3, 5.0
    curves = {"a": _straight((1, 1), (8, 2), K, N, T), "b": _straight((1, 9), (8, 8), K, N, T)}
    report = SolverReport("ipopt", "Solve_Succeeded", None, None, None, 0.0, 0.0, 0, 0, 0)
    p = check_refined(m, "bernstein", curves, K, N, T, RefineOptions(), report, (), {}, 0.1)
    assert p.milp_robustness is not None and p.milp_robustness > 0
    lines = [n for n in p.notes if "of the simulated vehicle" in n]
    if factor is None:
        assert not lines
    else:
        assert lines and factor in lines[0]


def test_an_impossible_arrival_schedule_is_not_an_infeasible_formula():
    """``coordinate arrival every 9`` leaves u1 2 time units for a 19 m trip at 1.5 m/s;
    the formula itself holds for arrivals at 13 (the spec's simultaneous plan), so the
    verdict must not be "infeasible" (it said "no trajectory satisfies the mission")."""
    text = (REPO / "specs" / "smooth_uav_team.stl").read_text()
    m = loads_mission(text.replace("coordinate arrival simultaneous", "coordinate arrival every 9"))
    p = plan_team(m)
    assert p.status == "error" and not p.trajectories
    assert any("arrival schedule" in n for n in p.notes)


QUAD_TEAM = """mission quad_team
time step 1 horizon 12
workspace box(0, 10, 0, 10)
region G1 = box(8, 10, 8, 10)
region G2 = box(8, 10, 0, 2)
agent q1 : quadrotor_hover { start x = 1, y = 1 }
agent q2 : quadrotor_hover { start x = 1, y = 9 }
require reach: F G in(q1, G1) & F G in(q2, G2)
require apart: G dist(q1, q2) >= 0.5
"""


def test_a_team_whose_vehicles_cannot_fly_its_curves_is_not_certified():
    # the quadrotor team NLP holds the dynamics at its nodes only: the curves were
    # "continuous-time certified" while the simulated vehicles strayed 8.4 m from them
    from stlplan.backends import plan
    p = plan(loads_mission(QUAD_TEAM, "quad_team.stl"), backend="bernstein")
    flight, certified = p.stats["sim_max_deviation_flight"], p.stats["certified_robustness"]
    assert 2 * flight >= certified > 0
    assert p.guarantee == "sampled"
    assert any("no continuous-time guarantee" in n for n in p.notes)
