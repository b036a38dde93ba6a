"""The workspace as a grid of square cells with time-varying, conservative labels.

Cells are ``cell`` metres wide, laid from the workspace's lower-left corner; a cell
exists only if it lies inside the workspace. Labels are computed with shapely and
are conservative, so that what the abstraction promises the continuous robot keeps:

- ``in(A)`` holds on a cell at sample k only if the cell lies inside A (grown by the
  atom's ``buffer``) throughout the time window of that sample, and A exists then;
- ``!in(A)`` holds only if the cell does not touch A at any time of the window, or A
  does not exist during it (a door that is open). "Touch" means sharing interior
  points: the robot crosses a cell's boundary only where it passes into the next
  cell, in the middle of the shared side (which an obstacle with area cannot reach
  without entering one of the two open cells, so a cell that merely shares an edge
  with a wall stays usable) or, moving diagonally, through the shared corner, which
  the search allows only when the two cells beside the move satisfy the same labels
  and are free too (then the corner is interior to four such cells). With
  ``boundary_touches`` boundary contact counts as touching as well;
- a move during step k (time [k dt, (k+1) dt]) needs both cells free of every
  obstacle's swept shape during that step.

The window of sample k is [(k-1) dt, (k+1) dt] (clipped to the horizon): the robot is
inside the cells it moves between from the step before to the step after. A moving
region is tested exactly through the cell swept backwards, the convex hull of the
cell translated by -v t0 and -v t1 (for any region shape: the cell meets A(t) for
some t in [t0, t1] iff that hull meets A). Labels are a function of (cell, sample);
each one is computed once per distinct time pattern (a static region once, a door
once per open/closed pattern, a moving region once per step while it overlaps the
workspace) and cached.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import box

from stlplan.automata.timed import Lit
from stlplan.errors import StlplanError
from stlplan.logic import ast
from stlplan.mission.geometry import Region, Shape

#: moves as (dy, dx) in cells; the first is waiting in place
MOVES4 = ((0, 0), (0, 1), (1, 0), (0, -1), (-1, 0))
MOVES8 = MOVES4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))
MAX_CELLS = 4_000_000


@dataclass(frozen=True)
class Grid:
    """``ny`` rows by ``nx`` columns of square cells of side ``cell`` (metres) from (x0, y0).

    Cell (iy, ix) spans [x0 + ix cell, x0 + (ix+1) cell] in x; ``valid`` marks the cells
    inside the workspace.
    """

    x0: float
    y0: float
    cell: float
    nx: int
    ny: int
    valid: np.ndarray          # (ny, nx) bool: the cell lies inside the workspace

    @classmethod
    def over(cls, workspace: Shape, cell: float) -> Grid:
        """Lay the grid of ``cell``-metre squares over the workspace's bounding box.

        ``valid`` marks the cells inside the workspace. ``StlplanError`` on a cell size
        that is not positive, larger than the workspace, or gives more than ``MAX_CELLS``.

        Parameters
        ----------
        workspace : Shape
            The workspace (metres).
        cell : float
            The side of a cell, in metres (> 0).

        Returns
        -------
        Grid
            The grid over the workspace's bounding box.

        Raises
        ------
        StlplanError
            If ``cell`` is not a positive finite number, is larger than the workspace, or
            gives more than ``MAX_CELLS`` cells.
        """
        if not (cell > 0 and math.isfinite(cell)):
            raise StlplanError(f"the cell size must be a positive number of metres, got {cell}")
        xmin, ymin, xmax, ymax = workspace.bounds()
        nx = int(math.floor((xmax - xmin) / cell + 1e-9))
        ny = int(math.floor((ymax - ymin) / cell + 1e-9))
        if nx < 1 or ny < 1:
            raise StlplanError(f"cell size {cell:g} m is larger than the workspace "
                               f"({xmax - xmin:g} x {ymax - ymin:g} m)")
        if nx * ny > MAX_CELLS:
            raise StlplanError(f"cell size {cell:g} m gives {nx * ny} cells (more than "
                               f"{MAX_CELLS}); use a larger --cell")
        g = cls(xmin, ymin, cell, nx, ny, np.ones((ny, nx), bool))
        inside = shapely.contains(workspace.polygon.buffer(1e-9), g.boxes).reshape(ny, nx)
        return cls(xmin, ymin, cell, nx, ny, inside)

    @cached_property
    def boxes(self) -> np.ndarray:
        """The cells as shapely boxes, row-major (index iy * nx + ix).

        Returns
        -------
        numpy.ndarray of shapely.Polygon, shape (ny * nx,)
            The boxes (metres), cached.
        """
        iy, ix = np.divmod(np.arange(self.nx * self.ny), self.nx)
        x = self.x0 + ix * self.cell
        y = self.y0 + iy * self.cell
        return shapely.box(x, y, x + self.cell, y + self.cell)

    def centre(self, iy: int, ix: int) -> tuple[float, float]:
        """Return the centre (metres) of cell (iy, ix).

        Parameters
        ----------
        iy, ix : int
            The cell's row and column.

        Returns
        -------
        tuple of (float, float)
            The centre's x and y, in metres.
        """
        return self.x0 + (ix + 0.5) * self.cell, self.y0 + (iy + 0.5) * self.cell

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Return the cell (iy, ix) holding point (x, y) (metres); far edges: the last cell.

        Parameters
        ----------
        x, y : float
            The point, in metres (inside the grid's bounding box).

        Returns
        -------
        tuple of (int, int)
            The cell's row and column.
        """
        ix = min(int(math.floor((x - self.x0) / self.cell)), self.nx - 1)
        iy = min(int(math.floor((y - self.y0) / self.cell)), self.ny - 1)
        return iy, ix

    def cell_box(self, iy: int, ix: int):
        """Return cell (iy, ix) as a shapely box.

        Parameters
        ----------
        iy, ix : int
            The cell's row and column.

        Returns
        -------
        shapely.Polygon
            The cell's square (metres).
        """
        x, y = self.x0 + ix * self.cell, self.y0 + iy * self.cell
        return box(x, y, x + self.cell, y + self.cell)


def _window_present(region: Region, t0: float, t1: float) -> tuple[bool, bool]:
    """(exists throughout [t0, t1], exists at some time of it)."""
    if region.closed is None:
        return True, True
    throughout = any(a <= t0 and t1 <= b for a, b in region.closed)
    anywhere = any(a <= t1 and b >= t0 for a, b in region.closed)
    return throughout, anywhere


class Labels:
    """The literals' truth on every cell at every sample, and the cells free of obstacles.

    Free of obstacles during each step; computed lazily, cached by time pattern.
    """

    def __init__(self, grid: Grid, regions: Mapping[str, Region], dt: float, steps: int,
                 boundary_touches: bool = False):
        self.grid, self.regions, self.dt, self.N = grid, regions, dt, steps
        self.boundary_touches = boundary_touches
        self.cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.masks: dict[tuple, np.ndarray] = {}
        self.keys: dict[tuple, tuple] = {}
        self.by_step: dict[tuple, np.ndarray] = {}
        self.obstacles = [r for r in regions.values() if r.obstacle]
        self.patterns = 0                     #: distinct (region, pattern) labellings made
        xmin, ymin = grid.x0, grid.y0
        self.room = box(xmin, ymin, xmin + grid.nx * grid.cell, ymin + grid.ny * grid.cell)

    @property
    def static(self) -> bool:
        """No region varies in time: one labelling holds at every sample.

        Returns
        -------
        bool
            True when no region moves (``velocity``) or has doors (``closed``).
        """
        return all(r.velocity is None and r.closed is None for r in self.regions.values())

    def _shape(self, region: Region, buffer: float):
        g = region.shape.grown(buffer)
        return g.polygon if isinstance(g, Shape) else g

    def _key(self, region: Region, buffer: float, t0: float, t1: float) -> tuple:
        """Return what the labels of ``region`` over [t0, t1] depend on (memoised)."""
        memo = (region.name, buffer, t0, t1)
        got = self.keys.get(memo)
        if got is None:
            got = self.keys[memo] = self._make_key(region, buffer, t0, t1)
        return got

    def _make_key(self, region: Region, buffer: float, t0: float, t1: float) -> tuple:
        throughout, anywhere = _window_present(region, t0, t1)
        if region.velocity is None or not anywhere:
            return (region.name, buffer, throughout, anywhere)
        vx, vy = region.velocity
        if vx == 0 and vy == 0:
            return (region.name, buffer, throughout, anywhere)
        shape = self._shape(region, buffer)
        if shape.is_empty:
            return (region.name, buffer, throughout, False)
        xmin, ymin, xmax, ymax = shape.bounds
        rx0, ry0, rx1, ry1 = self.room.bounds
        lo_x, hi_x = xmin + min(vx * t0, vx * t1), xmax + max(vx * t0, vx * t1)
        lo_y, hi_y = ymin + min(vy * t0, vy * t1), ymax + max(vy * t0, vy * t1)
        if hi_x < rx0 or lo_x > rx1 or hi_y < ry0 or lo_y > ry1:
            return (region.name, buffer, throughout, False)      # gone from the workspace
        return (region.name, buffer, throughout, anywhere, t0, t1)

    def _inside_touch(self, region: Region, buffer: float, t0: float, t1: float
                      ) -> tuple[np.ndarray, np.ndarray]:
        """(cell inside the region throughout, cell touches it at some time), cached."""
        key = self._key(region, buffer, t0, t1)
        cached = self.cache.get(key)
        if cached is not None:
            return cached
        self.patterns += 1
        g = self.grid
        shape = self._shape(region, buffer)
        throughout, anywhere = key[2], key[3]
        n = g.nx * g.ny
        if shape.is_empty or not anywhere:
            inside, touch = np.zeros(n, bool), np.zeros(n, bool)
        elif len(key) == 4:                           # static in space
            inside = shapely.contains(shape, self._cells) if throughout else np.zeros(n, bool)
            touch = self._touch(shape, self._cells)
        else:
            if region.velocity is None:   # _make_key gives a 6-tuple to moving regions only
                raise AssertionError(f"a moving key for the static region {region.name}")
            vx, vy = region.velocity
            b0 = shapely.transform(self._cells, lambda c: c - np.array([vx * t0, vy * t0]))
            b1 = shapely.transform(self._cells, lambda c: c - np.array([vx * t1, vy * t1]))
            hulls = shapely.convex_hull(shapely.union(b0, b1))
            inside = shapely.contains(shape, hulls) if throughout else np.zeros(n, bool)
            touch = self._touch(shape, hulls)
        pair = (inside.reshape(g.ny, g.nx), touch.reshape(g.ny, g.nx))
        self.cache[key] = pair
        return pair

    @cached_property
    def _cells(self) -> np.ndarray:
        """The cells shrunk by a rounding tolerance, row-major, for the labels.

        ``x0 + ix * cell`` is off by an ulp or so from the decimal a region is written
        in (``0.1 * 3 != 0.3``): a region that is a cell exactly would not contain it,
        and a wall beside a cell would overlap it. The robot keeps ``cell / (2 S)``
        (far more than the tolerance) inside its cells at the samples.
        """
        g = self.grid
        scale = max(1.0, abs(g.x0), abs(g.y0), abs(g.x0) + g.nx * g.cell,
                    abs(g.y0) + g.ny * g.cell)
        tol = min(1e-9 * scale, 1e-6 * g.cell)
        iy, ix = np.divmod(np.arange(g.nx * g.ny), g.nx)
        x = g.x0 + ix * g.cell
        y = g.y0 + iy * g.cell
        return shapely.box(x + tol, y + tol, x + g.cell - tol, y + g.cell - tol)

    def _touch(self, shape, cells: np.ndarray) -> np.ndarray:
        hit = shapely.intersects(shape, cells)
        return hit if self.boundary_touches else hit & ~shapely.touches(shape, cells)

    def _sample_window(self, k: int) -> tuple[float, float]:
        return max(k - 1, 0) * self.dt, min(k + 1, self.N) * self.dt

    def _region_of(self, lit: Lit) -> tuple[Region, float]:
        """Return the region and buffer of a region-membership literal (StlplanError else)."""
        atom = lit.atom
        if not isinstance(atom, ast.InRegion):
            raise StlplanError(f"the automata backend labels region membership only, not "
                               f"{atom!r}")
        region = self.regions.get(atom.region)
        if region is None:
            raise StlplanError(f"region {atom.region!r} is not defined")
        return region, atom.buffer

    def literal(self, lit: Lit, k: int) -> np.ndarray:
        """Where ``lit`` holds at sample k (a boolean (ny, nx) array).

        Parameters
        ----------
        lit : Lit
            A region literal: ``in(agent, region)`` (whole cell inside) or its negation (cell
            not touching the region).
        k : int
            The sample.

        Returns
        -------
        numpy.ndarray of bool, shape (ny, nx)
            True where the literal holds for every point of the cell.
        """
        region, buffer = self._region_of(lit)
        t0, t1 = self._sample_window(k)
        inside, touch = self._inside_touch(region, buffer, t0, t1)
        return inside if lit.positive else ~touch

    def mask(self, label: frozenset[Lit], k: int) -> np.ndarray:
        """Where every literal of ``label`` holds at sample k, cached by pattern.

        Parameters
        ----------
        label : frozenset of Lit
            A conjunction of literals (empty: true).
        k : int
            The sample.

        Returns
        -------
        numpy.ndarray of bool, shape (ny, nx)
            True in the valid cells where the label holds (shared: do not modify).
        """
        got = self.by_step.get((label, k))
        if got is not None:
            return got
        keys = tuple(sorted((self._key(*self._region_of(lit), *self._sample_window(k)),
                             lit.positive) for lit in label))
        got = self.masks.get(keys)
        if got is None:
            got = self.grid.valid.copy()
            for lit in label:
                got &= self.literal(lit, k)
            self.masks[keys] = got
        self.by_step[(label, k)] = got
        return got

    def free(self, k: int) -> np.ndarray:
        """Return the cells free of every obstacle's swept shape during step k, in the workspace.

        Step k is [k dt, (k+1) dt].

        Parameters
        ----------
        k : int
            The step.

        Returns
        -------
        numpy.ndarray of bool, shape (ny, nx)
            True in the valid cells that no obstacle touches during the step (shared: do not
            modify).
        """
        got = self.by_step.get(("free", k))
        if got is not None:
            return got
        t0, t1 = k * self.dt, (k + 1) * self.dt
        keys = ("free",) + tuple(self._key(o, 0.0, t0, t1) for o in self.obstacles)
        got = self.masks.get(keys)
        if got is None:
            got = self.grid.valid.copy()
            for o in self.obstacles:
                got &= ~self._inside_touch(o, 0.0, t0, t1)[1]
            self.masks[keys] = got
        self.by_step[("free", k)] = got
        return got
