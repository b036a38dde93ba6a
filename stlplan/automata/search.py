"""Least-time paths in the product of the grid, its time-varying labels and the
automaton network; lassos for recurrence.

``least_time`` is a Dijkstra search in which every edge takes one time step, so its
frontier is one time layer, and the layer is expanded for all cells at once: a layer
holds, per product automaton state q, an integer array over the grid with the fewest
moves that reach (step k, q, cell) (the tie-break: among least-time paths, fewest
moves). Automaton states are generated lazily (only those reached), joint edges once
per state (``Product.moves``), labels once per time pattern (``Labels``); each joint
edge then costs a few numpy operations per move direction instead of one Python step
per (cell, state). A backward pass over the same layers gives, for every reached
state, the fewest moves that still reach acceptance at the horizon, so the plan is
the earliest step at which the mission is done (every component accepting) from
which the horizon can be completed.

``lasso`` (static labels, a safety network, ``Product(H=inf)``) builds the reachable
untimed product (q, cell) with networkx, finds its strongly connected components and
returns the shortest prefix to a cycle plus that cycle (Baier and Katoen, Principles
of Model Checking, 2008, section 4.4: accepting lassos via SCCs).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from stlplan.automata.grid import Labels
from stlplan.automata.product import Product, State

INF = np.int32(2**30)


@dataclass(frozen=True)
class SearchResult:
    status: str                         #: optimal, infeasible, time-limit
    cells: tuple[tuple[int, int], ...]  #: (iy, ix) at samples 0..N
    states: tuple[State, ...] = ()      #: the automaton state before reading each sample
    finish: int | None = None           #: sample at which the last obligation was met
    moves: int | None = None
    product_states: int = 0
    transitions: int = 0
    seconds: float = 0.0
    lasso: tuple[int, int] | None = None     #: (prefix steps, cycle steps)
    why: str = ""


def _shift(a: np.ndarray, dy: int, dx: int) -> np.ndarray:
    """``out[iy + dy, ix + dx] = a[iy, ix]``; INF where nothing moves in."""
    if dy == 0 and dx == 0:
        return a
    out = np.full_like(a, INF)
    ny, nx = a.shape
    out[max(dy, 0):ny + min(dy, 0), max(dx, 0):nx + min(dx, 0)] = \
        a[max(-dy, 0):ny + min(-dy, 0), max(-dx, 0):nx + min(-dx, 0)]
    return out


def least_time(product: Product, labels: Labels, start: tuple[int, int], N: int,
               moves: tuple[tuple[int, int], ...], time_limit: float | None = None
               ) -> SearchResult:
    """The least-time plan over samples 0..N (see the module doc)."""
    t0 = time.perf_counter()
    g = labels.grid
    shape = (g.ny, g.nx)
    q0 = product.initial()
    first = np.full(shape, INF, np.int32)
    first[start] = 0
    R: list[dict[State, np.ndarray]] = [{q0: first}] + [{} for _ in range(N + 1)]
    n_states = n_trans = 0
    for k in range(N + 1):
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            return SearchResult("time-limit", (), product_states=n_states, transitions=n_trans,
                                seconds=time.perf_counter() - t0,
                                why=f"time limit reached at step {k} of {N}")
        free = labels.free(k) if k < N else None
        nxt = R[k + 1]
        for q, arr in R[k].items():
            reached = arr < INF
            n_states += int(np.count_nonzero(reached))
            for lab, q2 in product.moves(q, k):
                m = labels.mask(lab, k) & reached
                if free is not None:
                    m &= free
                if not m.any():
                    continue
                src = np.where(m, arr, INF)
                if free is None:
                    n_trans += int(np.count_nonzero(m))
                    old = nxt.get(q2)
                    nxt[q2] = src if old is None else np.minimum(old, src)
                    continue
                for dy, dx in moves:
                    dst = _shift(src, dy, dx)
                    if dy or dx:
                        dst = np.where(free, dst + 1, INF)
                    n_trans += int(np.count_nonzero(dst < INF))
                    old = nxt.get(q2)
                    nxt[q2] = dst if old is None else np.minimum(old, dst)
    # backward: fewest moves from (k, q, cell) to acceptance after sample N
    B: list[dict[State, np.ndarray]] = [{} for _ in range(N + 2)]
    zero, none = np.zeros(shape, np.int32), np.full(shape, INF, np.int32)
    B[N + 1] = {q: (zero if product.accepting(q) else none) for q in R[N + 1]}
    for k in range(N, -1, -1):
        free = labels.free(k) if k < N else None
        for q in R[k]:
            best = none
            for lab, q2 in product.moves(q, k):
                nb = B[k + 1].get(q2)
                if nb is None:
                    continue
                m = labels.mask(lab, k)
                if free is None:
                    cand = np.where(m, nb, INF)
                else:
                    m = m & free
                    nbf = np.where(free, nb, INF)
                    cand = none
                    for dy, dx in moves:
                        c = _shift(nbf, -dy, -dx)
                        cand = np.minimum(cand, c + 1 if (dy or dx) else c)
                    cand = np.where(m, cand, INF)
                best = np.minimum(best, cand)
            B[k][q] = best
    # the earliest step at which the mission is done and the horizon can be completed
    for k in range(N + 2):
        choice = None
        for q, arr in R[k].items():
            if not product.accepting(q):
                continue
            tot = arr.astype(np.int64) + B[k][q]
            j = int(np.argmin(tot))
            if tot.flat[j] < INF and (choice is None or tot.flat[j] < choice[0]):
                choice = (int(tot.flat[j]), q, divmod(j, g.nx))
        if choice is not None:
            break
    else:
        return SearchResult("infeasible", (), product_states=n_states, transitions=n_trans,
                            seconds=time.perf_counter() - t0,
                            why=f"no path in the product reaches acceptance within the "
                                f"horizon ({N} steps)")
    total, qk, ck = choice
    cells, states = _backtrack(product, labels, R, k, qk, ck, moves)
    fwd_cells, fwd_states = _forward(product, labels, B, k, qk, ck, N, moves)
    cells, states = cells + fwd_cells, states + fwd_states
    return SearchResult("optimal", tuple(cells[:N + 1]), tuple(states[:N + 1]),
                        finish=k - 1, moves=total, product_states=n_states,
                        transitions=n_trans, seconds=time.perf_counter() - t0)


def _backtrack(product, labels, R, k, q, c, moves):
    """Cells and states at samples 0..k-1 of a fewest-move path to (k, q, c)."""
    cells, states = [], []
    for j in range(k - 1, -1, -1):
        target = int(R[j + 1][q][c])
        free = labels.free(j) if j < len(R) - 2 else None
        found = None
        for qp, arr in R[j].items():
            for lab, q2 in product.moves(qp, j):
                if q2 != q:
                    continue
                m = labels.mask(lab, j)
                for dy, dx in (moves if free is not None else ((0, 0),)):
                    cy, cx = c[0] - dy, c[1] - dx
                    if not (0 <= cy < m.shape[0] and 0 <= cx < m.shape[1]):
                        continue
                    if not m[cy, cx] or (free is not None and not (free[cy, cx] and free[c])):
                        continue
                    if int(arr[cy, cx]) + (1 if (dy or dx) else 0) == target:
                        found = (qp, (cy, cx))
                        break
                if found:
                    break
            if found:
                break
        assert found is not None, "backtrack lost the path"  # invariant of the layers
        q, c = found
        cells.append(c)
        states.append(q)
    return cells[::-1], states[::-1]


def _forward(product, labels, B, k, q, c, N, moves):
    """Cells and states at samples k..N of a fewest-move completion from (k, q, c)."""
    cells, states = [], []
    for j in range(k, N + 1):
        cells.append(c)
        states.append(q)
        if j == N:
            break
        free = labels.free(j)
        target = int(B[j][q][c])
        found = None
        for lab, q2 in product.moves(q, j):
            nb = B[j + 1].get(q2)
            if nb is None or not labels.mask(lab, j)[c] or not free[c]:
                continue
            for dy, dx in moves:
                cy, cx = c[0] + dy, c[1] + dx
                if not (0 <= cy < nb.shape[0] and 0 <= cx < nb.shape[1]) or not free[cy, cx]:
                    continue
                if int(nb[cy, cx]) + (1 if (dy or dx) else 0) == target:
                    found = (q2, (cy, cx))
                    break
            if found:
                break
        assert found is not None, "forward completion lost the path"
        q, c = found
    return cells, states


def lasso(product: Product, labels: Labels, start: tuple[int, int], N: int,
          moves: tuple[tuple[int, int], ...], time_limit: float | None = None) -> SearchResult:
    """A shortest prefix-plus-cycle run of the untimed product (static labels; the
    product built with ``H = inf``), unrolled over samples 0..N."""
    import networkx as nx

    t0 = time.perf_counter()
    g = labels.grid
    free = labels.free(1)
    G = nx.DiGraph()
    src = (product.initial(), start)
    G.add_node(src)
    frontier, dist = [src], {src: 0}
    n_trans = 0
    while frontier:
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            return SearchResult("time-limit", (), product_states=len(dist), transitions=n_trans,
                                seconds=time.perf_counter() - t0, why="time limit reached")
        nxt = []
        for node in frontier:
            q, (cy, cx) = node
            t = 0 if node is src else 1
            if not free[cy, cx]:
                continue
            for lab, q2 in product.moves(q, t):
                if not labels.mask(lab, t)[cy, cx]:
                    continue
                for dy, dx in moves:
                    y, x = cy + dy, cx + dx
                    if 0 <= y < g.ny and 0 <= x < g.nx and free[y, x]:
                        v = (q2, (y, x))
                        n_trans += 1
                        G.add_edge(node, v)
                        if v not in dist:
                            dist[v] = dist[node] + 1
                            nxt.append(v)
        frontier = nxt
    best = None
    for comp in nx.strongly_connected_components(G):
        entry = min(comp, key=lambda v: dist[v])
        if len(comp) == 1 and not G.has_edge(entry, entry):
            continue
        if best is not None and dist[entry] >= best[0]:
            continue
        sub = G.subgraph(comp)
        cyc = min((nx.shortest_path(sub, nb, entry) for nb in sub.successors(entry)),
                  key=len)
        cost = dist[entry] + len(cyc)
        if best is None or cost < best[0] + best[1]:
            best = (dist[entry], len(cyc), entry, cyc)
    for v in G.nodes:                                # waiting in place: a 1-step cycle
        if G.has_edge(v, v) and (best is None or dist[v] + 1 <= best[0] + best[1]):
            best = (dist[v], 1, v, [v])
    if best is None:
        return SearchResult("infeasible", (), product_states=len(dist), transitions=n_trans,
                            seconds=time.perf_counter() - t0,
                            why="no cycle of the product can be reached: no infinite run "
                                "satisfies the formula")
    plen, clen, entry, cyc = best
    prefix = nx.shortest_path(G, src, entry)        # src .. entry
    loop = list(cyc)                                 # a successor of entry .. entry
    run = list(prefix)
    while len(run) < N + 1:
        run.extend(loop)
    run = run[:N + 1]
    return SearchResult("optimal", tuple(c for _, c in run), tuple(q for q, _ in run),
                        finish=None, moves=sum(1 for a, b in zip(run, run[1:]) if a[1] != b[1]),
                        product_states=len(dist), transitions=n_trans,
                        seconds=time.perf_counter() - t0, lasso=(plen, clen))
