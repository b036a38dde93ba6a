"""The ``stlplan`` command, run as a subprocess exactly as a user runs it: exit codes,
what it prints, the files it writes. Robustness values are computed by hand (or, for
the mission trajectories, with shapely) and compared with what the command prints."""

from __future__ import annotations

import csv
import io
import math
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from shapely.affinity import translate
from shapely.geometry import Point, Polygon, box

from stlplan.mission.loader import load_mission, loads_mission

REPO = Path(__file__).resolve().parents[1]
TASK1 = REPO / "specs" / "task1.stl"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def robustness_of(stdout: str) -> float:
    m = re.search(r"^robustness (\S+)", stdout, re.M)
    assert m, stdout
    return float(m.group(1))


def verdict_of(stdout: str) -> str:
    m = re.search(r"^verdict    (\w+)$", stdout, re.M)
    assert m, stdout
    return m.group(1)


def write_csv(path: Path, columns: dict[str, list[float] | np.ndarray]) -> Path:
    names = list(columns)
    rows = zip(*(columns[n] for n in names), strict=True)
    path.write_text(",".join(names) + "\n"
                    + "".join(",".join(repr(float(v)) for v in row) + "\n" for row in rows))
    return path


# A four-sample trace at dt = 0.5 with hand-computed robustness values:
#   x - 1 = [0.25, 0.1, 1.5, -1],  y - 1 = [-1, 1, -0.5, -1]
TRACE = {"time": [0.0, 0.5, 1.0, 1.5], "x": [1.25, 1.1, 2.5, 0.0], "y": [0.0, 2.0, 0.5, 0.0]}


@pytest.fixture
def trace(tmp_path) -> Path:
    return write_csv(tmp_path / "trace.csv", TRACE)


# ---------------------------------------------------------------------------- check

def test_check_prints_the_summary(stlplan_cli):
    r = stlplan_cli("check", TASK1)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert out.startswith(f"mission    task1  ({TASK1}): valid\n")
    assert "time       step 0.5, horizon 20 (40 steps)\n" in out
    for line in ["region     A = box(1, 2.5, 7, 8.5)  (area 2.25)",
                 "region     C = polygon((7, 1), (9, 1), (9, 3), (7, 3))  (area 4)",
                 "obstacle   wall = box(4, 5, 3, 7)  (area 4)",
                 "obstacle   cart = box(0, 1, 4.5, 5.5)  (area 1, moving (0.3, 0) per time unit)",
                 "obstacle   door = box(5, 6, 0, 1)  (area 1, present during [0, 4], [10, 12])"]:
        assert line + "\n" in out
    assert re.search(r"^agent      quad: quadrotor_hover, 10 states, inputs thrust, M1, M2; "
                     r"start x=0.5, y=0.5, z=0, phi=0, theta=0, u=0, v=0, w=0, p=0, q=0; "
                     r"3 input and 0 state bounds$", out, re.M)    # every state (issue 18)
    assert "horizon    formula 2 (4 steps) <= mission 20 (40 steps)\n" in out
    assert "objective  minimize effort\n" in out


def test_check_prints_the_formula_in_negation_normal_form(stlplan_cli, tmp_path):
    spec = tmp_path / "nnf.stl"
    spec.write_text(TASK1.read_text().replace(
        "require avoid: G not in(wall) and G not in(cart) and G not in(door)",
        "require avoid: !(F in(wall) | F[0, 1.5] in(cart)) & !G[0, 3] !in(A)"))
    r = stlplan_cli("check", spec)
    assert r.returncode == 0, r.stderr
    assert ("require    avoid: !(F in(quad, wall) | F[0, 1.5] in(quad, cart)) & "
            "!G[0, 3] !in(quad, A)\n") in r.stdout
    nnf = re.search(r"^formula    (.*)  \(negation normal form\)$", r.stdout, re.M).group(1)
    assert nnf.count("!") == 2
    assert "G !in(quad, wall) & G[0, 1.5] !in(quad, cart)" in nnf
    assert "F[0, 3] in(quad, A)" in nnf and "!F" not in nnf and "!G" not in nnf
    assert "horizon    formula 3 (6 steps) <= mission 20 (40 steps)\n" in r.stdout


# ------------------------------------------------------------------------------ fmt

def test_fmt_spec_reloads_to_an_equal_mission(stlplan_cli):
    r = stlplan_cli("fmt", TASK1)
    assert r.returncode == 0, r.stderr
    code = [line for line in r.stdout.splitlines() if not line.startswith("#")]
    assert code[0] == "mission task1"          # after the file's header comments
    again = loads_mission(r.stdout, "fmt.stl")
    assert replace(again, source=None) == replace(load_mission(TASK1), source=None)


@pytest.mark.parametrize("formula, canonical", [
    ("a & b U c", "a & b U c"),
    ("a and (b until c)", "a & b U c"),
    ("(a & b) U c", "(a & b) U c"),
    ("always [0,2] (x>=1 -> eventually[0, 1] not y < 0.5)",
     "G[0, 2] (x >= 1 -> F[0, 1] !(y < 0.5))"),
    ("a -> b -> c", "a -> b -> c"),
    ("(a -> b) -> c", "(a -> b) -> c"),
])
def test_fmt_formula_prints_canonical_text(stlplan_cli, formula, canonical):
    r = stlplan_cli("fmt", "--formula", formula)
    assert r.returncode == 0, r.stderr
    assert r.stdout == canonical + "\n"


def test_fmt_formula_syntax_error_has_caret_and_hint(stlplan_cli):
    r = stlplan_cli("fmt", "--formula", "F[2] a")
    assert r.returncode == 2
    assert "<formula>:1:4: error: unexpected ']'" in r.stderr
    assert "    F[2] a\n       ^\n" in r.stderr
    assert "hint: an interval needs two bounds" in r.stderr


def test_fmt_refuses_to_overwrite_its_input(stlplan_cli, tmp_path):
    spec = tmp_path / "task1.stl"
    shutil.copy(TASK1, spec)
    before = spec.read_bytes()
    for target in (spec, tmp_path / "." / "task1.stl"):
        r = stlplan_cli("fmt", spec, "-o", target)
        assert r.returncode == 2
        assert "refusing to overwrite the input file" in r.stderr
        assert spec.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["task1.stl"]  # no temp file left


def test_fmt_output_file(stlplan_cli, tmp_path):
    out = tmp_path / "canonical.stl"
    r = stlplan_cli("fmt", TASK1, "-o", out)
    assert r.returncode == 0 and r.stdout == ""
    assert replace(load_mission(out), source=None) == replace(load_mission(TASK1), source=None)


def test_fmt_needs_exactly_one_input(stlplan_cli):
    for args in (("fmt",), ("fmt", TASK1, "--formula", "a")):
        r = stlplan_cli(*args)
        assert r.returncode == 2 and "fmt takes a mission file or --formula" in r.stderr


# -------------------------------------------------------------------------- monitor

@pytest.mark.parametrize("formula, rho, verdict, code", [
    # F over samples 0..2 (1 time unit at dt 0.5): max(min(-.75, 1), min(.1-1, -1), min(.5, .5))
    ("F[0,1] (x >= 2 & y <= 1)", 0.5, "satisfied", 0),
    # the same over samples 0..1 only: the witness at t = 1 is out of reach
    ("F[0,0.5] (x >= 2 & y <= 1)", -0.75, "violated", 1),
    # unbounded G: the whole trace, min(x) - 0.5
    ("G x >= 0.5", -0.5, "violated", 1),
    # until: t' = 0.5 needs x >= 1 on [0, 0.5) only: min(y1 - 1, x0 - 1) = min(1, 0.25)
    ("x >= 1 U[0.5,1.5] y >= 1", 0.25, "satisfied", 0),
    ("!(x >= 1 U[0.5,1.5] y >= 1)", -0.25, "violated", 1),
])
def test_monitor_formula(stlplan_cli, trace, formula, rho, verdict, code):
    r = stlplan_cli("monitor", "--formula", formula, trace)
    assert r.returncode == code, r.stderr
    assert robustness_of(r.stdout) == pytest.approx(rho, abs=1e-12)
    assert verdict_of(r.stdout) == verdict
    assert f"trace      {trace}: 4 samples, dt = 0.5, signals x, y\n" in r.stdout


def test_monitor_weak_policy_on_a_short_trace_is_unknown(stlplan_cli, trace):
    r = stlplan_cli("monitor", "--formula", "G[0,5] x >= -1", "--policy", "weak", trace)
    assert r.returncode == 3, r.stderr
    assert verdict_of(r.stdout) == "unknown"
    # optimistic: the seen samples give min(x) + 1 = 1; the missing ones could be anything
    assert "robustness 1  (weak bound; every completion lies in [-inf, 1])" in r.stdout


def test_monitor_strict_on_a_short_trace_says_how_many_samples(stlplan_cli, trace):
    r = stlplan_cli("monitor", "--formula", "G[0,5] x >= -1", trace)
    assert r.returncode == 2
    assert r.stdout == ""
    # G[0,5] at dt 0.5 reads samples 0..10
    assert "the formula needs 11 samples" in r.stderr and "the trace has 4" in r.stderr
    assert "Traceback" not in r.stderr


def test_monitor_signal_file(stlplan_cli, trace, tmp_path):
    out = tmp_path / "rho.csv"
    r = stlplan_cli("monitor", "--formula", "G[0,0.5] x >= 0.5", trace, "--signal", out)
    assert r.returncode == 0, r.stderr
    rows = list(csv.reader(io.StringIO(out.read_text())))
    assert rows[0] == ["time", "robustness"]
    got = [(float(t), float(v)) for t, v in rows[1:]]
    # min of x - 0.5 over each pair of samples whose window fits: 3 of the 4 samples
    want = [(0.0, 0.6), (0.5, 0.6), (1.0, -0.5)]
    assert got == [(t, pytest.approx(v, abs=1e-12)) for t, v in want]


def test_monitor_json_report(stlplan_cli, trace, tmp_path):
    import json
    out = tmp_path / "report.json"
    r = stlplan_cli("monitor", "--formula", "G[0,5] x >= -1", "--policy", "weak", trace,
                    "-o", out)
    assert r.returncode == 3, r.stderr
    report = json.loads(out.read_text())
    assert report["schema"] == "stlplan.monitor/1" and report["verdict"] == "unknown"
    assert report["robustness"] == 1 and report["lower"] == "-inf" and report["upper"] == 1
    assert report["samples"] == 4 and report["policy"] == "weak"


def test_monitor_plot_is_a_png(stlplan_cli, trace, tmp_path):
    out = tmp_path / "rho.png"
    r = stlplan_cli("monitor", "--formula", "F[0,1] x >= 2", trace, "--plot", out)
    assert r.returncode == 0, r.stderr
    data = out.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000


def test_monitor_explain_names_the_critical_atom_and_time(stlplan_cli, trace):
    r = stlplan_cli("monitor", "--formula", "G x >= 0.5 & F[0,1] y >= 1", trace, "--explain")
    assert r.returncode == 1, r.stderr
    steps = re.findall(r"^  t = +(\S+)  rho = +(\S+)  (.*)$", r.stdout, re.M)
    assert steps[0] == ("0", "-0.5", "G x >= 0.5 & F[0, 1] y >= 1")
    # x = 0 at t = 1.5 sets the robustness: x >= 0.5 there is -0.5
    assert steps[-1] == ("1.5", "-0.5", "x >= 0.5")


def test_monitor_missing_column(stlplan_cli, trace):
    r = stlplan_cli("monitor", "--formula", "G[0,1] z >= 0", trace)
    assert r.returncode == 2
    assert "the trace has no signal 'z' (it has: x, y)" in r.stderr


# ---------------------------------------------- monitoring specs/task1.stl on a trajectory

DT, T = 0.5, 20.0
# (time, x, y) corners of a piecewise-linear flight: around the cart, into A, over the
# wall into B, down into C; it stays 2.5 s in each region.
FLIGHT = [(0, 0.5, 0.5), (2, 3, 3), (4, 3, 7.75), (5, 1.75, 7.75), (7.5, 1.75, 7.75),
          (10, 7.75, 7.75), (12.5, 7.75, 7.75), (15, 8, 2), (20, 8, 2)]
# the same, but from A straight through the wall (centre (4.5, 5) at t = 8.5) to B
CRASH = FLIGHT[:5] + [(8.5, 4.5, 5.0)] + FLIGHT[5:]


def sampled(corners):
    t = np.arange(0, T + DT / 2, DT)
    tc, xc, yc = map(np.array, zip(*corners, strict=True))
    return t, np.interp(t, tc, xc), np.interp(t, tc, yc)


def shapely_robustness(t, x, y) -> float:
    """Robustness of task1's formula, from shapely geometry and the definitions."""
    def sd(poly: Polygon, px: float, py: float) -> float:
        d = poly.boundary.distance(Point(px, py))
        return d if poly.contains(Point(px, py)) else -d

    n = len(t)
    visits = []
    for poly in (box(1, 7, 2.5, 8.5), box(7, 7, 8.5, 8.5),
                 Polygon([(7, 1), (9, 1), (9, 3), (7, 3)])):
        # F G[0,2]: the best window of 5 samples (2 s) that lies inside the trace
        visits.append(max(min(sd(poly, x[j], y[j]) for j in range(k, k + 5))
                          for k in range(n - 4)))
    avoid = math.inf
    for k in range(n):
        avoid = min(avoid, -sd(box(4, 3, 5, 7), x[k], y[k]),
                    -sd(translate(box(0, 4.5, 1, 5.5), 0.3 * t[k], 0), x[k], y[k]))
        if 0 <= t[k] <= 4 or 10 <= t[k] <= 12:
            avoid = min(avoid, -sd(box(5, 0, 6, 1), x[k], y[k]))
    return min(*visits, avoid)


def test_monitor_task1_satisfied(stlplan_cli, tmp_path):
    t, x, y = sampled(FLIGHT)
    trace = write_csv(tmp_path / "flight.csv", {"time": t, "quad.x": x, "quad.y": y})
    want = shapely_robustness(t, x, y)
    # by hand: 0.75 deep in A and B (1.5 m boxes), 1 in C, 0.75 above the wall
    assert want == pytest.approx(0.75)
    r = stlplan_cli("monitor", TASK1, trace)
    assert r.returncode == 0, r.stderr
    assert verdict_of(r.stdout) == "satisfied"
    assert robustness_of(r.stdout) == pytest.approx(want, abs=1e-6)


def test_monitor_task1_collision_with_the_wall(stlplan_cli, tmp_path):
    t, x, y = sampled(CRASH)
    trace = write_csv(tmp_path / "crash.csv", {"time": t, "quad.x": x, "quad.y": y})
    want = shapely_robustness(t, x, y)
    assert want == pytest.approx(-0.5)  # 0.5 inside the 1 m wide wall
    r = stlplan_cli("monitor", TASK1, trace, "--explain")
    assert r.returncode == 1, r.stderr
    assert verdict_of(r.stdout) == "violated"
    assert robustness_of(r.stdout) == pytest.approx(want, abs=1e-6)
    last = re.findall(r"^  t = +(\S+)  rho = +(\S+)  (.*)$", r.stdout, re.M)[-1]
    assert last == ("8.5", "0.5", "in(quad, wall)")


def test_monitor_task1_reaching_c_at_the_last_sample_is_not_a_visit(stlplan_cli, tmp_path):
    """F G[0,2] in(C) needs 2 s in C inside the trace: a window that runs past the last
    sample is no witness (this was a bug: the truncated window counted)."""
    late = FLIGHT[:-2] + [(20, 8, 2)]  # leave B at 12.5, in C only from t = 19
    t, x, y = sampled(late)
    trace = write_csv(tmp_path / "late.csv", {"time": t, "quad.x": x, "quad.y": y})
    want = shapely_robustness(t, x, y)
    assert want < 0
    r = stlplan_cli("monitor", TASK1, trace)
    assert r.returncode == 1, r.stderr
    assert verdict_of(r.stdout) == "violated"
    assert robustness_of(r.stdout) == pytest.approx(want, abs=1e-6)


def test_monitor_task1_missing_column(stlplan_cli, tmp_path):
    t, x, _ = sampled(FLIGHT)
    trace = write_csv(tmp_path / "flight.csv", {"time": t, "quad.x": x, "y": x})
    r = stlplan_cli("monitor", TASK1, trace)
    assert r.returncode == 2
    assert "the trace has no signal 'quad.y'" in r.stderr
    assert "Traceback" not in r.stderr


def test_monitor_formula_with_spec_regions(stlplan_cli, tmp_path):
    t, x, y = sampled(FLIGHT)
    trace = write_csv(tmp_path / "flight.csv", {"time": t, "quad.x": x, "quad.y": y})
    r = stlplan_cli("monitor", "--formula", "F[0,6] G[0,2] in(A)", "--spec", TASK1, trace)
    assert r.returncode == 0, r.stderr
    assert "formula    F[0, 6] G[0, 2] in(quad, A)\n" in r.stdout
    assert robustness_of(r.stdout) == pytest.approx(0.75)
    r = stlplan_cli("monitor", "--formula", "F in(Z)", "--spec", TASK1, trace)
    assert r.returncode == 2 and "undefined region 'Z'" in r.stderr


def test_monitor_nan_in_trace_is_bad_input(stlplan_cli, tmp_path):
    trace = tmp_path / "nan.csv"
    trace.write_text("time,x\n0,1\n0.5,nan\n1,2\n")
    r = stlplan_cli("monitor", "--formula", "G x >= 0", trace)
    assert r.returncode == 2
    assert "nan" in r.stderr.lower()


def test_monitor_huge_interval_bound_is_bad_input(stlplan_cli, trace):
    r = stlplan_cli("monitor", "--formula", "F[0, 1e308] x >= 0", trace)
    assert "internal error" not in r.stderr
    assert r.returncode == 2


def test_monitor_signal_through_a_symlink_writes_its_target(stlplan_cli, trace, tmp_path):
    target = tmp_path / "target.csv"
    target.write_text("")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    r = stlplan_cli("monitor", "--formula", "x >= 0", trace, "--signal", link)
    assert r.returncode == 0, r.stderr
    assert link.is_symlink()
    assert target.read_text().startswith("time,robustness\n")


# --------------------------------------------------------------------- doctor, help

def test_doctor(stlplan_cli):
    r = stlplan_cli("doctor")
    assert r.returncode == 0, r.stdout + r.stderr
    assert re.search(r"^ok +pyscipopt .*SCIP .*solved a 1-variable MILP$", r.stdout, re.M)
    assert "MISSING" not in r.stdout


def test_help(stlplan_cli):
    r = stlplan_cli("--help")
    assert r.returncode == 0 and r.stderr == ""
    assert r.stdout.startswith("usage: stlplan")
    for command in ("check", "fmt", "monitor", "doctor"):
        assert re.search(rf"^    {command} ", r.stdout, re.M), command


def test_version(stlplan_cli):
    import stlplan
    r = stlplan_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"stlplan {stlplan.__version__}"


def test_no_command_is_a_usage_error(stlplan_cli):
    r = stlplan_cli()
    assert r.returncode == 2 and "usage: stlplan" in r.stderr


@pytest.mark.parametrize("command, spec", [("formation", "formation_square.stl"),
                                           ("follow", "follow_parallel.stl"),
                                           ("automaton", "rooms.stl")])
def test_set_reaches_every_command_that_loads_a_mission(stlplan_cli, command, spec):
    """--set NAME=VALUE is one flag with one meaning on every mission command (issue 20)."""
    r = stlplan_cli(command, REPO / "specs" / spec, "--set", "nope=1")
    assert r.returncode == 2 and "cannot set parameter 'nope'" in r.stderr, r.stderr


# ------------------------------------------------------- one vocabulary (issue 20)

from stlplan import cli_types  # noqa: E402
from stlplan.cli import build_parser, main  # noqa: E402
from stlplan.cli_args import mission_and_plan  # noqa: E402

SPEC = REPO / "specs" / "reach_avoid.stl"
TEAM = REPO / "specs" / "coop_simultaneous.stl"


def _parsers():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return sub.choices


def _action(command: str, flag: str):
    return next((a for a in _parsers()[command]._actions if flag in a.option_strings
                 and a.help != "==SUPPRESS=="), None)


def _with(flag: str) -> list[str]:
    """The commands that take ``flag`` (visibly)."""
    return [c for c in _parsers() if _action(c, flag) is not None]


#: a valid line of each command, without the flag under test
LINES = {"track": ["track", SPEC, "--plan", "p.json"], "run": ["run", SPEC],
         "falsify": ["falsify", SPEC, "--plan", "p.json", "--disturbance", "0.1"],
         "coordinate": ["coordinate", TEAM], "formation": ["formation", TEAM],
         "follow": ["follow", TEAM], "verify": ["verify", SPEC, "--plan", "p.json"],
         "plan": ["plan", SPEC], "control-sets": ["control-sets", SPEC]}


def _parse(argv):
    return build_parser().parse_args([str(a) for a in argv])


def test_seed_is_the_seed_of_random_disturbances_in_every_command_that_takes_it():
    """One meaning: the same type, default and help opening everywhere; the MILP
    solver's seed is --solver-seed, in plan and run alike."""
    commands = _with("--seed")
    assert {"track", "run", "coordinate", "formation", "follow", "falsify"} <= set(commands)
    assert "plan" not in commands
    for c in commands:
        a = _action(c, "--seed")
        assert (a.type, a.default) == (cli_types.SEED, 0), c
        assert a.help.startswith("seed of the random "), (c, a.help)
    for c in ("plan", "run"):
        a = _action(c, "--solver-seed")
        assert a.type is cli_types.SEED and "MILP solver" in a.help
        assert _parse(LINES[c] + ["--solver-seed", "7"]).solver_seed == 7


def test_plan_seed_is_refused_naming_solver_seed(capsys):
    assert main(["plan", str(SPEC), "--seed", "3"]) == 2
    err = capsys.readouterr().err
    assert "--seed" in err and "--solver-seed" in err


def test_the_solver_seed_reaches_the_planner_options():
    from stlplan.cli_args import plan_options
    for c in ("plan", "run"):
        assert plan_options(_parse(LINES[c] + ["--solver-seed", "5"])).solver_seed == 5


@pytest.mark.parametrize("command", ["track", "run", "falsify", "coordinate", "formation",
                                     "follow"])
def test_trigger_has_one_syntax_and_one_help(command):
    """A bare number is state:NUMBER everywhere; the help text is the one of
    cli_types.trigger_help; a broadcast trigger's value is its threshold."""
    a = _action(command, "--trigger")
    assert a is not None and a.help.startswith("when to update/broadcast: state:DELTA")
    bare, spelled = (_parse(LINES[command] + ["--trigger", t]).trigger
                     for t in ("0.25", "state:0.25"))
    assert bare == spelled
    assert bare in ("state:0.25", 0.25)


@pytest.mark.parametrize("command, text, what", [
    ("track", "state:-1", "delta > 0"), ("run", "foo", "'foo'"),
    ("coordinate", "periodic:1", "no periodic trigger"), ("formation", "tube:0.1", "no tube"),
    ("follow", "0", "delta > 0"), ("falsify", "state:nan", "finite")])
def test_bad_triggers_exit_2_naming_the_flag(command, text, what, capsys):
    with pytest.raises(SystemExit) as exc:
        _parse(LINES[command] + ["--trigger", text])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--trigger" in err and what in err, err


def test_coordinate_continuous_trigger_broadcasts_every_step():
    assert _parse(LINES["coordinate"] + ["--trigger", "continuous"]).trigger is None


@pytest.mark.parametrize("command, flag", [(c, f) for f in ("--disturbance", "--noise")
                                          for c in ("track", "run", "verify")]
                         + [(c, "--disturbance") for c in ("coordinate", "formation",
                                                           "follow", "falsify")]
                         + [("falsify", "--noise"), ("verify", "--x0-box")])
def test_bounds_take_a_number_or_names_in_every_command(command, flag, capsys):
    a = _action(command, flag)
    assert a.type is cli_types.bounds, (command, flag)
    assert _parse(LINES[command] + [flag, "0.05"]).__dict__[a.dest] == 0.05
    assert _parse(LINES[command] + [flag, "x=0.05,r.y=0"]).__dict__[a.dest] == (
        ("x", 0.05), ("r.y", 0.0))
    for bad in ("-1", "x=nan", "x=1,x=2", "x"):
        with pytest.raises(SystemExit):
            _parse(LINES[command] + [flag, bad])
        assert flag in capsys.readouterr().err


@pytest.mark.parametrize("command", ["track", "verify"])
def test_mission_then_plan_and_the_old_order_mean_the_same(command, capsys):
    new = _parse([command, SPEC, "--plan", "p.json"])
    old = _parse([command, "p.json", "--spec", SPEC])
    mission_and_plan(new)
    assert capsys.readouterr().err == ""
    mission_and_plan(old)
    assert "is now" in capsys.readouterr().err          # one deprecation line
    assert (new.spec, new.plan) == (old.spec, old.plan) == (str(SPEC), "p.json")


@pytest.mark.parametrize("argv, what", [
    (["verify", "--plan", "p.json"], "needs the mission"),
    (["verify", SPEC], "needs the plan"),
    (["track", SPEC, "--spec", SPEC, "--plan", "p.json"], "given twice")])
def test_a_missing_or_doubled_mission_or_plan_exits_2(argv, what, capsys):
    assert main([str(a) for a in argv]) == 2
    assert what in capsys.readouterr().err


def test_track_without_a_mission_is_still_allowed():
    args = _parse(["track", "--plan", "p.json"])
    mission_and_plan(args)
    assert (args.spec, args.plan) == (None, "p.json")


def test_run_takes_every_plan_option():
    """Every plan option (one per PlanOptions field) is a run option, defined once."""
    from dataclasses import fields

    from stlplan.backends import PlanOptions

    def dests(command):
        return {a.dest for a in _parsers()[command]._actions}
    wanted = {f.name for f in fields(PlanOptions)} - {"progress"}
    assert wanted <= dests("plan") and wanted <= dests("run")
    for flag in ("--gap", "--threads", "--avoidance", "--cell", "--margin"):
        a, b = _action("plan", flag), _action("run", flag)
        assert (a.type, a.choices, a.help) == (b.type, b.choices, b.help), flag


def test_run_refuses_an_option_its_backend_does_not_use(capsys):
    assert main(["run", str(REPO / "specs" / "rooms.stl"), "--backend", "automata",
                 "--gap", "0.5", "--quiet"]) == 2
    assert "--gap is not an option of the automata backend" in capsys.readouterr().err


def test_control_sets_distance_and_its_old_name(capsys):
    new = _parse(["control-sets", SPEC, "--distance", "2"])
    assert capsys.readouterr().err == ""
    old = _parse(["control-sets", SPEC, "--separation", "2"])
    assert "--separation is now --distance" in capsys.readouterr().err
    assert new.distance == old.distance == 2.0
    assert _action("control-sets", "--separation") is None       # hidden
    assert "beyond their sizes" in _action("verify", "--separation").help


def test_monitor_takes_the_mission_first_with_a_formula(stlplan_cli, tmp_path):
    trace = write_csv(tmp_path / "t.csv", {"time": [0, 1, 2], "r.x": [0, 1, 2],
                                           "r.y": [0, 1, 2]})
    new = stlplan_cli("monitor", "--formula", "F in(r, goal)", SPEC, trace)
    old = stlplan_cli("monitor", "--formula", "F in(r, goal)", "--spec", SPEC, trace)
    assert new.returncode == old.returncode and new.stdout == old.stdout


def test_a_campaign_plan_job_seed_is_the_solver_seed():
    """A campaign's seeds reach a plan job as its --solver-seed (plan has no --seed)."""
    from stlplan.campaign.campaign_file import parse_options
    assert parse_options("plan", {"seed": 3}, SPEC).solver_seed == 3
    assert parse_options("run", {"seed": 3}, SPEC).seed == 3
    args = parse_options("track", {"plan": "p.json", "seed": 2}, SPEC)
    assert (args.spec, args.plan, args.seed) == (str(SPEC), "p.json", 2)


# -- monitor judges what plan and track wrote (JSON) and CSV on stdin -------------------

def test_monitor_reads_plan_and_execution_json_and_stdin(tmp_path, capsys, monkeypatch):
    """`monitor SPEC plan.json` gives the robustness `plan` recorded, `monitor SPEC
    ex.json` the one `track` recorded (both the monitor's, on other code paths: the
    planner's Plan object, track's Execution); `-` reads CSV from stdin; a JSON document
    of another kind is refused, exit 2."""
    import json
    spec = str(REPO / "specs" / "reach_avoid.stl")
    plan, ex, csv_path = tmp_path / "p.json", tmp_path / "ex.json", tmp_path / "t.csv"
    assert main(["plan", spec, "--quiet", "-o", str(plan), "--csv", str(csv_path)]) == 0
    assert main(["track", spec, "--plan", str(plan), "-o", str(ex), "--disturbance", "0.05",
                 "--seed", "3"]) in (0, 1)
    capsys.readouterr()
    for doc in (plan, ex):
        recorded = json.loads(doc.read_text())["robustness"]
        code = main(["monitor", spec, str(doc)])
        line = next(s for s in capsys.readouterr().out.splitlines()
                    if s.startswith("robustness"))
        assert math.isclose(float(line.split()[1]), recorded, rel_tol=1e-5, abs_tol=1e-6)
        assert code == (0 if recorded > 0 else 1)
    monkeypatch.setattr("sys.stdin", io.StringIO(csv_path.read_text()))
    assert main(["monitor", spec, "-"]) == 0
    other = tmp_path / "v.json"
    other.write_text('{"schema": "stlplan.verify/1"}')
    assert main(["monitor", spec, str(other)]) == 2
    assert "v.json" in capsys.readouterr().err


def test_the_progress_line_writes_to_the_stderr_of_its_creation(monkeypatch):
    """Regression: the default stream was bound when stlplan.cli was imported, so a later
    run wrote to a closed stream (pytest's capture) and failed with exit 70."""
    import io

    from stlplan.cli import ProgressLine
    now = io.StringIO()
    monkeypatch.setattr("sys.stderr", now)
    line = ProgressLine()
    line.LOG_EVERY = 0.0
    line(1.0, 2.0, 1.0, 0.5)
    assert "incumbent 2" in now.getvalue()
