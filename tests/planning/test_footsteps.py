import math

import numpy as np
import pytest

from walker.planning import LEFT, RIGHT, plan_footsteps
from walker.planning.footsteps import (
    footsteps_from_list,
    rotation_2d,
    sole_clearance,
    sole_corners,
    swing_clearance,
    wrap_angle,
)

EXACT = 1e-12


def test_ten_step_walk_lands_each_step_one_step_length_ahead_and_closes_the_feet():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    assert fs.steps == 10 and fs.phases == 12
    x = fs.landings[:, 0]
    np.testing.assert_allclose(x[:9], 0.2 * np.arange(1, 10), atol=EXACT)
    assert x[9] == pytest.approx(x[8])  # the last step lands beside the stance foot
    np.testing.assert_allclose(np.abs(fs.landings[:, 1]), 0.05, atol=EXACT)
    assert np.all(fs.swing_side[::2] == LEFT) and np.all(fs.swing_side[1::2] == RIGHT)


def test_supports_start_and_end_at_the_feet_midpoint_and_alternate_between_feet():
    fs = plan_footsteps(4, 0.2, 0.0, 0.1)
    sup = fs.supports()
    np.testing.assert_allclose(sup[0], [0.0, 0.0], atol=EXACT)
    np.testing.assert_allclose(sup[1], [0.0, -0.05], atol=EXACT)  # right stance while left swings
    np.testing.assert_allclose(sup[2], [0.2, 0.05], atol=EXACT)
    np.testing.assert_allclose(sup[-1], [0.6, 0.0], atol=EXACT)


@pytest.mark.parametrize(
    ("length", "lateral", "first"),
    [(-0.1, 0.0, LEFT), (0.0, 0.05, LEFT), (0.0, -0.05, RIGHT), (0.1, 0.05, LEFT)],
)
def test_backward_sideways_and_diagonal_walks_follow_the_step_vector(length, lateral, first):
    fs = plan_footsteps(6, length, lateral, 0.1)
    assert fs.swing_side[0] == first
    mid_final = fs.supports()[-1]
    np.testing.assert_allclose(mid_final, [5 * length, 5 * lateral], atol=EXACT)
    # feet never cross: the left foot stays left of the right foot at every phase
    for k in range(fs.phases):
        left = fs.foot_at_phase_start(k, LEFT)
        right = fs.foot_at_phase_start(k, RIGHT)
        assert left[1] - right[1] > 0.1 - 1e-9 - abs(lateral)


def test_shifting_a_landing_moves_it_and_every_later_step_only():
    fs = plan_footsteps(5, 0.2, 0.0, 0.1)
    before = fs.landings.copy()
    fs.shift_from(3, np.array([0.05, -0.01]))
    np.testing.assert_allclose(fs.landings[:2], before[:2])
    np.testing.assert_allclose(fs.landings[2:], before[2:] + [0.05, -0.01])


# -- headings: arcs, turning in place, explicit lists, sole clearance ----------------------------
ANGLE_EXACT = 1e-12  # [rad]


def _path_origins(fs, step_width):
    """The path frame's origin of each landing: the landing less half the width to its side."""
    half = np.array([0.0, 0.5 * step_width])
    return np.array([
        fs.landings[j] - fs.swing_side[j] * (rotation_2d(fs.landing_yaws[j]) @ half)
        for j in range(fs.steps)
    ])  # fmt: skip


@pytest.mark.parametrize("turn_deg", [18.0, -12.0])
def test_an_arc_keeps_the_path_on_a_circle_of_radius_sl_over_two_sin_half_the_turn(turn_deg):
    """Chords of length SL turning by theta each lie on a circle of radius
    rho = SL / (2 sin(theta / 2)) centred rho to the side the walk turns to, (0, rho) for a left
    turn and (0, -rho) for a right one; the inner soles on rho - SW / 2, the outer on rho + SW / 2."""
    steps, length, width = 21, 0.15, 0.15
    theta = math.radians(turn_deg)
    fs = plan_footsteps(steps, length, 0.0, width, turn=theta)
    rho = length / (2.0 * math.sin(0.5 * abs(theta)))
    centre = np.array([0.0, math.copysign(rho, theta)])
    origins = _path_origins(fs, width)
    np.testing.assert_allclose(np.linalg.norm(origins - centre, axis=1), rho, atol=EXACT)
    inner = LEFT if theta > 0 else RIGHT
    radius = np.linalg.norm(fs.landings - centre, axis=1)
    expected = np.where(fs.swing_side == inner, rho - 0.5 * width, rho + 0.5 * width)
    np.testing.assert_allclose(radius, expected, atol=EXACT)
    # the heading of step j is j theta (the closing step keeps the last), tangent to the circle
    j = np.minimum(np.arange(1, steps + 1), steps - 1)
    np.testing.assert_allclose(fs.landing_yaws, j * theta, atol=ANGLE_EXACT)
    assert fs.swing_side[0] == inner  # "auto" starts with the foot on the side of the turn
    assert fs.final_heading() == pytest.approx((steps - 1) * theta, abs=ANGLE_EXACT)
    # consecutive path origins are one step length apart, the chord of theta
    np.testing.assert_allclose(
        np.linalg.norm(np.diff(origins[:-1], axis=0), axis=1), length, atol=EXACT
    )


def test_turning_in_place_keeps_each_sole_half_the_step_width_from_the_centre():
    steps, width, theta = 7, 0.15, math.radians(15.0)
    fs = plan_footsteps(steps, 0.0, 0.0, width, turn=theta)
    np.testing.assert_allclose(np.linalg.norm(fs.landings, axis=1), 0.5 * width, atol=EXACT)
    j = np.minimum(np.arange(1, steps + 1), steps - 1)
    np.testing.assert_allclose(fs.landing_yaws, j * theta, atol=ANGLE_EXACT)
    # each sole's centre is on its own side of the heading: left at +90 deg, right at -90 deg
    for k in range(steps):
        yaw, side = fs.landing_yaws[k], fs.swing_side[k]
        bearing = math.atan2(fs.landings[k, 1], fs.landings[k, 0])
        assert wrap_angle(bearing - yaw - side * 0.5 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert fs.final_heading() == pytest.approx(math.radians(90.0), abs=ANGLE_EXACT)


def test_a_vanishing_turn_tends_to_the_straight_walk():
    straight = plan_footsteps(10, 0.2, 0.05, 0.1)
    assert not straight.turns
    arc = plan_footsteps(10, 0.2, 0.05, 0.1, turn=1e-9)
    assert arc.turns
    np.testing.assert_allclose(arc.landings, straight.landings, atol=1e-8)


def test_a_footstep_list_alternates_feet_and_unwraps_headings_the_short_way():
    fs = footsteps_from_list(
        [[0.1, 0.05], [0.2, -0.05], [0.3, 0.05]], np.radians([350.0, 10.0, -340.0]), 0.1
    )
    assert list(fs.swing_side) == [LEFT, RIGHT, LEFT]
    np.testing.assert_allclose(np.degrees(fs.landing_yaws), [-10.0, 10.0, 20.0], atol=1e-9)
    np.testing.assert_allclose(fs.initial_left, [0.0, 0.05])
    first_right = footsteps_from_list([[0.1, -0.05]], [0.0], 0.1)
    assert first_right.swing_side[0] == RIGHT  # "auto": the side of the first landing
    assert footsteps_from_list([[0.1, -0.05]], [0.0], 0.1, "left").swing_side[0] == LEFT


SOLE = (0.2, 0.095)  # [m] length, width


def test_rotated_sole_corners_are_the_rectangle_turned_about_its_centre():
    length, width = SOLE
    corners = sole_corners(np.array([1.0, 2.0]), 0.5 * math.pi, length, width)
    # turned 90 deg: the toe points to +y, the left edge to -x
    hand = [[1.0 - width / 2, 2.0 + length / 2], [1.0 - width / 2, 2.0 - length / 2],
            [1.0 + width / 2, 2.0 - length / 2], [1.0 + width / 2, 2.0 + length / 2]]  # fmt: skip
    np.testing.assert_allclose(corners, hand, atol=EXACT)


def test_sole_clearance_against_hand_computed_cases():
    length, width = SOLE
    origin = np.zeros(2)
    # side by side, 0.1 m apart: the lateral gap between the edges
    assert sole_clearance(origin, 0.0, np.array([0.0, 0.1]), 0.0, *SOLE) == pytest.approx(
        0.1 - width, abs=EXACT
    )
    # toe to heel, exactly touching
    assert sole_clearance(origin, 0.0, np.array([length, 0.03]), 0.0, *SOLE) == pytest.approx(
        0.0, abs=EXACT
    )
    # turned 90 deg ahead of the toe: its half-width reaches back along x
    gap = 0.01
    ahead = np.array([length / 2 + width / 2 + gap, 0.0])
    assert sole_clearance(origin, 0.0, ahead, 0.5 * math.pi, *SOLE) == pytest.approx(gap, abs=EXACT)
    # overlapping by half a width
    assert sole_clearance(origin, 0.0, np.array([0.0, width / 2]), 0.0, *SOLE) == pytest.approx(
        -width / 2, abs=EXACT
    )
    # turned 45 deg beside the stance sole, a corner pointing at its edge: the corner is
    # (L + W) / (2 sqrt 2) below the other sole's centre
    d = 0.12
    beside = np.array([0.0, width / 2 + d])
    corner_drop = (length + width) / (2.0 * math.sqrt(2.0))
    assert sole_clearance(origin, 0.0, beside, 0.25 * math.pi, *SOLE) == pytest.approx(
        d - corner_drop, abs=EXACT
    )
    # the same pair turned together about any point: the stance foot's frame, same clearance
    yaw, shift = 1.1, np.array([0.3, -0.7])
    r = rotation_2d(yaw)
    turned = sole_clearance(shift, yaw, shift + r @ beside, yaw + 0.25 * math.pi, *SOLE)
    assert turned == pytest.approx(d - corner_drop, abs=EXACT)


def test_a_straight_swing_keeps_the_lateral_gap_and_one_across_the_stance_foot_is_caught():
    length, width = SOLE
    stance = np.zeros(2)
    lowest, _ = swing_clearance(
        stance, 0.0, np.array([-0.2, 0.1]), 0.0, np.array([0.2, 0.1]), 0.0, *SOLE
    )
    assert lowest == pytest.approx(0.1 - width, abs=EXACT)
    # from the left of the stance foot to its right, through it: deepest half-way
    lowest, where = swing_clearance(
        stance, 0.0, np.array([0.0, 0.1]), 0.0, np.array([0.0, -0.1]), 0.0, *SOLE
    )
    assert lowest == pytest.approx(-width, abs=EXACT) and where == pytest.approx(0.5)


def test_turning_in_place_the_soles_touch_heel_to_heel_where_tan_half_the_turn_is_gap_over_length():
    """The two soles of a turn in place are one rotated by (turn + 180 deg) about the centre:
    mirror images across a line through it, which their inner heel corners, (-L / 2, (SW - w) / 2)
    from the centre, reach when tan(turn / 2) = (SW - w) / L."""
    length, width, step_width = 0.2, 0.095, 0.15
    touching = 2.0 * math.atan((step_width - width) / length)  # 30.75 deg
    for turn, sign in ((touching, 0), (touching - 0.01, 1), (touching + 0.01, -1)):
        fs = plan_footsteps(3, 0.0, 0.0, step_width, turn=turn)
        gap = sole_clearance(
            fs.initial_right, 0.0, fs.landings[0], fs.landing_yaws[0], length, width
        )
        assert fs.swing_side[0] == LEFT
        if sign == 0:
            assert gap == pytest.approx(0.0, abs=EXACT)
        else:
            assert np.sign(gap) == sign
