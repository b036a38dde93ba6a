"""Every script in examples/ runs, and says what it claims."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_monitor_trace_example_satisfies_task1(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "monitor_trace.py")],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "satisfied" in out.stdout and "violated" not in out.stdout
    assert "critical: in(quad, cart)" in out.stdout


def test_plan_track_verify_example_runs_the_pipeline(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "plan_track_verify.py")],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("plan:    optimal")
    assert lines[1].startswith("track:") and lines[1].endswith("satisfied")
    assert lines[2].startswith("verify:  safe")
