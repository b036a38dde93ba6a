"""Audit (h3) of the bernstein backend.

- a huge ``--segments`` built a model of tens of millions of nonzeros (14 GB, minutes,
  ``--time-limit`` not honoured: the build is before the solve); now refused while
  built, at the mission's ``option max_model_size`` (default that of the MILP);
- ``--no-intersample`` (an option of the MILP only) was silently accepted;
- a randomized differential test: "continuous-time certified" plans of random
  formulas (F, G, U, R, !, |, &; an obstacle) re-checked on 1000 points per segment of
  the Bezier curves evaluated here from the Bernstein basis (not the package's), with
  a naive robustness evaluator written here and shapely.
"""

from __future__ import annotations

import time
from math import comb

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from stlplan.backends import plan
from stlplan.errors import StlplanError
from stlplan.mission.loader import load_mission, loads_mission
from stlplan.smooth.planner import BernsteinOptions, plan_bernstein
from tests.conftest import REPO
from tests.random_formulas import random_formula, signed, text as formula_text

SPEC = REPO / "specs" / "reach_avoid.stl"


def test_huge_segment_counts_are_refused_fast_and_by_name():
    m = load_mission(SPEC)
    t0 = time.perf_counter()
    with pytest.raises(StlplanError, match=r"4000 segments .* more than 1e\+07 nonzeros"):
        plan(m, "bernstein", segments=4000, time_limit=1e-9)
    assert time.perf_counter() - t0 < 60          # was minutes and 14 GB


def test_the_limit_is_the_missions_option_max_model_size():
    text = SPEC.read_text() + "option max_model_size = 2000\n"
    m = loads_mission(text, "ra.stl")
    with pytest.raises(StlplanError, match="more than 2e\\+03 nonzeros") as e:
        plan_bernstein(m, BernsteinOptions(segments=15))
    assert "option max_model_size" in e.value.hint


def test_a_retry_above_the_limit_keeps_the_first_answer():
    """The default segmentation is retried with twice the segments when it certifies
    nothing; a retry above the size limit returns the first (infeasible) answer."""
    text = SPEC.read_text().replace("horizon 15", "horizon 6")
    small = plan_bernstein(loads_mission(text, "ra.stl"), BernsteinOptions())
    assert small.status.value == "infeasible"            # goal too far for 6 s
    K = small.stats["segments"]        # the retry's: twice the default segmentation
    from stlplan.logic.rewrite import nnf
    from stlplan.smooth.encode import BezierEncoder
    from stlplan.smooth.planner import _effort, _SizedBuilder
    m = loads_mission(text, "ra.stl")
    mb = _SizedBuilder(m, 5, K // 2)             # counts as the planner's build does
    enc = BezierEncoder(m, mb, 5, K // 2, 1e-3, pinned=True)
    enc.root(nnf(m.formula))
    _effort(mb, m, enc, 1.0)
    first = mb._nonzeros
    capped = loads_mission(text + f"option max_model_size = {first + 50}\n", "ra.stl")
    p = plan_bernstein(capped, BernsteinOptions())
    assert p.status.value == "infeasible" and p.stats["segments"] == K // 2


def test_no_intersample_is_refused_by_the_bernstein_backend(capsys):
    from stlplan.cli import main
    code = main(["plan", str(SPEC), "--backend", "bernstein", "--no-intersample", "--quiet"])
    assert code == 2
    assert "--no-intersample is not an option of the bernstein" in capsys.readouterr().err


# ------------------------------------------------ randomized differential test
DENSE = 1000


def _bezier(P: np.ndarray, tau: np.ndarray) -> np.ndarray:
    n = len(P) - 1
    B = np.array([[comb(n, i) * t**i * (1 - t) ** (n - i) for i in range(n + 1)] for t in tau])
    return B @ P


def _signal(f, pts: np.ndarray, times: np.ndarray, shapes) -> np.ndarray:
    """Naive robustness at every dense sample (docs/design.md semantics; until's inner
    range half-open; release its dual)."""
    n = len(times)
    match f:
        case ("in", name):
            return np.array([signed(shapes[name], p) for p in pts])
        case ("notin", name):
            return -_signal(("in", name), pts, times, shapes)
        case ("lin", i, s, c):
            return s * (pts[:, i] - c)
        case ("and", a, b):
            return np.minimum(_signal(a, pts, times, shapes), _signal(b, pts, times, shapes))
        case ("or", a, b):
            return np.maximum(_signal(a, pts, times, shapes), _signal(b, pts, times, shapes))
        case ("not", a):
            return -_signal(a, pts, times, shapes)
        case ("F" | "G" as op, a, b, c):
            s = _signal(c, pts, times, shapes)
            out = np.full(n, np.nan)
            for i in range(n):
                lo = np.searchsorted(times, times[i] + a - 1e-9)
                hi = np.searchsorted(times, times[i] + b + 1e-9)
                if hi > lo:
                    out[i] = s[lo:hi].max() if op == "F" else s[lo:hi].min()
            return out
        case ("U" | "R" as op, a, b, p, q):
            sp, sq = _signal(p, pts, times, shapes), _signal(q, pts, times, shapes)
            if op == "R":
                sp, sq = -sp, -sq
            out = np.full(n, np.nan)
            for i in range(n):
                lo = np.searchsorted(times, times[i] + a - 1e-9)
                hi = np.searchsorted(times, times[i] + b + 1e-9)
                if hi > lo:
                    pm = np.minimum.accumulate(np.concatenate([[np.inf], sp[i:hi - 1]]))
                    out[i] = np.max(np.minimum(sq[lo:hi], pm[lo - i:]))
            return -out if op == "R" else out
    raise AssertionError(f)


def _mission(seed: int):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(4, 8))
    boxes = {}
    for i in range(int(rng.integers(1, 3))):
        x0, y0 = rng.uniform(0, 7, 2)
        w, h = rng.uniform(1, 3, 2)
        boxes[f"A{i}"] = (round(x0, 1), round(min(x0 + w, 10), 1), round(y0, 1),
                          round(min(y0 + h, 10), 1))
    while True:
        x0, y0 = rng.uniform(2, 7, 2)
        w, h = rng.uniform(0.5, 2.5, 2)
        obst = (round(x0, 1), round(x0 + w, 1), round(y0, 1), round(y0 + h, 1))
        if not (obst[0] <= 1 <= obst[1] and obst[2] <= 1 <= obst[3]):
            break
    f = random_formula(rng, list(boxes), N, int(rng.integers(1, 3)))
    double = bool(rng.integers(0, 2))
    lines = [f"mission bz{seed}", f"time step 1 horizon {N}", "workspace box(0, 10, 0, 10)"]
    lines += [f"region {n} = box({b[0]}, {b[1]}, {b[2]}, {b[3]})" for n, b in boxes.items()]
    lines.append(f"obstacle O = box({obst[0]}, {obst[1]}, {obst[2]}, {obst[3]})")
    if double:
        lines += ["agent r : double_integrator {", "  start x = 1, y = 1, vx = 0, vy = 0",
                  "  input |ax| <= 1.5, |ay| <= 1.5", "  state |vx| <= 1.5, |vy| <= 1.5", "}"]
    else:
        lines += ["agent r : single_integrator {", "  start (1, 1)",
                  "  input |vx| <= 1.5, |vy| <= 1.5", "}"]
    lines += [f"require q: {formula_text(f)}", "require safe: G !in(O)",
              str(rng.choice(["maximize robustness", "minimize effort"]))]
    shapes = {n: box(b[0], b[2], b[1], b[3]) for n, b in boxes.items()}
    shapes["O"] = box(obst[0], obst[2], obst[1], obst[3])
    f = ("and", f, ("G", 0, N, ("notin", "O")))
    return "\n".join(lines) + "\n", f, shapes, double, rng


SEEDS = (0, 1, 2, 3, 5, 6, 8, 9)      # certified plans and infeasible ones (checked below)


@pytest.mark.parametrize("seed", SEEDS)
def test_certified_plans_hold_on_1000_points_per_segment(seed):
    text, f, shapes, double, rng = _mission(seed)
    m = loads_mission(text, f"bz{seed}.stl")
    degree = int(rng.integers(3, 7))
    segments = [None, int(rng.integers(2, 10))][int(rng.integers(0, 2))]
    p = plan(m, "bernstein", degree=degree, segments=segments, time_limit=60)
    if not p.trajectories:
        assert p.status.value == "infeasible"
        return
    C = np.asarray(p.coefficients["r"])
    pts, times, vel, acc, t0 = [], [], [], [], 0.0
    tau = np.arange(DENSE) / DENSE
    for seg, T in zip(C, p.durations, strict=True):
        n = len(seg) - 1
        H = n * np.diff(seg, axis=0) / T
        pts.append(_bezier(seg, tau))
        times.append(t0 + tau * T)
        vel.append(_bezier(H, tau))
        acc.append(_bezier((n - 1) * np.diff(H, axis=0) / T, tau))
        t0 += T
    pts.append(C[-1, -1:])
    times.append(np.array([t0]))
    P, times = np.concatenate(pts), np.concatenate(times)
    V, A = np.concatenate(vel), np.concatenate(acc)
    assert np.allclose(P[0], [1, 1]) and np.allclose(C[:-1, -1], C[1:, 0])
    rho = _signal(f, P, times, shapes)[0]
    assert p.guarantee == "continuous-time certified", (text, p.guarantee)
    assert rho > 0 and rho >= p.milp_robustness - 1e-6, (text, rho, p.milp_robustness)
    assert shapely.distance(shapely.LineString(P), shapes["O"]) > 0
    assert np.abs(V).max() <= 1.5 + 1e-6
    if double:
        assert np.abs(A).max() <= 1.5 + 1e-6 and np.allclose(V[0], 0)
    assert P.min() >= -1e-7 and P.max() <= 10 + 1e-7


def test_the_random_missions_give_both_verdicts():
    """The generator is not degenerate over SEEDS: certified plans and infeasible ones."""
    statuses = set()
    for seed in SEEDS:
        text, *_ = _mission(seed)
        statuses.add(plan(loads_mission(text), "bernstein", segments=6).status.value)
    assert {"optimal", "infeasible"} <= statuses
