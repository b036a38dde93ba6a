"""Ctrl-C (a real SIGINT to a real `stlplan` process, real solvers; issue 14): every
long command stops within a second or two, keeps and writes its best result with
status "interrupted", and exits 130, with no traceback and no solver chatter on
stdout.

The SIGINT is sent by the process to itself at a chosen moment (a few lines run
before `stlplan.cli.main`: once the live progress line shows an incumbent, or a
moment after a solve starts), so each test hits the moment it means to test. The HiGHS
adapter's own stop on a real SIGINT is in tests/milp/test_solvers.py; its CLI variant
here is slow (opt-in)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: sends SIGINT to this process once the progress line first shows an incumbent, and
#: writes the moment to stderr
ON_INCUMBENT = """
import os, signal, sys, time
import stlplan.cli as cli
report = cli.ProgressLine.__call__
def call(self, elapsed, incumbent, bound, gap):
    report(self, elapsed, incumbent, bound, gap)
    if incumbent is not None and not getattr(cli, "_sent", False):
        cli._sent = True
        print(f"SIGINT-AT {time.time()!r}", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)
cli.ProgressLine.__call__ = call
sys.exit(cli.main(sys.argv[1:]))
"""

#: sends SIGINT to this process 0.5 s into the first solve
IN_SOLVE = """
import os, signal, sys, threading, time
import stlplan.cli as cli
from stlplan.milp import solvers
enter = solvers.StopOnSigint.__enter__
def armed(self):
    def fire():
        print(f"SIGINT-AT {time.time()!r}", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)
    if not getattr(solvers, "_armed", False):
        solvers._armed = True
        threading.Timer(0.5, fire).start()
    return enter(self)
solvers.StopOnSigint.__enter__ = armed
sys.exit(cli.main(sys.argv[1:]))
"""

#: seconds from the SIGINT to the end of the process (the monitor check, writing the
#: outputs and Python's exit included), with room for a loaded test machine
PROMPT = 5.0
#: the same for a command that also renders a figure after the Ctrl-C (matplotlib's
#: import and drawing took 5.25 s at load 9 on 2 cores)
PROMPT_FIGURE = 10.0


def _run(script: str, *args) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``script`` with ``args``; the result and the seconds from its SIGINT to its
    end."""
    out = subprocess.run([sys.executable, "-c", script, *map(str, args)], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    end = time.time()
    sent = [float(line.split()[1]) for line in out.stderr.splitlines()
            if line.startswith("SIGINT-AT ")]
    assert sent, f"the SIGINT was never sent:\n{out.stdout}\n{out.stderr}"
    return out, end - sent[0]


def _quiet_and_clean(out: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in out.stderr, out.stderr
    assert "CTRL-C" not in out.stdout and "Ctrl-C pressed" not in out.stdout, out.stdout


@pytest.mark.parametrize("solver", ["scip", pytest.param("highs", marks=pytest.mark.slow)])
def test_ctrl_c_during_plan_writes_the_incumbent_and_exits_130(solver, tmp_path):
    """task1 takes both solvers well over the time to the first incumbent; Ctrl-C then
    ends `plan` at once, and -o / --csv hold the incumbent with status interrupted.
    Eager avoidance: every incumbent avoids every obstacle (lazy: the next test)."""
    plan, csv = tmp_path / "p.json", tmp_path / "p.csv"
    out, took = _run(ON_INCUMBENT, "plan", "specs/task1.stl", "--solver", solver,
                     "--avoidance", "eager", "-o", plan, "--csv", csv)
    assert out.returncode == 130, out.stdout + out.stderr
    assert took < PROMPT, took
    _quiet_and_clean(out)
    assert "status     interrupted" in out.stdout
    body = json.loads(plan.read_text())
    assert body["status"] == "interrupted" and body["agents"]
    # the kept plan is re-checked by the monitor like any other
    assert "robustness" in out.stdout and body["robustness"] is not None
    assert csv.read_text().startswith("time,")
    assert "interrupted (Ctrl-C" in out.stderr


def test_ctrl_c_at_a_lazy_incumbent_keeps_only_a_plan_that_avoids_every_obstacle(tmp_path):
    """Lazy avoidance (task1's default): the first incumbent may cross an obstacle not yet
    encoded. Ctrl-C then keeps the best solution found that avoids them all, re-checked
    by the monitor, or no plan, and says why."""
    plan = tmp_path / "p.json"
    out, took = _run(ON_INCUMBENT, "plan", "specs/task1.stl", "--avoidance", "lazy",
                     "-o", plan)
    assert out.returncode == 130, out.stdout + out.stderr
    assert took < PROMPT, took
    _quiet_and_clean(out)
    if plan.exists():
        from stlplan.mission.loader import load_mission
        from stlplan.results import Plan
        m = load_mission(ROOT / "specs" / "task1.stl")
        kept = Plan.from_json(plan.read_text())
        assert kept.status == "interrupted"
        assert stlplan_robustness(m, kept) > 0 and "verdict    satisfied" in out.stdout
    else:
        assert "no plan is kept" in out.stdout and "robustness" not in out.stdout


def stlplan_robustness(m, p) -> float:
    """The monitor's robustness of ``p`` on mission ``m``, recomputed here."""
    import stlplan
    return stlplan.robustness(m.formula, p.trace(), m.regions)


@pytest.mark.slow
def test_ctrl_c_before_any_incumbent_exits_130_without_plan(tmp_path):
    """Interrupted in the first half second (no plan yet for task2): 130, no file."""
    plan = tmp_path / "p.json"
    out, took = _run(IN_SOLVE, "plan", "specs/task2.stl", "--solver", "scip", "-o", plan)
    assert out.returncode == 130, out.stdout + out.stderr
    assert took < PROMPT, took
    _quiet_and_clean(out)
    assert "status     interrupted" in out.stdout and not plan.exists()


def test_ctrl_c_while_run_plans_ends_run(tmp_path):
    """`run`: Ctrl-C during planning ends the command; nothing is tracked after it."""
    out, took = _run(IN_SOLVE, "run", "specs/task1.stl", "--plan-output", tmp_path / "p.json")
    assert out.returncode == 130, out.stdout + out.stderr
    assert took < PROMPT, took
    _quiet_and_clean(out)
    assert "updates" not in out.stdout and "nothing tracked" in out.stderr


def at_call(target: str, nth: int, mark: Path | None = None) -> str:
    """A script that runs ``stlplan`` with ``target`` ("module:function" or
    "module:Class.staticmethod") counted: as its call number ``nth`` starts, the process
    sends SIGINT to itself and writes the moment to stderr, or, given ``mark``, only
    touches that file (no output of its own: the test then signals from outside)."""
    module, _, name = target.partition(":")
    owner, _, attr = name.rpartition(".")
    act = (f"open({str(mark)!r}, 'w').close()" if mark else
           "print(f'SIGINT-AT {time.time()!r}', file=sys.stderr, flush=True); "
           "os.kill(os.getpid(), signal.SIGINT)")
    wrap = "staticmethod(counted)" if owner else "counted"
    inner = f"owner = getattr(owner, {owner!r})" if owner else ""
    return f"""
import importlib, os, signal, sys, time
import stlplan.cli as cli
owner = importlib.import_module({module!r})
{inner}
real, calls = getattr(owner, {attr!r}), [0]
def counted(*args, **kwargs):
    calls[0] += 1
    if calls[0] == {nth}:
        {act}
    return real(*args, **kwargs)
setattr(owner, {attr!r}, {wrap})
sys.exit(cli.main(sys.argv[1:]))
"""


#: the simulation's RK4 step of ``track`` / ``run``
RK4_STEP = "stlplan.control.track:rk4_step"

#: sends SIGINT to this process as solve number NTH starts (its Ctrl-C handler in
#: place), and writes how many solves were started to stderr at exit
AT_SOLVE = """
import atexit, os, signal, sys, time
import stlplan.cli as cli
from stlplan.milp import solvers
enter, count = solvers.StopOnSigint.__enter__, [0]
def counted(self):
    out = enter(self)
    count[0] += 1
    if count[0] == NTH:
        print(f"SIGINT-AT {time.time()!r}", file=sys.stderr, flush=True)
        os.kill(os.getpid(), signal.SIGINT)
    return out
solvers.StopOnSigint.__enter__ = counted
atexit.register(lambda: print(f"SOLVES {count[0]}", file=sys.stderr, flush=True))
sys.exit(cli.main(sys.argv[1:]))
"""

#: the prompt of a command that writes only its JSON after the Ctrl-C (no figure)
PROMPT_JSON = 3.0


def _planned(spec: str, tmp_path_factory):
    """(plan file, mission, plan) of ``spec`` (planned in this process, default solver)."""
    from tests.conftest import planned
    mission, p, path = planned(ROOT / spec, tmp_path_factory)
    assert p.satisfied, p.status
    return path, mission, p


@pytest.fixture(scope="module")
def reach_avoid(tmp_path_factory):
    return _planned("specs/reach_avoid.stl", tmp_path_factory)


@pytest.fixture(scope="module")
def disturbed_reach(tmp_path_factory):
    return _planned("specs/verify/disturbed_reach.stl", tmp_path_factory)


def test_ctrl_c_while_tracking_keeps_the_execution_so_far(reach_avoid, tmp_path):
    """`track` at a high simulation rate, a Ctrl-C from outside once the simulation has
    started: it stops at once, -o holds the partial execution with status interrupted
    (not judged), 130."""
    plan, ex, mark = reach_avoid[0], tmp_path / "ex.json", tmp_path / "started"
    rate = 20000
    script = at_call(RK4_STEP, 100, mark)
    proc = subprocess.Popen([sys.executable, "-c", script, "track", "specs/reach_avoid.stl",
                             "--plan", plan, "--rate", str(rate), "-o", ex], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not mark.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert mark.exists() and proc.poll() is None, "tracking ended before the SIGINT; raise --rate"
    sent = time.time()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert time.time() - sent < PROMPT_JSON
    assert proc.returncode == 130, stdout + stderr
    assert "Traceback" not in stderr and "interrupted (Ctrl-C)" in stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    body = json.loads(ex.read_text())
    times = body["agents"]["r"]["times"]
    horizon = json.loads(plan.read_text())["agents"]["r"]["times"][-1]
    assert body["status"] == "interrupted" and 1 < len(times) < horizon * rate + 1
    assert body["robustness"] is None and body["satisfied"] is None
    assert "not judged" in stdout and "satisfied" not in stdout and "VIOLATED" not in stdout


def test_interrupted_execution_is_a_prefix_of_the_full_one(disturbed_reach, tmp_path):
    """Ctrl-C as step 401 of 1000 starts: the execution written is the first 400 steps
    of the uninterrupted run (the test's own, in this process), its online bounds are
    those of the full run so far and contain the full run's final value, and nothing is
    judged: no robustness, no verdict, no "inside the tube" (issue 14)."""
    from stlplan.control.track import track
    plan, mission, p = disturbed_reach
    out = tmp_path / "ex.json"
    args = ("--plan", plan, "--tube", "0.3", "--disturbance", "0.02", "--seed", "4")
    run, took = _run(at_call(RK4_STEP, 401), "track", "specs/verify/disturbed_reach.stl",
                     *args, "-o", out)
    assert run.returncode == 130, run.stdout + run.stderr
    assert took < PROMPT_JSON, took
    _quiet_and_clean(run)
    assert run.stderr.splitlines()[-1] == (f"stlplan track: interrupted (Ctrl-C) at t = 4; "
                                           f"the execution so far is kept in {out}")
    assert "verdict    not judged: interrupted (Ctrl-C) at t = 4" in run.stdout
    assert "inside so far" in run.stdout
    body = json.loads(out.read_text())
    full = track(p, mission=mission, tube=0.3, disturbance=0.02, seed=4)
    assert not full.interrupted and full.satisfied and full.within_tube
    part = body["agents"]["r"]
    assert len(part["times"]) == 401 < len(full.trajectories[0].times)
    for j, name in enumerate(full.trajectories[0].state_names):
        assert part["states"][name] == full.trajectories[0].states[:401, j].tolist()
    assert body["status"] == "interrupted"
    assert body["robustness"] is None and body["satisfied"] is None
    assert body["online_robustness"] is None and body["within_tube"] is None
    k = len(body["online"]["times"])
    assert body["online"]["times"] == full.monitor_times[:k].tolist() and k == 9  # t <= 4
    lo, hi = float(body["online"]["lower"][-1]), float(body["online"]["upper"][-1])  # or "inf"
    assert (lo, hi) == (full.lower[k - 1], full.upper[k - 1])
    assert lo <= full.online_robustness <= hi
    assert any("not judged" in n for n in body["notes"])


@pytest.mark.slow
def test_ctrl_c_while_run_tracks_writes_execution_and_figure(tmp_path):
    """`run`: a Ctrl-C during the simulation (after planning) still writes -o and --plot,
    and exits 130 with one line on stderr."""
    out, png = tmp_path / "ex.json", tmp_path / "ex.png"
    run, took = _run(at_call(RK4_STEP, 300), "run", "specs/verify/disturbed_reach.stl",
                     "-o", out, "--plot", png)
    assert run.returncode == 130, run.stdout + run.stderr
    assert took < PROMPT_FIGURE, took
    _quiet_and_clean(run)
    assert "plan       milp: optimal" in run.stdout
    assert [line for line in run.stderr.splitlines() if not line.startswith("SIGINT-AT")] == [
        f"stlplan run: interrupted (Ctrl-C) at t = 2.99; the execution so far is kept in {out}"]
    body = json.loads(out.read_text())
    assert body["status"] == "interrupted" and len(body["agents"]["r"]["times"]) == 300
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_ctrl_c_during_a_replan_ends_the_tracking(reach_avoid, tmp_path):
    """An alarm at t = 0 replans at t = 1 (tests/control/test_track.py); a Ctrl-C during
    that replan's solve stops the tracking there instead of following the interrupted
    plan: the execution ends at t = 1, status interrupted, 130."""
    plan, out = reach_avoid[0], tmp_path / "ex.json"
    run, took = _run(AT_SOLVE.replace("NTH", "1"), "track", "specs/reach_avoid.stl", "--plan",
                     plan, "--alarm", "10", "--replan", "-o", out)
    assert run.returncode == 130, run.stdout + run.stderr
    assert took < PROMPT_JSON, took
    _quiet_and_clean(run)
    body = json.loads(out.read_text())
    assert body["status"] == "interrupted" and body["agents"]["r"]["times"][-1] == 1.0
    assert {"time": 1.0, "agent": "*", "what": "replan interrupted (Ctrl-C)"} in body["events"]
    assert "replan at t=1 interrupted (Ctrl-C) during its solve" in body["notes"]
    assert "SOLVES 1" in run.stderr


def test_ctrl_c_during_the_diagnosis_stops_it(tmp_path):
    """specs/conflict.stl is infeasible (the first solve, then the exact check's);
    its diagnosis runs four more. A Ctrl-C in the first of them ends the diagnosis: no
    other solve, a note says so, and the proved infeasibility is still reported (exit
    1)."""
    out = tmp_path / "p.json"
    run, took = _run(AT_SOLVE.replace("NTH", "3"), "plan", "specs/conflict.stl", "-o", out)
    assert run.returncode == 1, run.stdout + run.stderr
    assert took < PROMPT, took
    _quiet_and_clean(run)
    assert "status     infeasible" in run.stdout
    assert "diagnosis interrupted (Ctrl-C): no further solve was run" in run.stderr
    assert "SOLVES 3" in run.stderr
    assert "would not help" not in run.stderr


def test_ctrl_c_during_the_exact_check_is_not_a_verdict(tmp_path):
    """The plan model of specs/conflict.stl is infeasible; a Ctrl-C in the exact check
    (the second solve) leaves it unproved: interrupted, exit 130, never infeasible."""
    out = tmp_path / "p.json"
    run, took = _run(AT_SOLVE.replace("NTH", "2"), "plan", "specs/conflict.stl", "-o", out)
    assert run.returncode == 130, run.stdout + run.stderr
    assert took < PROMPT, took
    _quiet_and_clean(run)
    assert "status     interrupted" in run.stdout and "infeasible" not in run.stdout
    assert "was not decided" in run.stdout and "SOLVES 2" in run.stderr


def test_ctrl_c_during_a_formation_run_keeps_the_run_so_far(tmp_path):
    """`formation`: Ctrl-C mid-run ends it at once; -o holds the steps simulated, marked
    interrupted and not judged; exit 130."""
    out = tmp_path / "run.json"
    step = at_call("stlplan.dynamics.vehicles:SingleIntegrator.flow", 200)
    run, took = _run(step, "formation", "specs/formation_line.stl", "--rate", "20", "-o", out)
    assert run.returncode == 130, run.stdout + run.stderr
    assert took < PROMPT_JSON, took
    _quiet_and_clean(run)
    assert "verdict    interrupted" in run.stdout and "satisfied" not in run.stdout
    body = json.loads(out.read_text())
    assert body["status"] == "interrupted" and body["verdict"] == "interrupted"
    assert 1 < len(body["times"]) < 40 * 20 + 1        # stopped before the 40 s horizon
