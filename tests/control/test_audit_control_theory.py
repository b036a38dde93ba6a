"""Audit regressions for the theory behind ``coordinate``'s event-triggered broadcast.

Event-triggered, an agent broadcasts its virtual time only when it leaves the
prediction its neighbours extrapolate from its last message by more than the threshold
E. On a switching network a receiver can be cut off when its neighbour broadcasts; it
then kept extrapolating an older message for as long as the neighbour stayed within
its own prediction, so what it heard could be far more than E from the neighbour's
virtual time (coop_switching, a late start of 0.3 and E = 0.01: final coordination
error 0.119, twelve times E, while the periodic broadcast ends at 0.0104). A link
that comes up now brings the sender's last broadcast (a handshake, as the formation
estimator does), so every receiver hears each neighbour to within E."""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.backends import plan
from stlplan.control.coordination import _Mailbox, coordinate
from stlplan.mission.loader import load_mission
from tests.conftest import REPO


def _oracle_messages(gams, rates, adjs, times, trigger):
    """Count the broadcasts and handshakes of the rule, written out per agent and link."""
    n = gams.shape[1]
    sent = [(gams[0, j], rates[0, j], 0.0) for j in range(n)]
    before = np.zeros((n, n))
    count = 0
    for k, t in enumerate(times):
        send = [k == 0 or abs(gams[k, j] - (sent[j][0] + sent[j][1] * (t - sent[j][2])))
                > trigger for j in range(n)]
        for j in range(n):
            if send[j]:
                count += 1
                sent[j] = (gams[k, j], rates[k, j], t)
        for i in range(n):
            for j in range(n):
                if adjs[k][i, j] > 0 and before[i, j] == 0 and not send[j]:
                    count += 1                  # the link came up: handshake
        before = adjs[k]
    return count


@pytest.mark.parametrize("seed", range(6))
def test_every_receiver_hears_its_neighbours_within_the_threshold(seed):
    rng = np.random.default_rng(seed)
    n, steps, h, trigger = 4, 400, 0.02, 0.05
    # random virtual times: pace 1 plus a smooth random drift; links switch at random
    drift = np.cumsum(rng.normal(0, 0.02, (steps, n)), axis=0)
    times = np.arange(steps) * h
    rates = 1.0 + drift
    gams = np.cumsum(rates * h, axis=0) - rates[0] * h + rng.normal(0, 0.3, n)
    adjs = []
    for k in range(steps):
        if k % 25 == 0:
            a = (rng.random((n, n)) < 0.35).astype(float)
            np.fill_diagonal(a, 0.0)
        adjs.append(a)
    mail = _Mailbox(gams[0], rates[0], trigger)
    for k in range(steps):
        heard = mail.exchange(k, times[k], adjs[k], gams[k], rates[k])
        up = adjs[k] > 0
        gap = np.abs(heard - gams[k][None, :])[up]
        assert gap.size == 0 or gap.max() <= trigger + 1e-12, (k, gap.max())
    assert mail.messages == _oracle_messages(gams, rates, adjs, times, trigger)


@pytest.fixture(scope="module")
def switching():
    m = load_mission(REPO / "specs" / "coop_switching.stl")
    p = plan(m)
    assert p.satisfied
    return m, p


def test_event_triggered_consensus_converges_on_a_switching_network(switching):
    m, p = switching
    gamma0 = np.array([0.0, 0.0, -0.3])
    periodic = coordinate(m, p, gamma0=gamma0)
    event = coordinate(m, p, gamma0=gamma0, trigger=0.01)
    assert periodic.guaranteed and event.guaranteed
    # what each agent hears is within E of the truth, so the error ends within a few E
    # of the periodic run's (before: 0.119 against 0.0104)
    assert event.error[-1] <= periodic.error[-1] + 3 * 0.01
    assert event.messages < periodic.messages / 10
    assert any("neighbourhood of 0 set by the threshold" in note for note in event.notes)


# ----------------------------------------------- formations: the sampled law's stability
# The guarantee checked the continuous-time conditions only: a delay below Olfati-Saber
# and Murray's pi / (2 k lambda_max) printed "below, converges" and "guarantee yes", but
# the run is sampled (x[k+1] = x[k] - h k L x[k - lag]), which diverges already when
# h k lambda_max >= 2 sin(pi / (4 lag + 2)) (Levin and May): three robots, delay 0.5 s,
# 10 Hz diverged to 583 m under "guarantee yes". Without a delay, Euler's h k mu < 2.

import networkx as nx  # noqa: E402

from stlplan.control.formation import simulate_formation  # noqa: E402
from stlplan.errors import StlplanError  # noqa: E402
from stlplan.mission.loader import loads_mission  # noqa: E402

RATE = 10.0          # the mission's step: one control update per sample


def _team(n, edges, k, delay, starts, horizon):
    agents = "\n".join(f"agent a{i + 1} : single_integrator {{ start ({x!r}, {y!r}) }}"
                       for i, (x, y) in enumerate(starts))
    net = ", ".join(f"a{i + 1} - a{j + 1}" for i, j in edges)
    dl = f"  delay {delay!r}" if delay else ""
    return (f"time step 0.1 horizon {horizon:g}\nworkspace box(-1e9, 1e9, -1e9, 1e9)\n"
            f"{agents}\nrequire meet: F[0,{horizon - 5:g}] G[0,5] formation_error <= 0.05\n"
            f"network undirected {{ edges {net}{dl} }}\nformation point {{ gains k = {k!r} }}\n")


def _oracle_diverges(lap, k, h, lag, x0, updates):
    """x[k+1] = x[k] - h k L x[k - lag], written out (initial history: x0)."""
    hist = [x0.copy() for _ in range(lag + 1)]
    for _ in range(updates):
        hist.append(hist[-1] - h * k * lap @ hist[-1 - lag])
        hist.pop(0)
    dis = lambda x: np.ptp(x, axis=0).max()          # noqa: E731
    return bool(dis(hist[-1]) > dis(x0))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("lag", [0, 3, 5])
@pytest.mark.parametrize("factor", [0.8, 1.05])
def test_the_sampled_law_decides_the_guarantee(seed, lag, factor):
    rng = np.random.default_rng(100 * seed + lag)
    n = int(rng.integers(3, 6))
    while True:
        g = nx.gnp_random_graph(n, 0.6, seed=int(rng.integers(1 << 30)))
        if nx.is_connected(g):
            break
    edges = sorted(g.edges())
    adj = nx.to_numpy_array(nx.Graph(edges), nodelist=range(n))
    lap = np.diag(adj.sum(1)) - adj
    lam = max(np.linalg.eigvalsh(lap))
    h = 1 / RATE
    limit = 2 * np.sin(np.pi / (4 * lag + 2))     # 2 without a delay (Euler)
    k = float(factor * limit / (h * lam))
    delay = round(lag * h, 10)
    if lag:   # the continuous bound holds either way: only the sampling decides
        assert delay < np.pi / (2 * k * lam)
    starts = rng.uniform(-3, 3, (n, 2))
    horizon = 40.0
    r = simulate_formation(loads_mission(_team(n, edges, k, delay,
                                                [tuple(map(float, p)) for p in starts],
                                                horizon)), rate=RATE)
    diverges = _oracle_diverges(lap, k, h, lag, starts, round(horizon / h))
    assert diverges is (factor > 1)
    assert r.theory.guaranteed is not diverges
    err = r.team_error
    assert bool(err[-1] > err[0]) is diverges
    if diverges:
        assert r.verdict != "satisfied" and "sampled every 0.1 s" in r.theory.reason


def test_a_run_that_overflows_is_refused_with_its_cause(tmp_path, capsys):
    from stlplan.cli import main
    spec = tmp_path / "fast.stl"
    spec.write_text(_team(3, [(0, 1), (1, 2), (0, 2)], 30.0, 0.0,
                          [(0.0, 0.0), (3.0, 0.0), (0.0, 3.0)], 80))
    assert main(["formation", str(spec), "--rate", "10"]) == 2
    err = capsys.readouterr().err
    assert "diverged" in err and "raise --rate" in err
    assert "RuntimeWarning" not in err and "NaN" not in err
    with pytest.raises(StlplanError, match="diverged"):
        simulate_formation(loads_mission(spec.read_text()), rate=10)


# ------------------------------------------- track: a period that is not whole steps
# The trigger is checked once per simulation step, so periodic:0.013 at 100 Hz silently
# updated every 0.02 s (1200 updates of 2401 samples, reported as a 0.013 s period).

from stlplan.control.track import TrackOptions  # noqa: E402


@pytest.mark.parametrize("trigger, rate, actual", [
    ("periodic:0.013", 100.0, "0.02"), ("periodic:0.001", 100.0, "0.01"),
    ("periodic:0.25", 10.0, "0.3")])
def test_a_period_off_the_simulation_steps_is_refused(trigger, rate, actual):
    with pytest.raises(StlplanError, match=f"every {actual} s"):
        TrackOptions(trigger=trigger, rate=rate)


@pytest.mark.parametrize("trigger, rate", [
    ("periodic:0.02", 100.0), ("periodic:0.07", 100.0), ("periodic:0.5", 10.0),
    ("continuous", 3.0), ("state:0.05", 7.0)])
def test_periods_on_the_simulation_steps_are_accepted(trigger, rate):
    assert TrackOptions(trigger=trigger, rate=rate).trigger == trigger


def test_cli_track_refuses_such_a_period(tmp_path, capsys):
    from stlplan.cli import main
    spec = tmp_path / "reach.stl"
    spec.write_text("time step 1 horizon 4\nworkspace box(0, 5, 0, 5)\n"
                    "region goal = box(3, 4, 3, 4)\n"
                    "agent r : single_integrator { start (0.5, 0.5) }\n"
                    "require reach: F in(r, goal)\n")
    plan_json = tmp_path / "p.json"
    assert main(["plan", str(spec), "-o", str(plan_json), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["track", str(spec), "--plan", str(plan_json),
                 "--trigger", "periodic:0.013"]) == 2
    err = capsys.readouterr().err
    assert "periodic:0.013" in err and "every 0.02 s" in err and "Traceback" not in err


# Double integrators: the acceleration c (u - v) is held over each update; at 10 Hz a
# damping of 50 diverged to 4.7e259 m under "guarantee yes: formation errors decay at
# rate 1.021/s", and a requirement on the start alone then gave "satisfied".

def _di_team(n, edges, k, damping, starts, horizon, require):
    agents = "\n".join(f"agent a{i + 1} : double_integrator {{ start ({x!r}, {y!r}) }}"
                       for i, (x, y) in enumerate(starts))
    net = ", ".join(f"a{i + 1} - a{j + 1}" for i, j in edges)
    return (f"time step 0.1 horizon {horizon:g}\nworkspace box(-1e9, 1e9, -1e9, 1e9)\n"
            f"{agents}\nrequire {require}\nnetwork undirected {{ edges {net} }}\n"
            f"formation point {{ gains k = {k!r}, damping = {damping!r} }}\n")


def _oracle_di_grows(lap, k, c, h, x0, updates):
    """Held acceleration c (-k L e - v) over h, integrated exactly, written out."""
    e, v = x0.copy(), np.zeros_like(x0)
    dis0 = np.ptp(e, axis=0).max()
    for _ in range(updates):
        acc = c * (-k * lap @ e - v)
        e, v = e + h * v + h * h / 2 * acc, v + h * acc
    return bool(np.ptp(e, axis=0).max() > dis0)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("damping", [6.0, 15.0, 25.0, 50.0])
def test_double_integrators_sampled_stability_decides_the_guarantee(seed, damping):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 6))
    while True:
        g = nx.gnp_random_graph(n, 0.6, seed=int(rng.integers(1 << 30)))
        if nx.is_connected(g):
            break
    edges = sorted(g.edges())
    adj = nx.to_numpy_array(nx.Graph(edges), nodelist=range(n))
    lap = np.diag(adj.sum(1)) - adj
    k = float(rng.uniform(0.5, 1.5))
    starts = rng.uniform(-3, 3, (n, 2))
    grows = _oracle_di_grows(lap, k, damping, 0.1, starts, 400)
    r = simulate_formation(loads_mission(_di_team(
        n, edges, k, damping, [tuple(map(float, p)) for p in starts], 40.0,
        "start_close: formation_error <= 100")), rate=RATE)
    assert r.theory.guaranteed is not grows
    assert bool(r.team_error[-1] > r.team_error[0]) is grows
    assert (r.verdict == "satisfied") is not grows       # the requirement holds at t = 0


def test_notes_say_a_triggered_formation_converges_to_a_neighbourhood():
    m = load_mission(REPO / "specs" / "formation_square.stl")
    r = simulate_formation(m, duration=20, trigger=0.01)
    assert any("neighbourhood of 0 set by the threshold" in note for note in r.notes)
