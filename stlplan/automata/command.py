"""``stlplan automaton``: translate a formula into timed automata, print, export."""

from __future__ import annotations

import argparse

from stlplan import cli_types as T


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``stlplan automaton`` subcommand and its options to ``sub``.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``stlplan`` parser's subcommands.
    """
    p = sub.add_parser(
        "automaton", help="translate a MITL formula into timed automata (UPPAAL, Graphviz)",
        description="Translate a formula into a network of timed automata (one component "
        "per temporal operator, composed by product) and print its locations, clocks and "
        "edges. Exit 0 ok, 2 bad input.")
    p.add_argument("spec", nargs="?", type=T.input_path,
                   help="mission file: its formula, time step, horizon and dialect")
    p.add_argument("--formula", help="the formula, over propositions (instead of a mission)")
    p.add_argument("--dialect", choices=["STL", "MTL", "MITL"], default=None,
                   help="dialect of --formula (default MITL)")
    p.add_argument("--dt", type=T.TIME_STEP, default=None,
                   help="time step: interval bounds become steps of dt (default: the "
                        "mission's, else 1)")
    p.add_argument("--horizon", type=T.real("a time >= 0 (time units)", 0), default=None,
                   metavar="T",
                   help="H in time units, a multiple of dt: traces up to time H, the "
                        "deadlines of unbounded operators (default: the mission's horizon, "
                        "else the formula's horizon + 10 dt)")
    p.add_argument("--uppaal", metavar="OUT.xml", type=T.output_path,
                   help="write a UPPAAL model (discrete time, no clocks) whose query "
                        "E<> ... holds iff some trace of H + 1 samples satisfies the formula")
    p.add_argument("--dot", metavar="OUT.dot", type=T.output_path, help="write Graphviz DOT")
    p.add_argument("--stats", action="store_true", help="print sizes and translation time")
    from stlplan.mission.overrides import add_set_argument
    add_set_argument(p)
    p.set_defaults(run=run)


def run(args) -> int:
    """Run ``stlplan automaton``: translate, print, export; return the exit code.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``stlplan automaton``.

    Returns
    -------
    int
        The exit code: 0 when the network was printed (and exported).

    Raises
    ------
    StlplanError
        If neither or both of a mission file and ``--formula`` are given, ``--horizon`` is
        not a multiple of the time step, is more than ``MAX_STEPS`` steps, or (with
        ``--uppaal``) is shorter than the formula's horizon; and on errors in the mission
        or formula.
    """
    import time

    from stlplan.automata.dot import to_dot
    from stlplan.automata.mitl import translate
    from stlplan.automata.uppaal import to_uppaal
    from stlplan.errors import StlplanError
    from stlplan.io import write_atomic
    from stlplan.logic.ast import MAX_STEPS
    from stlplan.logic.horizon import horizon_steps
    from stlplan.logic.parser import parse_formula

    if (args.spec is None) == (args.formula is None):
        raise StlplanError("give a mission file or --formula (exactly one)")
    if args.spec is not None:
        from stlplan.mission.loader import load_mission
        from stlplan.mission.overrides import overrides
        m = load_mission(args.spec, overrides(args))
        f, dt = m.formula, args.dt or m.dt
        horizon = args.horizon if args.horizon is not None else m.horizon
    else:
        dt, horizon = args.dt or 1.0, args.horizon
        f = parse_formula(args.formula, args.dialect or "MITL")
    t0 = time.perf_counter()
    net = translate(f, dt)
    seconds = time.perf_counter() - t0
    h = horizon_steps(f, dt)
    if horizon is None:
        H = h + 10
    else:
        H = round(horizon / dt)
        if abs(H * dt - horizon) > 1e-9 * max(1.0, horizon):
            raise StlplanError(f"--horizon {horizon:g} is not a multiple of the time step "
                               f"{dt:g}")
    if H > MAX_STEPS:      # UPPAAL's integers are 32-bit: t ranges over 0..H + 1
        what = ("--horizon" if args.horizon is not None else "the mission's horizon"
                if args.spec is not None else "the default horizon (the formula's + 10 dt)")
        raise StlplanError(f"{what} {H * dt:g} is more than {MAX_STEPS:g} time steps of "
                           f"dt = {dt:g}: lengthen the time step or shorten the horizon")
    if args.uppaal and H < h:
        raise StlplanError(
            f"--horizon {H * dt:g} is shorter than the formula's horizon, {h * dt:g} "
            f"({h} steps of {dt:g}): the --uppaal model decides satisfiability on traces "
            "of H / dt + 1 samples, which must cover it")
    print(net.text(), end="")
    if args.stats:
        print(f"stats      components = {len(net.components)}\n"
              f"stats      locations = {net.locations}\n"
              f"stats      clocks = {net.clocks}\n"
              f"stats      edges = {net.edges}\n"
              f"stats      horizon = {H * dt:g} ({H} steps)\n"
              f"stats      translation_seconds = {seconds:.6f}")
    if args.uppaal:
        write_atomic(args.uppaal, to_uppaal(net, H, dt))
    if args.dot:
        write_atomic(args.dot, to_dot(net))
    return 0
