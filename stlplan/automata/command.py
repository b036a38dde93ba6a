"""``stlplan automaton``: translate a formula into timed automata, print, export."""

from __future__ import annotations

import argparse

from stlplan import cli_types as T


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "automaton", help="translate a MITL formula into timed automata (UPPAAL, Graphviz)",
        description="Translate a formula into a network of timed automata (one component "
        "per temporal operator, composed by product) and print its locations, clocks and "
        "edges. Exit 0 ok, 2 bad input.")
    p.add_argument("--formula", required=True, help="the formula, over propositions")
    p.add_argument("--dialect", choices=["STL", "MTL", "MITL"], default="MITL",
                   help="formula dialect (default MITL)")
    p.add_argument("--dt", type=T.TIME_STEP, default=1.0,
                   help="time step: interval bounds become steps of dt (default 1)")
    p.add_argument("--horizon", type=T.STEPS, default=None, metavar="STEPS",
                   help="H in steps: traces of H + 1 samples, the deadlines of unbounded "
                        "operators (default: the formula's horizon + 10)")
    p.add_argument("--uppaal", metavar="OUT.xml", type=T.output_path,
                   help="write a UPPAAL model (discrete time, no clocks) whose query "
                        "E<> ... holds iff some trace of H + 1 samples satisfies the formula")
    p.add_argument("--dot", metavar="OUT.dot", type=T.output_path, help="write Graphviz DOT")
    p.add_argument("--stats", action="store_true", help="print sizes and translation time")
    p.set_defaults(run=run)


def run(args) -> int:
    import time

    from stlplan.automata.dot import to_dot
    from stlplan.automata.mitl import translate
    from stlplan.automata.uppaal import to_uppaal
    from stlplan.errors import StlplanError
    from stlplan.io import write_atomic
    from stlplan.logic.horizon import horizon_steps
    from stlplan.logic.parser import parse_formula

    if not args.dt > 0:
        raise StlplanError(f"--dt must be positive, got {args.dt}")
    f = parse_formula(args.formula, args.dialect)
    t0 = time.perf_counter()
    net = translate(f, args.dt)
    seconds = time.perf_counter() - t0
    h = horizon_steps(f, args.dt)
    H = args.horizon if args.horizon is not None else h + 10
    if H < 0:
        raise StlplanError(f"--horizon must be >= 0, got {H}")
    if args.uppaal and H < h:
        raise StlplanError(
            f"--horizon {H} is shorter than the formula's horizon, {h} steps: the --uppaal "
            "model decides satisfiability on traces of H + 1 samples, which must cover it")
    print(net.text(), end="")
    if args.stats:
        print(f"stats      components = {len(net.components)}\n"
              f"stats      locations = {net.locations}\n"
              f"stats      clocks = {net.clocks}\n"
              f"stats      edges = {net.edges}\n"
              f"stats      horizon_steps = {H}\n"
              f"stats      translation_seconds = {seconds:.6f}")
    if args.uppaal:
        write_atomic(args.uppaal, to_uppaal(net, H, args.dt))
    if args.dot:
        write_atomic(args.dot, to_dot(net))
    return 0
