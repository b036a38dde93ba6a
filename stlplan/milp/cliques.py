"""Maximal cliques of a small graph, for the clique rows of disjoint regions.

Bron and Kerbosch (CACM 1973) with Tomita's pivot (the vertex of P | X with the most
neighbours in P), over Python ints as bit sets. The graphs here have one vertex per
region atom of a mission (a few dozen at most), so this replaces importing networkx,
which costs 0.25-0.4 s of every plan's build (benchmarks/README.md, "Update 12").
``tests/milp/test_cliques.py`` compares it with ``networkx.find_cliques``.
"""

from __future__ import annotations

from collections.abc import Iterable


def maximal_cliques(n: int, edges: Iterable[tuple[int, int]]) -> list[list[int]]:
    """Return every maximal clique of the graph on vertices 0..n-1, each sorted.

    Parameters
    ----------
    n : int
        The number of vertices.
    edges : iterable of (int, int)
        The undirected edges (no self-loops).

    Returns
    -------
    list of list of int
        The maximal cliques (an isolated vertex is a clique of one), in the order the
        recursion finds them.

    Examples
    --------
    >>> maximal_cliques(4, [(0, 1), (1, 2), (0, 2), (2, 3)])
    [[0, 1, 2], [2, 3]]
    """
    if n == 0:
        return []
    adj = [0] * n
    for i, j in edges:
        adj[i] |= 1 << j
        adj[j] |= 1 << i
    found: list[list[int]] = []

    def expand(r: int, p: int, x: int) -> None:
        if not p and not x:
            found.append([v for v in range(n) if r >> v & 1])
            return
        pivot = max(_members(p | x), key=lambda u: (adj[u] & p).bit_count())
        for v in _members(p & ~adj[pivot]):
            expand(r | 1 << v, p & adj[v], x & adj[v])
            p &= ~(1 << v)
            x |= 1 << v

    expand(0, (1 << n) - 1, 0)
    return found


def _members(s: int) -> list[int]:
    """Return the vertices of the bit set ``s``, lowest first."""
    out = []
    while s:
        low = s & -s
        out.append(low.bit_length() - 1)
        s ^= low
    return out
