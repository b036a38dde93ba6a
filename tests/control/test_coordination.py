"""Time-critical coordination along MILP-planned paths: the seeds' rate estimate
bounds the simulated coordination error, arrivals stay within a stated tolerance
under a seeded disturbance, a network without a spanning tree is reported as unable
to guarantee coordination, and separation is re-checked on the executed
trajectories by the monitor (and against distances computed here with numpy)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.control.coordination import (Gains, coordinate, goal_regions,
                                          separation_requirements, simulate_virtual_time)
from stlplan.control.network import (connectivity_in_the_mean, guaranteed_rate, q_matrix,
                                     realise)
from stlplan.logic.parser import parse_formula
from stlplan.mission.loader import load_mission
from stlplan.mission.model import Coordination, Network, Requirement

REPO = Path(__file__).resolve().parents[2]
SPECS = REPO / "specs"
TOL = 0.3          # arrival-spread tolerance, time units, under a 0.3 m/s^2 disturbance


def _planned(spec: str):
    m = load_mission(SPECS / f"{spec}.stl")
    p = plan(m)
    assert p.satisfied
    return m, p


@pytest.fixture(scope="module")
def simultaneous():
    return _planned("coop_simultaneous")


@pytest.fixture(scope="module")
def landing():
    return _planned("coop_landing")


# ----------------------------------------------------------- the rate estimate

AG = ("a", "b", "c")
NETWORKS = {
    "fixed-path": (Network(False, (("a", "b"), ("b", "c"))), 1.0),
    "switching": (Network(False, (), ((0.0, (("a", "b"),)), (1.0, (("b", "c"),))), every=1.0),
                  2.0),
    "switching-dropout": (Network(False, (), ((0.0, (("a", "b"),)), (1.0, (("b", "c"),))),
                                  every=1.0, dropout=0.2, seed=3), 4.0),
}


@pytest.mark.parametrize("name", NETWORKS)
def test_error_decays_below_the_bound_by_the_predicted_time(name):
    """||Q gamma(t)|| <= e^{lambda T} e^{-lambda t} ||Q gamma(0)|| with lambda the seeds'
    estimate from the computed mu; so max |gamma_i - gamma_j| <= eps from
    t* = T + ln(sqrt(2) ||Q gamma(0)|| / eps) / lambda on."""
    net, window = NETWORKS[name]
    a, b, eps = 1.0, 2.0, 1e-2
    top = realise(net, AG, 0.5, 400)
    mu = connectivity_in_the_mean(top, window)
    lam = guaranteed_rate(a, b, 3, mu, window)
    assert mu > 0 and lam > 0
    gamma0 = np.array([0.0, -2.0, 1.5])
    xi0 = np.linalg.norm(q_matrix(3) @ gamma0)
    t_star = window + np.log(np.sqrt(2) * xi0 / eps) / lam
    t, g = simulate_virtual_time(top, a, b, gamma0, t_star + 5.0, h=0.05)
    xi = np.linalg.norm(g @ q_matrix(3).T, axis=1)
    bound = np.exp(lam * window) * np.exp(-lam * t) * xi0
    assert np.all(xi <= bound + 1e-9)
    spread = g.max(axis=1) - g.min(axis=1)
    assert spread[t >= t_star].max() <= eps
    assert spread[0] == pytest.approx(3.5)


def test_without_a_spanning_tree_the_error_does_not_decay():
    top = realise(Network(False, (("a", "b"),)), AG, 0.5, 400)
    assert connectivity_in_the_mean(top, 2.0) == 0.0
    t, g = simulate_virtual_time(top, 1.0, 2.0, np.array([0.0, -2.0, 1.5]), 200.0, h=0.05)
    assert abs(g[-1, 2] - g[-1, 0]) > 2.0        # c never hears anyone
    assert abs(g[-1, 1] - g[-1, 0]) < 1e-3       # a and b agree


# ----------------------------------------------------------- vehicles on planned paths

def _min_pair_distance(result) -> float:
    """Over the mission horizon, at the integration step (what the verdict reads)."""
    keep = result.fine[0].times <= result.horizon + 1e-9
    pos = np.stack([tr.states[keep, :2] for tr in result.fine])
    n = len(pos)
    return min(np.linalg.norm(pos[i] - pos[j], axis=1).min()
               for i in range(n) for j in range(i + 1, n))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_simultaneous_arrival_under_disturbance(simultaneous, seed):
    m, p = simultaneous
    r = coordinate(m, p, seed=seed, disturbance=0.3)
    assert r.guaranteed
    assert all(t is not None for t in r.arrival_times)
    assert r.arrival_spread <= TOL
    assert r.path_error.max() < 0.75                    # inputs saturate at |a| <= 1
    # separation, re-checked by the monitor on the executed trajectories ...
    assert [name for name, _ in r.separation] == ["separate"]
    rho = dict(r.separation)["separate"]
    assert rho > 0 and r.separation_holds
    # ... and agreeing with distances computed here (G dist >= 1: min distance - 1)
    assert rho == pytest.approx(_min_pair_distance(r) - 1.0, abs=1e-9)


def test_coordination_absorbs_a_late_start(simultaneous):
    m, p = simultaneous
    late = np.array([0.0, -2.0, 0.0])                       # v2 starts 2 s late
    r = coordinate(m, p, gamma0=late)
    alone = coordinate(m, p, gamma0=late, gains=Gains(a=0.0, k_alpha=0.0))
    assert r.arrival_spread <= TOL
    assert alone.arrival_spread == pytest.approx(2.0, abs=0.1)
    assert r.error[-1] < 0.05 * r.error[0]
    assert r.separation_holds


@pytest.mark.parametrize("spec", ["simultaneous", "switching"])
def test_vehicle_run_stays_under_the_rate_bound(simultaneous, landing, spec):
    """With vehicles in the loop (path-error coupling alpha, saturated inputs, a
    disturbance) the coordination error still stays under the seeds' exponential bound
    from the computed mu, after two agents start off the common clock."""
    m, p = (simultaneous if spec == "simultaneous" else
            (load_mission(SPECS / "coop_switching.stl"), landing[1]))
    gamma0 = np.array([0.0, -2.0, 1.0])
    r = coordinate(m, p, gamma0=gamma0, seed=2, disturbance=0.3)
    lam, window = r.network.rate, r.network.window
    assert lam > 0
    xi = np.linalg.norm(r.gamma @ q_matrix(3).T, axis=1)
    assert xi[0] == pytest.approx(np.linalg.norm(q_matrix(3) @ gamma0))
    assert np.all(xi <= np.exp(lam * window) * np.exp(-lam * r.times) * xi[0])
    assert r.error[-1] < 0.1 * r.error[0]


def test_disconnected_network_cannot_guarantee_coordination(simultaneous, capsys):
    from stlplan.control.coordination_command import report
    m, p = simultaneous
    dis = load_mission(SPECS / "coop_disconnected.stl")
    assert goal_regions(dis) == {"v1": "G1", "v2": "G2", "v3": "G3"}
    r = coordinate(dis, p, gamma0=np.array([0.0, 0.0, -2.0]))
    assert not r.guaranteed and r.network.mu == 0.0
    assert "not connected in the mean" in r.reason
    assert r.arrival_spread > 1.5                           # v3 stays 2 s behind
    # on time, the formula holds, but the network still guarantees nothing: exit 1
    assert report(dis, p, ()) == 1
    out = capsys.readouterr().out
    assert "guarantee  NO" in out and "require    arrive: robustness" in out
    assert "verdict    NOT COORDINATED: the network cannot guarantee coordination" in out


def test_landing_at_set_intervals(landing):
    m, p = landing
    r = coordinate(m, p, seed=3, disturbance=0.3)
    assert np.diff(r.target_arrival) == pytest.approx([2.0, 2.0])
    gaps = np.diff(np.array(r.arrival_times, float))
    assert np.all(np.abs(gaps - 2.0) <= TOL)
    assert r.arrival_spread <= TOL and r.separation_holds


def test_switching_network_connected_only_in_the_mean(landing):
    m, p = landing
    sw = load_mission(SPECS / "coop_switching.stl")
    r = coordinate(sw, p, seed=1, disturbance=0.3, gamma0=np.array([0.0, -1.5, 0.0]))
    assert r.guaranteed and r.network.mu > 0 and len(r.network.switch_times) > 5
    assert not r.network.spanning_tree_always and r.network.spanning_tree_in_union
    assert r.arrival_spread <= 0.5 and r.separation_holds
    body = json.loads(r.to_json())
    assert body["schema"] == "stlplan.coordination/1"
    assert len(body["topology"]) == len(r.network.switch_times) + 1
    assert set(body["gamma"]) == {"v1", "v2", "v3"}
    assert body["guaranteed"] is True and body["messages"] == r.messages


def test_event_triggered_broadcast_sends_fewer_messages(simultaneous):
    m, p = simultaneous
    periodic = coordinate(m, p, seed=2, disturbance=0.3)
    event = coordinate(m, p, seed=2, disturbance=0.3, trigger=0.02)
    assert periodic.messages == periodic.messages_periodic
    assert event.messages < periodic.messages / 10
    assert event.arrival_spread <= TOL


def test_leader_follower_learns_the_leaders_pace(simultaneous):
    m, p = simultaneous
    lead = replace(m, network=replace(m.network,
                                      coordination=Coordination("simultaneous", 0.0, "v1", 0.8)))
    r = coordinate(lead, p, settle=10.0)
    assert r.gamma_rate[0].tolist() == [0.8, 1.0, 1.0]     # followers start at pace 1
    np.testing.assert_allclose(r.gamma_rate[-1], 0.8, atol=0.02)
    arrivals = np.array(r.arrival_times, float)
    assert np.all((arrivals > 12.0) & (arrivals < 11 / 0.8 + 0.1))   # slower than planned
    assert r.arrival_spread <= TOL


def test_a_violated_separation_is_reported(simultaneous):
    m, p = simultaneous
    far = Requirement("far", parse_formula("G dist(v1, v2) >= 20"))
    strict = replace(m, requirements=m.requirements + (far,))
    assert [n for n, _ in separation_requirements(strict)] == ["separate", "far"]
    r = coordinate(strict, p)
    assert dict(r.separation)["far"] < 0 and not r.separation_holds


# ----------------------------------------------------------- the command

def test_cli_coordinate(stlplan_cli, simultaneous, tmp_path):
    _, p = simultaneous
    saved = tmp_path / "plan.json"
    saved.write_text(p.to_json())
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    r = stlplan_cli("coordinate", SPECS / "coop_simultaneous.stl", "--plan", saved,
                    "-o", out, "--plot", png)
    assert r.returncode == 0, r.stderr
    assert "verdict    coordinated" in r.stdout and "require    separate" in r.stdout
    body = json.loads(out.read_text())
    assert body["arrival_spread"] <= TOL and body["guaranteed"]
    assert body["verdict"] == "coordinated" and body["robustness"] > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the fixture's plan keeps a margin of 0.001 m only: a disturbance pushes a vehicle
    # out of its goal, and the verdict says so (it used to say coordinated, exit 0)
    r = stlplan_cli("coordinate", SPECS / "coop_simultaneous.stl", "--plan", saved,
                    "--disturbance", "0.2", "--seed", "4")
    assert r.returncode == 1, r.stderr
    assert "verdict    VIOLATED: requirement arrive fails" in r.stdout
    r = stlplan_cli("coordinate", SPECS / "coop_simultaneous.stl", "--plan", saved,
                    "--delay", "v9=2")
    assert r.returncode == 2 and "no agent 'v9'" in r.stderr


def test_single_integrator_team_with_a_directed_leader():
    """Kinematic agents, a directed chain from the leader: the followers hear only the
    agent ahead of them, and still arrive together with it."""
    from stlplan.mission.loader import loads_mission
    m = loads_mission("""mission si
time step 1 horizon 10
workspace box(0, 10, 0, 10)
region A = circle((8, 8), 0.5)
region B = circle((8, 2), 0.5)
agent p : single_integrator { start (1, 8)  input |vx| <= 1.5, |vy| <= 1.5 }
agent q : single_integrator { start (2, 2)  input |vx| <= 1.5, |vy| <= 1.5 }
require F[6,8] G in(p, A) & F[6,8] G in(q, B)
require G dist(p, q) >= 1
minimize effort
option effort = quadratic
network directed {
  edges p -> q
}
coordinate arrival simultaneous leader p
""", "si.stl")
    p = plan(m)
    assert p.satisfied
    r = coordinate(m, p, seed=5, disturbance=0.2)
    assert r.guaranteed and "spanning tree" in r.reason
    assert r.target_arrival == (max(r.planned_arrival),) * 2
    assert r.arrival_spread <= TOL and r.separation_holds
    assert r.executed[0].state_names == ("x", "y")
    # the follower q starts 1.5 s late and catches up with a leader that never waits (it
    # can: its plan runs below its speed bound, as quadratic effort spreads the motion
    # over the whole window; a follower already at its bound cannot)
    late = coordinate(m, p, seed=5, disturbance=0.2, gamma0=np.array([0.0, -1.5]))
    alone = coordinate(m, p, seed=5, disturbance=0.2, gamma0=np.array([0.0, -1.5]),
                       gains=Gains(a=0.0, k_alpha=0.0))
    assert alone.arrival_spread > 1.4 and late.arrival_spread < alone.arrival_spread / 2


def test_run_coordinates_a_mission_with_a_network(tmp_path, capsys):
    """`stlplan run` on a mission with a `network` block plans, then coordinates."""
    from stlplan.cli import main
    out = tmp_path / "run.json"
    assert main(["run", str(SPECS / "coop_landing.stl"), "-o", str(out)]) == 0
    assert "verdict    coordinated" in capsys.readouterr().out
    body = json.loads(out.read_text())
    assert body["schema"] == "stlplan.coordination/1" and body["mission"] == "coop_landing"


# ----------------------------------------------------------- the verdict (issue 13)

def _circle_oracle(result, mission, agent: str, region: str, deadline: float) -> float:
    """Robustness of ``F[0,deadline] G in(agent, region)`` for a circle region, by numpy
    on the executed trajectory over [0, horizon]: max over t <= deadline of the least
    (radius - distance to the centre) over [t, horizon]."""
    tr = next(t for t in result.fine if t.agent == agent)
    keep = tr.times <= mission.horizon + 1e-9
    cx, cy, radius = mission.regions[region].shape.data
    depth = radius - np.hypot(tr.states[keep, 0] - cx, tr.states[keep, 1] - cy)
    suffix_min = np.minimum.accumulate(depth[::-1])[::-1]
    return float(suffix_min[tr.times[keep] <= deadline + 1e-9].max())


def test_verdict_agrees_with_the_monitor_on_random_runs(simultaneous, landing):
    """Randomized differential test: random delays, disturbances and seeds. The
    robustness of the mission formula is computed here, independently, on the executed
    trajectories over [0, horizon] (a trace built here, and the `arrive` stays by numpy
    on the circles); "coordinated" must come with robustness > 0, "violated" with <= 0.
    Both verdicts must occur, so the test cannot pass vacuously."""
    from stlplan.logic.robustness import robustness
    from stlplan.logic.trace import Trace
    rng = np.random.default_rng(13)
    seen = set()
    for run in range(8):
        m, p = simultaneous if run % 2 == 0 else landing
        gamma0 = -rng.choice([0.0, 0.5, 1.0, 2.0], size=3) * (rng.random(3) < 0.5)
        disturbance = float(rng.choice([0.0, 0.2, 0.5]))
        if run < 2:                               # the nominal runs of both plans
            gamma0, disturbance = np.zeros(3), 0.0
        r = coordinate(m, p, seed=int(rng.integers(100)), gamma0=gamma0,
                       disturbance=disturbance)
        keep = r.fine[0].times <= m.horizon + 1e-9
        cols = {f"{tr.agent}.{s}": tr.states[keep, j] for tr in r.fine
                for j, s in enumerate(tr.state_names)}
        rho = robustness(m.formula, Trace(r.fine[0].times[keep], cols), m.regions)
        assert rho == pytest.approx(r.robustness, abs=1e-12)
        assert r.verdict in ("coordinated", "violated")
        if r.verdict == "coordinated":
            assert rho > 0
        else:
            assert rho <= 0 and r.failed
        seen.add(r.verdict)
        if m.name == "coop_simultaneous":       # G1..G3 are circles: check `arrive` by numpy
            arrive = min(_circle_oracle(r, m, f"v{i}", f"G{i}", 11.0) for i in (1, 2, 3))
            assert arrive == pytest.approx(dict(r.requirements)["arrive"], abs=2e-3)
    assert seen == {"coordinated", "violated"}


def test_a_late_start_past_the_deadline_is_violated_not_coordinated(stlplan_cli, simultaneous,
                                                                  tmp_path):
    """Issue 13: with v2 2 s late every vehicle arrives after the F[0,11] deadline; the
    old command said `verdict coordinated`, exit 0."""
    _, p = simultaneous
    saved = tmp_path / "plan.json"
    saved.write_text(p.to_json())
    out = tmp_path / "c.json"
    r = stlplan_cli("coordinate", SPECS / "coop_simultaneous.stl", "--plan", saved,
                    "--delay", "v2=2", "-o", out)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "verdict    VIOLATED: requirement arrive fails (robustness -" in r.stdout
    body = json.loads(out.read_text())
    assert body["verdict"] == "violated" and body["requirements"]["arrive"] < 0
    assert body["requirements"]["separate"] > 0 and body["robustness"] < 0


def test_the_shipped_plan_ends_at_rest_and_the_team_holds_its_goals(simultaneous):
    """Issue 13: the plan used to end at 1.16 m/s, and the coordinated run left G1 (1.03 m
    from its centre at t = 13). With `option terminal = stop` every vehicle ends at rest
    and stays inside its goal to the end of the run, past the horizon."""
    m, p = simultaneous
    assert m.options["terminal"] == "stop"
    for tr in p.trajectories:
        np.testing.assert_allclose(tr.states[-1, 2:4], 0.0, atol=1e-7)
    r = coordinate(m, p)
    assert r.verdict == "coordinated" and r.fine[0].times[-1] > m.horizon
    for i, tr in enumerate(r.fine, start=1):
        cx, cy, radius = m.regions[f"G{i}"].shape.data
        late = tr.times >= 11.0
        assert np.all(np.hypot(tr.states[late, 0] - cx, tr.states[late, 1] - cy) < radius)


def test_ctrl_c_during_the_simulation_keeps_the_result_so_far(simultaneous):
    """A KeyboardInterrupt raised inside the loop (as Ctrl-C does) ends the simulation
    at that step: the result is kept, marked interrupted (exit 130), and written."""
    from stlplan.control.coordination_command import VERDICT_EXIT
    m, p = simultaneous

    def pace(t: float) -> float:
        if t >= 5.0:
            raise KeyboardInterrupt
        return 1.0
    r = coordinate(m, p, pace=pace)
    assert r.interrupted and r.verdict == "interrupted" and VERDICT_EXIT[r.verdict] == 130
    assert r.times[-1] == pytest.approx(5.0) and len(r.fine[0].times) == len(r.times)
    assert any("interrupted" in n for n in r.notes)
    body = json.loads(r.to_json())
    assert body["status"] == "interrupted" and body["verdict"] == "interrupted"


# ----------------------------------------------------------- the margin planned with

SI_TEAM = """mission si
time step 1 horizon 8
workspace box(0, 10, 0, 10)
region A = circle((7, 7), {radius})
region B = circle((7, 3), 0.5)
agent p : single_integrator {{ start (2, 7)  input |vx| <= 1.5, |vy| <= 1.5 }}
agent q : single_integrator {{ start (2, 3)  input |vx| <= 1.5, |vy| <= 1.5 }}
require F[4,6] G in(p, A) & F[4,6] G in(q, B)
require G dist(p, q) >= 1
minimize effort
option effort = quadratic
option terminal = stop
network undirected {{
  edges p - q
}}
coordinate arrival simultaneous
"""


def test_coordination_plans_with_its_margin_where_the_mission_allows(capsys):
    from stlplan.control.coordination import DEFAULT_MARGIN, coordination_margin
    from stlplan.control.coordination_command import plan_with_margin
    from stlplan.mission.loader import loads_mission
    m = loads_mission(SI_TEAM.format(radius=0.5), "si.stl")
    assert coordination_margin(m, 0.0) == DEFAULT_MARGIN
    assert coordination_margin(m, 0.4) == pytest.approx(DEFAULT_MARGIN + 0.4 / Gains().kp)
    p = plan_with_margin(m, None, None, 0.4)
    assert "margin     0.15 m (default 0.05 m + disturbance bound 0.1 m)" in capsys.readouterr().out
    assert p.robustness >= 0.15                  # the plan keeps the margin on the original
    # a goal smaller than the margin: the robust formula is infeasible, so plan without
    tiny = loads_mission(SI_TEAM.format(radius=0.04), "si.stl")
    p = plan_with_margin(tiny, None, None, 0.0)
    assert "margin     0 m: the mission does not allow the margin of 0.05 m" in \
        capsys.readouterr().out
    assert p.satisfied and p.robustness < DEFAULT_MARGIN


def test_deviation_gain_is_the_worst_case_tracking_error():
    """sup ||e|| under ||w|| <= 1 for e'' + kd e' + kp e = -w is the L1 norm of the
    impulse response g, attained by w(t) = -sign(g(T - t)): simulated here with RK4."""
    from stlplan.control.coordination import deviation_gain
    from stlplan.mission.loader import load_mission
    m = load_mission(SPECS / "coop_simultaneous.stl")
    assert deviation_gain(m) == pytest.approx(1 / 4)           # kp = kd = 4: real poles
    gains = Gains(kp=4.0, kd=1.0)                               # complex poles
    sigma, omega = 0.5, np.sqrt(4.0 - 0.25)
    T, h = 30.0, 1e-3
    x = np.zeros(2)
    for k in range(int(T / h)):
        s = T - k * h - h / 2
        w = -np.sign(np.exp(-sigma * s) * np.sin(omega * s))

        def f(z, w=w):
            return np.array([z[1], -gains.kd * z[1] - gains.kp * z[0] - w])
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert deviation_gain(m, gains) == pytest.approx(abs(x[0]), rel=1e-3)
    assert deviation_gain(m, gains) > 1 / 4


def test_single_integrator_tracking_error_stays_within_the_bound():
    """The bound disturbance / kp holds on a run with no saturation (quadratic effort
    keeps the plan's speeds at half their bound)."""
    from stlplan.control.coordination import deviation_gain
    from stlplan.mission.loader import loads_mission
    m = loads_mission(SI_TEAM.format(radius=0.5), "si.stl")
    p = plan(m)
    r = coordinate(m, p, seed=3, disturbance=0.4)
    assert r.path_error.max() <= 0.4 * deviation_gain(m) + 1e-9
    assert r.path_error.max() > 0.2 * 0.4 * deviation_gain(m)     # not trivially small


def test_a_network_delay_is_refused_not_ignored(tmp_path):
    """`coordinate` does not model message delays: a mission declaring one is refused,
    naming the network block's line (it used to be simulated without the delay). The
    check comes before the plan is looked at, so no plan is needed here."""
    from stlplan.errors import StlplanError
    from stlplan.mission.loader import load_mission
    text = (SPECS / "coop_simultaneous.stl").read_text()
    delayed = text.replace("network undirected {", "network undirected {\n  delay 0.5", 1)
    assert delayed != text
    spec = tmp_path / "delayed.stl"
    spec.write_text(delayed)
    m = load_mission(spec)
    assert m.network.delay == 0.5
    with pytest.raises(StlplanError, match="delay") as err:
        coordinate(m, None)  # type: ignore[arg-type]
    assert err.value.loc is not None and "delayed.stl" in str(err.value)
