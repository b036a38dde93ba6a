"""Start-up time of the command (issue 20): ``stlplan --help`` and ``stlplan check``,
wall time of a fresh process (best of N), and which heavy modules each imports.

    python benchmarks/bench_startup.py [--repeat 7]

Targets: --help < 0.1 s, check < 0.15 s, neither imports scipy, networkx, matplotlib,
jsonschema, dask or a solver (tests/test_packaging.py checks the imports). The column
"needs" lists the libraries the mission loader itself imports (numpy, shapely, lark): their
import time is most of ``check``'s. The machine is shared: compare each command with the
bare interpreter of the same run (``x floor``). The first run after a grammar change
rebuilds lark's cached tables (not timed: one warm-up run first).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("scipy", "networkx", "matplotlib", "pyscipopt", "highspy", "casadi", "cvxpy",
         "distributed", "dask", "jsonschema")
NEEDED = ("numpy", "shapely", "lark")
PROBE = ("import sys, runpy; sys.argv = ['stlplan', *{argv!r}]\n"
         "try:\n    runpy.run_module('stlplan', run_name='__main__')\n"
         "except SystemExit:\n    pass\n"
         "print('HEAVY', [m for m in {heavy!r} if m in sys.modules], file=sys.stderr)\n"
         "print('NEEDED', [m for m in {needed!r} if m in sys.modules], file=sys.stderr)")


def _time(argv: list[str], repeat: int) -> tuple[float, str, str]:
    cmd = [sys.executable, "-m", "stlplan", *argv]
    subprocess.run(cmd, cwd=ROOT, capture_output=True)            # warm the caches
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    probe = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv, heavy=HEAVY,
                                                               needed=NEEDED)],
                           cwd=ROOT, capture_output=True, text=True)

    def line(tag: str) -> str:
        found = (x for x in probe.stderr.splitlines() if x.startswith(tag + " "))
        return next(found, f"{tag} ?").removeprefix(tag + " ")
    return best, line("HEAVY"), line("NEEDED")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    t_python = min(_run_python() for _ in range(args.repeat))
    print(f"{'command':34} {'best wall s':>11} {'x floor':>7}  heavy imported  needs")
    print(f"{'python -c pass (the floor)':34} {t_python:11.3f} {1:7.2f}")
    for argv in (["--help"], ["check", "specs/task1.stl"]):
        t, heavy, needed = _time(argv, args.repeat)
        print(f"{'stlplan ' + ' '.join(argv):34} {t:11.3f} {t / t_python:7.2f}  "
              f"{heavy:14}  {needed}")


def _run_python() -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "pass"], capture_output=True)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
