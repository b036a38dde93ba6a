"""The MILP plan's guarantee (issue 18): "inter-sample" exactly where the encoding keeps
obstacles (and other agents) clear of the continuous path between samples.

The oracle is written here: the double integrator's true path between two samples is
the parabola p + v s + a s^2 / 2 of the held acceleration, sampled densely and checked
against each obstacle's polygon (moved, or absent while a door is open) by shapely.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import shapely

from stlplan.backends import plan
from stlplan.milp.planner import (INTER_SAMPLE, SAMPLED, _plan_of, build, plan_guarantee)
from stlplan.milp.solvers import SolveOptions, solve
from stlplan.mission.loader import load_mission, loads_mission
from tests.milp.test_planner import SPECS

MARGIN = 1e-3
SEEDS = (0, 1, 2, 3, 4, 8, 9)   #: _random_mission seeds (each plans in about 1 s)
PER_STEP = 60           #: points of the oracle's parabola per step


def _random_mission(seed: int) -> str:
    """A double integrator from (1, 1) to a goal near (8.5, 8.5) past 1-3 obstacles in
    the middle of the workspace (boxes and circles; some moving, some doors open and
    closed at sample times), minimising effort so that paths hug the obstacles."""
    rng = np.random.default_rng(seed)
    lines = ["mission guarantee", "time step 1 horizon 14", "workspace box(0, 10, 0, 10)",
             f"region goal = box({rng.uniform(7.5, 8):.2f}, 9.5, {rng.uniform(7.5, 8):.2f}, 9.5)"]
    names = []
    for i in range(int(rng.integers(1, 4))):
        cx, cy = rng.uniform(3.5, 6.5, 2)
        if rng.random() < 0.3:
            shape = f"circle(({cx:.2f}, {cy:.2f}), {rng.uniform(0.5, 1.2):.2f})"
        else:
            w, h = rng.uniform(0.8, 2.5, 2)
            shape = f"box({cx - w / 2:.2f}, {cx + w / 2:.2f}, {cy - h / 2:.2f}, {cy + h / 2:.2f})"
        kind = rng.random()
        if kind < 0.25:
            shape += f" moving ({rng.uniform(-0.08, 0.08):.3f}, {rng.uniform(-0.08, 0.08):.3f})"
        elif kind < 0.5:
            a = int(rng.integers(0, 6))
            shape += f" closed during [{a}, {a + int(rng.integers(2, 8))}]"
        lines.append(f"obstacle o{i} = {shape}")
        names.append(f"o{i}")
    amax = rng.uniform(0.6, 1.5)
    lines += ["agent r : double_integrator {", "  start (1, 1)",
              f"  input |ax| <= {amax:.2f}, |ay| <= {amax:.2f}", "}",
              "require reach: F G[0,1] in(goal)",
              "require avoid: G (" + " & ".join(f"!in({n})" for n in names) + ")",
              "minimize effort"]
    return "\n".join(lines) + "\n"


def _parabolas(p) -> tuple[np.ndarray, np.ndarray]:
    """(times, (x, y)) of the plan's true path: PER_STEP points of each step's parabola."""
    tr = p.trajectories[0]
    s = np.linspace(0.0, 1.0, PER_STEP)[None, :, None]            # dt = 1
    pos, vel, acc = tr.states[:-1, None, :2], tr.states[:-1, None, 2:4], tr.inputs[:, None, :2]
    xy = (pos + vel * s + 0.5 * acc * s**2).reshape(-1, 2)
    t = (tr.times[:-1, None] + s[..., 0]).ravel()
    return t, xy


def _deepest(m, p) -> float:
    """How deep (metres; <= 0 when clear) the true path gets into any obstacle there."""
    t, xy = _parabolas(p)
    worst = -np.inf
    for region in m.regions.values():
        if not region.obstacle:
            continue
        on = region.present(t)
        q = xy[on] - (np.outer(t[on], region.velocity) if region.velocity is not None else 0.0)
        pts = shapely.points(q)                  # the obstacle's frame: it moves, they don't
        poly = region.shape.polygon
        d = shapely.distance(poly.exterior, pts)
        worst = max(worst, float(np.max(np.where(shapely.contains(poly, pts), d, -d),
                                        initial=-np.inf)))
    return worst


def test_inter_sample_plans_keep_the_true_path_out_of_every_obstacle():
    """Randomised differential test: every plan with the inter-sample rows says
    "inter-sample", and its true path (the parabolas, by shapely) stays at least the
    margin out of every obstacle at every instant; without the rows the plans say
    "sampled", and the same oracle finds one of them inside an obstacle between samples
    (so it can fail)."""
    planned = crossed = 0
    for seed in SEEDS:
        m = loads_mission(_random_mission(seed))
        on = plan(m, margin=MARGIN, threads=1)
        if on.status == "infeasible":
            continue
        assert on.status == "optimal", (seed, on.status)
        planned += 1
        assert on.guarantee == INTER_SAMPLE, (seed, on.notes)
        assert _deepest(m, on) <= -MARGIN + 1e-5, seed
        if not crossed:                  # until one crossing shows the oracle can fail
            off = plan(m, margin=MARGIN, threads=1, intersample=False)
            assert off.guarantee == SAMPLED
            crossed += _deepest(m, off) > 1e-3
    assert planned >= 6 and crossed >= 1, (planned, crossed)


def test_the_claim_is_rechecked_on_the_path():
    """A solution whose path crosses the wall between samples (the plan without the
    rows, under the activations of the model with them) is refused the claim, with a
    note: the guarantee does not rest on the encoding alone."""
    m = load_mission(SPECS / "reach_avoid.stl")
    built = build(m, MARGIN, True)
    r = solve(built.model, "scip", SolveOptions(threads=1))
    honest = _plan_of(m, built, r)
    assert plan_guarantee(m, built.inverse, r.x, honest) == (INTER_SAMPLE, ())
    cutting = plan(m, margin=MARGIN, threads=1, intersample=False)
    assert _deepest(m, cutting) > 1e-3
    claim, notes = plan_guarantee(m, built.inverse, r.x,
                                  replace(honest, trajectories=cutting.trajectories))
    assert claim == SAMPLED and "inter-sample check" in notes[0]


@pytest.mark.parametrize("declaration, why", [
    ("obstacle o0 = box(4, 6, 4, 6) closed during [2.5, 9]", "a door closing between samples"),
    ("region o0 = box(4, 6, 4, 6)", "a region avoided (no inter-sample rows)"),
])
def test_what_the_rows_do_not_cover_stays_sampled(declaration, why):
    text = "\n".join(["mission partial", "time step 1 horizon 14", "workspace box(0, 10, 0, 10)",
                      "region goal = box(8, 9.5, 8, 9.5)", declaration,
                      "agent r : double_integrator {", "  start (1, 1)",
                      "  input |ax| <= 1, |ay| <= 1", "}", "require reach: F G[0,1] in(goal)",
                      "require avoid: G !in(o0)", "minimize effort"]) + "\n"
    p = plan(loads_mission(text), margin=MARGIN, threads=1)
    assert p.status == "optimal" and p.guarantee == SAMPLED, why


def test_a_quadrotor_plan_is_sampled_only():
    """The quadrotor's path between samples is not bounded by the rows (no bulge)."""
    m = load_mission(SPECS / "task1.stl")
    built = build(m, MARGIN, True, lazy={})
    x = np.zeros(built.model.num_vars)
    assert plan_guarantee(m, built.inverse, x, None) == (SAMPLED, ())


def test_a_door_that_appears_at_the_next_sample_is_not_a_false_alarm():
    """``G[0,3] !in(door)`` with the door there from t = 4, and the agent inside it at
    t = 4 (allowed): the step [3, 4] ends in the door, but the rows (and the claim)
    are for samples where it is present, so the plan keeps "inter-sample" and no note."""
    text = "\n".join([
        "mission door_next", "time step 1 horizon 6", "workspace box(0, 10, 0, 10)",
        "region spot = box(4, 6, 4, 6)", "obstacle door = box(4, 6, 4, 6) closed during [4, 9]",
        "agent r : single_integrator {", "  start (1, 5)", "  input |vx| <= 2, |vy| <= 2", "}",
        "require enter: F[4,4] in(spot)", "require avoid: G[0,3] !in(door)",
        "minimize effort"]) + "\n"
    p = plan(loads_mission(text), margin=MARGIN, threads=1)
    assert p.status == "optimal" and p.robustness > 0
    assert p.guarantee == INTER_SAMPLE, p.notes
    assert not any("inter-sample check" in n for n in p.notes)
