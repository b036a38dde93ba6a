"""Control-set synthesis (cvxpy) on the seeds' scenarios, checked by the tube checker."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stlplan.mission.loader import load_mission
from stlplan.verify import check, reach, synthesis
from stlplan.verify.ellipsoid import Ellipsoid
from stlplan.verify.zonotope import Zonotope

SPECS = Path(__file__).resolve().parents[2] / "specs" / "verify"


def scenario(name):
    return synthesis.vehicles_from_mission(load_mission(SPECS / f"{name}.stl"))


@pytest.mark.parametrize("name", ["two_quadrotors", "fixed_wing"])
@pytest.mark.parametrize("relax", [False, True])
def test_synthesised_sets_are_separated_by_the_checker(name, relax):
    (v1, v2), d, steps = scenario(name)
    r = synthesis.synthesize_pair(v1, v2, d, steps, relax=relax)
    assert r.status == "optimal" and r.verified
    assert r.separation >= d and r.report.safe
    for v in (v1, v2):
        U = r.sets[v.name]
        assert v.admissible.containment_excess(U) <= 1e-6
        assert U.volume_log() > -40                      # not a degenerate set
    if relax:
        return                  # conservative: the relaxed sets may be separated with room
    # the check is not the optimiser's: the exact sets touch the demand, so sets grown
    # by 1.5 are not separated any more
    grown = {k: Ellipsoid(U.center, 1.5 * U.shape_root) for k, U in r.sets.items()}
    g = synthesis.verify_pair(v1, v2, grown, d, r.steps, r.direction)
    assert g.separation < d and not g.report.safe


def test_exact_norms_give_larger_sets_than_the_relaxation():
    (v1, v2), d, steps = scenario("two_quadrotors")
    exact = synthesis.synthesize_pair(v1, v2, d, steps, relax=False)
    relaxed = synthesis.synthesize_pair(v1, v2, d, steps, relax=True)
    assert exact.sets["q1"].volume_log() > relaxed.sets["q1"].volume_log()


def test_simulated_inputs_in_the_sets_stay_separated():
    (v1, v2), d, steps = scenario("fixed_wing")
    r = synthesis.synthesize_pair(v1, v2, d, steps)
    rng = np.random.default_rng(3)
    k = steps[-1]
    ends = []
    for v in (v1, v2):
        U = r.sets[v.name]
        dirs = rng.normal(size=(500, k, v.model.m))
        dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)     # boundary of the ellipsoid
        us = U.center + dirs @ U.shape_root.T
        x = np.tile(v.x0, (500, 1))
        for j in range(k):
            x = x @ v.model.A.T + us[:, j] @ v.model.B.T + v.model.c
        ends.append(x[:, list(v.position)])
    gap = (ends[0] - ends[1][rng.permutation(500)]) @ r.direction
    assert gap.min() >= d


def test_infeasible_separation_is_reported():
    (v1, v2), d, steps = scenario("fixed_wing")
    r = synthesis.synthesize_pair(v1, v2, 1000.0, steps)
    assert r.status == "infeasible" and not r.verified
    assert "no control sets" in r.notes[0]


def test_time_varying_sets_against_an_intruder_tube():
    (ego, intr), d, steps = scenario("fixed_wing")
    W = Zonotope(intr.model.B @ intr.admissible.center + intr.model.c,
                 intr.model.B @ np.diag([0.2, 0.2]))
    tb = reach.discrete_tube(intr.model.A, Zonotope.point(intr.x0), W, 20, 0.5).project((0, 1))
    occ = check.sample_occupancy("b", tb.times, tb.centers, tb.generators)
    r = synthesis.synthesize_time_varying(ego, ego.admissible, occ, d, 4, 20,
                                          np.array([0.0, 1.0]), enforce=tuple(range(16, 21)))
    assert r.status == "optimal" and r.verified
    assert np.all(r.separation >= d)
    assert r.scales[-1] == pytest.approx(1.0, abs=1e-3)     # free once far enough apart
    assert r.scales[0] < 0.5                                 # committed to climbing first
    bad = synthesis.synthesize_time_varying(ego, ego.admissible, occ, 500.0, 4, 20,
                                            np.array([0.0, 1.0]), enforce=(20,))
    assert bad.status == "infeasible"
