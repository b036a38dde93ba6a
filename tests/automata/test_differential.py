"""Randomized differential test of the timed-automata planner against a brute force
written here (issue 13).

Missions: n x n grids (n = 3..5) of 1 m cells, regions A and B made of whole cells,
static walls, doors (present during a closed interval) and moving carts, nested
bounded F / G / U formulas, 4 or 8 neighbours, time step 1 or 0.5. The oracle knows
nothing of automata: it enumerates the cell paths layer by layer (one (valuation
word, cell) pair per class, with its fewest moves), evaluates the formula directly on
the word of valuations with the literals after the prefix taken false (a prefix
"decides" the formula when it holds whatever comes after), and finds

- the least T at which some valid prefix decides the formula and can still be
  continued to the horizon (the planner's finish time), or that none exists;
- the fewest moves of a path to the horizon done at T.

A move during step k (4 neighbours, or a diagonal) needs both cells free of every
obstacle during [k dt, (k+1) dt] (an obstacle blocks a cell while it shares interior
points with it, computed exactly from the boxes' motion). A diagonal move also passes
the shared corner: the oracle brackets it between a relaxed rule (the two cells beside
the move free) and a strict one (also with the same valuation as the cell it leaves);
the planner, whose corner rule lies between, must be optimal for the strict rule and
valid for the relaxed one. Every plan's refined trajectory must pass the monitor.
"""

from __future__ import annotations

import math
import random

import pytest

from stlplan.automata.planner import AutomataOptions, plan_automata
from stlplan.logic.robustness import robustness
from stlplan.mission.loader import loads_mission

INF = math.inf

# ---------------------------------------------------------------- formulas
# A formula is a tuple: ("ap", name, positive), ("and", f, g), ("or", f, g),
# ("F", a, b, f), ("G", a, b, f), ("U", a, b, f, g); bounds in samples.


def _atom(rng: random.Random):
    return ("ap", rng.choice("AB"), rng.random() < 0.7)


def _formula(rng: random.Random, depth: int, budget: int, multi: bool = False):
    """A random formula whose horizon (in samples) is at most ``budget``. Under G or on
    the left of U (``multi``: needed at many steps) windows start at 0, the fragment
    the translation covers (``stlplan.automata.mitl``)."""
    if depth == 0 or budget < 2 or rng.random() < 0.2:
        return _atom(rng)
    kind = rng.choice(["F", "F", "G", "U", "U", "and", "or"])
    if kind in ("and", "or"):
        return (kind, _formula(rng, depth - 1, budget, multi),
                _formula(rng, depth - 1, budget, multi))
    b = rng.randint(1, budget)
    a = 0 if multi else rng.randint(0, b - 1)      # MITL: non-punctual windows
    if kind == "U":
        return ("U", a, b, _formula(rng, depth - 1, budget - b, True),
                _formula(rng, depth - 1, budget - b, multi))
    return (kind, a, b, _formula(rng, depth - 1, budget - b, multi or kind == "G"))


def _text(f, dt: float) -> str:
    k = f[0]
    if k == "ap":
        return f[1] if f[2] else f"!{f[1]}"
    if k in ("and", "or"):
        op = " & " if k == "and" else " | "
        return f"({_text(f[1], dt)}{op}{_text(f[2], dt)})"
    w = f"[{f[1] * dt:g},{f[2] * dt:g}]"
    if k == "U":
        return f"({_text(f[3], dt)} U{w} {_text(f[4], dt)})"
    return f"{k}{w} {_text(f[3], dt)}"


def _holds(f, t: int, word: list[dict[str, bool]]) -> bool:
    """Discrete-time semantics (docs/design.md; until's inner range half-open) on the
    known prefix ``word``; every literal after it is false (pessimistic)."""
    k = f[0]
    if k == "ap":
        return t < len(word) and word[t][f[1]] == f[2]
    if k == "and":
        return _holds(f[1], t, word) and _holds(f[2], t, word)
    if k == "or":
        return _holds(f[1], t, word) or _holds(f[2], t, word)
    a, b = f[1], f[2]
    if k == "F":
        return any(_holds(f[3], j, word) for j in range(t + a, t + b + 1))
    if k == "G":
        return all(_holds(f[3], j, word) for j in range(t + a, t + b + 1))
    return any(_holds(f[4], j, word) and all(_holds(f[3], i, word) for i in range(t, j))
               for j in range(t + a, t + b + 1))


def _horizon(f) -> int:
    k = f[0]
    if k == "ap":
        return 0
    if k in ("and", "or"):
        return max(_horizon(f[1]), _horizon(f[2]))
    return f[2] + max(_horizon(g) for g in f[3:])


# ---------------------------------------------------------------- worlds

def _blocked(ob, iy: int, ix: int, t0: float, t1: float) -> bool:
    """Whether obstacle ``ob`` shares interior points with cell (iy, ix) at some time of
    [t0, t1], exactly: the box (x0 + vx t, x1 + vx t) x (y0 + vy t, y1 + vy t) meets the
    open cell iff four strict linear inequalities in t hold; with the closed window
    (and the closed presence interval of a door) they leave an interval of times."""
    if ob["during"] is not None:
        t0, t1 = max(t0, ob["during"][0]), min(t1, ob["during"][1])
        if t0 > t1:
            return False
    x0, x1, y0, y1 = ob["box"]
    vx, vy = ob["v"]
    lo, hi, lo_open, hi_open = t0, t1, False, False
    # coef * t < rhs
    for coef, rhs in ((vx, ix + 1 - x0), (-vx, x1 - ix), (vy, iy + 1 - y0), (-vy, y1 - iy)):
        if coef == 0:
            if not 0 < rhs:
                return False
            continue
        bound = rhs / coef
        if coef > 0 and bound <= hi:
            hi, hi_open = bound, True
        elif coef < 0 and bound >= lo:
            lo, lo_open = bound, True
    return lo < hi or (lo == hi and not lo_open and not hi_open)


def _world(rng: random.Random, n: int, N: int, dt: float):
    cells = [(iy, ix) for iy in range(n) for ix in range(n)]
    start = (0, 0)
    rest = [c for c in cells if c != start]
    rng.shuffle(rest)
    regions = {}
    for name in "AB":
        iy, ix = rest.pop()
        w = 2 if (rng.random() < 0.3 and ix + 1 < n and (iy, ix + 1) in rest) else 1
        if w == 2:
            rest.remove((iy, ix + 1))
        regions[name] = (ix, ix + w, iy, iy + 1)
    obstacles = []
    for _ in range(rng.choice([0, 0, 1, 1, 2])):
        kind = rng.choice(["wall", "door", "cart"])
        iy, ix = rest.pop()
        ob = {"box": (ix, ix + 1, iy, iy + 1), "v": (0.0, 0.0), "during": None}
        if kind == "door":
            a = rng.randint(0, N - 1) * dt
            ob["during"] = (a, a + rng.randint(1, 3) * dt)
        elif kind == "cart":
            ob["v"] = (rng.choice([0.0, 0.25, -0.25, 0.5]), rng.choice([0.0, 0.25, -0.5]))
        obstacles.append(ob)
    return regions, obstacles


def _mission_text(n, N, dt, regions, obstacles, formula_text) -> str:
    lines = ["mission diff", "dialect MITL", f"time step {dt:g} horizon {N * dt:g}",
             f"workspace box(0, {n}, 0, {n})"]
    for name, (x0, x1, y0, y1) in regions.items():
        lines.append(f"region {name} = box({x0}, {x1}, {y0}, {y1})")
    for i, ob in enumerate(obstacles):
        x0, x1, y0, y1 = ob["box"]
        line = f"obstacle o{i} = box({x0}, {x1}, {y0}, {y1})"
        if ob["v"] != (0.0, 0.0):
            line += f" moving ({ob['v'][0]:g}, {ob['v'][1]:g})"
        if ob["during"] is not None:
            line += f" closed during [{ob['during'][0]:g}, {ob['during'][1]:g}]"
        lines.append(line)
    lines += ["agent robot : unicycle {", "  start (0.5, 0.5)", "}",
              f"require {formula_text}", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- the oracle

class Oracle:
    """Brute force over (cell, time) paths (see the module doc)."""

    def __init__(self, n, N, dt, regions, obstacles, neighbours, strict_corner):
        self.n, self.N, self.dt = n, N, dt
        self.regions, self.obstacles = regions, obstacles
        d = [(0, 0), (0, 1), (1, 0), (0, -1), (-1, 0)]
        if neighbours == 8:
            d += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
        self.dirs, self.strict = d, strict_corner
        self.free = [{(iy, ix): not any(_blocked(o, iy, ix, k * dt, (k + 1) * dt)
                                        for o in obstacles)
                      for iy in range(n) for ix in range(n)} for k in range(N)]

    def val(self, c) -> dict[str, bool]:
        iy, ix = c
        return {name: x0 <= ix < x1 and y0 <= iy < y1
                for name, (x0, x1, y0, y1) in self.regions.items()}

    def steps(self, c, k, strict: bool | None = None):
        """The cells reachable from c during step k (legal moves; ``strict``: the
        corner rule, default the oracle's)."""
        strict = self.strict if strict is None else strict
        free = self.free[k]
        if not free[c]:
            return
        for dy, dx in self.dirs:
            d = (c[0] + dy, c[1] + dx)
            if d not in free or not free[d]:
                continue
            if dy and dx:
                side = [(c[0] + dy, c[1]), (c[0], c[1] + dx)]
                if not all(free[s] for s in side):
                    continue
                if strict and any(self.val(s) != self.val(c) for s in side):
                    continue
            yield d

    def completion(self) -> list[dict]:
        """comp[k][c]: fewest moves from (c, sample k) to the horizon (INF: none)."""
        cells = list(self.free[0]) if self.N else [(iy, ix) for iy in range(self.n)
                                                      for ix in range(self.n)]
        comp = [dict() for _ in range(self.N + 1)]
        comp[self.N] = {c: 0 for c in cells}
        for k in range(self.N - 1, -1, -1):
            for c in cells:
                comp[k][c] = min((comp[k + 1][d] + (d != c) for d in self.steps(c, k)),
                                 default=INF)
        return comp

    def solve(self, f):
        """(finish sample, fewest moves) or None."""
        comp = self.completion()
        layer = {((tuple(sorted(self.val((0, 0)).items())),), (0, 0)): 0}
        for T in range(self.N + 1):
            best = INF
            for (word, c), m in layer.items():
                if comp[T][c] < INF and _holds(f, 0, [dict(w) for w in word]):
                    best = min(best, m + comp[T][c])
            if best < INF:
                return T, best
            if T == self.N:
                return None
            nxt: dict = {}
            for (word, c), m in layer.items():
                for d in self.steps(c, T):
                    key = (word + (tuple(sorted(self.val(d).items())),), d)
                    mm = m + (d != c)
                    if mm < nxt.get(key, INF):
                        nxt[key] = mm
            layer = nxt
        return None


# ---------------------------------------------------------------- the check

def _case(seed: int, budget: int = 5):
    """A random mission; ``budget`` bounds the formula's horizon (samples)."""
    rng = random.Random(seed)
    n = rng.randint(3, 5)
    dt = rng.choice([1.0, 0.5])
    neighbours = rng.choice([4, 8])
    f = _formula(rng, rng.randint(1, 3), budget)
    N = max(_horizon(f), 2) + rng.randint(0, 2)
    regions, obstacles = _world(rng, n, N, dt)
    return n, N, dt, neighbours, f, regions, obstacles


def _valid_path(oracle: Oracle, cells) -> bool:
    """A path from the start of legal moves (the relaxed corner rule)."""
    return cells[0] == (0, 0) and all(cells[k + 1] in set(oracle.steps(cells[k], k, False))
                                      for k in range(len(cells) - 1))


def check(seed: int, budget: int = 5) -> None:
    n, N, dt, neighbours, f, regions, obstacles = _case(seed, budget)
    text = _mission_text(n, N, dt, regions, obstacles, _text(f, dt))
    m = loads_mission(text)
    p = plan_automata(m, AutomataOptions(neighbours=neighbours))
    strict = Oracle(n, N, dt, regions, obstacles, neighbours, strict_corner=True)
    want = strict.solve(f)
    lower = want if neighbours == 4 else Oracle(n, N, dt, regions, obstacles, neighbours,
                                                 strict_corner=False).solve(f)
    ctx = f"seed {seed}:\n{text}"
    if lower is None:
        assert p.status == "infeasible", ctx
        return
    if p.status == "infeasible":
        assert want is None, f"{ctx}\nthe oracle finds {want}"
        return
    assert p.status == "optimal", ctx
    tr = p.trajectories[0]
    S = (len(tr.times) - 1) // N
    xy = tr.states[::S, :2]
    cells = [(int(math.floor(y)), int(math.floor(x))) for x, y in xy]
    assert _valid_path(strict, cells), f"{ctx}\nan illegal cell path {cells}"
    word = [strict.val(c) for c in cells[: int(round(p.stats["finish_time"] / dt)) + 1]]
    assert len(cells) == N + 1, ctx
    assert _holds(f, 0, word), f"{ctx}\nthe cell path does not decide the formula"
    finish = int(round(p.stats["finish_time"] / dt))
    got = (finish, p.stats["moves"])
    assert got >= lower, f"{ctx}\n{got} below the relaxed oracle's {lower}"
    if want is not None:
        assert finish <= want[0], f"{ctx}\nnot least time: {got} vs {want}"
    if neighbours == 4 or want == lower:
        assert got == want, f"{ctx}\n{got} vs {want}"
    # the refined trajectory passes the monitor on its own samples
    rho = robustness(m.formula, p.trace(), m.regions)
    assert rho > 0 and p.satisfied and p.exit_code == 0, f"{ctx}\nmonitor {rho}"
    assert rho == p.robustness


@pytest.mark.parametrize("block", range(10))
def test_planner_agrees_with_brute_force(block):
    for seed in range(block * 30, block * 30 + 30):
        check(seed)


@pytest.mark.slow
@pytest.mark.parametrize("block", range(40))
def test_planner_agrees_with_brute_force_many(block):
    for seed in range(10_000 + block * 100, 10_000 + block * 100 + 100):
        check(seed, budget=7)


def test_the_oracle_is_not_vacuous():
    """The random cases mix verdicts and moves: some infeasible, many with moves."""
    kinds = {"infeasible": 0, "moves": 0}
    for seed in range(300):
        n, N, dt, neighbours, f, regions, obstacles = _case(seed)
        got = Oracle(n, N, dt, regions, obstacles, neighbours, True).solve(f)
        kinds["infeasible" if got is None else "moves"] += got is None or got[1] > 0
    assert kinds["infeasible"] >= 10 and kinds["moves"] >= 50


def test_blocked_is_exact_for_a_moving_box():
    cart = {"box": (0, 1, 0, 1), "v": (0.5, 0.0), "during": None}
    assert _blocked(cart, 0, 1, 0.0, 1.0)              # it enters cell 1 at once
    assert not _blocked(cart, 0, 2, 0.0, 2.0)          # it touches cell 2 only at t = 2
    assert _blocked(cart, 0, 2, 0.0, 2.1)
    door = {"box": (1, 2, 0, 1), "v": (0.0, 0.0), "during": (2.0, 3.0)}
    assert _blocked(door, 0, 1, 1.0, 2.0) and not _blocked(door, 0, 1, 0.0, 1.9)


def test_moves_to_the_4_neighbours_keep_a_speed_bound_of_one_cell_per_step():
    """With |v| <= cell / dt every 4-neighbour plan's refinement keeps the bound (the
    sub-steps and routes chosen for it) and still passes the monitor."""
    checked = 0
    for seed in range(80):
        n, N, dt, _, f, regions, obstacles = _case(seed)
        text = _mission_text(n, N, dt, regions, obstacles, _text(f, dt)).replace(
            "  start (0.5, 0.5)\n", f"  start (0.5, 0.5)\n  input |v| <= {1 / dt:g}\n")
        m = loads_mission(text)
        p = plan_automata(m, AutomataOptions(neighbours=4))
        if p.status != "optimal":
            continue
        checked += 1
        v = p.trajectories[0].inputs[:, 0]
        assert abs(v).max() <= 1 / dt + 1e-9, f"seed {seed}:\n{text}"
        assert p.satisfied and p.robustness == robustness(m.formula, p.trace(), m.regions)
    assert checked >= 25
