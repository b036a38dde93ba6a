"""``option terminal = stop`` (issue 13): the plan ends at rest, so a stay that the
horizon cuts short keeps holding after it. Checked on the plans themselves and by
continuing the motion past the horizon with the model's own discrete dynamics."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.errors import StlplanError
from stlplan.milp.planner import discretise
from stlplan.mission.loader import loads_mission

REACH = """mission reach
time step 1 horizon 6
workspace box(0, 10, 0, 10)
region A = circle((6, 2), 0.5)
agent r : {model} {{ start (1, 2)  input {inputs} }}
require F[0,5] G in(r, A)
minimize effort
{option}
"""
DOUBLE = {"model": "double_integrator", "inputs": "|ax| <= 1, |ay| <= 1"}
SINGLE = {"model": "single_integrator", "inputs": "|vx| <= 2, |vy| <= 2"}


def _plan(kind: dict, option: str):
    m = loads_mission(REACH.format(option=option, **kind), "reach.stl")
    p = plan(m)
    assert p.satisfied
    return m, p


def test_a_double_integrator_ends_at_rest_and_stays_in_its_goal():
    m, free = _plan(DOUBLE, "")
    assert np.hypot(*free.trajectories[0].states[-1, 2:4]) > 0.1   # moving: the old way
    m, p = _plan(DOUBLE, "option terminal = stop")
    tr = p.trajectories[0]
    np.testing.assert_allclose(tr.states[-1, 2:4], 0.0, atol=1e-7)
    # go on past the horizon under zero input (x[k+1] = A x[k] + B 0): still in A
    (_, d), = discretise(m.agents[0], m.dt)
    x = tr.states[-1]
    for _ in range(20):
        x = d.A @ x + d.c
    assert np.hypot(x[0] - 6, x[1] - 2) < 0.5
    np.testing.assert_allclose(x, tr.states[-1], atol=1e-7)


def test_a_single_integrator_makes_its_last_step_at_rest():
    _, free = _plan(SINGLE, "")
    _, p = _plan(SINGLE, "option terminal = stop")
    tr = p.trajectories[0]
    np.testing.assert_allclose(tr.inputs[-1], 0.0, atol=1e-7)
    np.testing.assert_allclose(tr.states[-1], tr.states[-2], atol=1e-7)
    assert p.robustness > 0 and free.robustness > 0


def test_terminal_stop_without_a_rest_state_is_reported():
    """A model given by linearisations (not kinematic) has no rest state here."""
    from dataclasses import replace

    from stlplan.milp.planner import terminal_stop
    from stlplan.milp.model import ModelBuilder
    m = loads_mission(REACH.format(option="option terminal = stop", **DOUBLE), "reach.stl")
    agent = replace(m.agents[0], model="quadrotor_hover")
    models = discretise(m.agents[0], m.dt) * 2
    mb = ModelBuilder()
    X, U = mb.add_vars((7, 4)), mb.add_vars((6, 2))
    with pytest.raises(StlplanError, match="no rest state is defined for agent r"):
        terminal_stop(mb, agent, models, X, U, (np.full(2, -1.0), np.full(2, 1.0)))
