"""A door's `closed during [a, b]` at sample times k * dt, which carry rounding."""

import numpy as np

from stlplan.mission.geometry import Region, Shape
from stlplan.mission.loader import loads_mission
from stlplan.backends import plan


def test_closed_windows_hold_at_every_sample_they_name():
    rng = np.random.default_rng(3)
    for _ in range(300):
        dt = float(rng.choice([0.1, 0.2, 0.3, 0.05, 0.7, 1 / 3]))
        n = int(rng.integers(5, 200))
        k0, k1 = sorted(int(k) for k in rng.integers(0, n, 2))
        t0, t1 = float(f"{k0 * dt:.10g}"), float(f"{k1 * dt:.10g}")   # as a user writes them
        door = Region("door", Shape("box", (0, 1, 0, 1)), closed=((t0, t1),))
        on = door.present(np.arange(n + 1) * dt)
        k = np.arange(n + 1)
        assert np.array_equal(on, (k >= k0) & (k <= k1)), (dt, k0, k1)


DOOR = """
mission door
time step 0.1 horizon 1
workspace box(0, 10, 0, 10)
region D = box(5, 6, 0, 1)
obstacle door = box(5, 6, 0, 1) closed during [0, 0.3]
agent r : single_integrator { start (5.5, 1.5)  input |vx| <= 10, |vy| <= 10 }
require visit: F[0.3,0.3] in(D)
require avoid: G !in(door)
"""


def test_a_door_closed_until_0_3_is_closed_at_the_sample_0_3():
    # 3 * 0.1 = 0.30000000000000004 > 0.3: the door was open at its last closed sample;
    # the inter-sample rows hid it, and the exact check (no such rows) then planned, and
    # `plan` said "satisfied", a vehicle inside the door at t = 0.3
    p = plan(loads_mission(DOOR, "door.stl"))
    assert p.status == "infeasible"
