import math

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


def test_a_turned_sole_s_polygon_reaches_half_its_length_along_its_heading_only():
    yaw = math.radians(30.0)
    centre = np.array([0.4, 0.2])
    poly = SupportPolygon.from_points(foot_corners(centre, 0.2, 0.08, yaw))
    along = np.array([math.cos(yaw), math.sin(yaw)])
    across = np.array([-math.sin(yaw), math.cos(yaw)])
    assert poly.contains(centre + 0.099 * along) and not poly.contains(centre + 0.101 * along)
    assert poly.contains(centre + 0.039 * across) and not poly.contains(centre + 0.041 * across)
    # an axis-aligned sole would hold this point, the turned one does not
    corner = centre + np.array([0.099, -0.039])
    assert not poly.contains(corner)
    # the desired ZMP clipped into it lands on the turned toe edge
    np.testing.assert_allclose(poly.project(centre + 0.3 * along), centre + 0.1 * along, atol=1e-15)
    assert foot_corners(centre, 0.2, 0.08, 0.0).tolist() == foot_corners(centre, 0.2, 0.08).tolist()


def test_the_double_support_polygon_of_turned_soles_is_the_straight_one_turned():
    """Two soles 0.2 m apart fore-aft and 0.1 m sideways, both turned by psi about the origin:
    the hull is the axis-aligned double-support hull turned by psi (6 vertices, the same area)."""
    psi = math.radians(40.0)
    r = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    centres = [np.array([0.0, 0.05]), np.array([0.2, -0.05])]
    straight = SupportPolygon.from_points(np.vstack([foot_corners(c, 0.2, 0.08) for c in centres]))
    turned = SupportPolygon.from_points(
        np.vstack([foot_corners(r @ c, 0.2, 0.08, psi) for c in centres])
    )
    assert len(turned.vertices) == len(straight.vertices) == 6
    expected = straight.vertices @ r.T
    for vertex in turned.vertices:
        assert np.min(np.linalg.norm(expected - vertex, axis=1)) < 1e-12
    assert turned.contains(r @ np.array([0.1, 0.0]))  # between the feet
    assert not turned.contains(r @ np.array([-0.05, -0.08]))  # off the hull behind the front foot


def _closest_boundary_point_numpy(poly, point):
    """The vectorised form closest_boundary_point's floats must reproduce."""
    v, e = poly.vertices, np.roll(poly.vertices, -1, axis=0) - poly.vertices
    s = np.clip(np.einsum("ij,ij->i", point - v, e) / np.einsum("ij,ij->i", e, e), 0.0, 1.0)
    candidates = v + s[:, None] * e
    return candidates[np.argmin(np.linalg.norm(candidates - point, axis=1))]


def test_the_closest_boundary_point_is_the_vectorised_projection_to_the_bit():
    rng = np.random.default_rng(11)
    for trial in range(2000):
        feet = [
            foot_corners(rng.normal(0.0, 0.2, 2), 0.2, 0.1, rng.uniform(-0.6, 0.6) * (trial % 2))
            for _ in range(1 + trial % 2)
        ]
        poly = SupportPolygon.from_points(np.vstack(feet))
        point = rng.normal(0.0, 0.3, 2)
        got = poly.closest_boundary_point(point)
        assert got.tobytes() == _closest_boundary_point_numpy(poly, point).tobytes(), trial


@pytest.mark.parametrize(
    "sets", [[], ["gait.double_support_duration=0.2", "gait.turn=0.2"]], ids=["paper", "turning"]
)
def test_the_kept_support_polygon_is_the_one_of_each_row_s_own_soles(sets):
    """``SoleSupport`` keeps its polygon while the plan, phase and swing side stay: the soles on
    the ground are then the same, so every row gets what its own soles make."""
    from walker.control.controller import WalkingController
    from walker.control.support import SoleSupport
    from walker.planning import LEFT
    from walker.scenario import load_scenario

    ctrl = WalkingController(load_scenario("ten_steps", ["gait.steps=4", *sets]))
    plan, size = ctrl.nominal_plan, (ctrl._foot_length, ctrl._foot_width)
    support = SoleSupport(*size)
    for row in range(plan.time.size):
        side, feet = plan.swing_side[row], []
        if side != LEFT:
            feet.append(foot_corners(plan.left_foot[row, :2], *size, plan.left_yaw[row]))
        if side != -LEFT:
            feet.append(foot_corners(plan.right_foot[row, :2], *size, plan.right_yaw[row]))
        own = SupportPolygon.from_points(np.vstack(feet))
        assert support.polygon(plan, row).vertices.tobytes() == own.vertices.tobytes(), row


def _from_points_numpy(points):
    """The vectorised form ``SupportPolygon.from_points``'s floats must reproduce."""
    from scipy.spatial import ConvexHull

    v = points[ConvexHull(points).vertices]
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return SupportPolygon(v, normals, np.einsum("ij,ij->i", normals, v))  # its tables too


def _tables(poly) -> list[bytes]:
    return [
        poly.vertices.tobytes(),
        poly.normals.tobytes(),
        poly.offsets.tobytes(),
        np.array(poly._rows).tobytes(),
        np.array(poly._segments).tobytes(),
        poly.edge_rows.tobytes(),
    ]


def test_a_polygon_from_points_is_the_vectorised_one_to_the_bit():
    """Its edges, normals, offsets and per-edge tables in floats against the NumPy expressions
    (and the tables ``__post_init__`` makes from them): on drawn soles, turned and not, one or
    two, and on a rectangle with a corner at x = 0, whose left edge's offset is -0.0 + -0.0
    (+0.0 as einsum sums it)."""
    rng = np.random.default_rng(12)
    cases = [np.array([[0.0, 0.0], [0.2, 0.0], [0.2, 0.1], [0.0, 0.1]])]
    for trial in range(1000):
        feet = [
            foot_corners(rng.normal(0.0, 0.2, 2), 0.2, 0.1, rng.uniform(-0.6, 0.6) * (trial % 2))
            for _ in range(1 + trial % 2)
        ]
        cases.append(np.vstack(feet))
    for i, points in enumerate(cases):
        poly = SupportPolygon.from_points(points)
        assert _tables(poly) == _tables(_from_points_numpy(points)), i
        assert np.array(poly._segments).tobytes() == _segments_numpy(poly.vertices).tobytes(), i
    assert 0.0 in SupportPolygon.from_points(cases[0]).offsets.tolist()


def _segments_numpy(v):
    """The per-edge table (vertex, edge, squared length) as NumPy's expressions make it."""
    edges = np.roll(v, -1, axis=0) - v
    return np.column_stack([v, edges, np.einsum("ij,ij->i", edges, edges)])


def test_a_polygon_has_qhull_s_vertices_in_qhull_s_order_and_asks_qhull_once_per_points(
    monkeypatch,
):
    """from_points remembers ConvexHull's vertices by the points' exact bits: the same
    vertices in the same order as qhull's own answer, qhull called again only for new points."""
    from scipy.spatial import ConvexHull

    from walker.control import support

    rng = np.random.default_rng(11)
    for _ in range(50):
        pts = rng.normal(0.0, 0.1, (int(rng.integers(3, 10)), 2))
        poly = SupportPolygon.from_points(pts)
        assert poly.vertices.tobytes() == pts[ConvexHull(pts).vertices].tobytes()
    calls = []
    real = support.ConvexHull
    monkeypatch.setattr(support, "ConvexHull", lambda p: calls.append(1) or real(p))
    pts = rng.normal(0.0, 0.1, (8, 2))
    first = SupportPolygon.from_points(pts)
    again = SupportPolygon.from_points(pts.copy())
    assert len(calls) == 1 and again.vertices.tobytes() == first.vertices.tobytes()
    SupportPolygon.from_points(pts + 1e-3)
    assert len(calls) == 2
