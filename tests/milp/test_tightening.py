"""The tightenings of the MILP: per-sample reachable intervals that size each row's
big-M (they must enclose every trajectory the dynamics and bounds allow, else the MILP
would cut off plans, and be tight near the start, else they would not help), and the
flat disjunction of an eventually over a disjunction (fewer binaries, same optimum)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.milp.planner import build, discretise, reach_intervals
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
    m = load_mission(BENCH / "reach_avoid_T15_raw.stl")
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
    m = load_mission(BENCH / "reach_avoid_T15_raw.stl")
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
    m = load_mission(BENCH / "multitarget_T15_raw.stl")
    p = plan(m, margin=0.0, threads=1)
    assert p.status == "optimal"
    assert p.robustness == pytest.approx(0.278260, abs=1e-6)
    # five F[0,15] (A | B) requirements and one G[0,15] of an obstacle's 4 half-planes
    assert p.report.binaries == 5 * 2 * 16 + 4 * 16


THREE_STAYS = """mission stays
time step 0.5 horizon 12
workspace box(0, 10, 0, 10)
region A = box(1, 2.5, 7, 8.5)
region B = box(7, 8.5, 7, 8.5)
region C = {c}
agent r : double_integrator {{ start (0.5, 0.5)  input |ax| <= 2, |ay| <= 2 }}
require {req}
minimize effort
"""
VISITS = "F G[0,1] in(A) & F G[0,1] in(B) & F G[0,1] in(C)"


def _stays(req: str = VISITS, c: str = "box(7, 9, 1, 3)"):
    from stlplan.mission.loader import loads_mission
    return loads_mission(THREE_STAYS.format(req=req, c=c), "stays.stl")


def test_top_level_eventualities_as_witness_sets_keep_the_optimum():
    """Each top-level ``F G[0,1] in(R)`` is one SOS1 set of windows with aggregated stay
    rows (``FormulaEncoder._once``); under ``G[0,0]`` the same formula gets the general
    recursion with binaries. Same optimum, by SCIP (SOS1 sets) and by HiGHS (binaries),
    and no binaries left for the windows."""
    sets, nested = _stays(), _stays(f"G[0,0] ({VISITS})")
    p = plan(sets, threads=1)
    q = plan(nested, threads=1)
    h = plan(sets, solver="highs", threads=1)
    for r in (p, q, h):
        assert r.status == "optimal" and r.robustness > 0
    assert p.report.objective == pytest.approx(q.report.objective, rel=1e-6)
    assert h.report.objective == pytest.approx(q.report.objective, rel=1e-6)
    assert p.report.binaries == 0 < q.report.binaries


def test_plain_top_level_eventualities_keep_binary_witnesses():
    """Only stays (``F G[c,d] psi``) get SOS1 witness sets; ``F in(R)`` picks its
    witness with binaries (faster there, benchmarks/README.md "Update 5"), and the
    optimum is the general recursion's (under ``G[0,0]``)."""
    plain = "F in(A) & F in(B) & F G[0,1] in(C)"
    p, q = plan(_stays(plain), threads=1), plan(_stays(f"G[0,0] ({plain})"), threads=1)
    assert p.status == q.status == "optimal" and p.robustness > 0
    assert p.report.objective == pytest.approx(q.report.objective, rel=1e-6)
    assert p.report.sos_sets == 1 and p.report.binaries > 0


def test_disjoint_regions_share_a_clique_row_per_sample():
    """Disjoint regions cannot both hold at a sample: a row per sample and maximal
    clique of pairwise disjoint regions says so (A, B, C pairwise disjoint: one clique;
    with C meeting A: the cliques {A, B} and {B, C}). Overlapping regions share no
    row, so a mission that needs a sample inside both stays feasible."""
    disjoint, overlapping = _stays(), _stays(c="box(2, 4, 8, 9.5)")     # C meets A
    n = disjoint.steps + 1
    rows = build(disjoint, 1e-3).model.num_rows
    assert build(overlapping, 1e-3).model.num_rows - rows == n
    both = _stays("F G[0,1] (in(A) & in(C))", c="box(2, 4, 8, 9.5)")
    assert plan(both, threads=1).status == "optimal"
    apart = _stays("F G[0,1] (in(A) & in(C))")
    assert plan(apart, threads=1).status == "infeasible"


def test_robustness_is_pinned_to_the_margin_unless_maximised():
    """With ``minimize effort`` the robustness variable is the margin (every row only
    gets harder as it grows, so the big-M of each row is sized for the margin)."""
    p = plan(_stays(), margin=0.01, threads=1)
    assert p.milp_robustness == pytest.approx(0.01) and p.robustness >= 0.01 - 1e-6


def test_heading_picks_are_branched_on_in_time_order_and_keep_the_optimum():
    """The car's heading binaries carry branching priorities that fall with the step
    (SCIP fixes the early headings first; nothing else gets a priority), and the hint
    changes no answer: SCIP with it and HiGHS (which takes no priorities) agree."""
    m = load_mission(SPECS / "car_reach.stl")
    model = build(m, 1e-3).model
    ranked = np.flatnonzero(model.priority)
    assert model.integer[ranked].all()
    headings = len(discretise(m.agents[0], m.dt))
    assert len(ranked) == m.steps * headings
    by_step = model.priority[ranked].reshape(m.steps, headings)
    assert np.all(by_step == (m.steps - np.arange(m.steps))[:, None])
    p, q = plan(m, threads=1), plan(m, solver="highs", threads=1)
    assert p.status == q.status == "optimal"
    assert p.report.objective == pytest.approx(q.report.objective, abs=1e-6)
