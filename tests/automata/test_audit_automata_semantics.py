"""Audit (r2e) of the timed-automata planner's semantics against brute force.

What ``test_differential.py`` and ``test_uppaal_semantics.py`` leave out, checked here
against an oracle written in this file (it knows nothing of automata):

- the whole MITL fragment in plans: release, ``X``, negated temporal operators and
  unbounded windows ``[a, inf]``, besides F / G / U (the oracle evaluates the
  formula in negation normal form from the monitor's definitions);
- a recurrence ``G (...)`` with no infinite run on the grid may still have a plan
  within the horizon (the monitor checks an unbounded G only up to it): the lasso's
  "no cycle" is not "no plan";
- lassos: the cycle repeats, and unrolled far past the horizon the word still
  satisfies the formula;
- grids of decimal cells (0.1, 0.3 m ...) and offset origins: a region that is a cell
  exactly, or a wall beside one, must not be lost to rounding (``0.1 * 3 != 0.3``);
- the refined trajectory between samples (the unicycle's exact flow, 30 points per
  sub-step): in the step's cells, out of every obstacle at every instant, and every
  sample at least cell/8 inside its cell.
"""

from __future__ import annotations

import math
import random

import numpy as np

from stlplan.automata.planner import AutomataOptions, plan_automata
from stlplan.cli import main
from stlplan.logic.robustness import robustness
from stlplan.mission.loader import loads_mission
from tests.automata.test_differential import Oracle as _CellOracle
from tests.automata.test_differential import _world

INF = math.inf

# ---------------------------------------------------------------- formulas
# ("ap", name, positive), ("and"|"or", f, g), ("not", f), ("X", f),
# ("F"|"G", a, b, f), ("U"|"R", a, b, f, g); bounds in samples, b None: unbounded.


def _hz(f) -> int:
    k = f[0]
    if k == "ap":
        return 0
    if k in ("and", "or"):
        return max(_hz(f[1]), _hz(f[2]))
    if k in ("not", "X"):
        return _hz(f[1]) + (k == "X")
    return (f[1] if f[2] is None else f[2]) + max(_hz(g) for g in f[3:])


def _nnf(f, neg: bool = False):
    k = f[0]
    if k == "ap":
        return ("ap", f[1], f[2] != neg)
    if k == "not":
        return _nnf(f[1], not neg)
    if k in ("and", "or"):
        return ({"and": "or", "or": "and"}[k] if neg else k, _nnf(f[1], neg), _nnf(f[2], neg))
    if k == "X":
        return ("X", _nnf(f[1], neg))
    dual = {"F": "G", "G": "F", "U": "R", "R": "U"}
    return (dual[k] if neg else k, f[1], f[2], *(_nnf(g, neg) for g in f[3:]))


def _holds(f, t: int, word: list[dict[str, bool]], N: int) -> bool:
    """The monitor's semantics (README "Semantics"; unbounded windows end where the
    operands' horizons still fit in samples 0..N) on a formula in NNF; literals past
    the known ``word`` are false (so a prefix that makes it true decides it)."""
    k = f[0]
    if k == "ap":
        return t < len(word) and word[t][f[1]] == f[2]
    if k == "and":
        return _holds(f[1], t, word, N) and _holds(f[2], t, word, N)
    if k == "or":
        return _holds(f[1], t, word, N) or _holds(f[2], t, word, N)
    if k == "X":
        return _holds(f[1], t + 1, word, N)
    a, b = f[1], f[2]
    hi = t + b if b is not None else N - max(_hz(g) for g in f[3:])
    js = range(t + a, hi + 1)
    if k == "F":
        return any(_holds(f[3], j, word, N) for j in js)
    if k == "G":
        return all(_holds(f[3], j, word, N) for j in js)
    if k == "U":
        return any(_holds(f[4], j, word, N) and all(_holds(f[3], i, word, N)
                                                     for i in range(t, j)) for j in js)
    return all(_holds(f[4], j, word, N) or any(_holds(f[3], i, word, N) for i in range(t, j))
               for j in js)


def _unbounded_safety(f) -> bool:
    """An unbounded G or R (in NNF): the planner's "done" leaves it to the horizon."""
    if f[0] == "ap":
        return False
    if f[0] in ("and", "or", "X"):
        return any(_unbounded_safety(g) for g in f[1:])
    return (f[0] in ("G", "R") and f[2] is None) or any(_unbounded_safety(g) for g in f[3:])


def _text(f, dt: float, rng: random.Random) -> str:
    k = f[0]
    if k == "ap":
        return f[1] if f[2] else f"!{f[1]}"
    if k in ("and", "or"):
        return f"({_text(f[1], dt, rng)}{' & ' if k == 'and' else ' | '}{_text(f[2], dt, rng)})"
    if k == "not":
        return f"!({_text(f[1], dt, rng)})"
    if k == "X":
        return f"X ({_text(f[1], dt, rng)})"
    a, b = f[1], f[2]
    if b is None:
        w = "" if a == 0 and rng.random() < 0.5 else f"[{a * dt:g}, inf]"
    else:
        w = f"[{a * dt:g},{b * dt:g}]"
    if k in ("U", "R"):
        return f"({_text(f[3], dt, rng)} {k}{w} {_text(f[4], dt, rng)})"
    return f"{k}{w} ({_text(f[3], dt, rng)})"


def _formula(rng: random.Random, depth: int, budget: int, multi: bool = False,
             positive: bool = True):
    """Random formula; ``multi``: needed at many steps once in NNF (the translation
    covers windows starting at 0 there); ``positive``: under an even number of !."""
    if depth == 0 or budget < 1 or rng.random() < 0.2:
        return ("ap", rng.choice("AB"), rng.random() < 0.7)
    kind = rng.choice(["F", "G", "U", "R", "and", "or", "not", "X"])
    if kind in ("and", "or"):
        return (kind, _formula(rng, depth - 1, budget, multi, positive),
                _formula(rng, depth - 1, budget, multi, positive))
    if kind == "not":
        return ("not", _formula(rng, depth - 1, budget, multi, not positive))
    if kind == "X":
        if multi:
            return _formula(rng, depth, budget, multi, positive)
        return ("X", _formula(rng, depth - 1, budget - 1, multi, positive))
    nnf_kind = kind if positive else {"F": "G", "G": "F", "U": "R", "R": "U"}[kind]
    b = None if rng.random() < 0.25 else rng.randint(1, budget)
    a = 0 if multi else rng.randint(0, b - 1 if b is not None else 2)
    rest = budget - (b if b is not None else a)
    if kind in ("U", "R"):
        lm, rm = (True, multi) if nnf_kind == "U" else (multi, True)
        return (kind, a, b, _formula(rng, depth - 1, rest, lm, positive),
                _formula(rng, depth - 1, rest, rm, positive))
    return (kind, a, b, _formula(rng, depth - 1, rest, multi or nnf_kind == "G", positive))


# ---------------------------------------------------------------- the oracle

class Oracle(_CellOracle):
    """The cell moves of ``test_differential`` (exact obstacle sweeps, corner rules);
    the formula evaluated here (``_holds``)."""

    def solve_nnf(self, f) -> tuple[bool, tuple[int, int] | None]:
        """(some path to the horizon satisfies f, the least T at which a valid prefix
        decides f and can be completed, with its fewest moves, or None)."""
        N = self.N
        comp = self.completion()
        layer = {((tuple(sorted(self.val((0, 0)).items())),), (0, 0)): 0}
        first = None
        for T in range(N + 1):
            if first is None:
                best = min((m + comp[T][c] for (w, c), m in layer.items()
                            if comp[T][c] < INF and _holds(f, 0, [dict(x) for x in w], N)),
                           default=INF)
                if best < INF:
                    first = (T, int(best))
            if T == N:
                break
            nxt: dict = {}
            for (w, c), m in layer.items():
                for d in self.steps(c, T):
                    key = (w + (tuple(sorted(self.val(d).items())),), d)
                    if m + (d != c) < nxt.get(key, INF):
                        nxt[key] = m + (d != c)
            layer = nxt
        return any(_holds(f, 0, [dict(x) for x in w], N) for w, _ in layer), first


# ---------------------------------------------------------------- missions

def _mission(n, N, dt, regions, obstacles, formula, s=1.0, ox=0.0, oy=0.0, nb=4) -> str:
    """The mission of a unit-cell world scaled by ``s`` and moved to (ox, oy)."""
    def tr(x0, x1, y0, y1):
        return f"box({ox + s * x0!r}, {ox + s * x1!r}, {oy + s * y0!r}, {oy + s * y1!r})"
    lines = ["mission audit", "dialect MITL", f"time step {dt:g} horizon {N * dt:g}",
             f"workspace {tr(0, n, 0, n)}"]
    lines += [f"region {name} = {tr(*b)}" for name, b in regions.items()]
    for i, ob in enumerate(obstacles):
        line = f"obstacle o{i} = {tr(*ob['box'])}"
        if ob["v"] != (0.0, 0.0):
            line += f" moving ({s * ob['v'][0]!r}, {s * ob['v'][1]!r})"
        if ob["during"] is not None:
            line += f" closed during [{ob['during'][0]:g}, {ob['during'][1]:g}]"
        lines.append(line)
    lines += ["agent robot : unicycle {", f"  start ({ox + 0.5 * s!r}, {oy + 0.5 * s!r})", "}",
              f"require {formula}", f"option cell = {s!r}", f"option neighbours = {nb}", ""]
    return "\n".join(lines)


def _case(seed: int):
    rng = random.Random(seed)
    n = rng.randint(3, 4)
    dt = rng.choice([1.0, 0.5])
    nb = rng.choice([4, 4, 8])
    f = _formula(rng, rng.randint(1, 3), 4)
    N = min(max(_hz(f), 2) + rng.randint(0, 3), 7)
    regions, obstacles = _world(rng, n, N, dt)
    return rng, n, N, dt, nb, f, regions, obstacles


def _dense(tr, per: int = 30):
    """The unicycle's exact flow under each sub-step's constant (v, omega), ``per``
    points a sub-step: (times, xy)."""
    ts, pts = [], []
    for i in range(len(tr.times) - 1):
        x, y, th = tr.states[i]
        v, w = tr.inputs[i]
        h = tr.times[i + 1] - tr.times[i]
        for t in np.linspace(0.0, h, per + 1):
            if abs(w) < 1e-15:
                p = (x + v * t * math.cos(th), y + v * t * math.sin(th))
            else:
                p = (x + v / w * (math.sin(th + w * t) - math.sin(th)),
                     y - v / w * (math.cos(th + w * t) - math.cos(th)))
            ts.append(tr.times[i] + t)
            pts.append(p)
        assert math.dist(pts[-1], tr.states[i + 1][:2]) < 1e-9, "a sample off its input's flow"
    return ts, pts


def _check(seed: int, scaled: bool) -> str:
    rng, n, N, dt, nb, f, regions, obstacles = _case(seed)
    s, ox, oy = 1.0, 0.0, 0.0
    if scaled:
        s = rng.choice([0.1, 0.3, 0.7, 2.0])
        ox, oy = rng.choice([0.0, -1.3, 2.7]), rng.choice([0.0, 0.45, -3.1])
    text = _mission(n, N, dt, regions, obstacles, _text(f, dt, rng), s, ox, oy, nb)
    m = loads_mission(text)
    p = plan_automata(m, AutomataOptions(cell=s, neighbours=nb))
    g = _nnf(f)
    strict = Oracle(n, N, dt, regions, obstacles, nb, strict_corner=True)
    feasible, first = strict.solve_nnf(g)
    relaxed = feasible if nb == 4 else Oracle(n, N, dt, regions, obstacles, nb,
                                              strict_corner=False).solve_nnf(g)[0]
    ctx = f"seed {seed}:\n{text}\noracle {feasible} {first}"
    if p.status.value == "infeasible":
        assert not feasible, ctx
        return "infeasible"
    assert p.status.value == "optimal" and relaxed, ctx
    tr = p.trajectories[0]
    S = (len(tr.times) - 1) // N

    def cell_of(x, y):
        return int(math.floor((y - oy) / s + 1e-9)), int(math.floor((x - ox) / s + 1e-9))
    cells = [cell_of(x, y) for x, y in tr.states[::S, :2]]
    assert _holds(g, 0, [strict.val(c) for c in cells], N), ctx
    assert p.satisfied and p.robustness > 0, f"{ctx}\n{p.notes}"
    if "finish_time" in p.stats:          # not a lasso (a recurrence)
        finish, moves = int(round(p.stats["finish_time"] / dt)), p.stats["moves"]
        assert first is not None and finish <= first[0], f"{ctx}\nplanner {finish, moves}"
        if not _unbounded_safety(g) and nb == 4:
            assert (finish, moves) == first, f"{ctx}\nplanner {finish, moves}"
    # every sample after the first step at least cell/8 inside its cell
    for i in range(S, len(tr.times)):
        cy, cx = cells[min(i // S, N)]
        x, y = tr.states[i, :2]
        x0, y0 = ox + cx * s, oy + cy * s
        assert min(x - x0, x0 + s - x, y - y0, y0 + s - y) >= s / 8 - 1e-9, ctx
    # between samples: in the step's cells (the next one only in the last sub-step),
    # never inside an obstacle
    for t, (x, y) in zip(*_dense(tr), strict=True):
        k = min(int(t / dt + 1e-9), N - 1)
        last = t > (k + 1) * dt - dt / S + 1e-9
        assert any(ox + c[1] * s - 1e-9 <= x <= ox + (c[1] + 1) * s + 1e-9
                   and oy + c[0] * s - 1e-9 <= y <= oy + (c[0] + 1) * s + 1e-9
                   for c in ([cells[k], cells[k + 1]] if last else [cells[k]])), \
            f"{ctx}\nt = {t}: ({x}, {y}) outside the cells of step {k}"
        for ob in obstacles:
            if ob["during"] is not None and not ob["during"][0] <= t <= ob["during"][1]:
                continue
            (bx0, bx1, by0, by1), (vx, vy) = ob["box"], ob["v"]
            inside = (ox + s * (bx0 + vx * t) + 1e-9 < x < ox + s * (bx1 + vx * t) - 1e-9
                      and oy + s * (by0 + vy * t) + 1e-9 < y < oy + s * (by1 + vy * t) - 1e-9)
            assert not inside, f"{ctx}\nt = {t}: ({x}, {y}) inside an obstacle"
    return "optimal"


def _count(seeds, scaled: bool) -> dict[str, int]:
    out = {"optimal": 0, "infeasible": 0}
    for seed in seeds:
        out[_check(seed, scaled)] += 1
    return out


def test_release_next_negations_and_unbounded_windows_agree_with_brute_force():
    """Verdict, least time (fewest moves) and the monitor on 150 random missions of the
    whole fragment. Failed before the fix on every ``X``: the monitor read it as the
    next trajectory sample (dt/4 later), not the next step dt."""
    got = _count(range(150), scaled=False)
    assert got["optimal"] >= 40 and got["infeasible"] >= 40, got


def test_plans_on_scaled_decimal_grids_agree_with_brute_force_between_samples():
    """The same worlds with cells of 0.1 .. 2 m and offset origins, and the refined
    path checked between samples. Failed before the fix: cells rounded an ulp outside
    the regions they are (``0.2 + 0.1 > 0.3``) made plans "infeasible"."""
    got = _count(range(300, 380), scaled=True)
    assert got["optimal"] >= 20 and got["infeasible"] >= 20, got


def test_next_is_one_mission_step_in_the_plans_verdict():
    text = ("mission x\ndialect MITL\ntime step 0.5 horizon 1.5\nworkspace box(0, 3, 0, 3)\n"
            "region A = box(1, 2, 0, 1)\nagent robot : unicycle {\n  start (0.5, 0.5)\n}\n"
            "require X (X (A))\noption backend = automata\n")
    p = plan_automata(loads_mission(text))
    assert p.status.value == "optimal" and p.satisfied and p.robustness > 0, p.notes
    assert p.stats["finish_time"] == 1.0


def _decimal_grid(formula_line: str, obstacle_line: str, workspace: str, horizon: int) -> str:
    return (f"mission dec\ndialect MITL\ntime step 1 horizon {horizon}\n"
            f"workspace {workspace}\n{obstacle_line}\n"
            "agent robot : unicycle {\n  start (0.05, 0.05)\n}\n"
            f"require {formula_line}\noption backend = automata\noption cell = 0.1\n")


def test_a_region_that_is_a_cell_of_decimal_size_is_found():
    """Cell 2 of 0.1 m spans [0.2, 0.30000000000000004]: taken as not inside A."""
    m = loads_mission(_decimal_grid("F[0,10] A", "region A = box(0.2, 0.3, 0, 0.1)",
                                    "box(0, 1, 0, 0.1)", 10))
    p = plan_automata(m, AutomataOptions(cell=0.1))
    assert p.status.value == "optimal" and p.satisfied and p.stats["finish_time"] == 2


def test_a_wall_beside_a_row_of_decimal_cells_does_not_block_it():
    """The corridor row y in [0.2, 0.3] overlapped the wall at y >= 0.3 by 4e-17."""
    obstacles = ("region goal = box(0.9, 1, 0, 0.1)\nobstacle wall = box(0, 0.8, 0.3, 0.4)\n"
                 "obstacle wall2 = box(0.1, 0.9, 0, 0.2)")
    m = loads_mission(_decimal_grid("F[0,15] goal", obstacles, "box(0, 1, 0, 0.3)", 15))
    p = plan_automata(m, AutomataOptions(cell=0.1))
    assert p.status.value == "optimal" and p.satisfied and p.stats["moves"] == 13


# ---------------------------------------------------------------- recurrences

def _recurrence(rng: random.Random):
    def bounded(depth):
        if depth == 0 or rng.random() < 0.3:
            return ("ap", rng.choice("AB"), rng.random() < 0.7)
        k = rng.choice(["F", "F", "G", "U", "or", "and"])
        if k in ("and", "or"):
            return (k, bounded(depth - 1), bounded(depth - 1))
        if k == "U":
            return ("U", 0, rng.randint(1, 3), bounded(depth - 1), bounded(depth - 1))
        return (k, 0, rng.randint(1, 3), bounded(depth - 1))
    body = bounded(2)
    if body[0] == "ap":
        body = ("F", 0, rng.randint(1, 3), body)
    f = ("G", 0, None, body)
    if rng.random() < 0.4:
        f = ("and", f, ("G", 0, None, ("ap", rng.choice("AB"), False)) if rng.random() < 0.5
             else ("F", 0, rng.randint(1, 5), ("ap", rng.choice("AB"), True)))
    return f


def _check_recurrence(seed: int) -> str:
    rng = random.Random(seed)
    n, nb = rng.randint(3, 4), rng.choice([4, 8])
    f = _recurrence(rng)
    N = min(max(_hz(f), 2) + rng.randint(0, 4), 8)
    if _hz(f) > N:
        return "skip"
    regions, obstacles = _world(rng, n, N, 1.0)
    obstacles = [o for o in obstacles if o["v"] == (0.0, 0.0) and o["during"] is None]
    text = _mission(n, N, 1.0, regions, obstacles,
                    _text(f, 1.0, rng).replace("[0, inf]", ""), nb=nb)
    m = loads_mission(text)
    p = plan_automata(m, AutomataOptions(neighbours=nb))
    strict = Oracle(n, N, 1.0, regions, obstacles, nb, strict_corner=True)
    relaxed = Oracle(n, N, 1.0, regions, obstacles, nb, strict_corner=False)
    feasible = strict.solve_nnf(f)[0]
    ctx = f"seed {seed}:\n{text}\noracle {feasible}"
    if p.status.value == "infeasible":
        assert not feasible, ctx
        return "infeasible"
    assert p.status.value == "optimal" and relaxed.solve_nnf(f)[0], ctx
    assert p.satisfied and p.robustness > 0, ctx
    if "lasso_prefix_steps" not in p.stats:
        return "fallback" if any("no infinite plan" in n for n in p.notes) else "horizon"
    tr = p.trajectories[0]
    S = (len(tr.times) - 1) // N
    cells = [(int(math.floor(y)), int(math.floor(x))) for x, y in tr.states[::S, :2]]
    a, c = int(p.stats["lasso_prefix_steps"]), int(p.stats["lasso_cycle_steps"])
    assert all(cells[i] == cells[i + c] for i in range(a, N + 1 - c)), ctx
    if a + c <= N:      # unrolled far past the horizon, it still satisfies the formula
        long = cells[:a + 1] + cells[a + 1:a + 1 + c] * (60 // c + 2)
        assert all(long[k + 1] in set(relaxed.steps(long[k], 0)) for k in range(len(long) - 1))
        assert _holds(f, 0, [strict.val(x) for x in long], len(long) - 1), ctx
    return "lasso"


def test_recurrences_lassos_repeat_and_no_cycle_is_not_no_plan():
    """62 random recurrences on static grids: the plan exists iff some path satisfies
    the formula within the horizon; lassos repeat their cycle and hold unrolled. Failed
    before the fix: with no cycle the lasso search said infeasible although a path
    satisfied the formula within the horizon (an unbounded G is checked up to it)."""
    got = {"lasso": 0, "horizon": 0, "fallback": 0, "infeasible": 0, "skip": 0}
    for seed in [*range(60), 191, 296]:      # 191, 296: no cycle, a plan in the horizon
        got[_check_recurrence(seed)] += 1
    assert got["lasso"] >= 15 and got["infeasible"] >= 10 and got["fallback"] >= 2, got


def test_a_recurrence_cut_short_by_the_horizon_has_a_plan():
    """G (F[0,2] A & F[0,2] B), A and B two cells apart: no infinite run (no window of
    3 samples holds both forever), but on horizon 2 the G needs its body at t = 0 only:
    A at 0, B at 2. Was "infeasible" (exit 1)."""
    text = ("mission l\ndialect MITL\ntime step 1 horizon 2\nworkspace box(0, 3, 0, 1)\n"
            "region A = box(0, 1, 0, 1)\nregion B = box(2, 3, 0, 1)\n"
            "agent robot : unicycle {\n  start (0.5, 0.5)\n}\n"
            "require G (F[0,2] A & F[0,2] B)\noption backend = automata\n")
    m = loads_mission(text)
    p = plan_automata(m)
    assert p.status.value == "optimal" and p.satisfied, p.notes
    assert robustness(m.formula, p.trace(), m.regions) > 0
    assert any("no infinite plan" in n for n in p.notes)


def test_the_default_horizon_of_a_formula_is_not_called_the_missions(capsys):
    assert main(["automaton", "--formula", "F[0,1e9] p"]) == 2
    err = capsys.readouterr().err
    assert "default horizon" in err and "mission" not in err
