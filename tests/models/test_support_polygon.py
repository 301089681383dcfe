from __future__ import annotations

import numpy as np
import pytest

from models.support_polygon import SupportPolygon, convex_hull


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
