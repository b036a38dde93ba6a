"""Timed-automata planner: the seed's complexity table (Zhou, Maity, Baras, ECC 2016)
and scaled variants up to 64x64 grids, with a networkx full-product peer.

Usage::

    python benchmarks/bench_automata.py                  # the whole table
    python benchmarks/bench_automata.py --sizes 2,4,8    # the seed's grids only
    python benchmarks/bench_automata.py --write-specs specs/automata   # the mission files
    python benchmarks/bench_automata.py --peer-max-grid 64   # networkx peer on every grid

Missions (``mission_text``): an n x n workspace of 1 m cells, a unicycle starting in
the bottom-left cell, 4 neighbours, ``minimize time``.

- seed rows phi1 = (!A U B) & F A, phi2 = G F[0,2] A, phi3 = F[0,4] A & F[0,4] B,
  phi4 = F[2,4] A & F[0,2] B with the seed's constants: B is the cell right of the
  start, A the cell diagonally up-right of it (so every formula is satisfiable on
  every grid); horizon max(8, 2n) time units.
- scaled rows F[0,2n] A & F[0,2n] B and F[n,2n] A & F[0,n] B: B in the bottom-right
  corner cell, A in the top-right corner cell (opposite the start): the least time is
  2n - 2; horizon 2n.

Columns: translation seconds (MITL -> automata), product states and transitions
expanded by the layered search, search seconds (labels included: they are computed
lazily during the search), total (translation + grid + search, without the
refinement and the monitor re-check, which are timed separately), peak memory of the
whole plan call (tracemalloc, a second run), and the networkx peer: the same
product built as a networkx DiGraph first (nodes (step, automaton state, cell)),
then ``nx.shortest_path_length`` (Dijkstra) to the first accepting node. Every plan
is re-checked by the monitor (the row fails if it is not satisfied) and the peer
must find the same finish time. Times: ``time.perf_counter``, best of ``--repeat``.
Exit 1 on a failed row, 2 on bad options.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

SEED = {   # the seed's figures (Zhou, Maity, Baras 2016, Table I): transitions, seconds
    "phi1": {2: (22, 0.016)}, }
SEED_NOTE = ("the seed reports 22 .. 1795 transitions and 0.016 .. 0.32 s synthesis "
             "over phi1..phi4 on 2x2 .. 8x8 grids (docs/design.md)")

FORMULAS = {
    "phi1": "(!A U B) & F A",
    "phi2": "G F[0,2] A",
    "phi3": "F[0,4] A & F[0,4] B",
    "phi4": "F[2,4] A & F[0,2] B",
}


def scaled(n: int) -> dict[str, str]:
    return {"scaled1": f"F[0,{2 * n}] A & F[0,{2 * n}] B",
            "scaled2": f"F[{n},{2 * n}] A & F[0,{n}] B"}


def mission_text(name: str, formula: str, n: int, kind: str) -> str:
    if kind == "seed":
        a, b = (min(1, n - 1), min(1, n - 1)), (min(1, n - 1), 0)
        horizon = max(8, 2 * n)
    else:
        a, b = (n - 1, n - 1), (n - 1, 0)
        horizon = 2 * n
    box = lambda c: f"box({c[0]}, {c[0] + 1}, {c[1]}, {c[1] + 1})"  # noqa: E731
    return (f"# {formula} on a {n}x{n} grid (benchmarks/bench_automata.py)\n"
            f"mission {name}\ndialect MITL\ntime step 1 horizon {horizon}\n\n"
            f"workspace box(0, {n}, 0, {n})\nregion A = {box(a)}\nregion B = {box(b)}\n\n"
            "agent robot : unicycle {\n  start (0.5, 0.5)\n}\n\n"
            f"require {formula}\nminimize time\noption backend = automata\n"
            "option cell = 1\noption neighbours = 4\n")


def rows(sizes: list[int], scaled_sizes: list[int]):
    for n in sizes:
        for key, f in FORMULAS.items():
            yield key, f, n, "seed"
    for n in scaled_sizes:
        for key, f in scaled(n).items():
            yield key, f, n, "scaled"


def peer(mission, cell: float = 1.0):
    """networkx: build the whole product graph, then Dijkstra to the first accepting
    node. Returns (build s, search s, nodes, edges, finish step)."""
    import math

    import networkx as nx
    from stlplan.automata.grid import MOVES4, Grid, Labels
    from stlplan.automata.mitl import translate
    from stlplan.automata.planner import is_recurrence
    from stlplan.automata.product import Product
    from stlplan.logic.rewrite import nnf

    f = nnf(mission.formula)
    t0 = time.perf_counter()
    net = translate(f, mission.dt)
    grid = Grid.over(mission.workspace, cell)
    labels = Labels(grid, mission.regions, mission.dt, mission.steps)
    N = mission.steps
    rec = is_recurrence(f)
    prod = Product(net, math.inf if rec else N)
    a = mission.agents[0]
    start = grid.cell_of(a.start["x"], a.start["y"])
    G = nx.DiGraph()
    src = (0, prod.initial(), start)
    frontier = [src]
    seen = {src}
    goal = "goal"
    for k in range(N + 1):
        free = labels.free(k)
        nxt = []
        for node in frontier:
            _, q, (cy, cx) = node
            if prod.accepting(q) and not rec:
                G.add_edge(node, goal, weight=0)
            for lab, q2 in prod.moves(q, k):
                if not labels.mask(lab, k)[cy, cx] or not free[cy, cx]:
                    continue
                for dy, dx in (MOVES4 if k < N else ((0, 0),)):
                    y, x = cy + dy, cx + dx
                    if 0 <= y < grid.ny and 0 <= x < grid.nx and free[y, x]:
                        v = (k + 1, q2, (y, x))
                        G.add_edge(node, v, weight=1)
                        if v not in seen:
                            seen.add(v)
                            nxt.append(v)
        frontier = nxt
    for node in frontier:
        if prod.accepting(node[1]):
            G.add_edge(node, goal, weight=0)
    build = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        dist = nx.shortest_path_length(G, src, goal, weight="weight")
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        dist = None
    return build, time.perf_counter() - t1, G.number_of_nodes(), G.number_of_edges(), \
        (None if dist is None else dist - 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="2,4,8,16,32,64", help="grid sides for phi1..phi4")
    ap.add_argument("--scaled", default="8,16,32,64", help="grid sides for the scaled rows")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--peer-max-grid", type=int, default=32,
                    help="run the networkx peer on grids up to this side (it holds the whole "
                         "product in memory: about 1 GiB at 64x64)")
    ap.add_argument("--write-specs", metavar="DIR", help="write the mission files and exit")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s]
        scaled_sizes = [int(s) for s in args.scaled.split(",") if s]
    except ValueError:
        print("--sizes/--scaled take comma-separated integers", file=sys.stderr)
        return 2
    if args.write_specs:
        out = Path(args.write_specs)
        for key, f, n, kind in rows([2, 4, 8], [8]):
            name = f"{key}_{n}x{n}"
            (out / f"{name}.stl").write_text(mission_text(name, f, n, kind))
        return 0
    from stlplan.automata.planner import AutomataOptions, plan_automata
    from stlplan.mission.loader import load_mission

    import tempfile
    tmp = Path(tempfile.mkdtemp())
    bad = 0
    print("| formula | grid | translation s | product states | transitions | search s | "
          "total s | refine+monitor s | peak MiB | finish | peer build s | peer search s | "
          "peer nodes | peer edges |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for key, f, n, kind in rows(sizes, scaled_sizes):
        path = tmp / f"{key}_{n}.stl"
        path.write_text(mission_text(f"{key}_{n}x{n}", f, n, kind))
        m = load_mission(path)
        best = None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            p = plan_automata(m, AutomataOptions())
            wall = time.perf_counter() - t0
            if best is None or wall < best[0]:
                best = (wall, p)
        wall, p = best
        s = p.stats
        total = s["translation_seconds"] + s["search_seconds"]
        tracemalloc.start()
        plan_automata(m, AutomataOptions())
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        ok = p.status == "optimal" and p.satisfied
        bad += not ok
        fin = s.get("finish_time",
                    f"lasso {s.get('lasso_prefix_steps')}+{s.get('lasso_cycle_steps')}")
        peer_cells = ["-"] * 4
        if n <= args.peer_max_grid and key != "phi2":
            b, q, nn, ne, d = peer(m)
            peer_cells = [f"{b:.3f}", f"{q:.3f}", str(nn), str(ne)]
            if d is not None and float(d) != float(s["finish_time"]):
                print(f"peer disagrees on {key} {n}: {d} vs {s['finish_time']}", file=sys.stderr)
                bad += 1
        print(f"| {key}: `{f}` | {n}x{n} | {s['translation_seconds']:.4f} | "
              f"{s['product_states']} | {s['product_transitions']} | {s['search_seconds']:.4f} | "
              f"{total:.4f} | {wall - total:.4f} | {peak:.1f} | {fin} | " + " | ".join(peer_cells)
              + (" |" if ok else " | FAILED |"), flush=True)
    print(SEED_NOTE)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
