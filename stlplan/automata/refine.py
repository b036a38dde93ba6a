"""From a cell path to a continuous unicycle trajectory that stays in the cells.

Each step moves the robot from its point in cell c_k to the centre of c_{k+1} (or
keeps it still) along straight legs: one leg for a move between cells sharing a side
(their union is a rectangle, so the segment stays inside it), two legs through the
shared corner for a diagonal move that does not start at the centre. On each leg
the unicycle x' = v cos(theta), y' = v sin(theta), theta' = omega first turns in place
and then drives straight; both motions are integrated exactly.

Time scaling (the lemma of Zhou, Maity and Baras, ECC 2016): if u(s), s in [0, 1],
moves the robot along a path in unit time, then u_lambda(t) = u(t / lambda) / lambda
moves it along the same path in time lambda, and the cost integral |u|^2 dt scales
by 1 / lambda, so a control optimal in unit time stays optimal in time lambda. The
unit-time control of a leg with turn d_theta and length d is the energy-optimal one
among turn-then-drive controls with constant rates: the turn takes the fraction
tau = |d_theta| / (|d_theta| + d) of the time (the minimiser of
d_theta^2 / tau + d^2 / (1 - tau)), rounded to the S substeps of a step so that the
inputs are piecewise constant on the trajectory's samples; it is then scaled to
lambda = dt.
"""

from __future__ import annotations

import math

import numpy as np

from stlplan.automata.grid import Grid


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def unit_leg(d_theta: float, length: float, substeps: int) -> list[tuple[float, float]]:
    """The unit-time control of one leg over ``substeps`` equal parts: (v, omega) per
    part, in metres and radians per unit time."""
    S = substeps
    if length == 0 and d_theta == 0:
        return [(0.0, 0.0)] * S
    if length == 0:
        return [(0.0, d_theta)] * S
    if d_theta == 0:
        return [(length, 0.0)] * S
    tau = abs(d_theta) / (abs(d_theta) + length)
    j = min(max(round(tau * S), 1), S - 1)
    return [(0.0, d_theta * S / j)] * j + [(length * S / (S - j), 0.0)] * (S - j)


def scale(control: list[tuple[float, float]], lam: float) -> list[tuple[float, float]]:
    """u_lambda(t) = u(t / lambda) / lambda: the same path in time ``lam``."""
    return [(v / lam, w / lam) for v, w in control]


def refine(grid: Grid, cells: tuple[tuple[int, int], ...], start: tuple[float, float, float],
           dt: float, substeps: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, states (x, y, theta), inputs (v, omega)) sampled every dt / substeps for
    the cell path ``cells`` (samples 0..N), starting at ``start`` = (x, y, theta).
    ``substeps`` must be even (a diagonal move from off-centre uses two legs)."""
    if substeps < 2 or substeps % 2:
        raise ValueError("substeps must be even and at least 2")
    S, h = substeps, dt / substeps
    x, y, th = start
    states = [(x, y, th)]
    inputs: list[tuple[float, float]] = []
    for k in range(len(cells) - 1):
        (cy, cx), (ny_, nx_) = cells[k], cells[k + 1]
        if (cy, cx) == (ny_, nx_):
            legs = []
        else:
            tx, ty = grid.centre(ny_, nx_)
            centre = grid.centre(cy, cx)
            diagonal = cy != ny_ and cx != nx_
            if diagonal and math.hypot(x - centre[0], y - centre[1]) > 1e-12:
                corner = (grid.x0 + max(cx, nx_) * grid.cell, grid.y0 + max(cy, ny_) * grid.cell)
                legs = [corner, (tx, ty)]
            else:
                legs = [(tx, ty)]
        unit: list[tuple[float, float]] = []
        if not legs:
            unit = [(0.0, 0.0)] * S
        else:
            per = S // len(legs)
            hx, hy, hth = x, y, th
            for lx, ly in legs:
                d = math.hypot(lx - hx, ly - hy)
                heading = math.atan2(ly - hy, lx - hx) if d > 0 else hth
                dth = _wrap(heading - hth)
                unit += unit_leg(dth, d, per)
                hx, hy, hth = lx, ly, hth + dth
        for v, w in scale(unit, dt):
            if v == 0:
                th = th + w * h
            else:
                x, y = x + v * h * math.cos(th), y + v * h * math.sin(th)
            states.append((x, y, th))
            inputs.append((v, w))
        if legs:   # land exactly on the centre (no drift from the trigonometry)
            x, y = legs[-1]
            states[-1] = (x, y, th)
    times = np.arange(len(states)) * h
    return times, np.array(states), np.array(inputs).reshape(-1, 2)


def inside_cells(grid: Grid, cells: tuple[tuple[int, int], ...], xy: np.ndarray,
                 substeps: int, tol: float = 1e-9) -> bool:
    """Whether every sample of step k (samples k S .. (k+1) S) lies in the union of
    the closed cells c_k and c_{k+1}."""
    c = np.array(cells)
    k = np.minimum(np.arange(len(xy)) // substeps, len(cells) - 2)
    kk = np.maximum(k, 0)
    ok = np.zeros(len(xy), bool)
    for a in (c[kk], c[np.minimum(kk + 1, len(cells) - 1)]):
        x0 = grid.x0 + a[:, 1] * grid.cell
        y0 = grid.y0 + a[:, 0] * grid.cell
        ok |= ((xy[:, 0] >= x0 - tol) & (xy[:, 0] <= x0 + grid.cell + tol)
               & (xy[:, 1] >= y0 - tol) & (xy[:, 1] <= y0 + grid.cell + tol))
    # a sample on a step boundary belongs to both steps: it is the cell c_k itself
    return bool(ok.all())
