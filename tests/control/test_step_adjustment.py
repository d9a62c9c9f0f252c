import math

import numpy as np
import pytest

from walker.control import LipmModel, landing_offset, omega_for_height, predict_end_of_step_dcm
from walker.control.step_adjustment import residual_dcm_error
from walker.planning.footsteps import rotation_2d

OMEGA = omega_for_height(1.0)
MAX = np.array([0.15, 0.1])


def test_predicted_end_of_step_dcm_is_where_the_lipm_takes_it_with_the_zmp_held():
    m = LipmModel.create(OMEGA, 0.001)
    state = np.array([0.0, 0.04])
    p = 0.0
    for _ in range(400):
        state = m.a_discrete @ state + m.b_discrete[:, 0] * p
    predicted = predict_end_of_step_dcm(np.array([0.04]), np.array([p]), 0.4, OMEGA)  # eq. (11)
    assert predicted[0] == pytest.approx(state[1], abs=1e-12)


def test_no_offset_inside_the_compliance_margin():
    off = landing_offset(np.array([0.02, -0.025]), 0.025, 1.2, MAX)
    np.testing.assert_array_equal(off, [0.0, 0.0])


def test_offset_is_the_slope_times_the_error_beyond_the_margin_in_its_direction():
    off = landing_offset(np.array([0.075, -0.045]), 0.025, 1.2, MAX)
    np.testing.assert_allclose(off, [1.2 * 0.05, -1.2 * 0.02], atol=1e-15)


def test_offset_saturates_at_the_leg_reach():
    off = landing_offset(np.array([1.0, -1.0]), 0.025, 1.2, MAX)
    np.testing.assert_array_equal(off, [0.15, -0.1])


# -- on a turned stance foot: the reach box and the clearance rule in its frame -------------------
STANCE_YAW = math.radians(30.0)  # step 3 of turn_in_place_90 stands on the foot turned 2 x 15 deg


def _adjust_step_three(forward, inward):
    """Step 3 of the 90 deg turn in place, 0.1 s into its swing, with a DCM error of ``forward``
    along the stance foot's heading and ``inward`` across it toward the stance foot [m].

    Returns the scenario, the controller, the landing's offset (world), the stance foot's centre,
    the nominal landing, the tick and the swing side.
    """
    from walker import load_scenario
    from walker.control import WalkingController

    s = load_scenario("turn_in_place_90", ["step_adjustment.enabled=true"])
    ctrl = WalkingController(s)
    phase = 3
    tick = phase * ctrl.planner.ticks_per_phase + 20
    side = int(ctrl.footsteps.swing_side[phase - 1])
    assert ctrl.footsteps.yaw_at_phase_start(phase, -side) == pytest.approx(STANCE_YAW, abs=1e-12)
    nominal = ctrl.footsteps.landings[phase - 1].copy()
    error = rotation_2d(STANCE_YAW) @ np.array([forward, -side * inward])
    assert ctrl._adjust(tick, phase, ctrl.plan.row(tick), ctrl.nominal_plan.dcm[tick] + error)
    offset = ctrl.footsteps.landings[phase - 1] - nominal
    return s, ctrl, offset, ctrl.footsteps.support(phase), nominal, tick, side


def test_on_a_turned_stance_foot_the_reach_box_is_the_foot_s_and_the_offset_turns_with_it():
    s, ctrl, offset, _, _, tick, _ = _adjust_step_three(forward=0.2, inward=0.0)
    sa = s.step_adjustment
    time_left = 3 * s.gait.step_duration + s.gait.single_support_duration - tick * ctrl.dt
    error = np.array([0.2, 0.0])
    residual = residual_dcm_error(error, ctrl._ankle_reach, time_left, ctrl.omega)
    local = landing_offset(residual, sa.margin, sa.slope, np.asarray(sa.max_offset))
    assert local[0] == pytest.approx(sa.max_offset[0]) and local[1] == 0.0  # saturated forward
    np.testing.assert_allclose(offset, rotation_2d(STANCE_YAW) @ local, atol=1e-12)


def test_on_a_turned_stance_foot_the_landing_keeps_its_distance_in_that_foot_s_frame():
    # a large error toward the stance foot would pull the landing 0.1 m inward, past the
    # 0.09 m the feet keep apart: it stops at 0.09 m, measured across the stance foot
    s, _, offset, stance, nominal, _, side = _adjust_step_three(forward=0.0, inward=0.5)
    r = rotation_2d(STANCE_YAW)
    before, after = r.T @ (nominal - stance), r.T @ (nominal + offset - stance)
    assert side * before[1] - 0.1 < s.step_adjustment.min_foot_separation  # it would cross it
    assert after[1] == pytest.approx(side * s.step_adjustment.min_foot_separation, abs=1e-12)
    assert after[0] == pytest.approx(before[0], abs=1e-12)  # nothing along the foot
