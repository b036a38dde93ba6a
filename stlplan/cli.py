"""The ``stlplan`` command.

Exit codes (docs/design.md, ``stlplan.status``): 0 satisfied / ok, 1 violated or
infeasible, 2 bad input or usage, 3 undetermined (gave up with the best result kept),
130 interrupted, 70 internal error (a bug).
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import warnings
from collections.abc import Callable, Collection, Sequence

from stlplan import cli_types as T
from stlplan.status import (EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_NO, EXIT_OK, EXIT_UNKNOWN,
                            EXIT_USAGE, Status)


def _num(v: float | None) -> str:
    """Print a number as the summaries do (6 significant digits); None (not known): "-"."""
    if v is None:
        return "-"
    return "inf" if v == math.inf else "-inf" if v == -math.inf else f"{v:.6g}"


def _percent(gap: float | None) -> str:
    """Print a relative optimality gap as the progress line and the summary both do."""
    if gap is None:
        return "-"
    return "inf" if gap == math.inf else f"{100 * gap:.2f}%"


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--dialect", choices=["STL", "MTL", "MITL"], default=None,
                   help="formula dialect (default: the mission's, else STL)")


def terminal_columns() -> int:
    """Return the terminal's width, as ``shutil.get_terminal_size`` finds it.

    $COLUMNS if a positive number, else the width of the terminal on stdout, else 80,
    without importing shutil (and its compression modules: 4 ms of each start).

    Returns
    -------
    int
        The width, in characters (> 0).
    """
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns > 0:
        return columns
    if sys.__stdout__ is None:              # no standard output (pythonw, a daemon)
        return 80
    try:
        return os.get_terminal_size(sys.__stdout__.fileno()).columns or 80
    except (ValueError, OSError):
        return 80


class Formatter(argparse.HelpFormatter):
    """Lay out help as argparse does, with its default width (the terminal's less 2).

    The width is found by ``terminal_columns``: argparse makes a formatter for every
    argument it adds.
    """

    def __init__(self, prog: str, indent_increment: int = 2, max_help_position: int = 24,
                 width: int | None = None):
        super().__init__(prog, indent_increment, max_help_position,
                         terminal_columns() - 2 if width is None else width)


class Parser(argparse.ArgumentParser):
    """Parse arguments as argparse does, with a one-paragraph error.

    The error names the command, the option and what was expected, and where the usage
    is (exit 2).
    """

    def __init__(self, *args, **kwargs) -> None:     # (no typing import: start-up time)
        kwargs.setdefault("formatter_class", Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        """Print ``message`` and where the usage is on stderr, and exit 2.

        Parameters
        ----------
        message : str
            argparse's message: the option and what was expected.
        """
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n  (usage: {self.prog} --help)\n")


def build_parser(only: Collection[str] | None = None) -> argparse.ArgumentParser:
    """Build the ``stlplan`` argument parser.

    Every command with all its arguments (``only`` None), or only the commands in
    ``only`` built (with any other command their module registers), the rest listed by
    name and one-line help (``main``'s start-up: ``stlplan --help`` lists the commands
    without importing their modules, ``stlplan CMD`` builds CMD alone). A built command
    parses the same either way: argparse hands the words after the command to that
    command's parser alone.

    Parameters
    ----------
    only : Collection of str or None, optional
        The commands to build; None: all of them.

    Returns
    -------
    argparse.ArgumentParser
        The parser; each built command sets ``run``, the function that runs it.
    """
    ap = Parser(prog="stlplan", description="Plans that provably satisfy "
                                 "timed temporal logic missions (STL, MTL, MITL).")
    from stlplan import __version__
    ap.add_argument("--version", action="version", version=f"stlplan {__version__}")
    # prog given: argparse would otherwise lay out a usage line to find it
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND", prog="stlplan",
                            action=Commands)
    assert isinstance(sub, Commands)        # typeshed types the result as the default action
    for name, (help_, add_arguments) in BUILTIN_COMMANDS.items():
        if only is None or name in only:
            add_arguments(sub.add_parser(name, help=help_))
        else:
            sub.list_only(name, help_)
    # Commands that live with their package: each module has a cheap-to-import
    # ``register(sub)`` that adds its subparser and sets ``run``.
    for module in COMMAND_MODULES:
        listed = COMMAND_HELP.get(module)
        if only is None or listed is None or not set(listed).isdisjoint(only):
            importlib.import_module(module).register(sub)
        else:
            for name, help_ in listed.items():
                sub.list_only(name, help_)
    return ap


class Commands(argparse._SubParsersAction):
    """Hold argparse's sub-commands, of which some may be only listed.

    A listed-only command has its name and help shown by ``--help`` and is accepted as a
    choice, but no parser is made (an ArgumentParser costs 0.5 ms, most of it gettext
    looking for translations). ``main`` builds the command it runs (``_parser_for``);
    parsing a listed-only one is a bug.
    """

    def list_only(self, name: str, help: str) -> None:
        """List command ``name`` with its one-line ``help``, without a parser.

        Parameters
        ----------
        name : str
            The command's name.
        help : str
            Its one-line help, as ``--help`` shows it.
        """
        self._choices_actions.append(self._ChoicesPseudoAction(name, (), help))
        self._name_parser_map[name] = None


def _parser_for(argv: Sequence[str]) -> argparse.ArgumentParser:
    """Return the parser ``main`` needs for ``argv``.

    Its command word (the first word not starting with '-': the top-level options take
    no value) built alone when it is listed in ``BUILTIN_COMMANDS`` or ``COMMAND_HELP``,
    else every command (an unlisted module's command, or a word that is no command,
    which argparse's error answers with the list of all).
    """
    command = next((w for w in argv if not w.startswith("-")), None)
    if command is None:
        return build_parser(only=())
    listed = {*BUILTIN_COMMANDS, *(n for names in COMMAND_HELP.values() for n in names)}
    return build_parser(only=(command,) if command in listed else None)


def _check_arguments(p: argparse.ArgumentParser) -> None:
    from stlplan.mission.overrides import add_set_argument
    p.add_argument("spec", type=T.input_path, help="mission file (*.stl)")
    add_set_argument(p)
    p.set_defaults(run=cmd_check)


def _fmt_arguments(p: argparse.ArgumentParser) -> None:
    from stlplan.mission.overrides import add_set_argument
    p.add_argument("spec", nargs="?", type=T.input_path, help="mission file (*.stl)")
    p.add_argument("--formula", help="a formula instead of a mission file")
    p.add_argument("--nnf", action="store_true", help="print formulas in negation normal form")
    p.add_argument("-o", "--output", type=T.output_path,
                   help="write to this file (atomically) instead of stdout")
    _common(p)
    add_set_argument(p)
    p.set_defaults(run=cmd_fmt)


def _monitor_arguments(p: argparse.ArgumentParser) -> None:
    p.description = ("Robustness at t = 0 and the verdict of a formula on a trace. "
                     "Exit 0 satisfied, 1 violated, 3 unknown, 2 bad input.")
    p.add_argument("paths", nargs="+", metavar="PATH", type=T.input_path,
                   help="SPEC.stl TRACE (CSV, - for stdin, or a plan/execution JSON); "
                        "with --formula, [SPEC.stl] TRACE (the mission supplying regions "
                        "and agents)")
    p.add_argument("--formula", help="the formula (else the mission's requirements)")
    p.add_argument("--spec", type=T.input_path, help=argparse.SUPPRESS)   # old spelling
    p.add_argument("--policy", choices=["strict", "weak", "strong"], default="strict",
                   help="end of trace: strict (error if too short), weak (optimistic bound), "
                        "strong (pessimistic bound); weak/strong also print both bounds")
    p.add_argument("--tolerance", type=T.TOLERANCE, default=1e-9,
                   help="warn when |robustness| <= this (a verdict on the boundary)")
    p.add_argument("--explain", action="store_true",
                   help="name the atom and time that attain the robustness")
    p.add_argument("--online", action="store_true",
                   help="stream the trace (TRACE may be - for stdin) through the streaming "
                        "monitor: the verdict as soon as it is final, the first violation")
    p.add_argument("--stop-on-violation", action="store_true",
                   help="with --online: stop at the first sample whose robustness is final "
                        "and not positive (exit 1)")
    p.add_argument("-o", "--output", metavar="REPORT.json", type=T.output_path,
                   help="write the verdict, robustness and bounds as JSON")
    p.add_argument("--signal", metavar="OUT.csv", type=T.output_path,
                   help="write the robustness signal")
    p.add_argument("--plot", metavar="OUT.png", type=T.output_path,
                   help="plot the signals and the robustness")
    _common(p)
    p.set_defaults(run=cmd_monitor)


def _plan_arguments(p: argparse.ArgumentParser) -> None:
    from stlplan.cli_args import Refused, add_plan_options
    from stlplan.mission.overrides import add_set_argument
    p.description = ("Plan a mission. Exit 0 satisfied plan, 1 no plan exists within "
                     "the horizon (proved infeasible), 3 solver gave up (the best plan "
                     "found, if any, is still written), 2 bad input.")
    p.add_argument("spec", type=T.input_path, help="mission file (*.stl)")
    add_set_argument(p)
    add_plan_options(p)
    p.add_argument("--seed", action=Refused, why="plan has no random disturbances: the "
                   "MILP solver's seed is --solver-seed (--seed is the disturbance seed of "
                   "track, run, coordinate, ...)")
    p.add_argument("--stats", action="store_true",
                   help="print the backend's sizes and times")
    p.add_argument("-o", "--output", metavar="PLAN.json", type=T.output_path,
                   help="write the plan as JSON")
    p.add_argument("--csv", metavar="TRAJ.csv", type=T.output_path,
                   help="write the trajectories as CSV")
    p.add_argument("--plot", metavar="PLAN.png", type=T.output_path,
                   help="draw the workspace and trajectories")
    p.add_argument("--plot-time", metavar="TIME.png", type=T.output_path,
                   help="draw each signal against time, the formula's windows shaded")
    p.add_argument("--plot-control-points", metavar="CTRL.png", type=T.output_path,
                   help="bernstein backend: draw the curves, their control polygons and "
                        "the certified clearances")
    p.set_defaults(run=cmd_plan)


def _doctor_arguments(p: argparse.ArgumentParser) -> None:
    p.set_defaults(run=cmd_doctor)


#: the commands of this module: one-line help, and the function adding the arguments
BUILTIN_COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None]]] = {
    "check": ("parse and validate a mission file, print its summary", _check_arguments),
    "fmt": ("print the canonical form of a mission or formula", _fmt_arguments),
    "monitor": ("robustness and verdict of a trace (CSV)", _monitor_arguments),
    "plan": ("plan a mission; the plan is re-checked by the monitor", _plan_arguments),
    "doctor": ("which solvers and backends are usable here", _doctor_arguments),
}


COMMAND_MODULES: tuple[str, ...] = (
    "stlplan.automata.command",
    "stlplan.verify.command",
    "stlplan.control.coordination_command",
    "stlplan.control.formation_command",
    "stlplan.control.follow_command",
    "stlplan.control.command",
    "stlplan.campaign.falsify_command",
    "stlplan.campaign.command",
)

#: the commands each module of ``COMMAND_MODULES`` registers, with their one-line help,
#: so that ``stlplan --help`` lists them without importing the modules (start-up time,
#: issue 20; tests/test_startup.py checks this against what ``register`` adds). A module
#: missing here still works: it is imported and registered on every start.
COMMAND_HELP: dict[str, dict[str, str]] = {
    "stlplan.automata.command": {
        "automaton": "translate a MITL formula into timed automata (UPPAAL, Graphviz)"},
    "stlplan.verify.command": {
        "verify": "reachable tubes around a plan: safe under uncertainty?",
        "control-sets": "ellipsoidal collision-avoidance control sets for two vehicles "
                        "(cvxpy), re-checked by the tube checker"},
    "stlplan.control.coordination_command": {
        "coordinate": "plan, then coordinate the vehicles' arrivals over the network"},
    "stlplan.control.formation_command": {
        "formation": "run a formation (virtual structure, consensus estimation)"},
    "stlplan.control.follow_command": {
        "follow": "path following and coordinated path following (AUVs)"},
    "stlplan.control.command": {
        "track": "track a plan on a nonlinear plant, event-triggered",
        "run": "plan a mission, then track the plan on a plant"},
    "stlplan.campaign.falsify_command": {
        "falsify": "search for a disturbance under which a tracked plan violates SPEC"},
    "stlplan.campaign.command": {
        "sweep": "run a campaign (grid / random sweep, Monte Carlo) on Dask"},
}


def cmd_check(args) -> int:
    """Run ``stlplan check``: load the mission and print what it contains.

    Its dialect, time step and horizon, workspace, regions, agents, requirements, the
    formula in negation normal form with its horizon, the horizon warnings, the objective
    and the options.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options: ``spec`` (the mission file) and the ``--set`` overrides.

    Returns
    -------
    int
        0: the mission is valid (an invalid one raises).

    Raises
    ------
    StlplanError
        If the mission file does not load.
    """
    from stlplan.logic.horizon import horizon_steps
    from stlplan.logic.printer import to_text
    from stlplan.logic.rewrite import nnf
    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides
    from stlplan.mission.printer import shape_text

    m = load_mission(args.spec, overrides(args))
    out = [f"mission    {m.name}  ({args.spec}): valid",
           f"dialect    {m.dialect.value}",
           f"time       step {_num(m.dt)}, horizon {_num(m.horizon)} ({m.steps} steps)",
           f"workspace  {shape_text(m.workspace)}"]
    for r in m.regions.values():
        extra = ""
        if r.velocity:
            extra += f", moving ({_num(r.velocity[0])}, {_num(r.velocity[1])}) per time unit"
        if r.closed:
            extra += ", present during " + ", ".join(f"[{_num(a)}, {_num(b)}]"
                                                     for a, b in r.closed)
        kind = "obstacle" if r.obstacle else "region"
        out.append(f"{kind:10} {r.name} = {shape_text(r.shape)}  (area {_num(r.shape.polygon.area)}"
                   f"{extra})")
    for a in m.agents:
        start = ", ".join(f"{k}={_num(v)}" for k, v in a.start.items())
        out.append(f"agent      {a.name}: {a.model}, {len(a.states)} states, inputs "
                   f"{', '.join(a.inputs)}; start {start}; {len(a.input_bounds)} input and "
                   f"{len(a.state_bounds)} state bounds")
    for req in m.requirements:
        out.append(f"require    {req.name}: {to_text(req.formula)}")
    f = m.formula
    h = horizon_steps(f, m.dt)
    out.append(f"formula    {to_text(nnf(f))}  (negation normal form)")
    out.append(f"horizon    formula {_num(h * m.dt)} ({h} steps) <= mission {_num(m.horizon)} "
               f"({m.steps} steps)")
    from stlplan.logic.horizon_cut import horizon_warnings
    out += [f"warning    {w}" for w in horizon_warnings(m)]
    terms = " + ".join(t if w == 1 else f"{_num(w)}*{t}" for w, t in m.objective.terms) \
        or "none (feasibility)"
    out.append(f"objective  minimize {terms}")
    if m.options:
        out.append("options    " + ", ".join(f"{k}={v}" for k, v in m.options.items()))
    print("\n".join(out))
    return EXIT_OK


def _emit(text: str, output: str | None, inputs: tuple[str, ...]) -> None:
    if output:
        from stlplan.io import write_atomic
        write_atomic(output, text, inputs)
    else:
        sys.stdout.write(text)


def cmd_fmt(args) -> int:
    """Run ``stlplan fmt``: print a mission file or a formula in canonical form.

    A mission keeps its comments (``keep_comments``); ``--nnf`` prints the formulas in
    negation normal form; ``-o`` writes the text atomically instead of to stdout.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options: ``spec`` or ``formula``, ``dialect``, ``nnf``, ``output`` and
        the ``--set`` overrides.

    Returns
    -------
    int
        0.

    Raises
    ------
    StlplanError
        If both or neither of a mission file and ``--formula`` are given, or the input
        does not parse.
    """
    from stlplan.errors import StlplanError
    from stlplan.logic.parser import parse_formula
    from stlplan.logic.printer import to_text
    from stlplan.logic.rewrite import nnf

    if (args.formula is None) == (args.spec is None):
        raise StlplanError("fmt takes a mission file or --formula, not both or neither")
    if args.formula is not None:
        if getattr(args, "set", None):
            raise StlplanError("--set sets a mission file's `param`s; a --formula has none")
        f = parse_formula(args.formula, args.dialect or "STL")
        _emit(to_text(nnf(f) if args.nnf else f) + "\n", args.output, ())
        return EXIT_OK
    from dataclasses import replace

    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides
    from stlplan.mission.printer import mission_text
    m = load_mission(args.spec, overrides(args))
    if args.dialect and args.dialect != m.dialect.value:
        raise StlplanError(f"--dialect {args.dialect}: {args.spec} declares dialect "
                           f"{m.dialect.value}; --dialect applies to --formula")
    if args.nnf:
        m = replace(m, requirements=tuple(replace(r, formula=nnf(r.formula))
                                          for r in m.requirements))
    from pathlib import Path

    from stlplan.mission.comments import keep_comments
    _emit(keep_comments(Path(args.spec).read_text(encoding="utf-8"), mission_text(m)),
          args.output, (args.spec,))
    return EXIT_OK


def _offline_trace(path: str):
    """Read the trace ``monitor`` judges.

    A CSV file, ``-`` (CSV on stdin), or a plan or execution JSON file
    (``results.document_trace``: what ``plan``/``track -o`` wrote).
    """
    from stlplan.logic.trace import Trace
    if path == "-":
        return Trace.from_csv_text(sys.stdin.read(), "<stdin>")
    try:
        with open(path, "rb") as fh:
            json_like = fh.read(64).lstrip().startswith(b"{")
    except OSError:
        json_like = False          # Trace.from_csv names the problem
    if json_like:
        from stlplan.results import document_trace
        return document_trace(path)
    return Trace.from_csv(path)


def cmd_monitor(args) -> int:
    """Run ``stlplan monitor``: the verdict of a formula on a trace, by the monitor.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``stlplan monitor``.

    Returns
    -------
    int
        0 satisfied, 1 violated, 3 unknown (a weak/strong policy's bounds straddle 0).

    Raises
    ------
    StlplanError
        On a bad mission, formula or trace, or ``--stop-on-violation`` without
        ``--online``.
    """
    from stlplan.errors import StlplanError
    from stlplan.logic.robustness import Policy, Verdict, evaluate

    spec, trace_path = _monitor_paths(args)
    mission = None
    if spec:
        from stlplan.mission.loader import load_mission
        mission = load_mission(spec)
    formula = _monitor_formula(args, mission)
    regions = dict(mission.regions) if mission else None
    if args.online:
        return _monitor_online(args, formula, regions, trace_path)
    if args.stop_on_violation:
        raise StlplanError("--stop-on-violation needs --online")
    trace = _offline_trace(trace_path)
    policy = Policy.of(args.policy)
    result = evaluate(formula, trace, regions, policy, args.tolerance)
    print("\n".join(_monitor_lines(args, formula, trace, trace_path, regions, policy, result)))
    if result.boundary:
        print(f"warning: |robustness| = {_num(abs(result.robustness))} <= tolerance "
              f"{_num(args.tolerance)}: the verdict is on the boundary and a small change "
              "of the trace could flip it", file=sys.stderr)
    _monitor_outputs(args, formula, trace, trace_path, spec, regions, policy, result)
    return {Verdict.SATISFIED: EXIT_OK, Verdict.VIOLATED: EXIT_NO,
            Verdict.UNKNOWN: EXIT_UNKNOWN}[result.verdict]


def _monitor_paths(args) -> tuple[str | None, str]:
    """Return (SPEC or None, TRACE) from monitor's paths.

    SPEC TRACE, or with ``--formula`` [SPEC] TRACE (or the old TRACE --spec SPEC).
    """
    from stlplan.errors import StlplanError
    if args.formula is not None:
        if len(args.paths) not in (1, 2) or (len(args.paths) == 2 and args.spec):
            raise StlplanError("with --formula, give [SPEC.stl] TRACE.csv")
        return args.paths[0] if len(args.paths) == 2 else args.spec, args.paths[-1]
    if len(args.paths) != 2 or args.spec:
        raise StlplanError("give SPEC.stl TRACE.csv, or --formula F [SPEC.stl] TRACE.csv")
    return args.paths[0], args.paths[1]


def _monitor_formula(args, mission):
    """Return the formula monitor judges.

    ``--formula`` (parsed in the mission's dialect, its names resolved against the
    mission) or the mission's formula; with a mission, ``X`` is one mission step (a plan
    of the automata or bernstein backend is sampled more finely).
    """
    from stlplan.logic.parser import parse_formula
    from stlplan.logic.rewrite import next_as_shift
    if args.formula is None:
        assert mission is not None          # without --formula the SPEC is required
        return next_as_shift(mission.formula, mission.dt)
    formula = parse_formula(args.formula, args.dialect or (mission.dialect if mission
                                                           else "STL"))
    if mission:                             # X is one mission step, also on a dense plan
        from stlplan.mission.loader import resolve_formula
        formula = next_as_shift(resolve_formula(mission, formula), mission.dt)
    return formula


def _monitor_lines(args, formula, trace, trace_path: str, regions, policy,
                   result) -> list[str]:
    """Return the lines monitor prints.

    Formula, trace, policy, robustness (with the bounds of a weak/strong policy), the
    verdict, and with ``--explain`` the critical path.
    """
    from stlplan.logic.printer import to_text
    from stlplan.logic.robustness import Policy
    out = [f"formula    {to_text(formula)}",
           f"trace      {trace_path}: {len(trace)} samples, dt = {_num(trace.dt)}, "
           f"signals {', '.join(trace.signals)}",
           f"policy     {policy.value}"]
    if policy is Policy.STRICT:
        out.append(f"robustness {_num(result.robustness)}  (at t = {_num(trace.times[0])})")
    else:
        out.append(f"robustness {_num(result.robustness)}  ({policy.value} bound; every "
                   f"completion lies in [{_num(result.lower)}, {_num(result.upper)}])")
    out.append(f"verdict    {result.verdict.value}")
    if args.explain:
        from stlplan.logic.explain import explain
        from stlplan.logic.horizon import horizon_steps
        if horizon_steps(formula, trace.dt) + 1 > len(trace):
            out.append("explain    not available: the trace is shorter than the formula's "
                       "horizon (the critical path follows the strict policy)")
            return out
        out.append("explain    critical path (each node's value at its sample):")
        for step in explain(formula, trace, regions):
            out.append(f"  t = {_num(step.time):>8}  rho = {_num(step.value):>10}  "
                       f"{to_text(step.formula)}")
    return out


def _monitor_outputs(args, formula, trace, trace_path: str, spec: str | None, regions,
                     policy, result) -> None:
    """Write monitor's files.

    The JSON report (``-o``), the robustness signal CSV (``--signal``) and the plot
    (``--plot``), each naming the trace and spec as inputs.
    """
    if not (args.output or args.signal or args.plot):
        return
    from stlplan.io import dumps_json, write_atomic
    from stlplan.logic.printer import to_text
    from stlplan.logic.robustness import robustness_signal
    inputs = tuple(p for p in (trace_path, spec) if p)
    if args.output:
        write_atomic(args.output, dumps_json({
            "schema": "stlplan.monitor/1", "formula": to_text(formula),
            "trace": str(trace_path), "samples": len(trace), "dt": trace.dt,
            "policy": policy.value, "robustness": result.robustness, "lower": result.lower,
            "upper": result.upper, "verdict": result.verdict.value,
            "boundary": result.boundary}), inputs)
    if not (args.signal or args.plot):
        return
    rho = robustness_signal(formula, trace, regions, policy)
    if args.signal:
        times = trace.times[: len(rho)].tolist()
        body = "time,robustness\n" + "".join(
            f"{t!r},{r!r}\n" for t, r in zip(times, rho.tolist(), strict=True))
        write_atomic(args.signal, body, inputs)
    if args.plot:
        from stlplan.plot import monitor_figure
        write_atomic(args.plot, monitor_figure(trace.times, trace.signals, rho,
                                               to_text(formula)), inputs)


def _monitor_online(args, formula, regions, trace_path: str) -> int:
    from stlplan.errors import StlplanError
    from stlplan.logic.online_command import monitor_stream
    from stlplan.logic.printer import to_text
    for flag in ("explain", "signal", "plot", "output"):
        if getattr(args, flag):
            raise StlplanError(f"--{flag} is not available with --online")
    if args.policy != "strict":
        raise StlplanError("--online monitors with the strict policy: values become final "
                           "as the samples arrive")
    print(f"formula    {to_text(formula)}\ntrace      {trace_path} (streamed)", flush=True)
    if str(trace_path) == "-":
        r = monitor_stream(formula, sys.stdin, "<stdin>", regions,
                           stop_on_violation=args.stop_on_violation, out=sys.stdout)
    else:
        try:
            with open(trace_path, encoding="utf-8", newline="") as fh:
                r = monitor_stream(formula, fh, str(trace_path), regions,
                                   stop_on_violation=args.stop_on_violation, out=sys.stdout)
        except FileNotFoundError:
            raise StlplanError(f"no such trace file: {trace_path}") from None
        except UnicodeDecodeError:
            raise StlplanError(f"cannot read trace {trace_path}: not UTF-8 text") from None
        except OSError as exc:
            raise StlplanError(f"cannot read trace {trace_path}: {exc.strerror or exc}") from None
    if r.violation is not None and args.stop_on_violation:
        print(f"stopped    at the first violation ({r.samples} samples read)")
        return EXIT_NO
    # None only when the stream stopped early, at a violation: returned above
    assert r.robustness is not None
    first = f"t = {_num(r.signal[0][0])}" if r.signal else "the first sample"
    print(f"robustness {_num(r.robustness)}  (at {first}; {r.samples} samples, "
          f"{len(r.signal)} final values)")
    print(f"verdict    {'satisfied' if r.robustness > 0 else 'violated'}")
    return EXIT_OK if r.robustness > 0 else EXIT_NO


class ProgressLine:
    """Show the live solver line on stderr.

    Rewritten in place on a terminal; elsewhere (a log file, CI) one line per LOG_EVERY
    seconds so long solves still show life.
    """

    LOG_EVERY = 10.0

    def __init__(self, stream=None):
        stream = sys.stderr if stream is None else stream   # the stderr of now, not of import
        self.stream, self.tty, self.shown, self.last = stream, stream.isatty(), False, 0.0

    def __call__(self, elapsed: float, incumbent, bound, gap) -> None:
        """Show the solver's progress (a backend's progress callback).

        Parameters
        ----------
        elapsed : float
            Wall-clock time since the solve started (s).
        incumbent : float or None
            The best objective found so far; None: no solution yet.
        bound : float or None
            The solver's dual bound on the objective; None: not known.
        gap : float or None
            The relative optimality gap (0.01 is 1 %); None: not known.
        """
        text = (f"solving  {elapsed:7.1f} s  incumbent "
                f"{'-' if incumbent is None else f'{incumbent:.6g}'}  bound {_num(bound)}  gap "
                f"{_percent(gap)}")
        if self.tty:
            self.stream.write("\r" + text.ljust(78)[:78])
            self.shown = True
        elif elapsed - self.last >= self.LOG_EVERY:
            self.last = elapsed
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """Erase the line from the terminal, if it was shown there."""
        if self.shown:
            self.stream.write("\r" + " " * 78 + "\r")
            self.stream.flush()


#: who certified a plan's milp_robustness, by backend
_CERTIFIER = {"milp": "MILP", "bernstein": "Bezier MILP, in continuous time,",
              "bernstein+nlp": "refined Bezier plan, in continuous time,",
              "bernstein-team": "team's curves, in continuous time,"}


def cmd_plan(args) -> int:
    """Run ``stlplan plan``: plan, print the summary, write the outputs, say why.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``stlplan plan``.

    Returns
    -------
    int
        ``Plan.exit_code``: 0 optimal and satisfied by the monitor, 1 infeasible or
        violated, 3 stopped early with the best plan kept, 130 interrupted.

    Raises
    ------
    StlplanError
        On a bad mission or options, or ``--plot-control-points`` without the
        bernstein backend.
    """
    from stlplan.backends import plan_with
    from stlplan.cli_args import plan_options
    from stlplan.mission.loader import load_mission
    from stlplan.mission.overrides import overrides

    m = load_mission(args.spec, overrides(args))
    if args.plot_control_points and (args.backend or m.options.get("backend")) != "bernstein":
        from stlplan.errors import StlplanError
        raise StlplanError("--plot-control-points draws Bezier control points: it needs "
                           "--backend bernstein")
    progress = None if args.quiet or args.verbose else ProgressLine()
    try:
        p = plan_with(m, args.backend, plan_options(args, progress))
    finally:
        if progress:
            progress.close()
    print("\n".join(_plan_lines(args, m, p)))
    if p.trajectories:
        _plan_outputs(args, m, p)
    return _plan_outcome(m, p, args.epsilon)


def _plan_lines(args, m, p) -> list[str]:
    """Return the summary plan prints.

    Backend, status, model size, objective, and for a plan with trajectories the
    monitor's robustness, verdict, guarantee and warnings.
    """
    r = p.report
    out = [f"mission    {m.name}  ({args.spec})",
           f"backend    {p.backend}" + (f" ({r.solver})" if r else ""), f"status     {p.status}"]
    if r and r.rows:
        sets = f", {r.sos_sets} SOS1 sets" if r.sos_sets else ""
        out.append(f"model      {r.variables} variables ({r.binaries} binary{sets}), "
                   f"{r.rows} rows; built in {r.build_seconds:.3f} s, "
                   f"solved in {r.solve_seconds:.2f} s")
    if args.stats:
        out += [f"stats      {k} = {_num(v) if isinstance(v, float) else v}"
                for k, v in p.stats.items()]
    if r and r.objective is not None:
        out.append(f"objective  {_num(r.objective)} (bound {_num(r.bound)}, gap "
                   f"{_percent(r.gap)})")
    if p.trajectories:
        certified = "" if p.milp_robustness is None else (
            f" (the {_CERTIFIER.get(p.backend, 'cell path')} certified "
            f"{_num(p.milp_robustness)})")
        out.append(f"robustness {_num(p.robustness)} by the monitor on the plan's samples"
                   + certified)
        out.append(f"verdict    {'satisfied' if p.satisfied else 'VIOLATED'}")
        out.append(f"guarantee  {p.guarantee}")
        from stlplan.logic.horizon_cut import horizon_warnings
        out += [f"warning    {w}" for w in horizon_warnings(m, p)]
    return out


def _plan_outputs(args, m, p) -> None:
    """Write plan's files for a plan with trajectories.

    JSON (``-o``), CSV, and the workspace, time and control-point figures.
    """
    from stlplan.io import write_atomic
    inputs = (args.spec,)
    if args.output:
        write_atomic(args.output, p.to_json(), inputs)
    if args.csv:
        write_atomic(args.csv, p.trace().to_csv(), inputs)
    if args.plot:
        from stlplan.plot import plan_figure
        write_atomic(args.plot, plan_figure(m, p), inputs)
    if args.plot_time:
        from stlplan.plot import time_figure
        write_atomic(args.plot_time, time_figure(m, p), inputs)
    if args.plot_control_points:
        from stlplan.smooth.figure import control_figure
        write_atomic(args.plot_control_points, control_figure(m, p), inputs)


#: what ``infeasible`` means for a backend whose "no plan" is not a proof about the mission
CONSERVATIVE_NO_PLAN = {
    "bernstein": "no piecewise Bezier plan of this segmentation is certified in continuous time",
    "automata": "no plan on this grid abstraction (cells, neighbours, time steps)",
}


def _plan_outcome(m, p, epsilon: float | None = None) -> int:
    """Print why a plan is not a plain success, and its notes; return the exit code.

    Not a plain success: infeasible, stopped early, or violated by the monitor. The exit
    code is ``Plan.exit_code``.
    """
    r = p.report
    if p.status is Status.INFEASIBLE and p.backend in CONSERVATIVE_NO_PLAN:
        print(f"stlplan plan: {CONSERVATIVE_NO_PLAN[p.backend]} (the encoding is "
              "conservative: this does not prove that no trajectory satisfies the formula)",
              file=sys.stderr)
        for note in p.notes:
            print(f"  {note}", file=sys.stderr)
        return EXIT_NO
    if p.status is Status.INFEASIBLE:
        robustly = (f" {_num(epsilon)}-robustly (together with every trajectory within "
                    f"{_num(epsilon)} m of it; the formula itself may be satisfiable)"
                    if epsilon else "")
        print(f"stlplan plan: no trajectory within the horizon ({_num(m.horizon)} time units, "
              f"{m.steps} steps) satisfies the formula{robustly}", file=sys.stderr)
        for note in p.notes:
            print(f"  {note}", file=sys.stderr)
        return EXIT_NO
    for note in p.notes:
        print(f"note       {note}")
    if p.status is not Status.OPTIMAL:
        gap = f", gap {_percent(r.gap)}" if r and r.gap is not None and p.trajectories else ""
        why = ("interrupted (Ctrl-C" if p.status is Status.INTERRUPTED
               else f"the planner's own model has no solution ({p.status}, see the notes"
               if "exact_check_seconds" in p.stats else f"the solver stopped ({p.status}")
        print(f"stlplan plan: {why}{gap})"
              + ("; the best plan found is reported" if p.trajectories else ""), file=sys.stderr)
    elif not p.satisfied:
        print("stlplan plan: the plan does not satisfy the mission by the monitor "
              f"(robustness {_num(p.robustness)}); it is reported, not trusted", file=sys.stderr)
    return p.exit_code


def cmd_doctor(args) -> int:
    """Run ``stlplan doctor``: print each check of the installation and the backends.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (none).

    Returns
    -------
    int
        0 when every required dependency is present, else 1.
    """
    from stlplan.doctor import run_checks
    bad = False
    for check, required in run_checks():
        mark = "ok " if check.ok else ("MISSING" if required else "absent ")
        print(f"{mark:8} {check.name}: {check.detail}")
        bad |= required and not check.ok
    from stlplan.backends import PLANNERS
    for p in PLANNERS.values():
        print(f"backend  {p.name}: {p.summary}")
    return EXIT_NO if bad else EXIT_OK


def check_paths(args: argparse.Namespace) -> None:
    """Check, before any work, that no output is an input or another output.

    Outputs are the values typed ``cli_types.output_path``, inputs those typed
    ``cli_types.input_path``. Each output was already checked writable by its type; an
    option's name is ``--`` + its dest.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of any command.

    Raises
    ------
    StlplanError
        If an output is an input (``check_writable``) or the file of another output
        (devices and pipes such as /dev/null may take several).
    """
    from stlplan.errors import StlplanError
    from stlplan.io import check_writable

    def paths(kind: type[str]) -> list[tuple[str, str]]:
        out = []
        for dest, value in vars(args).items():
            for v in value if isinstance(value, list) else [value]:
                if isinstance(v, kind):
                    out.append(("--" + dest.replace("_", "-"), v))
        return out

    inputs = tuple(v for _, v in paths(T.InputPath))
    outputs = paths(T.OutputPath)
    seen: dict[str, str] = {}
    for option, path in outputs:
        check_writable(path, inputs, option)
        where = os.path.realpath(path)
        if os.path.exists(where) and not os.path.isfile(where):
            continue                        # /dev/null, a pipe: may take several outputs
        if where in seen:
            raise StlplanError(f"{option}: {path} is also the file of {seen[where]}; "
                               "expected a file of its own")
        seen[where] = option


def _warning_line(command: str):
    """Return a ``warnings.showwarning`` that prints one line.

    ``stlplan COMMAND: warning: ...``, without the library's file path and source line
    (numpy's RuntimeWarnings).
    """
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"stlplan {command}: warning: {category.__name__}: {message}", file=sys.stderr)
    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``stlplan`` command.

    Parameters
    ----------
    argv : Sequence of str or None, optional
        The arguments after ``stlplan``; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code: 0 ok, 1 violated or infeasible, 2 bad input or usage
        (a ``StlplanError``, printed without a traceback), 3 gave up with the best
        result kept, 130 interrupted, 70 internal error.
    """
    try:
        return _main(argv)
    except KeyboardInterrupt:         # Ctrl-C while the parser and commands load
        print("stlplan: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: Sequence[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = _parser_for(argv).parse_args(argv)
    except SystemExit as exc:        # usage errors and --help: argparse has said why
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    from stlplan.errors import StlplanError
    try:
        check_paths(args)
        with warnings.catch_warnings():
            warnings.showwarning = _warning_line(args.command)
            return args.run(args)
    except StlplanError as exc:
        print(f"stlplan {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:         # Ctrl-C outside a solve (a solve keeps its best plan)
        print(f"stlplan {args.command}: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - a bug must not look like a user error
        print(f"stlplan {args.command}: internal error: {type(exc).__name__}: {exc}\n"
              "  this is a bug in stlplan; please report it with the input that caused it",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
