"""Start-up of the ``stlplan`` command (issue 20): ``main`` builds only the parser of the
command it runs (``stlplan.cli.build_parser(only=...)``) and lists the others from
``COMMAND_HELP``; these tests hold that lazy parser to the full one (help text, every
argument's definition, errors), and the lazy imports to an eager run.
(Which modules each start imports: tests/test_packaging.py.)"""

from __future__ import annotations

import argparse
import importlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from stlplan import cli

REPO = Path(__file__).resolve().parents[1]


def _commands(ap: argparse.ArgumentParser) -> argparse._SubParsersAction:
    return next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))


def _listing(sub: argparse._SubParsersAction) -> list[tuple[str, str]]:
    """The (name, one-line help) of each command, as the top-level --help lists them."""
    return [(a.dest, a.help) for a in sub._choices_actions]


def _definition(p: argparse.ArgumentParser) -> list:
    """Everything argparse parses with: each argument's fields (types by name: a
    ``cli_types`` factory makes a new function at each call) and the set defaults."""
    fields = ("option_strings", "dest", "nargs", "const", "default", "choices", "required",
              "help", "metavar")
    args = [(type(a).__name__, getattr(a.type, "__name__", a.type),
             *(getattr(a, f) for f in fields)) for a in p._actions]
    groups = [[a.dest for a in g._group_actions] for g in p._mutually_exclusive_groups]
    return [args, groups, p._defaults, p.description, p.epilog, p.prog]


def test_listed_help_is_what_each_module_registers():
    """``COMMAND_HELP`` (what ``stlplan --help`` shows without importing the modules)
    names each module's commands with their own help, in order; every module is listed
    (an unlisted one is imported on every start)."""
    assert set(cli.COMMAND_HELP) == set(cli.COMMAND_MODULES)
    for module in cli.COMMAND_MODULES:
        sub = cli.Parser(prog="stlplan").add_subparsers()
        importlib.import_module(module).register(sub)
        assert _listing(sub) == list(cli.COMMAND_HELP[module].items()), module


def test_each_lazy_parser_is_the_full_one():
    """For every command, the parser built for it alone has the same top-level listing
    and the same definition of that command (and of the commands its module adds)."""
    full = cli.build_parser()
    full_sub = _commands(full)
    assert _listing(_commands(cli.build_parser(only=()))) == _listing(full_sub)
    for name, p in full_sub.choices.items():
        lazy = cli.build_parser(only=(name,))
        assert lazy.format_help() == full.format_help()
        assert _definition(_commands(lazy).choices[name]) == _definition(p), name
        assert _commands(lazy).choices[name].format_help() == p.format_help(), name
        assert callable(p.get_default("run")), name
        assert _commands(cli._parser_for([name, "x"])).choices[name] is not None, name


def test_main_prints_the_full_parsers_help_and_errors(capsys):
    """What a user sees: ``stlplan --help``, ``stlplan CMD --help`` and the usage errors
    through ``main`` are the full parser's, byte for byte."""
    full = cli.build_parser()
    assert cli.main(["--help"]) == 0
    assert capsys.readouterr().out == full.format_help()
    for name, p in _commands(full).choices.items():
        assert cli.main([name, "--help"]) == 0
        assert capsys.readouterr().out == p.format_help(), name
    for argv in (["nosuch"], [], ["check"], ["--version", "x"], ["plan", "--gap", "x"]):
        code = cli.main(argv)
        lazy_err = capsys.readouterr().err
        with pytest.raises(SystemExit) as exc:
            cli.build_parser().parse_args(argv)
        assert (code, lazy_err) == (exc.value.code, capsys.readouterr().err), argv


@pytest.mark.parametrize("columns", [None, "100", "37", "0", "-3", "wide"])
def test_terminal_columns_is_shutils(monkeypatch, columns):
    """The help width without shutil is shutil's (``$COLUMNS`` set or not, valid or not;
    stdout is not a terminal under pytest, and is one when run by hand)."""
    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    assert cli.terminal_columns() == shutil.get_terminal_size().columns


#: runs ``stlplan check`` on each mission given, in one process, and prints a JSON list of
#: (stdout, stderr, exit code); with "eager", first imports every module of the package
_CHECK_ALL = """
import contextlib, io, json, pkgutil, importlib, sys, warnings
from stlplan.cli import main
if sys.argv[1] == "eager":
    import stlplan
    warnings.simplefilter("ignore")
    for m in pkgutil.walk_packages(stlplan.__path__, "stlplan."):
        if not m.name.endswith(("__main__", ".preload")):
            importlib.import_module(m.name)
rows = []
for spec in sys.argv[2:]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["check", spec])
    rows.append((out.getvalue(), err.getvalue(), code))
print(json.dumps(rows))
"""


def test_check_prints_the_same_whatever_was_imported():
    """``stlplan check`` of every shipped mission (valid and invalid) prints the same
    lines and exits the same way in a fresh process (the lazy imports: no monitor, no
    command module) as after importing every module of the package: no registry or
    default depends on a module that check no longer loads."""
    specs = sorted(map(str, [*REPO.glob("specs/*.stl"), *REPO.glob("specs/invalid/*.stl")]))
    assert len(specs) > 40

    def run(mode: str) -> list:
        r = subprocess.run([sys.executable, "-c", _CHECK_ALL, mode, *specs], cwd=REPO,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)
    lazy, eager = run("lazy"), run("eager")
    assert lazy == eager
    assert {code for _, _, code in lazy} == {0, 2}       # the invalid ones are refused
