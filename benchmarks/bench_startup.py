"""Start-up time of the command (issue 20): ``stlplan --help`` and ``stlplan check``,
wall time of a fresh process (best of N), and which heavy modules each imports.

    python benchmarks/bench_startup.py [--repeat 7] [--beside OTHER_CHECKOUT] [--parts]

``--beside DIR`` times the same commands in another checkout of the repository (its
``stlplan`` package, run as ``python -m stlplan`` from DIR), interleaved with this one in
the same run: before and after a change. ``--parts`` splits ``check`` into its steps in
one process (best of 3): the libraries, stlplan's modules, lark's tables from its cache,
the first parse, the rest.

Targets: --help < 0.1 s, check < 0.15 s, neither imports scipy, networkx, matplotlib,
jsonschema, dask or a solver (tests/test_packaging.py checks the imports). The column
"needs" lists the libraries the mission loader itself imports (numpy, shapely, lark):
the row "python -c 'import numpy, shapely, lark'" is what they cost alone, the floor
of ``check`` short of a loader without them. The machine is shared: compare each command
with the bare interpreter of the same run (``x floor``); the load average is printed
before and after. The children may write bytecode (``PYTHONDONTWRITEBYTECODE`` is
dropped), as a user's runs do; the warm-up run of each command writes it, and rebuilds
lark's cached tables after a grammar change (neither is timed).
"""

from __future__ import annotations

import argparse
import os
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
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _imports(argv: list[str]) -> tuple[str, str]:
    """The heavy and the needed libraries ``stlplan ARGV`` has imported when it ends."""
    probe = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv, heavy=HEAVY,
                                                               needed=NEEDED)],
                           cwd=ROOT, env=ENV, capture_output=True, text=True)

    def line(tag: str) -> str:
        found = (x for x in probe.stderr.splitlines() if x.startswith(tag + " "))
        return next(found, f"{tag} ?").removeprefix(tag + " ")
    return line("HEAVY"), line("NEEDED")


#: the commands timed, as ``python -m stlplan ARGV``
COMMANDS = (["--help"], ["check", "specs/task1.stl"], ["fmt", "--formula", "F[0,2] x >= 1"])

#: ``check`` step by step in one process (``--parts``)
PARTS = """
import contextlib, io, time
t0 = time.perf_counter()
import numpy, shapely, shapely.validation, shapely.affinity, lark, lark.visitors
t1 = time.perf_counter()
import stlplan.cli, stlplan.io, stlplan.logic.horizon_cut, stlplan.mission.loader
import stlplan.mission.overrides, stlplan.mission.printer
t2 = time.perf_counter()
from stlplan.grammars_loader import parser
mission = parser("mission", "start")
t3 = time.perf_counter()
text = open("specs/task1.stl").read()
mission.parse(text)
t4 = time.perf_counter()
mission.parse(text)
t5 = time.perf_counter()
with contextlib.redirect_stdout(io.StringIO()):
    stlplan.cli.main(["check", "specs/task1.stl"])
t6 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)
"""
PART_NAMES = ("numpy, shapely, lark imported", "stlplan's modules imported",
              "lark's tables from its cache", "first parse of task1", "second parse",
              "check, everything loaded")


def _parts() -> None:
    runs = [[float(x) for x in subprocess.run([sys.executable, "-c", PARTS], cwd=ROOT,
                                               env=ENV, capture_output=True, text=True,
                                               check=True).stdout.split()]
            for _ in range(3)]
    for name, times in zip(PART_NAMES, zip(*runs, strict=True), strict=True):
        print(f"  {name:40} {min(times):7.3f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--beside", type=Path, metavar="DIR",
                    help="another checkout, timed in the same run")
    ap.add_argument("--parts", action="store_true", help="check, step by step")
    args = ap.parse_args()
    print("load average at the start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    trees = [("", ROOT)] + ([(f" ({args.beside})", args.beside)] if args.beside else [])
    cases = {"python -c pass (the floor)": ([sys.executable, "-c", "pass"], ROOT),
             f"python -c {'import ' + ', '.join(NEEDED)!r}":
                 ([sys.executable, "-c", "import " + ", ".join(NEEDED)], ROOT)}
    for label, tree in trees:
        for argv in COMMANDS:
            cases[f"stlplan {' '.join(argv)}{label}"] = (
                [sys.executable, "-m", "stlplan", *argv], tree)
    best = _interleaved(cases, args.repeat)
    floor = best["python -c pass (the floor)"]
    print(f"{'command':48} {'best wall s':>11} {'x floor':>7}  heavy imported  needs")
    probed = {f"stlplan {' '.join(argv)}": argv for argv in COMMANDS}
    for name, t in best.items():
        extra = "  {:14}  {}".format(*_imports(probed[name])) if name in probed else ""
        print(f"{name:48} {t:11.3f} {t / floor:7.2f}{extra}")
    if args.parts:
        print("check, step by step (one process, best of 3):")
        _parts()
    print("load average at the end:   {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


def _interleaved(cases: dict[str, tuple[list[str], Path]], repeat: int) -> dict[str, float]:
    """The best wall time of each case over ``repeat`` rounds, each round running every
    case once (so that a change of load hits all alike), after one warm-up round."""
    best = dict.fromkeys(cases, float("inf"))
    for round_ in range(repeat + 1):
        for name, (cmd, cwd) in cases.items():
            t0 = time.perf_counter()
            subprocess.run(cmd, cwd=cwd, env=ENV, capture_output=True)
            if round_:
                best[name] = min(best[name], time.perf_counter() - t0)
    return best


if __name__ == "__main__":
    main()
