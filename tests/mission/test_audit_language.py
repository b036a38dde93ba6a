"""Audit of the mission language (brief h1): inputs that ``stlplan check`` called valid
although they were nonsense (a start state of inf, an input bound ``>= inf``, a second
``start``, ``option`` or ``size`` silently replacing the first, maximized effort, numbers
so large that the planner crashed with exit 70), and valid missions it refused (a
workspace some 1e8 m wide, whose regions and starts all "lay outside" it). Each case is
checked against an oracle written here: shapely distances for containment, the
number's magnitude for the range, and exit 2 with file:line:col through the real CLI.
"""

from __future__ import annotations

import contextlib
import io
import math
import random
import re
from pathlib import Path

import pytest
from shapely.geometry import Point, box

from stlplan.cli import main
from stlplan.errors import SpecError
from stlplan.mission.loader import MAGNITUDE, loads_mission
from stlplan.mission.printer import mission_text

BASE = """mission p
time step 0.5 horizon 10
workspace box(0, 10, 0, 10)
region A = box(7, 9, 7, 9)
obstacle O = box(4, 5, 4, 5)
agent r : double_integrator { start (1, 1)  input |ax| <= 1, |ay| <= 1 }
require reach: F[0,8] in(A)
require safe: G !in(O)
"""


def _with(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new)


def _refused(text: str, *words: str) -> SpecError:
    with pytest.raises(SpecError) as info:
        loads_mission(text, "m.stl")
    err = info.value
    assert err.loc is not None and err.loc.line >= 1, str(err)
    for w in words:
        assert w in err.message, err.message
    return err


# --------------------------------------------------------------- a large workspace


def _big_mission(half: float, region: tuple[float, float, float, float],
                 start: tuple[float, float]) -> str:
    return (f"time step 1 horizon 4\nworkspace box({-half!r}, {half!r}, {-half!r}, {half!r})\n"
            f"region A = box{region!r}\n"
            f"agent r : single_integrator {{ start ({start[0]!r}, {start[1]!r}) }}\n"
            "require F[0, 2] in(A)\n")


@pytest.mark.parametrize("half", [1e8, 5e8, 1e9])
def test_a_large_workspace_holds_its_regions_and_starts(half):
    # shapely's buffer(1e-9) of a polygon this large is empty: every region "lay outside"
    m = loads_mission(_big_mission(half, (7.0, 9.0, 7.0, 9.0), (1.0, 1.0)))
    assert list(m.regions) == ["A"] and m.agents[0].start["x"] == 1.0


def test_containment_against_shapely_on_random_workspaces():
    rng = random.Random(7)
    for _ in range(60):
        half = 10 ** rng.uniform(0, 9)
        ws = box(-half, -half, half, half)
        x0, y0 = (rng.uniform(-1.5, 1.5) * half for _ in range(2))
        w = rng.uniform(0.01, 0.5) * half
        region = (x0, x0 + w, y0, y0 + w)
        start = (rng.uniform(-1.2, 1.2) * half, rng.uniform(-1.2, 1.2) * half)
        text = _big_mission(half, region, start)
        region_in = ws.distance(box(region[0], region[2], region[1], region[3])) <= 1e-9
        start_in = ws.distance(Point(start)) <= 1e-9
        if region_in and start_in:
            loads_mission(text)
        else:
            with pytest.raises(SpecError, match="outside the workspace"):
                loads_mission(text)


# --------------------------------------------------------------- start, size, option


@pytest.mark.parametrize("start", ["start x = 1, y = 1, vx = inf", "start (inf, 1)",
                                   "start x = 1, y = 1, vy = 2e9"])
def test_a_start_state_must_be_finite_and_in_range(start):
    # `vx = inf` was valid, and `plan` then "proved" the mission infeasible (exit 1)
    _refused(_with("start (1, 1)", start), "out of range")


def test_a_start_state_given_twice_is_refused():
    err = _refused(_with("start (1, 1)", "start x = 1, x = 2, y = 1"), "x is given twice")
    assert (err.loc.line, err.loc.column) == (6, 44)


@pytest.mark.parametrize("items, word", [
    ("start (1, 1) start (2, 2)", "start"),
    ("start x = 1, y = 1 start (2, 2)", "start"),
    ("start (1, 1) size 0.2 size 0.3", "size"),
])
def test_a_second_start_or_size_is_refused(items, word):
    # the second silently replaced the first
    _refused(_with("start (1, 1)", items), f"a second `{word}`", "line 6")


def test_an_option_given_twice_is_refused():
    err = _refused(BASE + "option margin = 0.1\noption margin = 0.2\n",
                   "a second `option margin`", "line 9")
    assert err.loc.line == 10


# --------------------------------------------------------------- bounds and objective


@pytest.mark.parametrize("bound", ["ay >= inf", "inf <= ay <= inf", "-$u <= ay <= -$u"])
def test_an_input_bound_that_nothing_satisfies_is_refused(bound):
    text = "param u = inf\n" + _with("|ay| <= 1", bound)
    _refused(text, "empty bound")


@pytest.mark.parametrize("bound", ["|ay| <= inf", "ay <= inf", "-$u <= ay <= $u"])
def test_an_infinite_bound_still_means_unbounded(bound):
    m = loads_mission("param u = inf\n" + _with("|ay| <= 1", bound))
    b = m.agents[0].input_bounds[1]
    assert (b.lo, b.hi) in ((-math.inf, math.inf),)


@pytest.mark.parametrize("objective", ["maximize effort", "minimize -1 * effort",
                                       "minimize time - 0.5 * effort",
                                       "maximize robustness + effort"])
def test_maximized_effort_is_refused(objective):
    # the l1 effort rows are unbounded when maximized: `plan` stopped with a solver error
    _refused(BASE + objective + "\n", "effort is a cost")


@pytest.mark.parametrize("objective, terms", [
    ("maximize robustness - 0.5 * effort", ((-1.0, "robustness"), (0.5, "effort"))),
    ("minimize effort - robustness", ((1.0, "effort"), (-1.0, "robustness"))),
    ("maximize time", ((-1.0, "time"),)),
])
def test_minimized_effort_and_other_signs_are_kept(objective, terms):
    assert loads_mission(BASE + objective + "\n").objective.terms == terms


# --------------------------------------------------------------- magnitudes

#: (text replaced, its replacement with {v} for the number); each number is one the
#: planner takes into its rows
PLACES = [
    ("box(4, 5, 4, 5)", "polygon((4, 4), ({v}, 4), (4, {v}))"),
    ("workspace box(0, 10, 0, 10)", "workspace box(0, {v}, 0, 10)"),
    ("obstacle O = box(4, 5, 4, 5)", "obstacle O = box(4, 5, 4, 5) moving ({v}, 0)"),
    ("F[0,8] in(A)", "F[0,8] ({v} * r.x >= 8)"),
    ("F[0,8] in(A)", "F[0,8] (r.x >= {v})"),
    ("F[0,8] in(A)", "F[0,8] in(A + {v})"),
    ("|ay| <= 1", "|ay| <= 1, {v} * ax <= 1"),
    ("|ay| <= 1", "-{v} <= ay <= 1"),
    ("start (1, 1)", "start (1, 1) size {v}"),
    ("require safe", "minimize {v} * effort\nrequire safe"),
]


@pytest.mark.parametrize("old, new", PLACES)
def test_a_number_beyond_the_mission_range_is_refused(old, new):
    # 1e300 here made SCIP fail (exit 70, "internal error") or was silently accepted
    for v in ("1e300", "2e9"):
        err = _refused(_with(old, new.format(v=v)), "out of range", f"{MAGNITUDE:g}")
        assert err.loc is not None


@pytest.mark.parametrize("old, new", PLACES)
def test_a_number_at_the_mission_range_is_accepted(old, new):
    # the oracle: |v| <= 1e9 is in range (the region A must still meet the workspace)
    text = _with(old, new.format(v="1e9"))
    m = loads_mission(text)
    assert loads_mission(mission_text(m)) == m


def test_a_circle_too_small_to_have_an_area_is_refused():
    # its polygon was empty, so an obstacle of radius 1e-300 was kept but never avoided
    _refused(_with("box(4, 5, 4, 5)", "circle((4, 4), 1e-300)"), "too small")


# --------------------------------------------------------------- through the real CLI


def _check(path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["check", str(path)])
    return rc, err.getvalue()


@pytest.mark.parametrize("old, new, line, col", [
    ("start (1, 1)", "start x = 1, y = 1, vx = inf", 6, 51),
    ("|ay| <= 1", "ay >= inf", 6, 62),
    ("require safe", "maximize effort\nrequire safe", 8, 10),
    ("box(4, 5, 4, 5)", "polygon((4, 4), (1e300, 4), (4, 1e300))", 5, 14),
    ("start (1, 1)", "start (1, 1) start (2, 2)", 6, 44),
])
def test_check_exits_2_with_file_line_col_and_a_caret(tmp_path, old, new, line, col):
    path = tmp_path / "m.stl"
    path.write_text(_with(old, new), encoding="utf-8")
    rc, err = _check(path)
    assert rc == 2, err
    assert f"{path}:{line}:{col}: error:" in err and "Traceback" not in err
    caret = err.splitlines()[2]
    assert re.fullmatch(r" *\^+", caret), err


# --------------------------------------------------------------- formation and path blocks

SPECS = Path(__file__).resolve().parents[2] / "specs"
FORMATION = SPECS / "formation_square.stl"
FOLLOW = SPECS / "follow_tracking.stl"


@pytest.mark.parametrize("spec, old, new", [
    (FORMATION, "side = 0.848528", "side = {v}"),
    (FORMATION, "alpha = 1", "alpha = {v}"),
    (FORMATION, "speed = 0.0565487", "speed = {v}"),
    (FORMATION, "start = (0, 0)", "start = ({v}, 0)"),
    (FORMATION, "lookahead 0.15", "lookahead {v}"),
    (FOLLOW, "at 1.2", "at {v}"),
    (FOLLOW, "from 5", "from {v}"),
    (FOLLOW, "radius 6", "radius {v}"),
])
def test_formation_and_path_numbers_beyond_the_range_are_refused(spec, old, new):
    # 1e300 ran: `formation` reported errors of 1e+300 m, `follow` overflowed
    text = spec.read_text(encoding="utf-8")
    assert old in text
    loads_mission(text)
    _refused(text.replace(old, new.format(v="1e300")), "out of range")


def test_a_formation_gain_given_twice_is_refused():
    text = FORMATION.read_text(encoding="utf-8")
    _refused(text.replace("alpha = 1, k = 1", "alpha = 1, alpha = 2, k = 1"),
             "gain alpha given twice")


# --------------------------------------------------------------- start within the state bounds


def test_a_start_outside_its_state_bounds_is_refused():
    # check said valid; plan then refused it (exit 2): "starts outside its state bounds"
    text = _with("start (1, 1)", "start x = 1, y = 1, vx = 3").replace(
        "|ay| <= 1 }", "|ay| <= 1  state |vx| <= 0.8 }")
    err = _refused(text, "starts outside its state bound", "3", "[-0.8, 0.8]")
    assert err.loc.line == 6


def test_start_against_random_state_bounds():
    # the oracle: the bound's expression evaluated at the start, inside [lo, hi]
    rng = random.Random(3)
    seen = set()
    for _ in range(80):
        vx, vy = rng.choice([-2, -1, 0, 0.5, 1, 2]), rng.choice([-1, 0, 1.5])
        a, b = rng.choice([1, 2, -1]), rng.choice([0, 1, -3])
        lo, hi = sorted(rng.choice([-4, -2, -1, 0, 1, 3]) for _ in range(2))
        expr = f"{a} * vx" + (f" + {b} * vy" if b else "")
        text = _with("start (1, 1)", f"start x = 1, y = 1, vx = {vx}, vy = {vy}").replace(
            "|ay| <= 1 }", f"|ay| <= 1  state {lo} <= {expr} <= {hi} }}")
        inside = lo <= a * vx + b * vy <= hi
        seen.add(inside)
        if inside:
            loads_mission(text)
        else:
            with pytest.raises(SpecError, match="starts outside its state bound"):
                loads_mission(text)
    assert seen == {True, False}


# --------------------------------------------------------------- fmt keeps comments in place


def test_fmt_keeps_each_requirement_s_comments_above_it():
    # the comments of unlabelled requirements (printed `require r1: ...`) went to the end
    from stlplan.mission.comments import keep_comments
    rng = random.Random(11)
    for _ in range(25):
        n = rng.randint(1, 5)
        lines = BASE.split("\n")[:6]
        labels = []
        for k in range(n):
            label = rng.choice([None, f"q{k}", f"r{k + 1}"])
            labels.append(label)
            if rng.random() < 0.8:
                lines.append(f"# about requirement {k}")
            lines.append(f"require {label + ': ' if label else ''}G !in(O)"
                         + (f"  # end of {k}" if rng.random() < 0.5 else ""))
        lines.append("# the end")
        source = "\n".join(lines) + "\n"
        out = keep_comments(source, mission_text(loads_mission(source))).splitlines()
        requires = [i for i, line in enumerate(out) if line.startswith("require ")]
        assert len(requires) == n and out[-1] == "# the end"
        for k, i in enumerate(requires):
            # the lines just above the k-th requirement: its own comments, and nothing else
            j = i
            while j > 0 and out[j - 1].startswith("#"):
                j -= 1
            mine = out[j:i]
            expected = [c for c in (f"# about requirement {k}", f"# end of {k}")
                        if c in source]
            assert mine == expected, (source, out)


# --------------------------------------------------------------- model parameters

TASK1 = SPECS / "task1.stl"


@pytest.mark.parametrize("mass, words", [
    ("1e-300", ["parameter mass", "out of range"]),     # plan: SCIP failed, exit 70
    ("1e300", ["parameter mass", "out of range"]),      # plan: "infeasible"
    ("5e8", ["with the model's constants", "out of range"]),  # weight 4.9e9: "infeasible"
])
def test_a_model_parameter_beyond_the_range_is_refused(mass, words):
    text = TASK1.read_text(encoding="utf-8")
    _refused(text.replace("mass = 1.0", f"mass = {mass}"), *words)


@pytest.mark.parametrize("mass", ["1e-9", "0.5", "1e8"])
def test_a_model_parameter_within_the_range_is_accepted(mass):
    # the oracle: the bound's centre is the weight mass * g, within 1e9
    text = TASK1.read_text(encoding="utf-8").replace("mass = 1.0", f"mass = {mass}")
    m = loads_mission(text)
    thrust = m.agents[0].input_bounds[0]
    g = m.agents[0].signature.constants["weight"] / float(mass)
    assert thrust.lo == pytest.approx(float(mass) * g - 5)
    assert thrust.hi == pytest.approx(float(mass) * g + 5)


def test_a_matrix_entry_beyond_the_range_is_refused():
    text = ("time step 1 horizon 4\nworkspace box(-5, 5, -5, 5)\n"
            "agent b : lti(A = [[0, 1], [-1e300, 0]], B = [[0], [1]]) { start (1, 1) }\n"
            "require F[0, 2] b.x >= 0\n")
    _refused(text, "parameter A", "out of range")
    loads_mission(text.replace("-1e300", "-1"))
