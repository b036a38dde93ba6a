"""Hybrid automaton tubes along a schedule: sound on simulated runs, invariant and guard
violations reported, unconnected switches refused."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.dynamics.lti import zoh
from stlplan.errors import StlplanError
from stlplan.verify import hybrid, reach
from stlplan.verify.zonotope import Zonotope


def automaton(guard_x: float = 2.0, invariant_v: float = 1.5):
    """A 1-D vehicle (position, speed): ``cruise`` tracks 1 m/s, ``brake`` decelerates;
    the switch is allowed once the position is past ``guard_x``; ``brake`` resets nothing
    but keeps |speed| <= invariant_v."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    m = zoh(A, B, None, 0.1)
    locs = {}
    for name, K, target in (("cruise", np.array([[0.0, 2.0]]), 1.0),
                            ("brake", np.array([[0.0, 4.0]]), 0.0)):
        Phi = reach.closed_loop(m, K)
        c = (m.B @ (K @ np.array([0.0, target]))).ravel()
        W = Zonotope(np.zeros(2), m.B * 0.2)
        inv = (np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([invariant_v, invariant_v]))
        locs[name] = hybrid.Location(name, Phi, c, W, inv if name == "brake" else None)
    guard = (np.array([[-1.0, 0.0]]), np.array([-guard_x]))
    trans = (hybrid.Transition("cruise", "brake", guard),)
    X0 = Zonotope.box(np.array([0.0, 1.0]), np.array([0.05, 0.05]))
    return hybrid.HybridAutomaton(locs, trans, ("cruise", X0))


SCHEDULE = ["cruise"] * 35 + ["brake"] * 30


def test_tube_holds_runs_across_the_switch():
    ha = automaton()
    ht = hybrid.schedule_tube(ha, SCHEDULE, 0.1)
    assert ht.ok
    rng = np.random.default_rng(0)
    x0 = ha.initial[1].center + rng.uniform(-1, 1, (500, 2)) * 0.05
    X = hybrid.simulate_schedule(ha, SCHEDULE, x0, rng)
    L = np.vstack([np.eye(2), -np.eye(2), rng.normal(size=(50, 2))])
    vals = np.einsum("krn,dn->krd", X, L).max(axis=1)
    assert np.all(vals <= ht.tube.support(L) + 1e-9)
    assert not np.all(vals <= ht.tube.scaled(0.5).support(L) + 1e-9)
    # it brakes: the speed interval ends near 0
    lo, hi = ht.tube.interval_hull()
    assert hi[-1, 1] < 0.2 and hi[30, 1] > 0.9


def test_guard_and_invariant_violations_are_reported():
    early = hybrid.schedule_tube(automaton(guard_x=5.0), SCHEDULE, 0.1)
    assert early.guard_violations == ((35, "cruise", "brake"),)
    tight = hybrid.schedule_tube(automaton(invariant_v=0.5), SCHEDULE, 0.1)
    assert tight.invariant_violations and tight.invariant_violations[0] == 35
    assert not tight.ok


def test_switch_without_transition_is_refused():
    with pytest.raises(StlplanError, match="no transition from brake to cruise"):
        hybrid.schedule_tube(automaton(), ["cruise", "brake", "cruise"], 0.1)
