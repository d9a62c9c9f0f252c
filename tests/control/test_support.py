import numpy as np
import pytest

from walker.control import SupportPolygon, foot_corners


def test_a_point_inside_the_foot_is_kept_and_one_outside_is_moved_to_the_nearest_edge():
    poly = SupportPolygon.from_points(foot_corners(np.array([0.2, 0.05]), 0.2, 0.08))
    inside = np.array([0.25, 0.06])
    np.testing.assert_array_equal(poly.project(inside), inside)
    np.testing.assert_allclose(poly.project(np.array([0.5, 0.05])), [0.3, 0.05], atol=1e-15)
    np.testing.assert_allclose(poly.project(np.array([0.5, 0.5])), [0.3, 0.09], atol=1e-15)
    assert poly.distance_outside(np.array([0.5, 0.05])) == pytest.approx(0.2, abs=1e-15)


def test_double_support_polygon_is_the_hull_of_both_feet():
    pts = np.vstack(
        [
            foot_corners(np.array([0.0, 0.05]), 0.2, 0.08),
            foot_corners(np.array([0.2, -0.05]), 0.2, 0.08),
        ]
    )
    poly = SupportPolygon.from_points(pts)
    assert poly.contains(np.array([0.1, 0.0]))  # between the feet
    assert not poly.contains(np.array([-0.05, -0.08]))  # behind the front right foot, off the hull
    assert len(poly.vertices) == 6


def test_an_outside_point_projects_to_the_closest_boundary_point():
    poly = SupportPolygon.from_points(foot_corners(np.array([0.2, 0.05]), 0.2, 0.08))
    for point in ([0.5, 0.05], [0.5, 0.5], [-0.3, -0.2], [0.21, -0.4]):
        p = np.array(point)
        assert not poly.contains(p)
        np.testing.assert_array_equal(poly.project(p), poly.closest_boundary_point(p))
