"""The corridor bound on rho (stlplan/milp/corridor.py): valid, and tight where it
should be.

- ``corridor_bound`` against an independent oracle: random walks of points, each step
  within the step box, scored in the test by the naive robustness of "in some box at
  every sample, in the goal at one": no walk beats the bound; and hand-made cases;
- random corridor missions solved with and without the bound: the same verdict and
  optimum, the bound at least that optimum, every plan's monitor robustness (and a
  naive one from the trajectory) equal to the MILP's;
- the missions the pattern does not fit get no bound;
- SteppingStones (benchmarks/specs): the bound equals the optimum proved without it.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.logic import ast
from stlplan.logic.rewrite import nnf
from stlplan.milp import encode
from stlplan.milp.corridor import SLACK, corridor_bound
from stlplan.milp.planner import build
from stlplan.mission.loader import load_mission, loads_mission

BENCH_SPECS = Path(__file__).resolve().parents[2] / "benchmarks" / "specs"


def _rob(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Robustness of points p (..., 2) in boxes (n, 2): (..., n)."""
    return np.minimum(p[..., None, :] - lo, hi - p[..., None, :]).min(axis=-1)


def _walk_robustness(walk: np.ndarray, lo, hi, glo, ghi) -> float:
    """min over samples of the best box, with the best goal sample (w) as the end."""
    inside = _rob(walk, lo, hi).max(axis=-1)                       # (T,)
    goal = _rob(walk, glo[None], ghi[None])[:, 0]
    prefix = np.minimum.accumulate(inside)
    return float(np.max(np.minimum(prefix, goal)))


def _random_boxes(rng, n):
    centres = np.cumsum(rng.uniform(-1.5, 1.5, (n, 2)), axis=0) + 5.0
    half = rng.uniform(0.3, 0.9, (n, 2))
    return centres - half, centres + half


@pytest.mark.parametrize("seed", range(8))
def test_no_walk_beats_the_bound(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    lo, hi = _random_boxes(rng, n)
    start = rng.uniform(lo[0], hi[0])
    dlo, dhi = -rng.uniform(0.3, 1.5, 2), rng.uniform(0.3, 1.5, 2)
    g = int(rng.integers(n))
    glo, ghi = lo[g] + rng.uniform(-0.3, 0.3, 2), hi[g] + rng.uniform(-0.3, 0.3, 2)
    bound = corridor_bound(lo, hi, start, dlo, dhi, glo, ghi)
    # walks that head for random box centres, each step clipped to the step box
    steps, best = 12, -np.inf
    for _ in range(200):
        targets = (lo + hi)[rng.integers(n, size=steps)] / 2
        p, walk = start.copy(), [start.copy()]
        for t in targets:
            p = p + np.clip(t - p + rng.normal(0, 0.2, 2), dlo, dhi)
            walk.append(p.copy())
        best = max(best, _walk_robustness(np.array(walk), lo, hi, glo, ghi))
    assert best <= bound + 1e-12


def test_a_gap_costs_half_its_shortfall_from_one_step():
    lo, hi = np.array([[0.0, 0.0], [2.8, 0.0]]), np.array([[2.0, 2.0], [4.8, 2.0]])
    step = np.ones(2)
    # from box 0 to box 1 across a gap of 0.8 with steps of at most 1: r <= (1 - 0.8) / 2
    assert corridor_bound(lo, hi, np.array([1.0, 1.0]), -step, step,
                          lo[1], hi[1]) == pytest.approx(0.1)
    # a goal in the start's box: the start's own margin (0.5 from the left edge)
    assert corridor_bound(lo, hi, np.array([0.5, 1.0]), -step, step,
                          lo[0], hi[0]) == pytest.approx(0.5)
    # steps that never go right reach box 1 only with both boxes grown by 0.4
    assert corridor_bound(lo, hi, np.array([1.0, 1.0]), -step, np.array([0.0, 1.0]),
                          lo[1], hi[1]) == pytest.approx(-0.4)


def _corridor_mission(seed: int) -> tuple[str, list[str], str]:
    """(mission text, the union's boxes, the goal): a double integrator that stays in
    random overlapping or nearly touching boxes and reaches a goal, robustness
    maximised."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 5))
    lo, hi = _random_boxes(rng, n)
    lo, hi = np.clip(lo, 0.0, 10.0), np.clip(hi, 0.0, 10.0)
    start = np.round((lo[0] + hi[0]) / 2 + rng.uniform(-0.2, 0.2, 2), 3)
    dt = float(rng.choice([0.5, 1.0]))
    steps = int(rng.integers(5, 9))
    stones = [f"S{i}" for i in range(n)]
    goal = stones[-1] if seed % 2 else "Goal"
    lines = [f"mission corridor{seed}", f"time step {dt:g} horizon {steps * dt:g}",
             "workspace box(0, 10, 0, 10)"]
    lines += [f"region S{i} = box({lo[i, 0]:.3f}, {hi[i, 0]:.3f}, {lo[i, 1]:.3f}, "
              f"{hi[i, 1]:.3f})" for i in range(n)]
    if goal == "Goal":
        c = (lo[-1] + hi[-1]) / 2
        lines.append(f"region Goal = box({c[0] - 0.4:.3f}, {c[0] + 0.6:.3f}, {c[1] - 0.5:.3f}, "
                     f"{c[1] + 0.3:.3f})")
    lines += ["agent r : double_integrator {", f"  start ({start[0]}, {start[1]})",
              "  input |ax| <= 1, |ay| <= 1", "  state |vx| <= 1.5, |vy| <= 1.5", "}",
              "require stay: G (" + " | ".join(f"in({s})" for s in stones) + ")",
              f"require reach: F[0,{steps * dt:g}] in({goal})",
              "maximize robustness", "option intersample = off"]
    return "\n".join(lines) + "\n", stones, goal


def _corners(m, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    data = np.array([m.regions[r].shape.data for r in names])      # (xmin, xmax, ymin, ymax)
    return data[:, [0, 2]], data[:, [1, 3]]


def _naive(p, m, stones: list[str], goal: str) -> float:
    """G (in(S0) | ..) & F in(goal) on the plan's samples, from the boxes' corners."""
    tr = p.trace()
    pts = np.column_stack([tr.column("r.x"), tr.column("r.y")])
    lo, hi = _corners(m, stones)
    glo, ghi = _corners(m, [goal])
    return min(float(_rob(pts, lo, hi).max(axis=1).min()),
               float(_rob(pts, glo, ghi)[:, 0].max()))


def _rho_bound(m) -> float:
    """The upper bound of rho in the model ``plan`` builds first."""
    return float(build(m, 0.0, False, lazy={}).encoder.rho_ub)


@pytest.mark.parametrize("seed", range(6))
def test_the_bound_keeps_the_optimum(seed, monkeypatch):
    text, stones, goal = _corridor_mission(seed)
    m = loads_mission(text)
    bound = _rho_bound(m)
    with_bound = plan(m, margin=0.0, threads=1, solver_seed=0)
    monkeypatch.setattr(encode, "formula_corridor_bound", lambda *a: np.inf)
    assert _rho_bound(m) >= bound
    without = plan(m, margin=0.0, threads=1, solver_seed=0)
    assert with_bound.status == without.status
    if without.status == "infeasible":
        return
    assert without.status == "optimal"
    assert bound >= without.milp_robustness - 1e-9
    assert with_bound.milp_robustness == pytest.approx(without.milp_robustness, abs=1e-6)
    for p in (with_bound, without):
        assert p.robustness == pytest.approx(p.milp_robustness, abs=1e-6)
        assert _naive(p, m, stones, goal) == pytest.approx(p.robustness, abs=1e-9)


@pytest.mark.parametrize("old, new", [
    (r"G \(", "G[1,4] ("),                                           # not from sample 0
    (r"G \(", "G[0,2] ("),                                           # ends before the goal's
    (r"region (S0 = box\([^)]*\))", r"obstacle \1 moving (0.1, 0)"),  # a moving box
    (r"region (S0 = box\([^)]*\))", r"obstacle \1 closed during [1, 2]"),   # a door
    (r"region S0 = box\([^)]*\)", "region S0 = circle((5, 5), 1)"),   # not a box
])
def test_missions_outside_the_pattern_get_no_corridor_bound(old, new):
    text, _, _ = _corridor_mission(5)
    base = loads_mission(text)
    enc = build(base, 0.0, False, lazy={}).encoder
    assert enc.rho_ub < enc.bounds(nnf(base.formula))[1] - 0.1     # the bound applies
    changed = re.sub(old, new, text)
    assert changed != text
    m = loads_mission(changed)
    enc = build(m, 0.0, False, lazy={}).encoder
    assert enc.rho_ub == enc.bounds(nnf(m.formula))[1]             # interval bound alone


def test_stepping_stones_bound_is_the_optimum(monkeypatch):
    m = load_mission(BENCH_SPECS / "stepping_stones_T15.stl")
    bound = _rho_bound(m)
    monkeypatch.setattr(encode, "formula_corridor_bound", lambda *a: np.inf)
    without = plan(m, margin=0.0, threads=1, solver_seed=0)
    assert without.status == "optimal"
    assert bound == pytest.approx(without.milp_robustness + SLACK, abs=1e-9)


def _raw(text: str, m) -> str:
    """``text`` with every in(R) of a box region written as its four bounds on x, y."""
    def bounds(match):
        xmin, xmax, ymin, ymax = m.regions[match.group(1)].shape.data
        return f"(x >= {xmin!r} & x <= {xmax!r} & y >= {ymin!r} & y <= {ymax!r})"
    return re.sub(r"in\((\w+)\)", bounds, text)


@pytest.mark.parametrize("seed", range(6))
def test_raw_predicate_boxes_get_the_bound_of_their_regions(seed):
    """stlpy writes regions as conjunctions of bounds: the same corridor bound, the
    same optimum, and the monitor agreeing with the plan."""
    text, _, _ = _corridor_mission(seed)
    m = loads_mission(text)
    raw = loads_mission(_raw(text, m))
    assert "in(" not in _raw(text, m).split("require", 1)[1]
    assert _rho_bound(raw) == pytest.approx(_rho_bound(m), abs=1e-12)
    p, q = (plan(x, margin=0.0, threads=1, solver_seed=0) for x in (m, raw))
    assert p.status == q.status
    if p.status == "optimal":
        assert q.milp_robustness == pytest.approx(p.milp_robustness, abs=1e-6)
        assert q.robustness == pytest.approx(q.milp_robustness, abs=1e-6)


@pytest.mark.parametrize("conjunct, bounded", [
    ("(x >= 1 & x <= 2 & y >= 1)", False),                  # a side missing
    ("(x >= 1 & x <= 2 & y >= 1 & y <= 2 & vx >= 0)", False),   # another signal
    ("(2 * x >= 1 & x <= 2 & y >= 1 & y <= 2)", False),     # not a unit coefficient
    ("(x >= 1 & x <= 2 & (y >= 1 & y <= 2))", True),        # nested: still a box
    ("(-x <= -1 & -x >= -2 & y >= 1 & y <= 2)", True),      # signs flipped: the same box
])
def test_which_predicate_conjunctions_are_boxes(conjunct, bounded):
    from stlplan.milp.corridor import _predicate_box
    text = ("mission m\ntime step 1 horizon 4\nworkspace box(0, 10, 0, 10)\n"
            "agent r : double_integrator {\n  start (1.5, 1.5)\n  input |ax| <= 1, |ay| <= 1\n"
            "}\nrequire a: G " + conjunct + "\n")
    f = loads_mission(text).formula
    while not isinstance(f, ast.And):
        f = f.child
    box = _predicate_box(f)
    assert (box is not None) == bounded
    if box is not None:
        assert box[0] == "r" and box[1].tolist() == [1, 1] and box[2].tolist() == [2, 2]
