"""specs/task1.stl through the Python API: every part of the Mission it describes, the
formula with its agent made explicit, and the canonical text loading back unchanged."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

import stlplan
from stlplan.logic import ast
from stlplan.logic.dialect import Dialect
from stlplan.mission.geometry import Shape
from stlplan.mission.loader import loads_mission
from stlplan.mission.model import Bound, Mission
from stlplan.mission.printer import mission_text

REPO = Path(__file__).resolve().parents[2]
TASK1 = REPO / "specs" / "task1.stl"
G = 9.81  # quadrotor_hover's default gravity


@pytest.fixture(scope="module")
def task1() -> Mission:
    return stlplan.load_mission(TASK1)


def _line_of(prefix: str) -> int:
    return next(i for i, ln in enumerate(TASK1.read_text().splitlines(), 1)
                if ln.startswith(prefix))


def _in(region: str) -> ast.InRegion:
    return ast.InRegion(region, "quad")


def test_time(task1):
    assert task1.name == "task1"
    assert task1.dialect is Dialect.STL
    assert (task1.dt, task1.horizon, task1.steps) == (0.5, 20.0, 40)
    assert task1.source == str(TASK1)


def test_workspace_and_regions(task1):
    assert task1.workspace == Shape("box", (0.0, 10.0, 0.0, 10.0))
    assert list(task1.regions) == ["A", "B", "C", "wall", "cart", "door"]
    r = task1.regions
    assert r["A"].shape == Shape("box", (1.0, 2.5, 7.0, 8.5))
    assert r["B"].shape == Shape("box", (7.0, 8.5, 7.0, 8.5))
    assert r["C"].shape == Shape("polygon", ((7.0, 1.0), (9.0, 1.0), (9.0, 3.0), (7.0, 3.0)))
    assert r["C"].shape.polygon.area == 4.0
    assert r["wall"].shape == Shape("box", (4.0, 5.0, 3.0, 7.0))
    assert [n for n, reg in r.items() if reg.obstacle] == ["wall", "cart", "door"]
    assert [o.name for o in task1.obstacles] == ["wall", "cart", "door"]
    for name in ("A", "B", "C", "wall", "door"):
        assert r[name].velocity is None
    assert r["cart"].shape == Shape("box", (0.0, 1.0, 4.5, 5.5))
    assert r["cart"].velocity == (0.3, 0.0)
    assert r["door"].closed == ((0.0, 4.0), (10.0, 12.0))
    assert all(r[n].closed is None for n in ("A", "B", "C", "wall", "cart"))
    assert r["wall"].loc.line == _line_of("obstacle wall") and r["wall"].loc.file == str(TASK1)


def test_agent(task1):
    (quad,) = task1.agents
    assert task1.agent("quad") is quad
    assert quad.name == "quad" and quad.model == "quadrotor_hover"
    assert dict(quad.params) == {"mass": 1.0, "Ix": 0.01, "Iy": 0.01, "g": G}
    assert quad.states == ("x", "y", "z", "phi", "theta", "u", "v", "w", "p", "q")
    assert quad.inputs == ("thrust", "M1", "M2")
    assert dict(quad.start) == {"x": 0.5, "y": 0.5, **{s: 0.0 for s in quad.states[2:]}}
    assert quad.size == 0.0
    assert quad.state_bounds == ()


def test_input_bounds_substitute_weight(task1):
    """|thrust - weight| <= 5 with weight = mass * g = 9.81 is 4.81 <= thrust <= 14.81."""
    thrust, m1, m2 = task1.agents[0].input_bounds
    assert thrust.terms == ((1.0, "thrust"),)
    assert thrust.lo == pytest.approx(1.0 * G - 5) and thrust.hi == pytest.approx(1.0 * G + 5)
    assert m1 == Bound(((1.0, "M1"),), -0.5, 0.5)
    assert m2 == Bound(((1.0, "M2"),), -0.5, 0.5)


def test_weight_follows_mass_and_g():
    text = TASK1.read_text().replace("mass = 1.0", "mass = 2.0, g = 10")
    thrust = loads_mission(text).agents[0].input_bounds[0]
    assert (thrust.lo, thrust.hi) == (15.0, 25.0)
    text = TASK1.read_text().replace("|thrust - weight| <= 5", "0 <= 2 * thrust - weight <= 4")
    thrust = loads_mission(text).agents[0].input_bounds[0]
    assert thrust.terms == ((2.0, "thrust"),)
    assert (thrust.lo, thrust.hi) == pytest.approx((G, G + 4))


def test_requirements_have_the_agent_made_explicit(task1):
    visit, avoid = task1.requirements
    assert (visit.name, avoid.name) == ("visit", "avoid")
    stay = ast.Interval(0.0, 2.0)
    assert visit.formula == ast.And(tuple(
        ast.Eventually(ast.Interval(), ast.Always(stay, _in(r))) for r in "ABC"))
    assert avoid.formula == ast.And(tuple(
        ast.Always(ast.Interval(), ast.Not(_in(r))) for r in ("wall", "cart", "door")))
    assert task1.formula == ast.And((visit.formula, avoid.formula))
    atoms = [n for n in ast.walk(task1.formula) if isinstance(n, ast.InRegion)]
    assert len(atoms) == 6 and {a.agent for a in atoms} == {"quad"}
    assert stlplan.to_text(visit.formula) == (
        "F G[0, 2] in(quad, A) & F G[0, 2] in(quad, B) & F G[0, 2] in(quad, C)")
    assert visit.loc.line == _line_of("require visit")
    assert avoid.loc.line == _line_of("require avoid")


def test_objective_and_options(task1):
    assert task1.objective.terms == ((1.0, "effort"),)
    assert task1.objective.sense == "minimize"
    assert task1.objective.weight("effort") == 1.0 and task1.objective.weight("time") == 0.0
    assert dict(task1.options) == {}


def test_unlabelled_requirements_are_numbered():
    text = TASK1.read_text().replace("require visit: ", "require ").replace("require avoid: ",
                                                                           "require ")
    assert [r.name for r in loads_mission(text).requirements] == ["r1", "r2"]


def test_maximize_robustness_is_a_negative_weight():
    text = TASK1.read_text().replace("minimize effort", "maximize robustness - 0.5 * effort")
    obj = loads_mission(text).objective
    assert obj.sense == "maximize" and obj.terms == ((-1.0, "robustness"), (0.5, "effort"))


# ------------------------------------------------------------------------ round trip

RICH = """\
# every construct the printer has to reproduce
mission rich
dialect STL
time step 0.25 horizon 12
workspace box(-5, 5, -5, 5)
region home = circle((0, 0), 1.5)
region L = polygon((1, 1), (4, 1), (4, 2), (2, 2), (2, 4), (1, 4))
obstacle rock = box(-4, -3, -4, -3) moving (0.1, -0.05) closed during [0, 2.5], [6, 8]
agent a : double_integrator(dim = 2) {
  start x = -4.5, y = 4.5, vx = 0.25
  input |ax| <= 1, -1 <= ay <= 2
  state vx + 2 * vy <= 3, -vx >= -4
  size 0.2
}
agent b : lti(A = [[0, 1], [-1, 0]], B = [[0], [1]]) {
  start (4.5, -4.5)
  input u0 <= inf
}
agent c : unicycle(headings = 4) {
  start theta = 1.5, x = 0, y = 2
}
require F[0, 2] in(a, home - 0.25) & G !in(b, rock + 0.5)
require near: G[1, 3] (dist(a, b) >= 0.5 -> a.x - 2*b.y < -1.5) U[0.5, 4] in(c, L)
require F (a.vx >= 0 <-> X in(c, home)) | true & !false
maximize 2 * robustness - effort + 0.5 * time
option backend = automata
option cell = 0.5
option neighbours = 8
"""


@pytest.mark.parametrize("text", [TASK1.read_text(), RICH], ids=["task1", "rich"])
def test_canonical_text_loads_back_to_an_equal_mission(text):
    m = loads_mission(text, "in.stl")
    again = loads_mission(mission_text(m), "out.stl")
    assert replace(again, source=None) == replace(m, source=None)
    # and the canonical text is a fixed point
    assert mission_text(again) == mission_text(m)


def test_rich_mission_content():
    """The round trip above is only worth something if RICH loads what it says."""
    m = loads_mission(RICH)
    assert m.steps == 48 and len(m.agents) == 3 and len(m.requirements) == 3
    assert m.regions["home"].shape == Shape("circle", (0.0, 0.0, 1.5))
    rock = m.regions["rock"]
    assert rock.velocity == (0.1, -0.05) and rock.closed == ((0.0, 2.5), (6.0, 8.0))
    a = m.agent("a")
    assert a.start["vx"] == 0.25 and a.size == 0.2
    assert a.state_bounds == (Bound(((1.0, "vx"), (2.0, "vy")), -math.inf, 3.0),
                              Bound(((-1.0, "vx"),), -4.0, math.inf))
    assert m.agent("b").params["A"] == ((0.0, 1.0), (-1.0, 0.0))
    assert m.agent("c").start == {"x": 0.0, "y": 2.0, "theta": 1.5}
    assert m.objective.terms == ((-2.0, "robustness"), (1.0, "effort"), (-0.5, "time"))
    assert dict(m.options) == {"backend": "automata", "cell": 0.5, "neighbours": 8.0}
    r1 = m.requirements[0].formula
    assert r1.args[0].child == ast.InRegion("home", "a", -0.25)
    assert r1.args[1].child.child == ast.InRegion("rock", "b", 0.5)


def test_default_name_from_the_file_round_trips(tmp_path):
    spec = tmp_path / "my-task.stl"
    spec.write_text(TASK1.read_text().replace("mission task1\n", ""))
    m = stlplan.load_mission(spec)
    again = loads_mission(mission_text(m))
    assert replace(again, source=None) == replace(m, source=None)


def test_keyword_agent_name_round_trips():
    text = (TASK1.read_text().replace("agent quad", "agent F")
            .replace("require avoid:", "require up: G x >= 0\nrequire avoid:"))
    try:
        m = loads_mission(text)
    except stlplan.SpecError:
        return  # refusing the name is a fine fix too
    again = loads_mission(mission_text(m))
    assert replace(again, source=None) == replace(m, source=None)


def test_objective_with_leading_minus_one_round_trips():
    m = loads_mission(TASK1.read_text().replace("minimize effort",
                                                "minimize -1 * robustness + effort"))
    assert m.objective.terms == ((-1.0, "robustness"), (1.0, "effort"))
    again = loads_mission(mission_text(m))
    assert again.objective == m.objective


def test_non_finite_model_parameter_is_refused():
    with pytest.raises(stlplan.SpecError, match="mass"):
        loads_mission(TASK1.read_text().replace("mass = 1.0", "mass = inf"))


@pytest.mark.parametrize("formula", ["G quad.z <= 1e999", "G 1e999 * quad.z >= 0"])
def test_infinite_number_in_a_predicate_round_trips(formula):
    text = TASK1.read_text().replace("require avoid:", f"require up: {formula}\nrequire avoid:")
    try:
        m = loads_mission(text)
    except stlplan.SpecError:
        return  # refusing a number that overflows is a fine fix too
    again = loads_mission(mission_text(m))
    assert replace(again, source=None) == replace(m, source=None)
