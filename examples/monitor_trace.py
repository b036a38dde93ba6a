"""Monitor a trajectory against a mission with the Python API.

Loads specs/task1.stl, builds a piecewise-linear flight through A, B and C, and
prints the robustness, the verdict and the critical atom (run from anywhere).
"""

from pathlib import Path

import numpy as np

import stlplan
from stlplan.logic.explain import explain
from stlplan.logic.printer import to_text

SPEC = Path(__file__).resolve().parent.parent / "specs" / "task1.stl"


def main() -> stlplan.Result:
    mission = stlplan.load_mission(SPEC)
    t = np.arange(0, mission.horizon + mission.dt / 2, mission.dt)
    # waypoints (x, y, time): climb behind the cart, hold 2.5 s in A, B and C,
    # pass above the wall and to the right of the door
    way = [(0.5, 0.5, 0), (0.5, 4.0, 1.5), (0.5, 6.0, 2.5), (1.75, 7.75, 4.5),
           (1.75, 7.75, 7), (7.75, 7.75, 11), (7.75, 7.75, 13.5), (8, 2, 17), (8, 2, 20)]
    times = [w[2] for w in way]
    trace = stlplan.Trace(t, {"quad.x": np.interp(t, times, [w[0] for w in way]),
                              "quad.y": np.interp(t, times, [w[1] for w in way])})
    result = stlplan.evaluate(mission.formula, trace, mission.regions)
    print(f"robustness {result.robustness:.3f}: {result.verdict.value}")
    atom = explain(mission.formula, trace, mission.regions)[-1]
    print(f"critical: {to_text(atom.formula)} at t = {atom.time:g} (rho = {atom.value:.3f})")
    return result


if __name__ == "__main__":
    main()
