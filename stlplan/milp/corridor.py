"""A valid upper bound on rho from a corridor of boxes.

Part of ``FormulaEncoder`` (stlplan/milp/encode.py), through
``RobustnessBounds.bound_rho``.

The pattern: among the top-level conjuncts of the formula, ``G[0,b] (in(S_1) | ... |
in(S_n))`` (the agent stays in the union of the boxes S_i: stepping stones, corridors,
roads) and ``F[c,d] in(Goal)`` for the same agent, every region a static box that is
present at every sample (or written as its four bounds, ``x >= a & x <= b & y >= c &
y <= d``, as stlpy writes regions), and the ``G`` window covering every witness sample of the
``F``. Its LP relaxation lets the fractional binaries "teleport" between boxes, so
SCIP proves an optimum such as SteppingStones' 0.0527 (set by one jump between two
stones) only by branching over which boxes are used when (2,807 nodes at T = 50).

The bound. Let D = [dlo, dhi] (per axis, metres) enclose every step p(k+1) - p(k)
of the agent's position (``step_bounds``: the interval image of (A - I) x + B u + c
over the reachable box of x at each sample and the input box; for a switched model,
such as the unicycle's linearisations, D is the whole plane and the bound still holds).
Take any solution of the MILP with robustness r. At every sample t <= b some box
S_{k_t} holds p(t) with margin r (its rows are active: p(t) in S_{k_t} shrunk by r;
in every ``option disjunctions`` encoding an integral solution's active disjunction
activates one disjunct fully), p(0) is the start, and at its witness w <= b the
goal's rows are active too. So:

- p(0) lies in S_{k_0} shrunk by r: r <= start_cap(k_0), the start's robustness in it;
- consecutive boxes i = k_t, j = k_{t+1} hold p(t) and p(t+1) = p(t) + delta with
  delta in D: per axis, [lo_j + r, hi_j - r] - [lo_i + r, hi_i - r] meets [dlo, dhi],
  i.e. r <= (dhi + hi_i - lo_j) / 2 and r <= (hi_j - lo_i - dlo) / 2, and both shrunk
  boxes are non-empty, r <= the half-widths: r <= cap(i, j), the least of these;
- p(w) lies in S_{k_w} and Goal both shrunk by r: r <= goal_cap(k_w) = the least
  over the axes of (min(hi_k, hi_g) - max(lo_k, lo_g)) / 2.

So r is at most the bottleneck (the least capacity) of the walk k_0 .. k_w in the
directed graph with these capacities, hence at most the widest-path bottleneck from
the start to any box, combined with its goal capacity: ``corridor_bound``. Every
feasible solution satisfies rho <= that bound (it only forgets the dynamics beyond one
step and the number of steps), so adding it never cuts one off; it is exact when the
best walk is realisable, as on SteppingStones (0.052717, the optimum at every
horizon). Any other formula shape or region kind gets no bound (inf).
"""

from __future__ import annotations

import numpy as np

from stlplan.logic import ast
from stlplan.mission.model import Mission

#: metres added to the bound, so that rounding in the capacities (~1e-16) cannot cut
#: off a solution whose rows hold exactly; far below the solvers' feasibility
#: tolerance (1e-6), so a plan's robustness is the bound's within that tolerance
SLACK = 1e-12


def corridor_bound(lo: np.ndarray, hi: np.ndarray, start: np.ndarray, dlo: np.ndarray,
                   dhi: np.ndarray, glo: np.ndarray, ghi: np.ndarray) -> float:
    """Return the widest walk's margin: a valid upper bound on rho.

    The largest robustness r for which some walk through the boxes starts at
    ``start``, moves by at most the step box per sample and ends in a box that meets
    the goal, every point with margin r (module docstring: a valid bound on rho).

    Parameters
    ----------
    lo, hi : numpy.ndarray, shape (n, 2)
        Metres: the corners of the n boxes of the union (x, y).
    start : numpy.ndarray, shape (2,)
        Metres: the agent's position at sample 0.
    dlo, dhi : numpy.ndarray, shape (2,)
        Metres: bounds of one step p(k+1) - p(k) (may be infinite).
    glo, ghi : numpy.ndarray, shape (2,)
        Metres: the corners of the goal box.

    Returns
    -------
    float
        The bound (metres; negative when even the best walk needs the boxes grown).
    """
    hw = (hi - lo) / 2                                          # (n, 2)
    n = len(lo)
    cap = np.minimum.reduce([(dhi + hi[:, None] - lo[None]) / 2,   # (n, n, 2): i -> j
                             (hi[None] - lo[:, None] - dlo) / 2,
                             np.broadcast_to(hw[:, None], (n, n, 2)),
                             np.broadcast_to(hw[None], (n, n, 2))]).min(axis=-1)
    widest = np.minimum(start - lo, hi - start).min(axis=1)     # walks of length 0
    for _ in range(len(lo)):                                    # Bellman-Ford on max-min
        longer = np.maximum(widest, np.minimum(widest[:, None], cap).max(axis=0))
        if np.array_equal(longer, widest):
            break
        widest = longer
    goal = ((np.minimum(hi, ghi) - np.maximum(lo, glo)) / 2).min(axis=1)
    return float(np.max(np.minimum(widest, goal)))


def _box(mission: Mission, atom: ast.Formula, samples: np.ndarray
         ) -> tuple[str, np.ndarray, np.ndarray] | None:
    """Return (agent, lo, hi) of ``in(R)`` for a static box R present at every sample.

    R is grown by the atom's buffer; a conjunction of bounds on x and y is its box too
    (``_predicate_box``); None for anything else.
    """
    if isinstance(atom, ast.And):
        return _predicate_box(atom)
    if not isinstance(atom, ast.InRegion) or atom.agent is None:
        return None
    region = mission.regions[atom.region]
    if (region.shape.kind != "box" or region.velocity is not None
            or not np.all(region.present(samples))):
        return None
    xmin, xmax, ymin, ymax = region.shape.data
    return (atom.agent, np.array([xmin, ymin]) - atom.buffer,
            np.array([xmax, ymax]) + atom.buffer)


def _predicate_box(f: ast.And) -> tuple[str, np.ndarray, np.ndarray] | None:
    """Return (agent, lo, hi) of ``x >= a & x <= b & y >= c & y <= d`` (raw predicates).

    Each conjunct one bound on one agent's x or y with coefficient +-1 (several on one
    side: the tightest), both sides of both axes given. Its MILP rows are a box's: p(t)
    within the box shrunk by rho wherever the conjunction is active, as ``in(box)``'s
    (stlpy writes its regions so). None for anything else.
    """
    lo, hi = {"x": -np.inf, "y": -np.inf}, {"x": np.inf, "y": np.inf}
    agents, stack = set(), list(f.args)
    while stack:
        g = stack.pop()
        if isinstance(g, ast.And):
            stack.extend(g.args)
            continue
        if not isinstance(g, ast.LinPred) or len(g.terms) != 1:
            return None
        c, v = g.terms[0]
        if v.name not in lo or v.index is not None or v.agent is None or abs(c) != 1.0:
            return None
        sign = 1.0 if g.op in (">=", ">") else -1.0     # robustness sign (c x - rhs)
        if sign * c > 0:                                # x - sign rhs: a lower side
            lo[v.name] = max(lo[v.name], sign * g.rhs)
        else:                                           # -sign rhs - x: an upper side
            hi[v.name] = min(hi[v.name], -sign * g.rhs)
        agents.add(v.agent)
    corners = np.array([lo["x"], lo["y"], hi["x"], hi["y"]])
    if len(agents) != 1 or not np.all(np.isfinite(corners)):
        return None
    return agents.pop(), corners[:2], corners[2:]


def _union(mission: Mission, part: ast.Formula, dt: float, samples: np.ndarray
           ) -> tuple[str, int, np.ndarray, np.ndarray] | None:
    """Return (agent, last sample, lo (n, 2), hi (n, 2)) of ``G[0,b] (in(S_1) | ..)``.

    Only for a conjunct whose window lies within the samples (else the encoder does not
    require it at every sample of [0, b]); None for anything else.
    """
    if not isinstance(part, ast.Always):
        return None
    a, b = part.interval.steps(dt)
    last = len(samples) - 1
    if a != 0 or (b is not None and b > last):
        return None
    stack, boxes = [part.child], []
    while stack:                                 # the leaves of nested |
        f = stack.pop()
        if isinstance(f, ast.Or):
            stack.extend(f.args)
            continue
        box = _box(mission, f, samples)
        if box is None:
            return None
        boxes.append(box)
    if len({agent for agent, _, _ in boxes}) != 1:
        return None
    return (boxes[0][0], last if b is None else b, np.array([lo for _, lo, _ in boxes]),
            np.array([hi for _, _, hi in boxes]))


def _goal(mission: Mission, part: ast.Formula, dt: float, samples: np.ndarray
          ) -> tuple[str, int, np.ndarray, np.ndarray] | None:
    """Return (agent, last witness sample, lo, hi) of a conjunct ``F[c,d] in(Goal)``.

    Only with a witness sample within the horizon (without one the encoder does not
    require the goal at all: ``TemporalRows._once``); None for anything else.
    """
    if not isinstance(part, ast.Eventually):
        return None
    box = _box(mission, part.child, samples)
    if box is None:
        return None
    c, d = part.interval.steps(dt)
    last = len(samples) - 1 if d is None else min(d, len(samples) - 1)
    return None if c > last else (box[0], last, box[1], box[2])


def formula_corridor_bound(mission: Mission, conjuncts: list[ast.Formula], dt: float,
                           starts: dict[str, np.ndarray],
                           steps: dict[str, tuple[np.ndarray, np.ndarray]]) -> float:
    """Return the least ``corridor_bound`` over the formula's corridor conjuncts.

    The least ``corridor_bound`` over the pairs of top-level conjuncts of the
    corridor pattern (module docstring): a valid upper bound on rho, inf when no pair
    fits.

    Parameters
    ----------
    mission : Mission
        The mission (its regions).
    conjuncts : list of ast.Formula
        The top-level conjuncts of the NNF formula required at t = 0.
    dt : float
        Time units per sample.
    starts : dict of str to numpy.ndarray
        Each agent's (x, y) at sample 0, metres.
    steps : dict of str to (numpy.ndarray, numpy.ndarray)
        Each agent's bounds (dlo, dhi) of one step of (x, y), metres.

    Returns
    -------
    float
        The bound (metres), or inf.
    """
    samples = np.arange(mission.steps + 1) * dt
    unions = [u for u in (_union(mission, p, dt, samples) for p in conjuncts) if u]
    goals = [g for g in (_goal(mission, p, dt, samples) for p in conjuncts) if g]
    bound = np.inf
    for agent, end, lo, hi in unions:
        for who, last, glo, ghi in goals:
            if who == agent and last <= end:
                bound = min(bound, corridor_bound(lo, hi, starts[agent], *steps[agent],
                                                  glo, ghi) + SLACK)
    return bound
