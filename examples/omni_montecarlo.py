"""A Monte Carlo of disturbed closed loops from Python: the campaign of
specs/campaigns/omni_montecarlo.toml (the three omni robots of specs/omni_three.stl,
planned once per worker for the 0.1-robust formula, then tracked under a 0.05 m/s
disturbance, one seed per run) on a local Dask cluster, then its summary: the
success rate with its 95 % Wilson score interval, and the smallest robustness.

Run from anywhere: ``python examples/omni_montecarlo.py [RUNS]`` (default 20 runs;
the shipped campaign has 1000, about 40 min on 2 loaded cores: README, "Campaigns").
Rows go to ``omni_montecarlo.example/`` in the current folder; run it again and the
finished runs are skipped.
"""

import sys
from dataclasses import replace
from pathlib import Path

import stlplan
from stlplan.campaign.report import render, wilson
from stlplan.campaign.store import Store

CAMPAIGN = Path(__file__).resolve().parent.parent / "specs" / "campaigns" / "omni_montecarlo.toml"


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    campaign = stlplan.load_campaign(CAMPAIGN)                     # validated, located errors
    campaign = replace(campaign, seeds=tuple(range(runs)))          # the first RUNS seeds
    out = Path("omni_montecarlo.example")
    counts = stlplan.run_campaign(campaign, out, workers=2, quiet=False)
    print(f"{counts['ran']} run, {counts['skipped']} already done, {counts['failed']} failed "
          f"(workers up in {counts['startup_seconds']:.1f} s)")
    rows = [r for r in Store(out).latest().values() if r["error"] is None]
    ok = sum(r["verdict"] == "satisfied" for r in rows)
    lo, hi = wilson(ok, len(rows))
    print(f"satisfied in {ok} of {len(rows)} runs: rate {ok / len(rows):.3f}, 95 % Wilson "
          f"interval [{lo:.3f}, {hi:.3f}]; smallest robustness "
          f"{min(r['robustness'] for r in rows):.4f} (the monitor on each executed run)")
    print(render(Store(out), None))


if __name__ == "__main__":
    main()
