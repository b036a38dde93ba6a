"""Regions of the workspace, with an exact vectorised signed distance.

A region is static, moving at constant velocity, or present only during time windows
(doors).

Coordinates are metres, times are time units of the mission, velocities metres
per time unit. Shapes are shapely polygons; a circle keeps its exact centre and
radius for distances (its polygon is used only for drawing and containment).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import Point, Polygon, box

from stlplan.source import Loc

ShapeKind = Literal["box", "polygon", "circle"]


@dataclass(frozen=True)
class Shape:
    """A box (xmin, xmax, ymin, ymax), a polygon ((x, y), ...), or a circle (cx, cy, r)."""

    kind: ShapeKind
    data: tuple

    @cached_property
    def polygon(self) -> Polygon:
        """The shape as a shapely polygon (a circle with 32 segments per quarter turn).

        Returns
        -------
        shapely.geometry.Polygon
            The box, polygon or circle approximation (m), computed once per shape.
        """
        if self.kind == "box":
            xmin, xmax, ymin, ymax = self.data
            return box(xmin, ymin, xmax, ymax)
        if self.kind == "circle":
            cx, cy, r = self.data
            return Point(cx, cy).buffer(r, quad_segs=32)
        return Polygon(self.data)

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax), exact also for circles.

        Returns
        -------
        tuple of float
            (xmin, ymin, xmax, ymax), m (shapely's order, not the box's).
        """
        if self.kind == "circle":
            cx, cy, r = self.data
            return cx - r, cy - r, cx + r, cy + r
        return self.polygon.bounds

    def grown(self, buffer: float) -> Shape | Polygon:
        """Return the shape grown by ``buffer`` metres (shrunk when negative).

        Boxes and circles stay exact; polygons use shapely's mitred buffer, which contains the
        true Minkowski sum when growing (conservative for obstacles).

        Parameters
        ----------
        buffer : float
            The margin (m); 0 returns the shape itself.

        Returns
        -------
        Shape or shapely.geometry.Polygon
            A Shape for a box or circle (an empty Polygon when shrunk away), a shapely polygon
            for a polygon.
        """
        if buffer == 0:
            return self
        if self.kind == "box":
            xmin, xmax, ymin, ymax = self.data
            b = (xmin - buffer, xmax + buffer, ymin - buffer, ymax + buffer)
            return Shape("box", b) if b[0] < b[1] and b[2] < b[3] else Polygon()
        if self.kind == "circle":
            cx, cy, r = self.data
            return Shape("circle", (cx, cy, r + buffer)) if r + buffer > 0 else Polygon()
        return self.polygon.buffer(buffer, join_style="mitre", mitre_limit=10.0)

    def signed_distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Distance of each point to the boundary, positive inside (metres).

        Parameters
        ----------
        x, y : numpy.ndarray, shape (n,)
            The points' coordinates (m).

        Returns
        -------
        numpy.ndarray, shape (n,)
            The signed distance of each point (m): positive inside, negative outside (the
            Euclidean distance to the shape in both cases; exact for circles).
        """
        if self.kind == "box":
            xmin, xmax, ymin, ymax = self.data
            inside = np.minimum(np.minimum(x - xmin, xmax - x), np.minimum(y - ymin, ymax - y))
            dx = np.maximum(np.maximum(xmin - x, x - xmax), 0.0)
            dy = np.maximum(np.maximum(ymin - y, y - ymax), 0.0)
            return np.where(inside >= 0, inside, -np.hypot(dx, dy))
        if self.kind == "circle":
            cx, cy, r = self.data
            return r - np.hypot(x - cx, y - cy)
        return polygon_signed_distance(self.polygon, x, y)


def polygon_signed_distance(poly: Polygon, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Signed distance to a shapely polygon (empty: -inf everywhere), vectorised by shapely.

    Parameters
    ----------
    poly : shapely.geometry.Polygon
        The polygon (m); may be empty.
    x, y : numpy.ndarray, shape (n,)
        The points' coordinates (m).

    Returns
    -------
    numpy.ndarray, shape (n,)
        The distance of each point to the polygon's boundary (m), positive for points the
        polygon contains; -inf everywhere for an empty polygon.
    """
    if poly.is_empty:
        return np.full(len(x), -np.inf)
    pts = shapely.points(x, y)
    d = shapely.distance(poly.boundary, pts)
    return np.where(shapely.contains_xy(poly, x, y), d, -d)


@dataclass(frozen=True)
class Region:
    """A named region or obstacle.

    ``velocity`` (metres per time unit) moves the shape rigidly from its declared
    place at t = 0; ``closed`` lists the time windows [t0, t1] during which the
    region exists (a door that is closed); outside them it does not exist and a
    point's signed distance to it is -inf. ``None`` means always present.
    """

    name: str
    shape: Shape
    obstacle: bool = False
    velocity: tuple[float, float] | None = None
    closed: tuple[tuple[float, float], ...] | None = None
    loc: Loc | None = field(default=None, compare=False, repr=False)

    def present(self, t: np.ndarray) -> np.ndarray:
        """Whether the region exists at each time of ``t``.

        Parameters
        ----------
        t : numpy.ndarray, shape (n,)
            Times (time units of the mission).

        Returns
        -------
        numpy.ndarray of bool, shape (n,)
            True where ``t`` lies in one of the ``closed`` windows (inclusive), everywhere
            when ``closed`` is None.
        """
        t = np.asarray(t, dtype=float)
        if self.closed is None:
            return np.ones(t.shape, dtype=bool)
        on = np.zeros(t.shape, dtype=bool)
        for t0, t1 in self.closed:
            # sample times k * dt carry rounding (3 * 0.1 > 0.3): a window's ends are
            # matched within 1e-9 relative, or a door is open at its last closed sample
            tol = 1e-9 * max(1.0, abs(t0), abs(t1))
            on |= (t >= t0 - tol) & (t <= t1 + tol)
        return on

    def at(self, t: float) -> Polygon | None:
        """Return the region's polygon at time ``t``, or None when it does not exist then.

        Parameters
        ----------
        t : float
            The time (time units).

        Returns
        -------
        shapely.geometry.Polygon or None
            The shape translated by ``velocity * t`` (m), or None when the region is absent
            at ``t``.
        """
        if not self.present(np.array([t]))[0]:
            return None
        poly = self.shape.polygon
        if self.velocity is None:
            return poly
        return shapely.affinity.translate(poly, self.velocity[0] * t, self.velocity[1] * t)

    def signed_distance(self, xy: np.ndarray, t: np.ndarray, buffer: float = 0.0) -> np.ndarray:
        """Return the signed distance (metres, positive inside) of points to the region.

        Points ``xy`` (n, 2) at times ``t`` (n,), to this region grown by ``buffer`` (m).

        Parameters
        ----------
        xy : numpy.ndarray, shape (n, 2)
            The points (m).
        t : numpy.ndarray, shape (n,)
            Their times (time units); moving regions are taken at these times.
        buffer : float, optional
            Grow (positive) or shrink (negative) the region by this margin first (m); 0 by
            default.

        Returns
        -------
        numpy.ndarray, shape (n,)
            The signed distance of each point (m); -inf where the region is absent.
        """
        x, y = xy[:, 0], xy[:, 1]
        if self.velocity is not None:
            x = x - self.velocity[0] * t
            y = y - self.velocity[1] * t
        g = self.shape.grown(buffer)
        d = g.signed_distance(x, y) if isinstance(g, Shape) else polygon_signed_distance(g, x, y)
        return d if self.closed is None else np.where(self.present(t), d, -np.inf)
