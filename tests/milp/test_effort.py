"""The L1 effort objective (``planner.add_effort``): u - u_eq = P - N with P, N >= 0.

On random small missions (the quadrotor linearised about hover, whose equilibrium
input is the hover thrust, and the double integrator, whose is 0), each with a stay and
``minimize effort``, the plan's objective must equal the effort recomputed here from
its inputs, sum_k |u_k - u_eq| dt, and the optimum of the same mission posed with the
epigraph form S >= +-(u - u_eq) (the encoding before benchmarks/README.md "Update 8",
written out here as the oracle), for SCIP and HiGHS.
"""

from __future__ import annotations

import numpy as np
import pytest

import stlplan
from stlplan.backends import plan
from stlplan.milp import planner
from stlplan.mission.loader import loads_mission

SEEDS = range(4)


def _mission_text(seed: int) -> str:
    """A random mission: one agent, a stay in a box near the start, maybe a reach."""
    rng = np.random.default_rng(seed)
    quad = seed % 2 == 0
    x0, y0 = (round(float(v), 2) for v in rng.uniform(1.0, 2.0, 2))
    x1, y1 = (round(float(v), 2) for v in rng.uniform(x0 + 0.2, x0 + 0.8, 2))
    lines = ["mission effort", "time step 0.5 horizon 4", "workspace box(0, 5, 0, 5)",
             f"region A = box({x1}, {x1 + 0.5}, {y1}, {y1 + 0.5})",
             f"region B = box({x0 - 0.6}, {x0 - 0.2}, 0, 5)"]
    if quad:
        lines += ["agent r : quadrotor_hover(mass = 1.0) {", f"  start ({x0}, {y0})",
                  "  input |thrust - weight| <= 5, |M1| <= 0.5, |M2| <= 0.5", "}"]
    else:
        lines += ["agent r : double_integrator {", f"  start ({x0}, {y0})",
                  "  input |ax| <= 1, |ay| <= 1", "  state |vx| <= 2, |vy| <= 2", "}"]
    lines.append("require stay: F G[0,1] in(A)")
    if rng.random() < 0.5:
        lines.append("require back: F in(B)")
    lines.append("minimize effort")
    return "\n".join(lines) + "\n"


def _epigraph(mb, mission, agents, weight) -> None:
    """The oracle: effort as S >= +-(u - u_eq), S >= 0, cost S dt (two rows per input)."""
    for a in mission.agents:
        U, ueq = agents[a.name].inputs, planner.equilibrium_input(a)
        S = mb.add_vars(U.shape, lb=0.0)
        pairs = np.column_stack([S.ravel(), U.ravel()])
        for sign in (1.0, -1.0):
            mb.add_rows(pairs, [1.0, -sign], np.tile(-sign * ueq, len(U)), np.inf)
        mb.add_cost(S, weight * mission.dt)


def _effort(m, p) -> float:
    """sum_k |u_k - u_eq| dt over the plan's inputs (hover thrust = m g for the quad)."""
    total = 0.0
    for tr in p.trajectories:
        agent = m.agent(tr.agent)
        ueq = planner.equilibrium_input(agent)
        total += float(np.sum(np.abs(np.asarray(tr.inputs) - ueq))) * m.dt
    return total


@pytest.mark.parametrize("solver", ["scip", "highs"])
@pytest.mark.parametrize("seed", SEEDS)
def test_split_effort_is_the_recomputed_effort_and_the_epigraph_optimum(seed, solver,
                                                                         monkeypatch):
    m = loads_mission(_mission_text(seed))
    p = plan(m, solver=solver)
    assert p.status == "optimal"
    assert stlplan.robustness(m.formula, p.trace(), m.regions) > 0
    assert p.report.objective == pytest.approx(_effort(m, p), rel=1e-6, abs=1e-7)
    monkeypatch.setattr(planner, "add_effort", _epigraph)
    oracle = plan(m, solver=solver)
    assert oracle.status == "optimal"
    assert p.report.objective == pytest.approx(oracle.report.objective, rel=1e-6, abs=1e-7)

