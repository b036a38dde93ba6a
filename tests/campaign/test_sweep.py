"""Sweeps: jobs run through the Python API give the rows the monitor confirms; the
report's table and Wilson intervals against independent computations; the command."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stlplan.campaign.campaign_file import load_campaign, loads_campaign, parse_options
from stlplan.campaign.report import flat, rate_figure, render, summary, wilson
from stlplan.campaign.store import Store
from stlplan.campaign.sweep import run_campaign, run_job
from stlplan.control.command import _options, execute
from stlplan.logic import robustness
from stlplan.mission.loader import load_mission

MISSION = """\
param gx = 3
param T = 6
mission reach
time step 1 horizon $T
workspace box(-5, 5, -5, 5)
region goal = box($gx, 4, -1, 1)
agent a : single_integrator { start (0, 0) input |vx| <= 1, |vy| <= 1 }
require F in(goal)
minimize effort
"""
PLAN_CAMPAIGN = """\
[campaign]
missions = ["reach.stl"]
command = "plan"

[options]
solver = "highs"

[grid.params]
gx = [2, 3.5]
T = [2, 6]
"""
RUN_CAMPAIGN = """\
[campaign]
missions = ["reach.stl"]
command = "run"
seeds = [1, 2]

[options]
rate = 20
epsilon = 0.1

[grid.options]
disturbance = [0.0, 0.3]
"""


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "reach.stl").write_text(MISSION)
    return tmp_path


def test_plan_sweep_rows_agree_with_the_monitor(folder):
    camp = loads_campaign(PLAN_CAMPAIGN, folder / "c.toml")
    counts = run_campaign(camp, folder / "out", scheduler="serial")
    assert counts.pop("startup_seconds") >= 0.0          # the preload's imports
    assert counts == {"jobs": 4, "skipped": 0, "ran": 4, "failed": 0}
    rows = list(Store(folder / "out").rows())
    assert len(rows) == 4
    for row in rows:
        m = load_mission(folder / "reach.stl", row["params"])
        if row["params"]["T"] == 2:          # 3+ m away at 1 m/s: proved infeasible
            assert row["status"] == "infeasible" and row["verdict"] is None
            continue
        import stlplan
        p = stlplan.plan(m, solver="highs")
        rho = robustness(m.formula, p.trace(), m.regions)          # the monitor
        assert row["robustness"] == pytest.approx(rho, abs=1e-9)
        assert row["verdict"] == ("satisfied" if rho > 0 else "violated")
        assert row["variables"] > 0 and row["solve_seconds"] >= 0
    again = run_campaign(camp, folder / "out", scheduler="serial")
    assert again == {"jobs": 4, "skipped": 4, "ran": 0, "failed": 0,
                     "startup_seconds": 0.0}                     # nothing to run: no engine


def test_run_job_matches_a_direct_closed_loop_and_its_monitor(folder):
    camp = loads_campaign(RUN_CAMPAIGN, folder / "c.toml")
    job = next(j for j in camp.jobs() if j["options"]["disturbance"] == 0.3)
    row = run_job(job)
    m = load_mission(folder / "reach.stl")
    args = parse_options("run", job["options"], folder / "reach.stl")
    import stlplan
    p = stlplan.plan(m, epsilon=0.1)
    ex = execute(m, p, _options(args, 0.1))
    rho = robustness(m.formula, ex.trace(), m.regions)             # the monitor
    assert row["robustness"] == pytest.approx(rho, abs=1e-12)
    assert row["verdict"] == ("satisfied" if rho > 0 else "violated")
    assert row["updates"] == ex.n_updates and row["samples"] == ex.samples
    assert row["max_deviation"] == pytest.approx(ex.max_deviation)


@pytest.mark.slow
def test_run_sweep_on_two_workers_equals_serial(folder):
    camp = loads_campaign(RUN_CAMPAIGN, folder / "c.toml")
    run_campaign(camp, folder / "serial", scheduler="serial")
    run_campaign(camp, folder / "dask", workers=2)
    key = ("robustness", "updates", "max_deviation", "verdict")
    serial = {k: tuple(r[c] for c in key) for k, r in Store(folder / "serial").latest().items()}
    dask = {k: tuple(r[c] for c in key) for k, r in Store(folder / "dask").latest().items()}
    assert serial == dask and len(serial) == 4


def _wilson_oracle(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The interval's ends as the roots of (p_hat - p)^2 = z^2 p (1 - p) / n."""
    ph = k / n
    roots = np.roots([1 + z * z / n, -(2 * ph + z * z / n), ph * ph])
    lo, hi = sorted(float(np.real(r)) for r in roots)
    return max(lo, 0.0), min(hi, 1.0)


def test_wilson_matches_the_quadratic_roots():
    for n in (1, 2, 5, 10, 37, 1000):
        for k in range(0, n + 1, max(1, n // 7)):
            assert wilson(k, n) == pytest.approx(_wilson_oracle(k, n), abs=1e-9)
    assert wilson(0, 0) == (0.0, 1.0)


def test_wilson_interval_contains_the_observed_rate():
    """Regression: rounding put the upper end at 0.9999999999999999 for 10 of 10, and
    the success-rate plot failed on a negative error bar."""
    for n in range(1, 200):
        for k in range(n + 1):
            lo, hi = wilson(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0
    lines = summary([flat({"key": str(i), "params": {"a": 1}, "verdict": "satisfied",
                           "robustness": 1.0, "error": None}) for i in range(10)],
                    ["params.a"])
    assert rate_figure(lines, ["params.a"])[:4] == b"\x89PNG"


def test_summary_counts_by_brute_force():
    rng = np.random.default_rng(4)
    rows = []
    for i in range(200):
        err = "boom" if rng.random() < 0.1 else None
        rho = float(rng.normal())
        rows.append(flat({"key": str(i), "params": {"a": int(rng.integers(3))},
                          "options": {"b": ["x", "y"][int(rng.integers(2))]},
                          "verdict": None if err else ("satisfied" if rho > 0 else "violated"),
                          "robustness": None if err else rho, "error": err, "seconds": 1.0}))
    lines = summary(rows, ["params.a", "options.b"])
    assert len(lines) == 6 and sum(line["jobs"] for line in lines) == 200
    for line in lines:
        g = [r for r in rows if (r["params.a"], r["options.b"]) ==
             (line["params.a"], line["options.b"])]
        ok = [r for r in g if r["error"] is None]
        assert line["failed"] == len(g) - len(ok)
        assert line["successes"] == sum(r["robustness"] > 0 for r in ok)
        assert line["min_robustness"] == min(r["robustness"] for r in ok)
        assert (line["rate_lo"], line["rate_hi"]) == wilson(line["successes"], len(ok))


def cli(capsys, *argv) -> tuple[int, str, str]:
    """The real ``stlplan`` command, in this process (exit code, stdout, stderr)."""
    from stlplan.cli import main
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_report_re_renders_a_partial_campaign(folder, capsys):
    store = Store(folder / "out")
    store.create()
    for i, (a, rho) in enumerate([(1, 0.5), (1, -0.2), (2, 0.1)]):
        store.append({"key": str(i), "mission": "m.stl", "command": "run", "params": {"a": a},
                      "options": {"seed": i}, "seed": i, "robustness": rho, "error": None,
                      "verdict": "satisfied" if rho > 0 else "violated", "seconds": 0.1})
    code, _, err = cli(capsys, "sweep", "--report", folder / "rep", "--out", folder / "out")
    assert code == 0, err
    assert (folder / "rep" / "summary.csv").read_text().splitlines()[1].startswith("1,2,0,1,")
    for name in ("rows.csv", "success_rate.png", "robustness_params_a.png",
                 "robustness_histogram.png"):
        assert (folder / "rep" / name).stat().st_size > 0
    text = render(store, None)
    assert "params.a" in text and math.isfinite(wilson(1, 2)[0])


def test_sweep_command_bad_input_exits_2(folder, capsys):
    (folder / "c.toml").write_text(PLAN_CAMPAIGN.replace("gx = [", "gy = ["))
    code, _, err = cli(capsys, "sweep", folder / "c.toml", "--scheduler", "serial")
    assert code == 2 and "c.toml:9:1" in err and "Traceback" not in err
    code, _, err = cli(capsys, "sweep", "--report", folder / "rep")
    assert code == 2 and "--out" in err
    code, _, err = cli(capsys, "sweep", folder / "c.toml", "--workers", "0")
    assert code == 2 and "--workers" in err


REPO = Path(__file__).resolve().parents[2]


def test_shipped_campaigns_load_with_their_job_counts():
    uni = load_campaign(REPO / "specs" / "campaigns" / "unicycle_sweep.toml")
    assert len(uni.jobs()) == 4 * 6 * 3
    assert uni.swept == ("options.epsilon", "options.disturbance", "seed")
    omni = load_campaign(REPO / "specs" / "campaigns" / "omni_montecarlo.toml")
    jobs = omni.jobs()
    assert len(jobs) == 1000 and {j["options"]["seed"] for j in jobs} == set(range(1000))


@pytest.mark.slow
def test_omni_montecarlo_subset_rows_are_consistent(tmp_path):
    omni = load_campaign(REPO / "specs" / "campaigns" / "omni_montecarlo.toml")
    run_campaign(replace(omni, seeds=(0, 1)), tmp_path, scheduler="serial")
    rows = list(Store(tmp_path).rows())
    assert len(rows) == 2 and all(r["error"] is None for r in rows)
    for r in rows:
        assert r["verdict"] == ("satisfied" if r["robustness"] > 0 else "violated")


FORMULA_MISSION = """\
param R = 6
param m = 0
mission reach_by
time step 1 horizon 6
workspace box(-5, 5, -5, 5)
region goal = box(3, 4, -1, 1)
agent a : single_integrator { start (0, 0) input |vx| <= 1, |vy| <= 1 }
require F[0, $R] in(goal - $m)
minimize effort
"""
FORMULA_CAMPAIGN = """\
[campaign]
missions = ["reach_by.stl"]
command = "plan"

[options]
solver = "highs"

[grid.params]
R = [2, 4, 6]
m = [0, 0.2]
"""


def test_sweep_over_formula_parameters_matches_the_literal_missions(tmp_path):
    """A campaign sweeping a deadline and a margin inside `require`: each row equals
    the plan of the mission with those numbers written in, judged by the monitor
    (R = 2 cannot reach x >= 3 at speed 1: no plan)."""
    import stlplan
    from stlplan.mission.loader import loads_mission
    (tmp_path / "reach_by.stl").write_text(FORMULA_MISSION)
    camp = loads_campaign(FORMULA_CAMPAIGN, tmp_path / "c.toml")
    run_campaign(camp, tmp_path / "out", scheduler="serial")
    rows = list(Store(tmp_path / "out").rows())
    assert sorted((r["params"]["R"], r["params"]["m"]) for r in rows) == \
        sorted((R, m) for R in (2, 4, 6) for m in (0, 0.2))
    for r in rows:
        R, m = r["params"]["R"], r["params"]["m"]
        literal = FORMULA_MISSION.replace("$R", f"{R:g}").replace("$m", f"{m:g}")
        mission = loads_mission(literal, "lit.stl")
        p = stlplan.plan(mission, solver="highs")
        assert r["status"] == str(p.status)
        assert (not p.trajectories) == (R == 2)
        if not p.trajectories:
            assert r["status"] == "infeasible" and r["verdict"] is None
            continue
        rho = robustness(mission.formula, p.trace(), mission.regions)     # the monitor
        assert r["robustness"] == pytest.approx(rho, abs=1e-9)
        assert r["verdict"] == ("satisfied" if rho > 0 else "violated")
