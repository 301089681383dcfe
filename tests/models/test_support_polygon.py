from __future__ import annotations

import numpy as np
import pytest

from models.support_polygon import (
    SupportPolygon,
    convex_hull,
    hull_vertices,
    nearest_point_in_polygon,
    polygon_edges,
    signed_distance_to_edges,
)


def test_hull_drops_interior_points_and_is_counter_clockwise() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    points = np.vstack([square, [[0.5, 0.5], [0.2, 0.7], [1, 0.5]]])
    hull = convex_hull(points)
    assert len(hull) == 4
    polygon = SupportPolygon(hull)
    assert polygon.area_m2 == pytest.approx(1.0)
    np.testing.assert_allclose(polygon.centroid, [0.5, 0.5])


def test_signed_distance_inside_outside_and_on_edge() -> None:
    polygon = SupportPolygon.from_points(np.array([[0, 0], [2, 0], [2, 1], [0, 1]], dtype=float))
    assert polygon.signed_distance(np.array([1.0, 0.5])) == pytest.approx(0.5)
    assert polygon.signed_distance(np.array([1.9, 0.5])) == pytest.approx(0.1)
    assert polygon.signed_distance(np.array([3.0, 0.5])) == pytest.approx(-1.0)
    assert polygon.signed_distance(np.array([3.0, 2.0])) == pytest.approx(-np.sqrt(2))
    assert polygon.signed_distance(np.array([2.0, 0.5])) == pytest.approx(0.0)


def test_degenerate_polygons_count_everything_as_outside() -> None:
    edge = SupportPolygon.from_points(np.array([[0, 0], [1, 0]], dtype=float))
    assert edge.area_m2 == 0.0
    assert edge.signed_distance(np.array([0.5, 0.0])) == pytest.approx(0.0)
    assert edge.signed_distance(np.array([0.5, 0.2])) == pytest.approx(-0.2)


def test_the_nearest_point_of_a_polygon_is_the_point_inside_and_on_the_boundary_outside() -> None:
    """Against the signed distance (an independent loop): inside, the point itself; outside, a
    boundary point (distance 0) as far from the point as the polygon's edge is."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        corners = [tuple(p) for p in rng.uniform(-0.3, 0.3, (8, 2))]
        edges = polygon_edges(hull_vertices(corners))
        for px, py in rng.uniform(-0.6, 0.6, (50, 2)):
            qx, qy = nearest_point_in_polygon(edges, float(px), float(py))
            d = signed_distance_to_edges(edges, float(px), float(py))
            if d >= 0:
                assert (qx, qy) == (px, py)
            else:
                assert abs(signed_distance_to_edges(edges, qx, qy)) < 1e-12
                assert np.hypot(px - qx, py - qy) == pytest.approx(-d, abs=1e-12)


def test_the_nearest_point_of_a_box_is_the_clamp() -> None:
    edges = polygon_edges([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)])
    for px, py in ((3.0, 0.5), (3.0, 2.0), (-1.0, -1.0), (1.0, -0.5), (0.5, 0.5)):
        assert nearest_point_in_polygon(edges, px, py) == pytest.approx((min(max(px, 0), 2), min(max(py, 0), 1)))
