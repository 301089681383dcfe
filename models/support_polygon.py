"""The support polygon: convex hull of the sole corners in contact, and signed distances to it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidStateError


def hull_vertices(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Convex hull of 2D points given as float pairs, counter-clockwise, without repeated end point.

    Andrew's monotone chain on Python floats: for the handful of sole corners of a biped this is
    several times faster than any numpy formulation, whose per-call overhead dominates.
    Collinear points on an edge are dropped.
    """
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def half(chain_points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        chain: list[tuple[float, float]] = []
        for p in chain_points:
            while len(chain) >= 2:
                (ox, oy), (ax, ay) = chain[-2], chain[-1]
                if (ax - ox) * (p[1] - oy) - (ay - oy) * (p[0] - ox) > 1e-12:
                    break
                chain.pop()
            chain.append(p)
        return chain

    return half(pts)[:-1] + half(pts[::-1])[:-1]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2D points (n, 2), counter-clockwise, without repeated end point (see
    :func:`hull_vertices`). A point that is not finite is refused (:class:`~robots.errors.InvalidStateError`
    naming ``points``): the sort would drop a NaN corner and hand back a hull without it."""
    array = np.asarray(points, dtype=float)
    if array.size % 2:
        raise InvalidStateError(f"points must be (x, y) pairs, got shape {array.shape}", "points")
    if not np.isfinite(array).all():
        raise InvalidStateError("points: a corner is not finite (NaN or infinite)", "points")
    pts = list(map(tuple, array.reshape(-1, 2).tolist()))
    return np.array(hull_vertices(pts), dtype=float).reshape(-1, 2)


Edge = tuple[float, float, float, float]  # start x, y and the vector to the next vertex [m]


def polygon_edges(vertices: list[tuple[float, float]]) -> list[Edge]:
    """The edges of a counter-clockwise polygon (a point or a segment: one or two degenerate ones)."""
    ends = vertices[1:] + vertices[:1] if len(vertices) > 2 else vertices[::-1]
    return [(ax, ay, bx - ax, by - ay) for (ax, ay), (bx, by) in zip(vertices, ends, strict=True)]


def _closest_on_edges(edges: list[Edge], px: float, py: float) -> tuple[float, float, float, bool]:
    """The boundary point of the polygon of ``edges`` nearest (px, py) [m], its squared
    distance [m^2], and whether (px, py) is inside."""
    inside = len(edges) >= 3
    best, bx, by = float("inf"), px, py
    for ax, ay, ex, ey in edges:
        apx, apy = px - ax, py - ay
        length2 = ex * ex + ey * ey
        t = 0.0 if length2 <= 1e-18 else min(1.0, max(0.0, (apx * ex + apy * ey) / length2))
        dx, dy = apx - t * ex, apy - t * ey
        d2 = dx * dx + dy * dy
        if d2 < best:
            best, bx, by = d2, ax + t * ex, ay + t * ey
        if ex * apy - ey * apx < 0.0:
            inside = False
    return bx, by, best, inside


def signed_distance_to_edges(edges: list[Edge], px: float, py: float) -> float:
    """Distance from (px, py) to the edge of the polygon of ``edges`` [m]: positive inside,
    negative out; -inf for no edges (a point or segment has no inside); NaN for a point that is
    not finite (a NaN compares false with every edge: it read as +inf, infinitely safe)."""
    if not (math.isfinite(px) and math.isfinite(py)):
        return math.nan
    if not edges:
        return float("-inf")
    _, _, best, inside = _closest_on_edges(edges, px, py)
    distance = math.sqrt(best)
    return distance if inside else -distance


def nearest_point_in_polygon(edges: list[Edge], px: float, py: float) -> tuple[float, float]:
    """The point of the polygon of ``edges`` nearest (px, py) [m]: the point itself inside (as
    :func:`signed_distance_to_edges` counts it), else the nearest point of its boundary."""
    bx, by, _, inside = _closest_on_edges(edges, px, py)
    return (px, py) if inside else (bx, by)


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon in the ground plane, vertices counter-clockwise [m]."""

    vertices: np.ndarray  # (n, 2)

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "vertices", v)
        # Edges as Python floats: signed_distance loops over a handful of them.
        object.__setattr__(self, "_edges", polygon_edges([(p[0], p[1]) for p in v.tolist()]))

    @classmethod
    def from_points(cls, points: np.ndarray) -> SupportPolygon:
        return cls(convex_hull(points))

    @property
    def area_m2(self) -> float:
        v = self.vertices
        if len(v) < 3:
            return 0.0
        x, y = v[:, 0], v[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))

    @property
    def centroid(self) -> np.ndarray:
        """Area centroid (vertex mean when degenerate) [m]."""
        v = self.vertices
        area = self.area_m2
        if area <= 1e-12:
            return v.mean(axis=0)
        x, y = v[:, 0], v[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        c = x * yn - xn * y
        return np.array([np.dot(x + xn, c), np.dot(y + yn, c)]) / (6.0 * area)

    def signed_distance(self, point: np.ndarray) -> float:
        """Distance from ``point`` (x, y) to the polygon's edge [m]: positive inside, negative out.

        An empty polygon gives -inf; a point or segment has no inside.
        """
        edges: list[Edge] = self._edges  # type: ignore[attr-defined]
        return signed_distance_to_edges(edges, float(point[0]), float(point[1]))
