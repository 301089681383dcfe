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
from robots.errors import InvalidStateError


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
    """Against a brute force written here: inside (left of every counter-clockwise edge), the
    point itself; outside, the closest of the edges' clamped projections, and the signed distance
    minus that distance."""
    rng = np.random.default_rng(0)
    outside = 0
    for _ in range(20):
        corners = [tuple(p) for p in rng.uniform(-0.3, 0.3, (8, 2))]
        hull = np.array(hull_vertices(corners))
        edges = polygon_edges([tuple(v) for v in hull])
        a, b = hull, np.roll(hull, -1, axis=0)
        for p in rng.uniform(-0.6, 0.6, (50, 2)):
            px, py = float(p[0]), float(p[1])
            qx, qy = nearest_point_in_polygon(edges, px, py)
            d = signed_distance_to_edges(edges, px, py)
            ab, ap = b - a, p - a
            inside = bool(np.all(ab[:, 0] * ap[:, 1] - ab[:, 1] * ap[:, 0] >= 0))
            if inside:
                assert (qx, qy) == (px, py) and d >= 0
                continue
            outside += 1
            t = np.clip(np.sum(ap * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
            candidates = a + t[:, None] * ab
            k = int(np.argmin(np.hypot(*(p - candidates).T)))
            np.testing.assert_allclose((qx, qy), candidates[k], atol=1e-12)
            assert d == pytest.approx(-float(np.hypot(*(p - candidates[k]))), abs=1e-12)
    assert outside > 100  # the brute force's outside branch ran


def test_the_nearest_point_of_a_box_is_the_clamp() -> None:
    edges = polygon_edges([(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)])
    for px, py in ((3.0, 0.5), (3.0, 2.0), (-1.0, -1.0), (1.0, -0.5), (0.5, 0.5)):
        assert nearest_point_in_polygon(edges, px, py) == pytest.approx((min(max(px, 0), 2), min(max(py, 0), 1)))


def test_a_point_that_is_not_finite_has_no_distance() -> None:
    """A NaN compares false with every edge: it read as +inf, infinitely safe (a capture-point
    margin of +inf from one NaN velocity)."""
    polygon = SupportPolygon.from_points(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
    for point in ([np.nan, np.nan], [np.nan, 5.0], [np.inf, 0.5], [0.5, np.nan], [0.5, -np.inf]):
        assert np.isnan(polygon.signed_distance(np.array(point)))


def test_a_segment_or_a_point_has_no_inside_and_no_corners_are_no_support() -> None:
    """One sole on its edge gives a segment: a point on its line beyond it is outside by its
    distance to the nearer end (not inside); no contact corners at all are no support (-inf),
    never an infinitely safe margin."""
    segment = SupportPolygon.from_points(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert segment.signed_distance(np.array([2.0, 0.0])) == pytest.approx(-1.0)
    assert segment.signed_distance(np.array([0.5, 0.0])) == pytest.approx(0.0)
    assert SupportPolygon(np.zeros((0, 2))).signed_distance(np.array([0.0, 0.0])) == -np.inf
    assert convex_hull(np.array([[1.0, 1.0]] * 3)).shape == (1, 2)  # repeated points are one


def test_area_and_centroid_of_a_triangle_and_of_degenerate_polygons() -> None:
    triangle = SupportPolygon.from_points(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]))
    assert triangle.area_m2 == pytest.approx(0.5)
    assert triangle.centroid == pytest.approx([1 / 3, 1 / 3])
    segment = SupportPolygon.from_points(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert segment.area_m2 == 0.0 and segment.centroid == pytest.approx([0.5, 0.0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_corner_that_is_not_finite_is_refused_not_dropped(bad: float) -> None:
    # A NaN sorted with the others was dropped: the hull of the four finite corners came back.
    points = np.array([[0.0, 0.0], [1.0, 0.0], [bad, 1.0], [0.0, 1.0], [1.0, 1.0]])
    with pytest.raises(InvalidStateError) as err:
        convex_hull(points)
    assert err.value.field == "points"
    with pytest.raises(InvalidStateError):
        SupportPolygon.from_points(points)


def test_points_that_are_not_pairs_are_refused() -> None:
    with pytest.raises(InvalidStateError, match="pairs") as err:
        convex_hull(np.zeros(5))
    assert err.value.field == "points"
