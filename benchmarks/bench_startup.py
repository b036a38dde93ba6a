"""Start-up time of the command (issue 20): ``stlplan --help`` and ``stlplan check``,
wall time of a fresh process (best of N), and which heavy modules each imports.

    python benchmarks/bench_startup.py [--repeat 7]

Targets: --help < 0.1 s, check < 0.15 s, neither imports scipy, networkx, matplotlib or a
solver. The first run after a grammar change rebuilds lark's cached tables (not timed:
one warm-up run first).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("scipy", "networkx", "matplotlib", "pyscipopt", "highspy", "casadi", "cvxpy",
         "distributed")
PROBE = ("import sys, runpy; sys.argv = ['stlplan', *{argv!r}]\n"
         "try:\n    runpy.run_module('stlplan', run_name='__main__')\n"
         "except SystemExit:\n    pass\n"
         "print('HEAVY', [m for m in {heavy!r} if m in sys.modules], file=sys.stderr)")


def _time(argv: list[str], repeat: int) -> tuple[float, list[str]]:
    cmd = [sys.executable, "-m", "stlplan", *argv]
    subprocess.run(cmd, cwd=ROOT, capture_output=True)            # warm the caches
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    probe = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv, heavy=HEAVY)],
                           cwd=ROOT, capture_output=True, text=True)
    heavy = next((line for line in probe.stderr.splitlines() if line.startswith("HEAVY")),
                 "HEAVY ?")
    return best, heavy.removeprefix("HEAVY ")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    t_python = min(_run_python() for _ in range(args.repeat))
    print(f"{'command':34} {'best wall s':>11}  heavy modules imported")
    print(f"{'python -c pass (the floor)':34} {t_python:11.3f}")
    for argv in (["--help"], ["check", "specs/task1.stl"]):
        t, heavy = _time(argv, args.repeat)
        print(f"{'stlplan ' + ' '.join(argv):34} {t:11.3f}  {heavy}")


def _run_python() -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], capture_output=True)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
