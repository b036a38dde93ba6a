"""Event-triggered tracking (stlplan.control.track): satisfaction checks by the monitor
on the executed trajectories, the epsilon-robust planning test, Zeno-freedom, the
three omni robots, the Execution JSON and the commands."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import stlplan
from stlplan.backends import plan as make_plan
from stlplan.cli import main
from stlplan.control.controllers import make_controller
from stlplan.control.plants import make_plant
from stlplan.control.reference import Reference
from stlplan.control.track import (SimulateOptions, TrackOptions, initial_state,
                                   runs_robustness, simulate, track)
from stlplan.control.triggers import parse_trigger
from stlplan.errors import StlplanError
from stlplan.logic.parser import parse_formula
from stlplan.logic.robustness import robustness
from stlplan.logic.trace import Trace
from stlplan.mission.loader import load_mission
from stlplan.results import Plan
from tests.control.test_triggers import parabola

SPECS = Path(__file__).resolve().parents[2] / "specs"
TUBE = 0.25


@pytest.fixture(scope="module")
def seed():
    m = load_mission(SPECS / "unicycle_seed.stl")
    robust = make_plan(m, solver="highs", epsilon=TUBE)
    plain = make_plan(m, solver="highs")
    assert robust.satisfied and plain.satisfied
    return m, robust, plain


def _subsample(ex, every: int) -> Trace:
    tr = ex.trace()
    return Trace(tr.times[::every], {k: v[::every] for k, v in tr.signals.items()})


def test_seed_unicycle_tracked_in_its_tube(seed):
    m, robust, _ = seed
    ex = stlplan.track(robust, plant="unicycle", trigger=f"tube:{TUBE}", mission=m,
                       disturbance=0.05, seed=4, tube=TUBE)
    assert ex.satisfied and ex.robustness == robustness(m.formula, ex.trace(), m.regions)
    assert ex.max_deviation <= TUBE and ex.within_tube
    assert ex.n_updates < ex.samples / 3
    # the online monitor ran at the plan's rate: its final value is the offline value
    # of the execution sampled at that rate
    every = round(robust.trajectories[0].times[1] * ex.rate)
    assert ex.online_robustness == robustness(m.formula, _subsample(ex, every), m.regions)
    assert np.all(ex.lower <= ex.online_robustness) and np.all(ex.upper >= ex.online_robustness)


def test_epsilon_margin_makes_every_disturbed_run_satisfy(seed):
    """The centrepiece: 24 seeded runs under a bounded disturbance (||w|| <= 0.05 m/s),
    tube trigger of radius EPS = 0.25. Planned with the margin every run satisfies
    the original formula and stays within EPS of the plan; planned without it, in the
    same setting, some runs violate it."""
    m, robust, plain = seed
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    results = {}
    for name, p in (("margin", robust), ("plain", plain)):
        ref = Reference.from_trajectories(p.trajectories)
        runs = simulate(ref, plant, law, parse_trigger(f"tube:{TUBE}"),
                        SimulateOptions(runs=24, disturbance=0.05, seed=11),
                        x0=initial_state(plant, p.trajectories, ref))
        rho = runs_robustness(runs, ("uni",), plant, m)
        results[name] = (rho, runs.deviation().max(axis=(0, 2)), runs.fired.sum() / 24)
    rho, dev, updates = results["margin"]
    assert (rho > 0).all(), rho
    assert (dev <= TUBE).all(), dev.max()
    assert updates <= 0.024 * 2401          # issue 13: it was 456 (19 %)
    rho_plain, _, _ = results["plain"]
    assert (rho_plain <= 0).sum() >= 1, rho_plain


def test_state_trigger_has_no_zeno_behaviour(seed):
    m, robust, _ = seed
    delta = 0.05
    ex = track(robust, plant="unicycle", trigger=f"state:{delta}", mission=m,
               disturbance=0.05, seed=2)
    tr = ex.trajectories[0]
    r = Reference.from_trajectories(robust.trajectories).sample(tr.times)
    x_r = np.column_stack([r.p[:, 0], r.theta[:, 0]])
    rate = sum(np.max(np.linalg.norm(np.diff(z, axis=0), axis=1)) * ex.rate
               for z in (tr.states, x_r))
    # between two events the error e = x - x_r changes by delta, at most at
    # ||x'|| + ||x_r'||: the gap is at least delta / that, far above one step
    assert ex.min_inter_event >= delta / rate - 1 / ex.rate
    assert ex.min_inter_event > 3 / ex.rate


def _check_verdicts(m, plan: Plan, rng: np.random.Generator, robust: bool) -> bool:
    """One random disturbed run of ``plan`` with the tube trigger: its verdicts against
    the offline monitor and the test's own deviation; the reported smallest
    inter-event time against the updates; for a ``robust`` (TUBE-robust) plan, inside
    the tube means satisfied. Returns whether the run stayed in the tube."""
    ex = track(plan, plant="unicycle", trigger=f"tube:{TUBE}", mission=m, tube=TUBE,
               disturbance=float(rng.uniform(0.0, 0.3)), seed=int(rng.integers(10 ** 6)))
    rho = robustness(m.formula, ex.trace(), m.regions)
    assert ex.robustness == rho and ex.satisfied is bool(rho > 0)
    tr = ex.trajectories[0]
    own = np.linalg.norm(tr.states[:, :2] - parabola(plan, tr.times), axis=1).max()
    assert ex.max_deviation == pytest.approx(own, abs=1e-9)
    assert ex.within_tube is bool(own <= TUBE)
    body = json.loads(ex.to_json())
    ups = np.asarray(body["agents"]["uni"]["updates"])
    np.testing.assert_array_equal(ups, ex.updates[0])
    assert body["min_inter_event"] == ex.min_inter_event == float(np.diff(ups).min())
    assert ex.min_inter_event > 0.1                   # the dwell: no chattering
    assert ex.n_updates <= 0.024 * ex.samples
    if robust and ex.within_tube:
        assert ex.satisfied
    return bool(ex.within_tube)


@pytest.mark.parametrize("case", range(3))
def test_tube_verdicts_agree_with_the_monitor_on_random_runs(seed, case):
    """Issue 13's differential test on the shipped seed mission: random disturbance
    bounds (up to 0.3 m/s) and seeds, the 0.25-robust plan. Satisfied and inside the
    tube are the offline monitor's and the test's own verdicts, every run inside the
    tube satisfies the formula (the epsilon-robust guarantee), and the smallest
    inter-event time reported is the one of the updates."""
    m, robust, _ = seed
    assert _check_verdicts(m, robust, np.random.default_rng(1300 + case), robust=True)


@pytest.mark.slow
def test_tube_verdicts_agree_with_the_monitor_on_many_random_runs(seed):
    m, robust, plain = seed
    rng = np.random.default_rng(13)
    for _ in range(10):
        assert _check_verdicts(m, robust, rng, robust=True)
        _check_verdicts(m, plain, rng, robust=False)   # the verdicts agree either way


def test_alarm_on_the_online_bound(seed):
    m, robust, _ = seed
    ex = track(robust, plant="unicycle", trigger="state:0.05", mission=m, alarm=1.0)
    assert len(ex.alarms) == 1
    t, lo, hi = ex.alarms[0]
    assert hi < 1.0 and t > 0
    k = int(np.flatnonzero(ex.monitor_times == t)[0])
    assert (ex.upper[:k] >= 1.0).all()
    assert any("alarm" in what for _, _, what in ex.events)


def test_three_omni_robots_few_updates_and_heading():
    m = load_mission(SPECS / "omni_three.stl")
    p = make_plan(m, solver="highs", epsilon=0.1)
    assert p.satisfied
    ex = track(p, plant="omni", trigger="tube:0.1", mission=m, heading=np.pi / 4, tube=0.1,
               disturbance=0.01, seed=5)
    assert ex.satisfied and ex.within_tube
    assert ex.n_updates < ex.samples / 50          # the seed: 185 of 7725
    # the seed's heading part, on the executed trajectory (which has theta)
    heading = parse_formula(" & ".join(
        f"F[0,50] (in({r}, A{i}) & {r}.theta >= 0.70 & {r}.theta <= 0.87)"
        for i, r in enumerate(("r1", "r2", "r3"), start=1)))
    assert robustness(heading, ex.trace(), m.regions) > 0


def test_execution_json(seed, tmp_path):
    m, robust, _ = seed
    ex = track(robust, plant="unicycle", trigger="state:0.05", mission=m, tube=TUBE)
    body = json.loads(ex.to_json())
    assert body["schema"] == "stlplan.execution/1"
    assert body["updates_total"] == ex.n_updates and body["samples"] == ex.samples
    assert body["robustness"] == ex.robustness and body["satisfied"] is ex.satisfied
    assert len(body["agents"]["uni"]["times"]) == ex.samples
    assert len(body["online"]["times"]) == m.steps + 1
    assert body["min_inter_event"] == ex.min_inter_event


def test_track_command(seed, tmp_path, capsys):
    m, robust, _ = seed
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(robust.to_json())
    out = tmp_path / "exec.json"
    png = tmp_path / "exec.png"
    rc = main(["track", str(SPECS / "unicycle_seed.stl"), "--plan", str(plan_file),
               "--plant", "unicycle", "--trigger", "tube:0.25", "--disturbance", "0.02",
               "--seed", "3", "--tube", "0.25", "-o", str(out), "--plot", str(png)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "updates" in text and "satisfied" in text
    body = json.loads(out.read_text())
    assert body["satisfied"] is True
    gap = float(np.diff(body["agents"]["uni"]["updates"]).min())
    assert body["min_inter_event"] == gap
    assert f"smallest inter-event time {gap:.3g} s" in text
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    (["--trigger", "sometimes"], "bad trigger"),
    (["--trigger", "state:-1"], "delta > 0"),
    (["--disturbance", "-0.1"], ">= 0"),
    (["--gains", "k1"], "NAME=NUMBER"),
    (["--controller", "pd", "--plant", "unicycle"], "no controller"),
])
def test_track_bad_input_exit_2(seed, tmp_path, capsys, args, message):
    m, robust, _ = seed
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(robust.to_json())
    rc = main(["track", str(SPECS / "unicycle_seed.stl"), "--plan", str(plan_file), *args])
    assert rc == 2
    assert message in capsys.readouterr().err


def test_track_not_a_plan(tmp_path, capsys):
    bad = tmp_path / "p.json"
    bad.write_text("{}")
    assert main(["track", str(bad)]) == 2
    assert "not a stlplan plan" in capsys.readouterr().err


def test_empty_plan_is_refused():
    with pytest.raises(StlplanError, match="nothing to track"):
        track(Plan("m", "milp", "infeasible"), plant="unicycle")


@pytest.mark.slow
def test_run_command(tmp_path, capsys):
    out = tmp_path / "exec.json"
    rc = main(["run", str(SPECS / "unicycle_seed.stl"), "--solver", "highs", "--epsilon", "0.25",
               "--plant", "unicycle", "--trigger", "tube:0.25", "--disturbance", "0.05",
               "-o", str(out)])
    assert rc == 0, capsys.readouterr().out
    body = json.loads(out.read_text())
    assert body["satisfied"] and body["within_tube"]


def test_replan_on_alarm_is_tried_once_and_recorded(seed):
    m, _, plain = seed
    ex = track(plain, plant="unicycle", trigger="state:0.05", mission=m, alarm=0.2, replan=True,
               disturbance=0.05, seed=1)
    assert len(ex.alarms) == 1
    tries = [w for _, a, w in ex.events if a == "*" and w.startswith("replan")]
    assert len(tries) == 1
    assert any(n.startswith("replan") for n in ex.notes)
    # whatever the replan did, the verdict is the monitor's on the whole execution
    assert ex.robustness == robustness(m.formula, ex.trace(), m.regions)


def test_replan_with_the_tube_trigger_follows_the_new_plan():
    m = load_mission(SPECS / "reach_avoid.stl")
    p = make_plan(m, solver="highs", epsilon=0.2)
    # G !wall caps the upper bound at the distance to the wall (2.24 m): alarm at t = 0
    ex = track(p, plant="double_integrator", trigger="tube:0.2", mission=m, alarm=10.0, replan=True,
               tube=0.2, seed=1)
    assert ex.alarms[0][0] == 0.0
    assert [(t, w) for t, a, w in ex.events if a == "*" and w.startswith("replan")] == \
        [(1.0, "replan")]
    assert sum("tube trigger" in n for n in ex.notes) == 2          # a second twin
    assert any(n.startswith("replanned at t=1") for n in ex.notes)
    # the deviation is measured against the plan tracked at each instant
    assert ex.within_tube
    assert ex.satisfied and ex.robustness == robustness(m.formula, ex.trace(), m.regions)


def test_measurement_noise_is_seeded(seed):
    m, robust, _ = seed
    a = track(robust, plant="unicycle", trigger="state:0.05", mission=m, noise=0.01, seed=9)
    b = track(robust, plant="unicycle", trigger="state:0.05", mission=m, noise=0.01, seed=9)
    c = track(robust, plant="unicycle", trigger="state:0.05", mission=m, noise=0.01, seed=10)
    np.testing.assert_array_equal(a.trajectories[0].states, b.trajectories[0].states)
    assert not np.array_equal(a.trajectories[0].states, c.trajectories[0].states)
    assert a.satisfied and a.max_deviation < TUBE


def _ctrl_c_at_step(monkeypatch, step: int) -> None:
    """Ctrl-C (KeyboardInterrupt, as Python raises it on SIGINT) as the ``step``-th RK4
    step of the tracking simulation (1-based) starts; the real signal is sent to a real
    process in tests/test_interrupt.py."""
    import stlplan.control.track as track_module
    real, calls = track_module.rk4_step, [0]

    def step_or_stop(*args, **kwargs):
        calls[0] += 1
        if calls[0] == step:
            raise KeyboardInterrupt
        return real(*args, **kwargs)
    monkeypatch.setattr(track_module, "rk4_step", step_or_stop)


def test_interrupted_track_writes_json_and_figure_exits_130(seed, tmp_path, capsys,
                                                             monkeypatch):
    """Issue 14: Ctrl-C during `track`'s simulation keeps the 249 steps done; -o and
    --plot are written, the JSON says interrupted and judges nothing, exit 130."""
    m, robust, _ = seed
    plan_file, out, png = tmp_path / "plan.json", tmp_path / "ex.json", tmp_path / "ex.png"
    plan_file.write_text(robust.to_json())
    _ctrl_c_at_step(monkeypatch, 250)
    rc = main(["track", str(SPECS / "unicycle_seed.stl"), "--plan", str(plan_file),
               "--tube", str(TUBE), "-o", str(out), "--plot", str(png)])
    cap = capsys.readouterr()
    assert rc == 130, cap.out + cap.err
    assert cap.err == (f"stlplan track: interrupted (Ctrl-C) at t = 2.49; the execution so "
                       f"far is kept in {out}\n")
    assert "not judged" in cap.out and "VIOLATED" not in cap.out
    body = json.loads(out.read_text())
    assert body["status"] == "interrupted" and len(body["agents"]["uni"]["times"]) == 250
    assert body["robustness"] is None and body["satisfied"] is None
    assert all(len(u) == 249 for u in body["agents"]["uni"]["inputs"].values())
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_ctrl_c_before_the_first_step_keeps_nothing(seed, tmp_path, capsys, monkeypatch):
    """Nothing simulated, nothing to keep: the Ctrl-C ends the command (130), no file."""
    m, robust, _ = seed
    plan_file, out = tmp_path / "plan.json", tmp_path / "ex.json"
    plan_file.write_text(robust.to_json())
    _ctrl_c_at_step(monkeypatch, 1)
    rc = main(["track", str(SPECS / "unicycle_seed.stl"), "--plan", str(plan_file),
               "-o", str(out)])
    assert rc == 130 and not out.exists()
    assert capsys.readouterr().err == "stlplan track: interrupted (Ctrl-C)\n"


def test_interrupted_execution_is_never_judged(seed, monkeypatch):
    """A partial execution that the monitor would call satisfied on its own samples (a
    prefix of a satisfying run) is still not judged: satisfied None, and within_tube
    None while inside (False once outside: that part did happen)."""
    m, robust, _ = seed
    full = track(robust, plant="unicycle", trigger="state:0.05", mission=m, tube=TUBE)
    assert full.satisfied and full.within_tube and not full.interrupted
    _ctrl_c_at_step(monkeypatch, 2000)
    part = track(robust, plant="unicycle", trigger="state:0.05", mission=m, tube=TUBE)
    n = len(part.trajectories[0].times)
    assert part.interrupted and n == 2000 < len(full.trajectories[0].times)
    np.testing.assert_array_equal(part.trajectories[0].states, full.trajectories[0].states[:n])
    assert part.robustness is None and part.satisfied is None and part.within_tube is None
    assert part.status == "interrupted" and full.status == "complete"
    k = len(part.monitor_times)
    np.testing.assert_array_equal(part.lower, full.lower[:k])
    np.testing.assert_array_equal(part.upper, full.upper[:k])
    assert part.lower[-1] <= full.online_robustness <= part.upper[-1]
    outside = replace(part, tube=part.max_deviation / 2)
    assert outside.within_tube is False
    assert json.loads(part.to_json())["status"] == "interrupted"


# ------------------------------------------------ options as data (issue 20, part 2)

REACH = (SPECS / "reach_avoid.stl").read_text()


@pytest.fixture(scope="module")
def reach():
    """reach_avoid with and without ``option tube = 0.4``, and a plan of it."""
    from stlplan.mission.loader import loads_mission
    plain = loads_mission(REACH, "reach_avoid.stl")
    tubed = loads_mission(REACH + "option tube = 0.4\n", "reach_avoid.stl")
    return plain, tubed, make_plan(plain, solver="highs")


def test_track_options_precedence_caller_then_mission_then_default(reach):
    """One rule, resolved once: the caller's value, else the mission's option, else
    the default; the replan margin follows the tube unless given."""
    plain, tubed, p = reach
    assert TrackOptions().resolved(p, plain).tube is None                 # default
    assert TrackOptions().resolved(p, tubed).tube == 0.4                  # mission
    assert TrackOptions(tube=0.1).resolved(p, tubed).tube == 0.1          # caller
    assert TrackOptions().resolved(p, tubed).epsilon == 0.4
    assert TrackOptions(epsilon=0.2).resolved(p, tubed).epsilon == 0.2
    assert TrackOptions().resolved(p, plain).plant == "double_integrator"  # the model's
    assert TrackOptions(plant="omni").resolved(p, plain).plant == "omni"
    # and track() uses exactly that: the execution is judged by the mission's tube
    ex = track(p, mission=tubed, rate=10)
    assert ex.tube == 0.4 and ex.plant == "double_integrator"
    assert track(p, mission=tubed, rate=10, tube=0.1).tube == 0.1


def test_track_keywords_are_the_options(reach):
    plain, _, p = reach
    a = track(p, TrackOptions(rate=10, noise=0.01, seed=3), mission=plain)
    b = track(p, mission=plain, rate=10, noise=0.01, seed=3)
    assert np.array_equal(a.trajectories[0].states, b.trajectories[0].states)


@pytest.mark.parametrize("changes, name", [
    ({"rate": -1.0}, "rate"), ({"rate": math.nan}, "rate"), ({"tube": -0.1}, "tube"),
    ({"seed": -1}, "seed"), ({"hold": 0}, "hold"), ({"alarm_bound": "middle"}, "alarm_bound"),
    ({"noise": {"x": math.inf}}, "noise x"), ({"disturbance": -1}, "disturbance"),
    ({"gains": {"k1": "a"}}, "gains k1"), ({"trigger": "state:0"}, "delta > 0")])
def test_a_bad_track_option_is_refused_naming_it(changes, name):
    with pytest.raises(StlplanError, match=re.escape(name)):
        TrackOptions(**changes)


def test_an_unknown_track_option_is_refused(reach):
    plain, _, p = reach
    with pytest.raises(StlplanError, match="disturbence: not an option of track"):
        track(p, mission=plain, disturbence=0.1)


def test_simulate_options_are_validated_once():
    for bad in ({"runs": 0}, {"rate": 0.0}, {"disturbance": np.array([[0.1, -1]])},
                {"duration": -1.0}):
        with pytest.raises(StlplanError, match=next(iter(bad))):
            SimulateOptions(**bad)


def test_noise_per_name_equal_to_a_number_is_that_number(reach):
    """Per-name bounds mean the same as a number when they are all that number (the
    double integrator's states x, y, vx, vy), draw for draw."""
    plain, _, p = reach
    a = track(p, mission=plain, rate=10, noise=0.02, disturbance=0.05, seed=1)
    b = track(p, mission=plain, rate=10, noise={"x": 0.02, "y": 0.02, "vx": 0.02,
                                                "vy": 0.02},
              disturbance={"vx": 0.05, "vy": 0.05}, seed=1)
    assert np.array_equal(a.trajectories[0].states, b.trajectories[0].states)


def test_a_disturbance_per_name_stays_in_its_ellipsoid():
    """The seeded draws with half-axes (0.3, 0) per agent: w_y = 0 and |w_x| <= 0.3,
    and the whole ellipsoid is used (a draw near its edge)."""
    from stlplan.control.simulate import Disturbance
    axes = np.array([[0.3, 0.0], [0.1, 0.2]])
    draw = Disturbance(0.3, 4, 1, axes).sampler(2 * 3, 2)    # 3 runs of 2 agents
    w = np.stack([draw(k) for k in range(400)]).reshape(400, 3, 2, 2)
    assert np.all(w[:, :, 0, 1] == 0) and np.abs(w[:, :, 0, 0]).max() <= 0.3
    scaled = np.linalg.norm(w[:, :, 1] / axes[1], axis=-1)
    assert scaled.max() <= 1 + 1e-12 and scaled.max() > 0.95


def test_an_unknown_disturbance_name_is_refused_with_the_valid_ones(reach, capsys,
                                                                   tmp_path):
    plain, _, p = reach
    with pytest.raises(StlplanError, match="--disturbance: 'theta'.*valid: vx, vy"):
        track(p, mission=plain, rate=10, disturbance={"theta": 0.1})
    plan_file = tmp_path / "p.json"
    plan_file.write_text(p.to_json())
    assert main(["track", str(SPECS / "reach_avoid.stl"), "--plan", str(plan_file),
                 "--rate", "10", "--noise", "r.z=0.1"]) == 2
    assert "--noise: 'r.z'" in capsys.readouterr().err


def test_a_plant_in_place_of_the_options_is_the_plant(tmp_path):
    """`track(plan, "double_integrator", mission=m)`, the call of earlier versions, means
    plant="double_integrator": the same execution as the keyword form."""
    from stlplan.backends import plan as make_plan
    from stlplan.control.track import track
    from stlplan.mission.loader import load_mission
    m = load_mission(SPECS / "verify" / "disturbed_reach.stl")
    p = make_plan(m)
    a = track(p, "double_integrator", mission=m, disturbance=0.02, seed=1)
    b = track(p, mission=m, plant="double_integrator", disturbance=0.02, seed=1)
    assert a.plant == b.plant == "double_integrator" and a.robustness == b.robustness


def _unicycle_loop(robust):
    """(reference, plant, law, trigger, x0) of the unicycle tracking ``robust``'s plan."""
    plant = make_plant("unicycle")
    law = make_controller(plant, "lyapunov")
    ref = Reference.from_trajectories(robust.trajectories)
    return ref, plant, law, parse_trigger("state:0.05"), initial_state(
        plant, robust.trajectories, ref)


def test_simulate_keywords_replace_option_fields(seed):
    """`simulate(..., runs=3, seed=2)` is `simulate(..., SimulateOptions(runs=3, seed=2))`:
    the same runs, draw for draw; a bad value is refused by the options' validation."""
    ref, plant, law, trig, x0 = _unicycle_loop(seed[1])
    a = simulate(ref, plant, law, trig, SimulateOptions(runs=3, disturbance=0.05, seed=2,
                                                        duration=2.0), x0=x0)
    b = simulate(ref, plant, law, trig, x0=x0, runs=3, disturbance=0.05, seed=2,
                 duration=2.0)
    assert np.array_equal(a.X, b.X)
    with pytest.raises(StlplanError):
        simulate(ref, plant, law, trig, x0=x0, rate=-1.0)


def test_per_agent_half_axes_need_one_row_per_agent(seed):
    """Half-axes (rows, dim) whose rows divide runs x agents but are not the agents
    (2 rows, 1 agent, 2 runs) used to give each run another row's axes, silently."""
    ref, plant, law, trig, x0 = _unicycle_loop(seed[1])
    one = simulate(ref, plant, law, trig, x0=x0, runs=2, disturbance=np.array([[0.05, 0.0]]),
                   seed=2, duration=1.0)
    assert np.isfinite(one.X).all()
    with pytest.raises(StlplanError, match="2 rows; the plan has 1 agent"):
        simulate(ref, plant, law, trig, x0=x0, runs=2, seed=2, duration=1.0,
                 disturbance=np.array([[0.05, 0.0], [0.0, 0.05]]))
