"""The tightenings of the MILP: per-sample reachable intervals that size each row's
big-M (they must enclose every trajectory the dynamics and bounds allow, else the MILP
would cut off plans, and be tight near the start, else they would not help), and the
flat disjunction of an eventually over a disjunction (fewer binaries, same optimum)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.milp.planner import discretise, reach_intervals
from stlplan.mission.loader import load_mission

SPECS = Path(__file__).resolve().parents[2] / "specs"
BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "specs"


def _simulate(d, x0, inputs):
    xs = [x0]
    for u in inputs:
        xs.append(d.A @ xs[-1] + d.B @ u + d.c)
    return np.array(xs)


@pytest.mark.parametrize("spec", ["reach_avoid", "task1"])
def test_intervals_enclose_random_admissible_trajectories(spec):
    m = load_mission(SPECS / f"{spec}.stl")
    agent = m.agents[0]
    (_, d), = discretise(agent, m.dt)
    n, k = d.A.shape[0], d.B.shape[1]
    start = np.array([agent.start[s] for s in agent.states])
    lb, ub = np.full(n, -1e3), np.full(n, 1e3)
    ulb, uub = np.full(k, -1e3), np.full(k, 1e3)
    for b in agent.input_bounds:
        (c, name), = b.terms
        j = agent.inputs.index(name)
        ulb[j], uub[j] = b.lo / c, b.hi / c
    lo, hi = reach_intervals([(None, d)], start, (lb, ub), (ulb, uub), m.steps)
    rng = np.random.default_rng(0)
    ueq = np.linalg.lstsq(d.B, start - d.A @ start - d.c, rcond=None)[0]   # holds still
    inside = 0
    for _ in range(200):
        scale = rng.choice([1.0, 0.1, 0.01, 1e-3, 1e-4])
        u = np.clip(ueq + scale * rng.uniform(ulb - ueq, uub - ueq, (m.steps, k)), ulb, uub)
        still = rng.random(k) < 0.3                  # some inputs held at equilibrium
        u[:, still] = np.clip(ueq, ulb, uub)[still]
        xs = _simulate(d, start, u)
        if np.all(np.abs(xs) < 1e3):
            inside += 1
            assert np.all(xs >= lo - 1e-9) and np.all(xs <= hi + 1e-9)
    assert inside > 60
    np.testing.assert_array_equal(lo[0], start)
    np.testing.assert_array_equal(hi[0], start)


def test_first_step_of_the_double_integrator_is_exact():
    m = load_mission(BENCH / "reach_avoid_T15.stl")
    agent = m.agents[0]
    (_, d), = discretise(agent, m.dt)
    start = np.array([agent.start[s] for s in agent.states])
    box = (np.array([0, 0, -1, -1.0]), np.array([10, 10, 1, 1.0]))
    lo, hi = reach_intervals([(None, d)], start, box, (np.full(2, -0.5), np.full(2, 0.5)), 15)
    # p+ = p + v, v+ = v + u from rest: after one step only v moves, by at most 0.5
    np.testing.assert_allclose(lo[1], start - [0, 0, 0.5, 0.5])
    np.testing.assert_allclose(hi[1], start + [0, 0, 0.5, 0.5])
    np.testing.assert_allclose(hi[2, :2], start[:2] + 0.5)        # then p moves by v
    assert np.all(lo[-1] >= box[0]) and np.all(hi[-1] <= box[1])


def test_planned_states_lie_within_the_intervals_and_the_optimum_is_kept():
    """The stlpy reach-avoid optimum (0.5, proven by stlpy's own model) is unchanged
    with the per-sample bounds, and the plan stays within them."""
    m = load_mission(BENCH / "reach_avoid_T15.stl")
    p = plan(m, margin=0.0, threads=1)
    assert p.status == "optimal"
    assert p.robustness == pytest.approx(0.5, abs=1e-6)
    agent = m.agents[0]
    (_, d), = discretise(agent, m.dt)
    start = np.array([agent.start[s] for s in agent.states])
    box = (np.array([0, 0, -1, -1.0]), np.array([10, 10, 1, 1.0]))
    lo, hi = reach_intervals([(None, d)], start, box, (np.full(2, -0.5), np.full(2, 0.5)), 15)
    states = p.trajectories[0].states
    assert np.all(states >= lo - 1e-6) and np.all(states <= hi + 1e-6)


def test_eventually_of_a_disjunction_is_one_flat_disjunction():
    """F[0,15] (A | B) costs 2 binaries per sample, not 3 (one per window sample plus
    two for the inner |), and the stlpy multitarget optimum (0.278260, which stlpy's
    own model proves, benchmarks/README.md) is unchanged."""
    m = load_mission(BENCH / "multitarget_T15.stl")
    p = plan(m, margin=0.0, threads=1)
    assert p.status == "optimal"
    assert p.robustness == pytest.approx(0.278260, abs=1e-6)
    # five F[0,15] (A | B) requirements and one G[0,15] of an obstacle's 4 half-planes
    assert p.report.binaries == 5 * 2 * 16 + 4 * 16

