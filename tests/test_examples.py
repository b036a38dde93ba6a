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
