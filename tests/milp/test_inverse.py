"""The read-back data of a built MILP (``stlplan.milp.inverse.Inverse``, issue 20).

Lazy avoidance's ``violations`` is re-checked on random solutions against box
geometry written here (which sides of a box a point lies beyond, by coordinates, and
when a door is closed, from its interval), independent of the half-planes and the
presence masks the encoder builds; and the snapshot a model carries does not change
when a later round extends the live encoder.
"""

from __future__ import annotations

import numpy as np
import pytest

from stlplan.milp.planner import _all_avoided, build
from stlplan.mission.loader import loads_mission

MARGIN = 1e-3
N = 10
#: (x0, x1, y0, y1) of each avoided box, whether it is an obstacle (inter-sample rows),
#: and the times it is present (None: always)
BOXES = {"wall": ((4.0, 6.0, 2.0, 8.0), True, None),
         "door": ((7.0, 8.0, 0.0, 10.0), True, (3.0, 6.0)),
         "pond": ((1.0, 3.0, 6.0, 9.0), False, None)}


def _mission():
    lines = ["mission inverse", f"time step 1 horizon {N}", "workspace box(0, 10, 0, 10)"]
    for name, ((x0, x1, y0, y1), obstacle, closed) in BOXES.items():
        kind = "obstacle" if obstacle else "region"
        during = f" closed during [{closed[0]:g}, {closed[1]:g}]" if closed else ""
        lines.append(f"{kind} {name} = box({x0:g}, {x1:g}, {y0:g}, {y1:g}){during}")
    lines += ["region goal = box(8.5, 9.5, 8.5, 9.5)",
              "agent r : single_integrator {", "  start (1, 1)",
              "  input |vx| <= 2, |vy| <= 2", "}",
              "require reach: F in(goal)",
              "require avoid: G (" + " & ".join(f"!in({n})" for n in BOXES) + ")"]
    return loads_mission("\n".join(lines) + "\n")


def _oracle(p: np.ndarray, rho: float, active: np.ndarray, box, between: bool,
            closed) -> np.ndarray:
    """Samples where the point p[t] relies on avoiding ``box`` (active) and the box is
    there, but p is beyond no side by rho (with ``between``, no side that p[t + 1] is
    also beyond): a single integrator's path between samples is the straight segment."""
    x0, x1, y0, y1 = box
    x, y = p[:, 0], p[:, 1]
    sides = np.column_stack([x <= x0 - rho, x >= x1 + rho, y <= y0 - rho, y >= y1 + rho])
    if between:
        sides[:-1] &= sides[1:]
    t = np.arange(len(p), dtype=float)
    there = np.ones(len(p), bool) if closed is None else (t >= closed[0]) & (t <= closed[1])
    return active & there & ~sides.any(axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_violations_match_box_geometry_on_random_solutions(seed):
    m = _mission()
    built = build(m, MARGIN, lazy={})
    inv = built.inverse
    rng = np.random.default_rng(seed)
    states = built.agents["r"].states
    names = m.agent("r").states
    px, py = states[:, names.index("x")], states[:, names.index("y")]
    found = 0
    for _ in range(20):
        x = rng.uniform(0.0, 1.0, built.model.num_vars)
        x[px], x[py] = rng.uniform(0, 10, N + 1), rng.uniform(0, 10, N + 1)
        x[inv.rho] = rng.uniform(0.0, 0.8)
        assert len(inv.avoid) == len(BOXES)
        for a in inv.avoid:                   # relied on at about 70 % of the samples
            x[a.s] = np.where(rng.random(N + 1) < 0.7, rng.uniform(0.5, 1.0, N + 1), 0.0)
        got = {f.child.region: mask for f, mask in inv.violations(x).items()}
        for name, (box, obstacle, closed) in BOXES.items():
            s = next(a.s for a in inv.avoid if a.atom.child.region == name)
            want = _oracle(np.column_stack([x[px], x[py]]), x[inv.rho], x[s] > 0, box,
                           obstacle, closed)
            assert np.array_equal(got.get(name, np.zeros(N + 1, bool)), want), name
            found += int(want.sum())
    assert found > 0                          # the random points do enter the boxes


def test_a_models_inverse_is_a_snapshot_and_only_lazy_keeps_the_encoder():
    """Eager and relaxed models keep no live encoder; the lazy first model does (its
    next rounds extend it), and extending it leaves that model's ``Inverse`` as it was
    (the masks of the rows it has), while the extended model's says every sample."""
    m = _mission()
    assert build(m, MARGIN).encoder is None and build(m, MARGIN, relax=True).encoder is None
    first = build(m, MARGIN, lazy={})
    assert first.encoder is not None and first.inverse.lazy == {}
    # eager avoidance's binaries: 4 sides x samples each box is present at
    present = {"wall": N + 1, "door": 4, "pond": N + 1}
    assert first.inverse.pairs == 4 * sum(present.values())
    full = _all_avoided(first)
    assert first.inverse.lazy == {} and full.encoder is None
    assert full.model.num_rows > first.model.num_rows
    assert sorted(f.child.region for f in full.inverse.lazy) == sorted(BOXES)
    assert all(mask.all() for mask in full.inverse.lazy.values())
    assert full.inverse.pairs == first.inverse.pairs
