"""The whole pipeline from Python: plan a mission with the MILP planner, track the plan
on a disturbed plant with an event-triggered controller, and verify the plan's
reachable tube against the obstacles.

Run from anywhere: ``python examples/plan_track_verify.py``.
"""

from pathlib import Path

import stlplan
from stlplan.verify.tubes import UncertaintySpec, verify_plan

SPEC = Path(__file__).resolve().parent.parent / "specs" / "verify" / "disturbed_reach.stl"

mission = stlplan.load_mission(SPEC)

# 1. plan for the 0.1-robust formula: any execution within 0.1 m of the plan satisfies it
plan = stlplan.plan(mission, epsilon=0.1)
print(f"plan:    {plan.status}, robustness {plan.robustness:.3f} (monitor, original formula)")

# 2. track it on a double integrator with a bounded disturbance, updating the control
#    only when the tracking error has changed by 5 cm since the last update
run = stlplan.track(plan, plant="double_integrator", trigger="state:0.05", mission=mission,
                    disturbance=0.05, seed=1)
print(f"track:   {run.n_updates} control updates of {run.samples} samples, deviation "
      f"{run.max_deviation:.3f} m, robustness {run.robustness:.3f}: "
      f"{'satisfied' if run.satisfied else 'violated'}")

# 3. the reachable tube of the tracking loop under the same disturbance bound
report = verify_plan(mission, plan, UncertaintySpec(x0=0.01, disturbance=0.05)).report
print(f"verify:  {'safe' if report.safe else 'UNSAFE'}, minimum clearance "
      f"{report.min_clearance:.3f} m ({report.nearest})")
