"""The horizon-cut analysis: which unbounded G the end of the horizon cuts short, and
the warnings of `check` and `plan` (issue 13). The deadlines are checked against the
monitor itself: the latest start of a stay that still satisfies the formula."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.logic import ast
from stlplan.logic.horizon_cut import cuts, horizon_warnings, moving_at_end
from stlplan.logic.parser import parse_formula
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace
from stlplan.mission.loader import loads_mission
from stlplan.results import Plan, Trajectory

H = 12                      # horizon, samples of dt = 1


def _wrap(rng: np.random.Generator, inner: str) -> str:
    """``inner`` under 1-3 random existential wrappers: F[a,b], X, unbounded F."""
    for _ in range(rng.integers(1, 4)):
        kind = rng.integers(3)
        if kind == 0:
            a = int(rng.integers(0, 3))
            inner = f"F[{a},{a + int(rng.integers(0, 3))}] ({inner})"
        elif kind == 1:
            inner = f"X ({inner})"
        else:
            inner = f"F ({inner})"
    return inner


def _latest_start_by_the_monitor(f: ast.Formula) -> int:
    """The latest t0 such that the trace with p true exactly on [t0, H] satisfies f."""
    best = -1
    for t0 in range(H + 1):
        p = np.where(np.arange(H + 1) >= t0, 1.0, -1.0)
        if robustness(f, Trace.from_arrays(dt=1, p=p)) > 0:
            best = t0
    return best


@pytest.mark.parametrize("seed", range(40))
def test_the_deadline_is_the_latest_start_the_monitor_accepts(seed):
    """Random chains of F[a,b], X and F around `G p >= 0`: the reported deadline is the
    latest time a stay to the horizon may start and still satisfy the formula, by brute
    force over the monitor."""
    rng = np.random.default_rng(seed)
    text = _wrap(rng, "G p >= 0")
    f = parse_formula(text)
    latest = _latest_start_by_the_monitor(f)
    found = cuts(f, H, 1.0, "r")
    if latest <= 0:                       # the stay must start at t = 0: nothing is cut
        assert found == []
        return
    assert len(found) == 1, text
    assert found[0].deadline == latest, text
    assert found[0].formula == parse_formula("G p >= 0")


def test_a_stay_that_must_start_at_zero_or_is_bounded_is_not_cut():
    assert cuts(parse_formula("G p >= 0 & F[0,3] G[0,2] q >= 0"), H, 1.0) == []
    assert cuts(parse_formula("F[0,0] G p >= 0"), H, 1.0) == []
    # under a G[a,b] the stay may start as late as b; a release is cut like a G
    (g,) = cuts(parse_formula("G[0,4] G p >= 0"), H, 1.0)
    assert g.deadline == 4
    (r,) = cuts(parse_formula("F[0,3] (q >= 0 R p >= 0)"), H, 1.0)
    assert isinstance(r.formula, ast.Release) and r.deadline == 3
    # negation normal form first: !F !(...) is a G
    (n,) = cuts(parse_formula("F[0,5] !F !(p >= 0)"), H, 1.0)
    assert n.deadline == 5


MISSION = """mission m
time step 1 horizon 12
workspace box(0, 12, 0, 12)
region G1 = circle((10, 10), 0.6)
agent v1 : double_integrator {{ start (1, 1) input |ax| <= 1, |ay| <= 1 }}
agent v2 : double_integrator {{ start (1, 5) input |ax| <= 1, |ay| <= 1 }}
require arrive: F[0,11] G in(v1, G1)
{option}
"""


def _plan(speeds: dict[str, float]) -> Plan:
    times = np.arange(H + 1.0)
    trajs = []
    for agent, v in speeds.items():
        states = np.zeros((H + 1, 4))
        states[-1, 2] = v
        trajs.append(Trajectory(agent, times, ("x", "y", "vx", "vy"), states, ("ax", "ay"),
                                np.zeros((H, 2))))
    return Plan("m", "milp", "optimal", tuple(trajs))


def test_check_and_plan_warn_about_a_stay_cut_by_the_horizon():
    m = loads_mission(MISSION.format(option=""), "m.stl")
    (w,) = horizon_warnings(m)
    assert w.startswith("G in(v1, G1) (requirement arrive) is checked only until t = 12, "
                        "1 s after the deadline t = 11: a plan may satisfy it while still moving")
    # a plan whose v1 still moves at the end is named; v2 is not in the stay
    (w,) = horizon_warnings(m, _plan({"v1": 1.16, "v2": 0.5}))
    assert "still moving then (v1 1.16 m/s)" in w and "v2" not in w.split("moving then")[1]
    assert horizon_warnings(m, _plan({"v1": 0.0, "v2": 0.5})) == []
    assert moving_at_end(_plan({"v1": 0.0, "v2": 0.5})) == {"v2": 0.5}


def test_terminal_stop_silences_the_warning():
    m = loads_mission(MISSION.format(option="option terminal = stop"), "m.stl")
    assert m.options["terminal"] == "stop"
    assert horizon_warnings(m) == []
    assert horizon_warnings(m, _plan({"v1": 0.0})) == []
    # a plan that does not honour the option (a backend that ignores it) is still named
    (w,) = horizon_warnings(m, _plan({"v1": 1.0}))
    assert w.endswith("(v1 1 m/s): the milp backend does not apply `option terminal = stop`")


def test_cli_check_prints_the_warning(stlplan_cli, tmp_path):
    spec = tmp_path / "m.stl"
    spec.write_text(MISSION.format(option=""))
    r = stlplan_cli("check", spec)
    assert r.returncode == 0, r.stderr
    assert "warning    G in(v1, G1) (requirement arrive) is checked only until t = 12" in r.stdout
    spec.write_text(MISSION.format(option="option terminal = sometimes"))
    r = stlplan_cli("check", spec)
    assert r.returncode == 2 and "option terminal takes one of: free, stop" in r.stderr


def test_cli_plan_names_the_agent_still_moving(stlplan_cli, tmp_path):
    """`plan` on a reach-and-hold whose plan ends moving: the warning names the agent;
    with `option terminal = stop` the plan ends at rest and there is nothing to say."""
    spec = tmp_path / "m.stl"
    text = """mission m
time step 1 horizon 6
workspace box(0, 10, 0, 10)
region A = circle((6, 2), 0.5)
agent r : double_integrator { start (1, 2)  input |ax| <= 1, |ay| <= 1 }
require hold: F[0,5] G in(r, A)
minimize effort
"""
    spec.write_text(text)
    r = stlplan_cli("plan", spec)
    assert r.returncode == 0, r.stderr
    assert ("warning    G in(r, A) (requirement hold) is checked only until t = 6, 1 s after "
            "the deadline t = 5, and the plan is still moving then (r ") in r.stdout
    spec.write_text(text + "option terminal = stop\n")
    r = stlplan_cli("plan", spec)
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stdout
