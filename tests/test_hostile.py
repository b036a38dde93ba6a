"""Hostile inputs (issue 14): every command, every option, plan file, trace and output
path. The standard each case asserts: exit 2 for bad input or usage, a message that
names the file or option and what was expected, no Python traceback, nothing the user
had changed (the working folder is byte-for-byte the same apart from declared outputs),
no temporary file left behind, and a refusal before any work (nothing printed on stdout,
where every command prints its results).

Commands run in-process through ``stlplan.cli.main`` (fast); a few run as a subprocess
to see exactly what a user sees (no traceback, no numpy warning)."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stlplan
from stlplan import cli_types
from stlplan.cli import build_parser, main
from stlplan.errors import StlplanError
from stlplan.io import check_writable, dumps_json, json_number, read_json, write_atomic
from stlplan.mission.loader import loads_mission
from stlplan.results import Execution, Plan, Trajectory

REPO = Path(__file__).resolve().parents[1]
SPEC = REPO / "specs" / "reach_avoid.stl"
TEAM = REPO / "specs" / "coop_simultaneous.stl"
PAIR = REPO / "specs" / "verify" / "two_quadrotors.stl"
FUZZ = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


# ------------------------------------------------------------------ helpers

def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too) with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def cli(argv: list, capsys) -> tuple[int, str, str]:
    """``stlplan ARGV`` in-process: (exit code, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:           # argparse refusing an option or a usage
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(argv: list, capsys, folder: Path, *names: str) -> str:
    """``stlplan ARGV`` exits 2 before any work with a one-paragraph message naming
    each of ``names``, no traceback, and ``folder`` unchanged."""
    before = snapshot(folder)
    code, out, err = cli(argv, capsys)
    assert code == 2, (argv, code, out, err)
    assert out == "", (argv, out)                       # no work was done
    assert "Traceback" not in err and "internal error" not in err, err
    assert err.startswith("stlplan "), err
    assert err.strip().count("\n\n") == 0, err          # one paragraph
    for name in names:
        assert name in err, (name, err)
    assert snapshot(folder) == before, argv
    return err


@pytest.fixture(scope="module")
def plan_text() -> str:
    """A real plan of specs/reach_avoid.stl, as ``stlplan plan -o`` writes it."""
    p = stlplan.plan(stlplan.load_mission(SPEC))
    assert p.satisfied
    return p.to_json()


@pytest.fixture
def work(tmp_path, monkeypatch, plan_text) -> Path:
    """A working folder holding plan.json and trace.csv; the current directory."""
    (tmp_path / "plan.json").write_text(plan_text)
    (tmp_path / "trace.csv").write_text("time,r.x,r.y\n" + "".join(
        f"{k},{min(k, 8)},{min(k, 8)}\n" for k in range(16)))
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --------------------------------------------------------- numeric options

def finite(lo: float | None = None, strict: bool = False, hi: float = math.inf):
    """The test's own acceptance rule for a real-valued option (the oracle)."""
    def ok(text: str) -> bool:
        try:
            v = float(text)
        except ValueError:
            return False
        if not (math.isfinite(v) and v <= hi):
            return False
        return lo is None or (v > lo if strict else v >= lo)
    return ok


def whole(lo: int, hi: int = 2**31 - 1):
    def ok(text: str) -> bool:
        try:
            v = int(text)
        except ValueError:
            return False
        return lo <= v <= hi
    return ok


POSITIVE, NONNEG, ANY = finite(0, True), finite(0), finite()
#: the test's acceptance rule for each kind of number (cli_types)
ORACLES = {
    cli_types.SECONDS: finite(0, True, 1e20), cli_types.TIME_STEP: POSITIVE,
    cli_types.RATE: POSITIVE, cli_types.LENGTH: NONNEG, cli_types.POSITIVE_LENGTH: POSITIVE,
    cli_types.BOUND: NONNEG, cli_types.MARGIN: POSITIVE, cli_types.TOLERANCE: NONNEG,
    cli_types.GAP: NONNEG, cli_types.THRESHOLD: ANY, cli_types.POSITIVE: POSITIVE,
    cli_types.ANGLE: ANY, cli_types.ORDER: finite(1), cli_types.COUNT: whole(1),
    cli_types.STEPS: whole(0), cli_types.SAMPLES: whole(0), cli_types.THREADS: whole(1, 64),
    cli_types.SEED: whole(0), cli_types.bounds: NONNEG,
    cli_types.TIME: NONNEG, cli_types.POSITIVE_TIME: POSITIVE,
}
#: each command's line without the option: valid, so only the option can stop it
BASES = {
    "plan": ["plan", SPEC], "monitor": ["monitor", SPEC, "trace.csv"],
    "automaton": ["automaton", "--formula", "F[0,2] a"],
    "verify": ["verify", SPEC, "--plan", "plan.json"], "control-sets": ["control-sets", PAIR],
    "coordinate": ["coordinate", TEAM], "track": ["track", SPEC, "--plan", "plan.json"],
    "run": ["run", SPEC],
    "formation": ["formation", REPO / "specs" / "formation_square.stl"],
    "follow": ["follow", REPO / "specs" / "follow_parallel.stl"],
    "falsify": ["falsify", SPEC, "--plan", "plan.json", "--disturbance", "0.05"],
    "sweep": ["sweep", REPO / "specs" / "campaigns" / "unicycle_sweep.toml"],
}


def _commands():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def _numeric_options():
    """(command line, option, oracle) of every option typed by a kind of number."""
    return [(BASES[command], action.option_strings[-1], ORACLES[action.type])
            for command, p in _commands().items() for action in p._actions
            if action.type in ORACLES]


OPTIONS = _numeric_options()


def test_every_numeric_option_has_a_validated_type_and_is_fuzzed():
    """No option is parsed with a bare float or int (which take nan, inf, -1) unless it
    is a choice; every
    kind of number has its oracle; every command with numeric options has a base line;
    and the commands of issue 14's list are all there."""
    for command, p in _commands().items():
        for action in p._actions:
            if not action.choices:                      # a choice of numbers is fine
                assert action.type not in (float, int), (command, action.option_strings)
    assert {o.__name__ for o in vars(cli_types).values() if callable(o)
            and getattr(o, "__module__", "") == "stlplan.cli_types"
            and o.__name__.startswith(("a ", "an "))} == {o.__name__ for o in ORACLES}
    fuzzed = {(b[0], o) for b, o, _ in OPTIONS}
    for option in [("plan", "--time-limit"), ("plan", "--threads"), ("plan", "--gap"),
                   ("plan", "--solver-seed"), ("plan", "--margin"), ("plan", "--epsilon"),
                   ("run", "--rate"), ("track", "--rate"), ("coordinate", "--epsilon"),
                   ("control-sets", "--distance"), ("verify", "--samples"),
                   ("track", "--tube"), ("track", "--noise"), ("track", "--heading"),
                   ("monitor", "--tolerance")]:
        assert option in fuzzed, option


NUMBER_TEXT = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "NaN", "Infinity", "1e400", "-1", "-3", "0",
                     "-0", "0.5", "1", "3", "64", "65", "1e20", "1e21", "2147483648",
                     "-1e-300", "1.0", "3.0", "", " ", "abc", "0x10", "1,5"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-2**40, 2**40).map(str))


@pytest.mark.parametrize("kind", list(ORACLES), ids=[k.__name__ for k in ORACLES])
@settings(max_examples=60, deadline=None)
@given(text=NUMBER_TEXT)
def test_each_kind_of_number_accepts_exactly_what_its_oracle_accepts(kind, text):
    if ORACLES[kind](text):
        assert kind(text) == float(text) and math.isfinite(kind(text))
    else:
        with pytest.raises(argparse.ArgumentTypeError, match="^expected .*, got " +
                           re.escape(repr(text)) + "$"):
            kind(text)


BAD_NUMBERS = ["nan", "inf", "-inf", "1e400", "-1", "0", "0.5", "65", "abc", "", "1e21"]


@pytest.mark.parametrize("base, option, oracle", OPTIONS,
                         ids=[f"{b[0]}{o}" for b, o, _ in OPTIONS])
def test_numeric_options_are_refused_before_any_work(base, option, oracle, work, capsys):
    bad = [t for t in BAD_NUMBERS if not oracle(t)]
    assert {"nan", "inf", "abc"} <= set(bad)
    for text in bad:
        err = assert_refused(base + [f"{option}={text}"], capsys, work, option, "expected")
        assert repr(text) in err
    good = next(t for t in ("0.5", "1", "0") if oracle(t))
    args = build_parser().parse_args([str(a) for a in base] + [option, good])
    assert getattr(args, option.lstrip("-").replace("-", "_")) == float(good)


@pytest.mark.parametrize("argv, names", [
    (["run", SPEC, "--trigger", "foo"], ["--trigger", "'foo'"]),
    (["run", SPEC, "--trigger", "state:nan"], ["--trigger", "finite"]),
    (["run", SPEC, "--gains", "k1=nan"], ["k1=nan", "NAME=NUMBER"]),
    (["track", SPEC, "--plan", "plan.json", "--gains", "k1"], ["k1", "NAME=NUMBER"]),
    (["coordinate", TEAM, "--delay", "v1=nan"], ["--delay", "finite"]),
    (["run", SPEC, "--disturbance", "theta=0.1"], ["--disturbance", "'theta'", "vx, vy"]),
    (["run", SPEC, "--noise", "q.x=0.1"], ["--noise", "no agent 'q'"]),
    (["run", SPEC, "--seed", "1", "--trigger", "periodic:-1"], ["--trigger", "period > 0"]),
])
def test_text_options_are_validated_before_planning(argv, names, work, capsys):
    assert_refused(argv, capsys, work, *names)


# ------------------------------------------------------------ output paths

OUTPUTS = [
    (["plan", SPEC], ["-o", "--csv", "--plot", "--plot-time", "--write-model"]),
    (["fmt", SPEC], ["-o"]),
    (["monitor", SPEC, "trace.csv"], ["--signal", "--plot"]),
    (["automaton", "--formula", "F[0,2] a"], ["--uppaal", "--dot"]),
    (["verify", SPEC, "--plan", "plan.json"], ["--plot"]),
    (["control-sets", PAIR], ["--plot"]),
    (["coordinate", TEAM], ["-o", "--plot"]),
    (["track", SPEC, "--plan", "plan.json"], ["-o", "--plot"]),
    (["run", SPEC], ["-o", "--plot", "--plan-output"]),
]
CASES = [(base, opt) for base, opts in OUTPUTS for opt in opts]


@pytest.mark.parametrize("base, option", CASES, ids=[f"{b[0]}{o}" for b, o in CASES])
def test_bad_output_paths_are_refused_before_any_work(base, option, work, capsys):
    (work / "sub").mkdir()
    cases = {"sub": "is a directory", ".": "is a directory",
             "nodir/out.txt": "no such folder", "/sys/out.txt": "not writable",
             "n" * 300 + ".txt": "File name too long"}
    for path, what in cases.items():
        assert_refused(base + [option, path], capsys, work, option, path, what)
    input_file = next((str(a) for a in base[1:] if str(a).endswith((".json", ".csv"))),
                      str(base[1]) if base[0] != "automaton" else None)
    if input_file:
        copy_in = work / "in" / Path(input_file).name
        copy_in.parent.mkdir()
        copy_in.write_bytes(Path(input_file).read_bytes())
        argv = [str(copy_in) if str(a) == input_file else a for a in base]
        assert_refused(argv + [option, str(copy_in)], capsys, work, option,
                       "expected a .mps or .lp file" if option == "--write-model"
                       else "refusing to overwrite the input file")


def test_a_model_file_needs_its_format_before_the_model_is_built(work, capsys):
    assert_refused(["plan", SPEC, "--write-model", "m.txt"], capsys, work, "--write-model",
                   "expected a .mps or .lp file, got 'm.txt'")


def test_two_outputs_naming_one_file_are_refused(work, capsys):
    assert_refused(["plan", SPEC, "-o", "p.json", "--csv", "./p.json"], capsys, work,
                   "--csv", "p.json", "--output")


def test_a_read_only_output_file_is_refused():
    """Permission bits bind only an ordinary user: the check runs in a forked child
    that, if it is the superuser, first becomes user nobody."""
    folder = Path(tempfile.mkdtemp(dir="/tmp"))
    try:
        folder.chmod(0o777)
        out = folder / "old.json"
        out.write_text("keep me")
        out.chmod(0o444)
        pid = os.fork()
        if pid == 0:                                     # the child: report by exit code
            code = 4
            try:
                if os.geteuid() == 0:
                    os.setuid(65534)
                check_writable(out, option="-o")
                code = 1
            except StlplanError as exc:
                code = 0 if exc.message == f"-o: {out} exists and is read-only; expected " \
                    "a file stlplan may replace" else 2
            finally:
                os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        assert out.read_text() == "keep me" and os.listdir(folder) == ["old.json"]
    finally:
        shutil.rmtree(folder)


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_outputs_respect_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        write_atomic(tmp_path / "new.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o666 & ~mask


def test_replacing_a_file_keeps_its_mode_and_leaves_no_temporary(tmp_path):
    out = tmp_path / "kept.txt"
    out.write_text("old")
    out.chmod(0o640)
    write_atomic(out, b"new")
    assert out.read_bytes() == b"new" and stat.S_IMODE(out.stat().st_mode) == 0o640
    with pytest.raises(UnicodeEncodeError):            # fails half-way through the write
        write_atomic(out, "ok \udc80")
    assert out.read_bytes() == b"new" and sorted(os.listdir(tmp_path)) == ["kept.txt"]


def test_write_atomic_failures_are_user_errors_naming_the_file(tmp_path):
    (tmp_path / "d").mkdir()
    for path, what in ((tmp_path / "d", "is a directory"),
                       (tmp_path / "none" / "f", "no such folder"),
                       (Path("/sys/f.txt"), "not writable")):
        with pytest.raises(StlplanError, match=what) as e:
            write_atomic(path, "x")
        assert str(path) in str(e.value)
    assert sorted(os.listdir(tmp_path)) == ["d"] and os.listdir(tmp_path / "d") == []


def test_a_name_near_the_file_system_limit_is_written(tmp_path):
    """The temporary file's name is cut short: a 250-character name still works."""
    out = tmp_path / ("n" * 250)
    write_atomic(out, "x")
    assert out.read_text() == "x" and os.listdir(tmp_path) == [out.name]


def test_devices_are_written_to_and_checked(tmp_path):
    check_writable("/dev/null")
    write_atomic("/dev/null", "discarded")
    with pytest.raises(StlplanError, match="cannot write /dev/full: No space left"):
        write_atomic("/dev/full", "x")


# -------------------------------------------------------------- plan files

def _number_paths(body, where=()):
    """Every (path, value) of a number in a plan body (bools excluded)."""
    if isinstance(body, dict):
        for k, v in body.items():
            yield from _number_paths(v, (*where, k))
    elif isinstance(body, list):
        for k, v in enumerate(body):
            yield from _number_paths(v, (*where, k))
    elif isinstance(body, (int, float)) and not isinstance(body, bool):
        yield where, body


def _set(body, path, value):
    for k in path[:-1]:
        body = body[k]
    body[path[-1]] = value


def _field_name(path) -> str:
    text = ""
    for k in path:
        text += f"[{k}]" if isinstance(k, int) else ("." if text else "") + k
    return text


@FUZZ
@given(data=st.data())
def test_a_non_finite_or_mistyped_sample_names_the_file_and_the_field(plan_text, tmp_path,
                                                                      data):
    body = json.loads(plan_text)
    samples = [(p, v) for p, v in _number_paths(body) if p[0] == "agents"]
    path, _ = data.draw(st.sampled_from(samples))
    bad = data.draw(st.sampled_from([1e999, -1e999, "1", True, None, [1.0], {}]))
    _set(body, path, bad)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(body))          # 1e999 is written "Infinity": not strict JSON
    with pytest.raises(StlplanError) as e:
        Plan.read(str(f))
    msg = str(e.value)
    assert str(f) in msg
    if isinstance(bad, float):
        assert "Infinity is not JSON" in msg
        f.write_text(json.dumps(body).replace("Infinity", "1e999"))   # strict, still inf
        with pytest.raises(StlplanError) as e:
            Plan.read(str(f))
        msg = str(e.value)
    assert f"{_field_name(path)}: expected a finite number" in msg, msg


PLAN_MUTATIONS = {
    "missing state column": (lambda b: b["agents"]["r"]["states"].pop("y"), "states"),
    "reversed times": (lambda b: b["agents"]["r"]["times"].reverse(), "agents.r.times[1]"),
    "short inputs": (lambda b: b["agents"]["r"]["inputs"]["ax"].pop(), "agents.r.inputs.ax"),
    "no agents": (lambda b: b.pop("agents"), "agents: missing"),
    "no times": (lambda b: b["agents"]["r"].pop("times"), "agents.r.times: missing"),
    "empty times": (lambda b: b["agents"]["r"].update(times=[], states={}, inputs={}),
                    "agents.r.times"),
    "agent not an object": (lambda b: b["agents"].update(r=3), "agents.r"),
    "unknown agent": (lambda b: b["agents"].update(q=b["agents"].pop("r")), "q"),
    "bad status": (lambda b: b.update(status="great"), "status"),
    "bad schema": (lambda b: b.update(schema="stlplan.plan/9"), "stlplan.plan/1"),
    "report field": (lambda b: b["report"].update(rows="many"), "report.rows"),
    "report extra": (lambda b: b["report"].update(colour=1), "report.colour"),
    "notes": (lambda b: b.update(notes=[1]), "notes[0]"),
    "robustness text": (lambda b: b.update(robustness="high"), "robustness"),
    "fingerprint": (lambda b: b.update(fingerprint=3), "fingerprint"),
    "mission": (lambda b: b.update(mission=None), "mission"),
}


@pytest.mark.parametrize("what", list(PLAN_MUTATIONS))
def test_malformed_plans_are_refused_by_track_and_verify(what, plan_text, work, capsys):
    mutate, field = PLAN_MUTATIONS[what]
    body = json.loads(plan_text)
    mutate(body)
    (work / "bad.json").write_text(json.dumps(body))
    for command in (["track", SPEC, "--plan", "bad.json", "-o", "ex.json"],
                    ["verify", SPEC, "--plan", "bad.json", "--plot", "v.png"]):
        assert_refused(command, capsys, work, "bad.json", field)


def test_report_fields_follow_the_solver_report_and_older_files_read(plan_text):
    body = json.loads(plan_text)
    body["report"].pop("sos_sets")                       # a file from before SOS1 sets
    body["report"].update(build_seconds=0, solve_seconds=0.0, gap=None, bound="-inf")
    r = Plan.from_json(json.dumps(body)).report
    assert r.sos_sets == 0 and r.build_seconds == 0 and r.bound == -math.inf
    for field, bad in (("solve_seconds", -1), ("solve_seconds", None), ("rows", -2),
                       ("rows", 1.5), ("solver", 3)):
        body = json.loads(plan_text)
        body["report"][field] = bad
        with pytest.raises(StlplanError, match=f"p.json: malformed plan: report.{field}: "):
            Plan.from_json(json.dumps(body), "p.json")


@pytest.mark.parametrize("value, shown", [(1e300, "1e+300"), (-2e9, "-2000000000.0"),
                                          (10**400, "1" + "0" * 36 + "...")])
def test_absurd_magnitudes_are_refused_before_they_overflow(value, shown, plan_text, work,
                                                             capsys):
    """1e300 in a plan used to reach the simulation (deviation inf, numpy overflow
    warnings) and verify (shapely overflow): refused on reading."""
    body = json.loads(plan_text)
    body["agents"]["r"]["states"]["x"][3] = value
    (work / "big.json").write_text(json.dumps(body))
    for command in (["track", SPEC, "--plan", "big.json"],
                    ["verify", SPEC, "--plan", "big.json"]):
        assert_refused(command, capsys, work, "big.json: malformed plan: agents.r.states.x[3]: "
                       f"expected a finite number of magnitude at most 1e9, got {shown}")
    body = json.loads(plan_text)
    body["report"]["objective"] = 10**400
    (work / "big.json").write_text(json.dumps(body))
    assert_refused(["track", "big.json"], capsys, work, "report.objective")


@pytest.mark.parametrize("text, what", [
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"a": NaN}', "NaN is not JSON"),
    ("{", "not JSON"),
    ("", "not JSON"),
    ("[]", "not a stlplan plan"),
])
def test_unreadable_plan_files(text, what, work, capsys):
    (work / "bad.json").write_text(text)
    for command in (["track", "--plan", "bad.json"], ["verify", SPEC, "--plan", "bad.json"],
                    ["coordinate", TEAM, "--plan", "bad.json"]):
        assert_refused(command, capsys, work, "bad.json", what)


def test_binary_and_missing_files(work, capsys):
    (work / "bin.json").write_bytes(bytes(range(256)))
    assert_refused(["track", "--plan", "bin.json"], capsys, work, "bin.json", "not UTF-8")
    assert_refused(["verify", SPEC, "--plan", "plan.json", "--gain", "bin.json"], capsys,
                   work, "bin.json", "gain")
    assert_refused(["verify", SPEC, "--plan", "nope.json"], capsys, work, "nope.json")
    assert_refused(["monitor", SPEC, "bin.json"], capsys, work, "bin.json", "not UTF-8")
    assert_refused(["track", "--plan", "."], capsys, work, "directory")


# ----------------------------------------------------------------- traces

@pytest.mark.parametrize("rows, line, what", [
    ("0,1,2\n1,inf,3\n", 3, "'inf' in column 'x': expected a finite number"),
    ("0,1,2\n1,2,-inf\n", 3, "'-inf' in column 'y': expected a finite number"),
    ("0,1,2\n1,nan,3\n", 3, "'nan' in column 'x': expected a finite number"),
    ("0,1,2\n1,2,3\n3,3,4\n", 4, "not uniformly sampled at time stamp 3"),
    ("0,1,2\n2,2,3\n1,3,4\n", 4, "not uniformly sampled at time stamp 1"),
    ("0,1,2\n1,abc,3\n", 3, "'abc' in column 'x' is not a number"),
    ("0,1,2\n1,2\n", 3, "2 values, the header has 3"),
])
def test_trace_errors_name_the_file_and_the_line(rows, line, what, work, capsys):
    (work / "bad.csv").write_text("time,x,y\n" + rows)
    assert_refused(["monitor", "--formula", "x >= 0", "bad.csv", "--signal", "s.csv"],
                   capsys, work, f"bad.csv:{line}:", what)


# ------------------------------------------------------------ strict JSON

def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"{name} in stlplan's JSON")
    return json.loads(text, parse_constant=refuse)


def test_an_infinite_robustness_is_written_as_strict_json_and_read_back(tmp_path):
    m = loads_mission(SPEC.read_text().replace(
        "require reach: F G[0,2] goal\nrequire avoid: G !wall", "require any: true"))
    p = stlplan.plan(m)
    assert p.robustness == math.inf
    body = _strict(p.to_json())
    assert body["robustness"] == "inf"
    q = Plan.from_json(p.to_json())
    assert q.robustness == math.inf and q.satisfied


def test_execution_json_is_strict():
    tr = Trajectory("r", np.arange(3.0), ("x",), np.zeros((3, 1)), ("u",), np.zeros((2, 1)))
    ex = Execution("m", "omni", "omni", "state:0.1", 10.0, (tr,), (np.array([0.0]),),
                   alarms=((1.0, -math.inf, 2.0),), monitor_times=np.arange(2.0),
                   lower=np.array([-np.inf, 0.5]), upper=np.array([np.inf, np.nan]),
                   robustness=math.inf)
    body = _strict(ex.to_json())
    assert body["robustness"] == "inf" and body["alarms"][0]["lower"] == "-inf"
    assert body["online"]["lower"] == ["-inf", 0.5] and body["online"]["upper"] == ["inf", None]


@given(st.recursive(st.floats() | st.integers() | st.text(max_size=3) | st.none(),
                    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3),
                                                                        c, max_size=3)))
def test_dumps_json_is_always_strict_and_numbers_read_back(value):
    text = dumps_json(value)
    back = _strict(text)

    def same(a, b):
        if isinstance(a, float):
            return b is None if math.isnan(a) else json_number(b, "x") == a
        if isinstance(a, (list, tuple)):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        return a == b
    assert same(value, back)


def test_read_json_names_the_file(tmp_path):
    f = tmp_path / "g.json"
    f.write_text('{"K": Infinity}')
    with pytest.raises(StlplanError, match="g.json: not JSON: Infinity"):
        read_json(f, "stlplan.gain/1")


# ----------------------------------------------------------------- models

def test_an_unknown_agent_is_a_user_error():
    m = stlplan.load_mission(SPEC)
    with pytest.raises(StlplanError, match="no agent 'nope' .*its agents: r"):
        m.agent("nope")


# --------------------------------------------------- as a user sees it

def test_subprocess_shows_no_traceback_and_no_warning(stlplan_cli, work):
    before = snapshot(work)
    for argv in (["track", SPEC, "--plan", "plan.json", "--rate", "nan"],
                 ["plan", SPEC, "-o", "nodir/p.json"],
                 ["monitor", "--formula", "r.x >= 0", "trace.csv", "--tolerance", "-1"]):
        r = stlplan_cli(*argv, cwd=work)
        assert r.returncode == 2 and r.stdout == "", (argv, r)
        assert "Traceback" not in r.stderr and "Warning" not in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) <= 3, r.stderr
    assert snapshot(work) == before


def test_a_numpy_warning_is_one_line_without_library_paths(stlplan_cli, work):
    (work / "big.csv").write_text("time,x,y\n0,1e308,1e308\n1,1e308,1e308\n")
    r = stlplan_cli("monitor", "--formula", "x + y >= 0", "big.csv", cwd=work)
    assert r.returncode == 0 and "robustness inf" in r.stdout      # 2e308 >= 0 does hold
    assert r.stderr == "stlplan monitor: warning: RuntimeWarning: overflow encountered in add\n"
