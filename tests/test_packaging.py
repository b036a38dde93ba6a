"""The wheel carries the grammars, so a non-editable install works outside the tree.
(.ci/run goes further: it installs the wheel into a fresh venv and runs `stlplan check`.)"""

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_wheel_ships_grammars_and_console_script(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "-w", str(tmp_path), str(ROOT)], check=True, timeout=300)
    (wheel,) = tmp_path.glob("stlplan-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "stlplan/grammars/formula.lark" in names
    assert "stlplan/grammars/mission.lark" in names
    assert "stlplan/py.typed" in names
    # the JSON Schema files the readers validate against (stlplan.io.read_json)
    for schema in (ROOT / "stlplan" / "schemas").glob("*.json"):
        assert f"stlplan/schemas/{schema.name}" in names
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "stlplan = stlplan.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()
    # every package of the source tree ships (stlplan.milp was once left out)
    for init in (ROOT / "stlplan").rglob("__init__.py"):
        assert init.relative_to(ROOT).as_posix() in names


def test_runs_from_the_source_tree_without_installing(tmp_path):
    """``python -m stlplan`` from a checkout that is not installed (issue 20): ``-S`` skips
    the site hooks, so the editable install's finder (which maps ``stlplan.grammars``)
    is not there; the grammars must be found in the tree's ``grammars/`` folder."""
    repo = ROOT
    env = {"PYTHONPATH": os.pathsep.join([str(repo), sysconfig.get_paths()["purelib"]]),
           "PATH": os.environ.get("PATH", "")}
    r = subprocess.run([sys.executable, "-S", "-m", "stlplan", "check",
                        str(repo / "specs" / "task1.stl")], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "valid" in r.stdout


def test_api_names_are_the_functions_whatever_was_imported_first():
    """``stlplan.robustness`` is the function even when the submodule of the same name
    (``stlplan.logic.robustness``) was imported first (a lazy ``stlplan.logic`` once
    handed out the module instead)."""
    code = ("import stlplan.logic.robustness, stlplan, stlplan.logic; "
            "assert callable(stlplan.robustness), stlplan.robustness; "
            "assert callable(stlplan.logic.robustness), stlplan.logic.robustness")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr


#: what ``stlplan --help`` and ``stlplan check`` must not import (issue 20: start-up
#: time; benchmarks/bench_startup.py measures it)
HEAVY = ("scipy", "networkx", "pyscipopt", "highspy", "casadi", "dask", "distributed",
         "cvxpy", "matplotlib", "jsonschema")

#: runs ``stlplan ARGV`` and prints the modules then loaded (``sys.modules`` after the
#: command returned), one a line
_PROBE = ("import sys, runpy, io, contextlib\n"
          "sys.argv = ['stlplan', *sys.argv[1:]]\n"
          "try:\n"
          "    with contextlib.redirect_stdout(io.StringIO()):\n"
          "        runpy.run_module('stlplan', run_name='__main__')\n"
          "except SystemExit as exc:\n"
          "    assert exc.code == 0, exc.code\n"
          "print('\\n'.join(sys.modules))\n")


def _imported(argv: list[str]) -> set[str]:
    """The modules a fresh interpreter has loaded after ``stlplan ARGV`` (exit 0)."""
    r = subprocess.run([sys.executable, "-c", _PROBE, *argv], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return set(r.stdout.split())


def test_help_and_check_do_not_import_solvers_or_heavy_libraries():
    for argv in (["--help"], ["check", str(ROOT / "specs" / "task1.stl")],
                 ["check", str(ROOT / "specs" / "formation_line.stl")]):
        loaded = {m.split(".")[0] for m in _imported(argv)}
        assert loaded.isdisjoint(HEAVY), (argv, sorted(loaded & set(HEAVY)))


def test_each_start_imports_only_what_its_command_needs():
    """Start-up (issue 20): ``--help`` lists the commands without importing their modules
    or building their arguments, nor the errors' dataclasses (``dataclasses`` imports
    ``inspect``), nor shutil (argparse's terminal width: ``cli.terminal_columns``);
    ``check`` loads no monitor and no other command's module; ``fmt --formula`` not
    numpy (the formula needs no geometry)."""
    from stlplan.cli import COMMAND_MODULES
    commands = {*COMMAND_MODULES, "stlplan.cli_args", "stlplan.backends"}
    monitors = {f"stlplan.logic.{m}" for m in ("online", "streaming", "robustness",
                                               "trace", "windows", "explain")}
    for argv, kept_out in (
            (["--help"], commands | {"stlplan.errors", "dataclasses", "shutil", "lark"}),
            (["check", str(ROOT / "specs" / "task1.stl")], set(COMMAND_MODULES) | monitors),
            (["fmt", "--formula", "F[0, 2] x >= 1"], {"numpy", "shapely"} | monitors)):
        loaded = _imported(argv)
        assert not loaded & kept_out, (argv, sorted(loaded & kept_out))
