import math

import numpy as np
import pytest

from walker.control import LipmModel, landing_offset, omega_for_height, predict_end_of_step_dcm
from walker.control.step_adjustment import residual_dcm_error
from walker.planning.footsteps import rotation_2d

OMEGA = omega_for_height(1.0)
MAX = np.array([0.15, 0.1])
UNLIMITED = ["step_adjustment.max_landing_speed=100"]  # 0.5 m a tick: no limit within a tick


def test_predicted_end_of_step_dcm_is_where_the_lipm_takes_it_with_the_zmp_held():
    m = LipmModel.create(OMEGA, 0.001)
    state = np.array([0.0, 0.04])
    p = 0.0
    for _ in range(400):
        state = m.a_discrete @ state + m.b_discrete[:, 0] * p
    predicted = predict_end_of_step_dcm(np.array([0.04]), np.array([p]), 0.4, OMEGA)  # eq. (11)
    assert predicted[0] == pytest.approx(state[1], abs=1e-12)


def _ankle_best_effort(e0: float, reach: float, time_left: float) -> float:
    """|e| at the end of the step, integrated: de/dt = omega (e - dp) on the LIPM's exact
    discretisation (1 ms), the ZMP offset dp = reach toward the error until the error is gone,
    then whatever holds it at zero (a ZMP inside the reach; the clamp at 0)."""
    m = LipmModel.create(OMEGA, 0.001)
    a, b = m.a_discrete[1, 1], m.b_discrete[1, 0]  # the DCM row: zeta' = a zeta + b p
    e = e0
    for _ in range(round(time_left / 0.001)):
        e = max(a * e + b * reach, 0.0)
    return e


@pytest.mark.parametrize("e0", [0.0, 0.01, 0.02, 0.03, 0.0374, 0.0375, 0.0376, 0.05, 0.09])
@pytest.mark.parametrize("time_left", [0.05, 0.2, 0.6])
def test_the_residual_is_what_the_ankle_at_its_best_leaves_at_the_end_of_the_step(e0, time_left):
    # once the plane is engaged (its error has been past the reach in this step)
    reach = 0.0375
    engaged = np.array([True, True])
    error = np.array([e0, -e0])
    residual = residual_dcm_error(error, np.array([reach, reach]), time_left, OMEGA, engaged)
    truth = _ankle_best_effort(e0, reach, time_left)
    np.testing.assert_allclose(residual, [truth, -truth], atol=1e-9)
    # before that, an error inside the reach is the ankle's alone: nothing left for a step
    fresh = residual_dcm_error(error, np.array([reach, reach]), time_left, OMEGA)
    if e0 <= reach:
        np.testing.assert_array_equal(fresh, [0.0, 0.0])
    else:
        np.testing.assert_allclose(fresh, [truth, -truth], atol=1e-9)


def test_once_engaged_the_residual_is_continuous_across_the_edge_of_the_foot():
    # an error riding the edge (as the LQG holds one) must not switch the landing offset on and
    # off: were just inside the reach to count as nothing left and just outside as the reach
    # itself, the offset would flip by centimetres between two ticks on the full body
    reach, time_left = np.array([0.09, 0.0375]), 0.14
    engaged = np.array([True, True])  # it has been beyond the reach in this step
    inside = residual_dcm_error(reach - 1e-4, reach, time_left, OMEGA, engaged)
    outside = residual_dcm_error(reach + 1e-4, reach, time_left, OMEGA, engaged)
    assert np.all(np.abs(outside - inside) < 4e-4)
    offsets = [landing_offset(r, 0.025, 1.2, MAX) for r in (inside, outside)]
    assert np.all(np.abs(offsets[1] - offsets[0]) < 5e-4) and np.all(offsets[0] > 0.01)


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

    # (the landing may jump in the one tick looked at: its speed limit is tested below)
    s = load_scenario("turn_in_place_90", ["step_adjustment.enabled=true", *UNLIMITED])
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


def test_an_error_back_inside_the_reach_keeps_its_offset_in_the_step_and_not_in_the_next():
    # the controller's latch: in step 2 a forward DCM error just past the ankle's reach, then
    # just inside it two ticks later, keeps (nearly) the same offset; in step 3 the same error
    # just inside the reach, never past it, moves nothing
    from walker import load_scenario
    from walker.control import WalkingController

    s = load_scenario("ten_steps", ["step_adjustment.enabled=true", *UNLIMITED])
    ctrl = WalkingController(s)
    reach = float(ctrl._ankle_reach[0])
    offsets = []
    for phase, ticks, errors in ((2, (40, 42), (1.001, 0.999)), (3, (40,), (0.999,))):
        for dt, e in zip(ticks, errors, strict=True):
            tick = phase * ctrl.planner.ticks_per_phase + dt
            dcm = ctrl.nominal_plan.dcm[tick] + ctrl._shift + np.array([e * reach, 0.0])
            ctrl._adjust(tick, phase, ctrl.plan.row(tick), dcm)
            offsets.append(ctrl._offset.copy())  # this step's landing offset
    past, back, fresh = offsets
    assert past[0] > 0.05 and abs(back[0] - past[0]) < 0.005  # no flip to zero
    np.testing.assert_array_equal(fresh, [0.0, 0.0])


def test_the_landing_moves_at_most_max_landing_speed_a_tick_toward_its_offset():
    """A large forward error held from 0.2 s into step 2's swing: the offset grows by
    max_landing_speed x control_dt a tick (forward), up to the reach (max_offset), then stays."""
    from walker import load_scenario
    from walker.control import WalkingController

    s = load_scenario("ten_steps", ["step_adjustment.enabled=true"])
    ctrl = WalkingController(s)
    sa, phase = s.step_adjustment, 2
    per_tick = sa.max_landing_speed * ctrl.dt
    assert per_tick == pytest.approx(0.005)
    first = phase * ctrl.planner.ticks_per_phase + 40
    offsets = []
    for n in range(30):
        tick = first + n
        dcm = ctrl.nominal_plan.dcm[tick] + ctrl._shift + np.array([0.3, 0.0])
        ctrl._adjust(tick, phase, ctrl.plan.row(tick), dcm)
        offsets.append(ctrl._offset.copy())
    forward = np.array(offsets)[:, 0]
    expected = np.minimum(per_tick * np.arange(1, 31), sa.max_offset[0])
    np.testing.assert_allclose(forward, expected, atol=1e-12)
    np.testing.assert_array_equal(np.array(offsets)[:, 1], 0.0)
    assert forward[-1] == pytest.approx(sa.max_offset[0])  # reached in 20 ticks, 0.1 s


def test_a_landing_speed_too_slow_to_re_plan_is_refused_naming_the_field():
    from walker import load_scenario
    from walker.errors import ScenarioError

    with pytest.raises(ScenarioError, match="step_adjustment.max_landing_speed.*0.2 m/s"):
        load_scenario("ten_steps", ["step_adjustment.max_landing_speed=0.1"])
    load_scenario("ten_steps", ["step_adjustment.max_landing_speed=0.2"])  # 1 mm a tick: fine


def _sagittal_errors_in_step_two(errors, clipped):
    """Step 2 of ten_steps from 0.2 s into its swing: one tick per sagittal DCM error (in
    reaches, behind the plan), the ZMP demand ``clipped`` [m] past the sole in x the tick
    before. Returns the controller and the times left at each tick [s]."""
    from walker import load_scenario
    from walker.control import WalkingController

    s = load_scenario("ten_steps", ["step_adjustment.enabled=true", *UNLIMITED])
    ctrl = WalkingController(s)
    reach = float(ctrl._ankle_reach[0])
    phase, lefts = 2, []
    land = phase * s.gait.step_duration + s.gait.single_support_duration
    for n, e in enumerate(errors):
        tick = phase * ctrl.planner.ticks_per_phase + 40 + n
        ctrl._clipped = np.array([clipped, 0.0])
        dcm = ctrl.nominal_plan.dcm[tick] + ctrl._shift + np.array([-e * reach, 0.0])
        ctrl._adjust(tick, phase, ctrl.plan.row(tick), dcm)
        lefts.append(land - tick * ctrl.dt)
    return ctrl, reach, lefts


def test_an_error_inside_the_reach_that_grows_against_a_saturated_zmp_moves_the_landing():
    """The ankle is losing: the error (70 % of the reach and growing) grows while the demand is
    past the heel. Its reach shrinks to the error it had at the first such tick, and the
    residual is reckoned from that reach: the landing steps back."""
    errors = [0.70, 0.71, 0.72, 0.73]
    ctrl, reach, lefts = _sagittal_errors_in_step_two(errors, clipped=-0.02)
    sa = ctrl.scenario.step_adjustment
    held = errors[1] * reach  # the first tick cannot be growing: the second's error
    assert ctrl._reach[0] == pytest.approx(held, abs=1e-12)
    residual = residual_dcm_error(
        np.array([-errors[-1] * reach, 0.0]),
        np.array([held, ctrl._ankle_reach[1]]),
        lefts[-1],
        OMEGA,
        np.array([True, False]),
    )
    expected = landing_offset(residual, sa.margin, sa.slope, np.asarray(sa.max_offset))
    assert expected[0] < -0.02  # a real step back
    np.testing.assert_allclose(ctrl._offset, expected, atol=1e-12)


@pytest.mark.parametrize(
    ("errors", "clipped"),
    [
        ([0.70, 0.71, 0.72, 0.73], 0.0),  # growing, but the ZMP is not at its limit
        ([0.70, 0.71, 0.72, 0.73], 0.02),  # at the limit on the other side
        ([0.73, 0.72, 0.71, 0.70], -0.02),  # at its limit toward it, but the ankle gains
    ],
)
def test_an_error_inside_the_reach_the_ankle_is_not_losing_moves_nothing(errors, clipped):
    ctrl, reach, _ = _sagittal_errors_in_step_two(errors, clipped)
    np.testing.assert_array_equal(ctrl._offset, [0.0, 0.0])
    assert ctrl._reach[0] == pytest.approx(reach)
