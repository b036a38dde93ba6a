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
    ends `plan` at once, and -o / --csv hold the incumbent with status interrupted."""
    plan, csv = tmp_path / "p.json", tmp_path / "p.csv"
    out, took = _run(ON_INCUMBENT, "plan", "specs/task1.stl", "--solver", solver,
                     "-o", plan, "--csv", csv)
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


def test_ctrl_c_while_tracking_ends_track(tmp_path):
    """`track` at a high simulation rate: Ctrl-C stops the simulation at once, 130."""
    plan = tmp_path / "p.json"
    made = subprocess.run([sys.executable, "-m", "stlplan", "plan", "specs/reach_avoid.stl",
                           "--quiet", "-o", plan], cwd=ROOT, capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    proc = subprocess.Popen([sys.executable, "-m", "stlplan", "track", plan, "--rate", "20000",
                             "--spec", "specs/reach_avoid.stl"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.5)
    assert proc.poll() is None, "tracking ended before the SIGINT; raise --rate"
    sent = time.time()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert time.time() - sent < PROMPT
    assert proc.returncode == 130, stdout + stderr
    assert "Traceback" not in stderr and "interrupted (Ctrl-C)" in stderr
