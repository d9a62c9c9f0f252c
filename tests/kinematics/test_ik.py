"""Whole-body IK: reaches gait-like COM and sole targets, fails loudly on unreachable ones."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from walker.errors import IKError, ModelError
from walker.kinematics import (
    IDENTITY_ROTATION,
    IKTargets,
    WholeBodyIK,
    qpos_pinocchio_to_mujoco,
)
from walker.robot_model import load_robot_model

POSITION_TOL_M = 1e-3
ROTATION_TOL_RAD = 1e-3
COM_HEIGHT_M = 1.0
STANCE_Y_M = 0.05  # half the paper's step width SW = 0.1 m
STEP_LENGTHS_M = (0.1, 0.2, 0.3)
SWING_HEIGHTS_M = (0.05, 0.08)
SWING_PHASES = (0.0, 0.25, 0.5, 0.75, 1.0)
COM_OFFSETS_M = (-0.05, 0.0, 0.05)  # along x, about the midpoint between the feet
COM_LATERAL_M = (0.0, STANCE_Y_M)  # midway between the feet, or over the stance foot
WARM_TICKS = 200  # 1 s at 200 Hz
WARM_MAX_ITERATIONS = 3
CONTROL_DT_S = 0.005  # 200 Hz
TRACK_STEP_DURATION_S = 0.8
TRACK_STEP_LENGTH_M = 0.4  # the swing sole goes from 0.2 m behind to 0.2 m ahead
TRACK_SWING_HEIGHT_M = 0.06
TRACK_COM_SPEEDS_M_S = (0.01, 0.1, 0.5)
TRACK_COM_SWAY_M = 0.02
# One Newton step per tick lags the exact solve by the step's quadratic remainder. Measured on
# the walk below: at most 2.2e-5 m (COM, soles), 3.1e-9 rad, 3.1e-4 rad on a joint.
TRACK_POSITION_TOL_M = 1e-4
TRACK_ROTATION_TOL_RAD = 1e-6
TRACK_JOINT_TOL_RAD = 1e-3
# Error after a track call <= C * (error before)^2 + rounding on a fixed target (errors as
# the 18-row norm, m and rad). Measured C: 0.6 to 4.3 on the target below, up to 6.7 on targets
# of the step.
QUADRATIC_CONSTANT = 10.0
ROUNDING_ERROR = 1e-14  # the error rounding leaves on a converged solution (measured ~3e-16)
RESIDUAL_TOL = 1e-12  # track's residual against separate forward kinematics
ONE_STEP_TOL = 1e-12  # track against solve_detailed stopped after one iteration
UNREACHABLE_TICKS = 50
UNREACHABLE_RESIDUAL_M = 0.05  # measured: the COM or a sole stays at least 0.3 m off


@pytest.fixture()
def ik() -> WholeBodyIK:
    return WholeBodyIK()


def _targets(com, left, right, left_rot=None, right_rot=None, torso_rot=None) -> IKTargets:
    eye = np.eye(3)
    return IKTargets(
        com_world=np.asarray(com, dtype=float),
        left_foot_position=np.asarray(left, dtype=float),
        left_foot_rotation=eye if left_rot is None else left_rot,
        right_foot_position=np.asarray(right, dtype=float),
        right_foot_rotation=eye if right_rot is None else right_rot,
        torso_rotation=eye if torso_rot is None else torso_rot,
    )


def _assert_reached(ik: WholeBodyIK, q: np.ndarray, targets: IKTargets) -> None:
    """Check with independent forward kinematics, not the solver's own residuals."""
    assert np.all(np.isfinite(q))
    reached = ik.forward_kinematics(q)
    assert np.linalg.norm(reached.com_world - targets.com_world) < POSITION_TOL_M
    for side in ("left", "right"):
        position = getattr(reached, f"{side}_foot_position")
        rotation = getattr(reached, f"{side}_foot_rotation")
        assert np.linalg.norm(position - getattr(targets, f"{side}_foot_position")) < POSITION_TOL_M
        angle = Rotation.from_matrix(rotation.T @ getattr(targets, f"{side}_foot_rotation"))
        assert angle.magnitude() < ROTATION_TOL_RAD
    torso = Rotation.from_matrix(reached.torso_rotation.T @ targets.torso_rotation)
    assert torso.magnitude() < ROTATION_TOL_RAD
    assert np.all(q[7:] >= ik.joint_lower_limits) and np.all(q[7:] <= ik.joint_upper_limits)


def _gait_grid():
    """Single and double support poses of a walk: left foot stance at the origin, right swinging.

    The swing foot travels from one step length behind to one ahead on a sine arc; the COM moves
    from midway behind to midway ahead, offset by up to 5 cm, midway or over the stance foot.
    """
    for length, height, phase, dx, cy in itertools.product(
        STEP_LENGTHS_M, SWING_HEIGHTS_M, SWING_PHASES, COM_OFFSETS_M, COM_LATERAL_M
    ):
        swing = [-length + 2 * length * phase, -STANCE_Y_M, height * np.sin(np.pi * phase)]
        com = [-length / 2 + length * phase + dx, cy, COM_HEIGHT_M]
        yield com, [0.0, STANCE_Y_M, 0.0], swing


def test_joint_names_are_the_models_hinges_in_its_order(ik: WholeBodyIK) -> None:
    robot = load_robot_model()
    assert ik.joint_names == robot.joint_names == tuple(ik.model.names[2:])
    assert ik.model.nq == 7 + len(robot.joints)


def test_home_targets_are_met_by_home_without_iterating(ik: WholeBodyIK) -> None:
    home = ik.home_configuration()
    result = ik.solve_detailed(ik.forward_kinematics(home))
    assert result.iterations == 0
    assert np.allclose(result.q, home)
    assert result.com_error_m < 1e-12 and result.foot_error_m < 1e-12


def test_home_configuration_is_one_metre_com_with_soles_on_the_floor(ik: WholeBodyIK) -> None:
    reached = ik.forward_kinematics(ik.home_configuration())
    assert reached.com_world[2] == pytest.approx(COM_HEIGHT_M, abs=0.005)
    assert abs(reached.left_foot_position[2]) < 1e-9
    assert reached.left_foot_position[1] - reached.right_foot_position[1] == pytest.approx(0.1)


def test_reaches_every_pose_of_a_gait_grid_within_a_millimetre_and_milliradian(
    ik: WholeBodyIK,
) -> None:
    count = 0
    for com, left, right in _gait_grid():
        targets = _targets(com, left, right)
        ik.reset()  # cold start from home: harder than the warm-started control loop
        q = ik.solve(targets)
        _assert_reached(ik, q, targets)
        count += 1
    assert count == 180


def test_reaches_rotated_feet_and_a_yawed_torso(ik: WholeBodyIK) -> None:
    swing_rotation = Rotation.from_euler("xyz", [0.05, 0.2, 0.1]).as_matrix()
    stance_rotation = Rotation.from_euler("z", 0.1).as_matrix()
    torso_rotation = Rotation.from_euler("xyz", [0.0, 0.05, 0.1]).as_matrix()
    targets = _targets(
        [0.05, 0.03, COM_HEIGHT_M],
        [0.0, STANCE_Y_M, 0.0],
        [0.15, -STANCE_Y_M, 0.06],
        left_rot=stance_rotation,
        right_rot=swing_rotation,
        torso_rot=torso_rotation,
    )
    _assert_reached(ik, ik.solve(targets), targets)


def test_result_reports_the_same_configuration_in_both_conventions(ik: WholeBodyIK) -> None:
    targets = _targets([0.02, 0.02, 0.99], [0.0, STANCE_Y_M, 0.0], [0.1, -STANCE_Y_M, 0.05])
    result = ik.solve_detailed(targets)
    assert np.array_equal(result.qpos_mujoco, qpos_pinocchio_to_mujoco(result.q))
    assert np.array_equal(result.joint_positions, result.q[7:])
    assert result.com_error_m < POSITION_TOL_M and result.foot_error_m < POSITION_TOL_M
    assert result.foot_error_rad < ROTATION_TOL_RAD and result.torso_error_rad < ROTATION_TOL_RAD


def test_warm_started_solves_along_a_slow_trajectory_take_at_most_three_iterations(
    ik: WholeBodyIK,
) -> None:
    home = ik.forward_kinematics(ik.home_configuration())
    iterations = []
    for tick in range(WARM_TICKS):
        phase = tick / WARM_TICKS
        targets = dataclasses.replace(
            home,
            com_world=home.com_world + [0.1 * phase, 0.05 * np.sin(2 * np.pi * phase), 0.0],
            right_foot_position=home.right_foot_position
            + [0.2 * phase, 0.0, 0.05 * np.sin(np.pi * phase)],
        )
        result = ik.solve_detailed(targets)
        assert np.array_equal(ik.last_solution, result.q)
        iterations.append(result.iterations)
    assert max(iterations) <= WARM_MAX_ITERATIONS
    assert iterations[0] == 0  # tick 0 asks for home, where the solver starts
    assert min(iterations[1:]) >= 1  # the target moved every later tick


@pytest.mark.parametrize(
    ("com", "right", "match"),
    [
        ([0.0, 0.0, COM_HEIGHT_M], [2.0, -STANCE_Y_M, 0.0], "out of reach"),
        ([0.0, 0.0, 1.5], [0.0, -STANCE_Y_M, 0.0], "did not reach"),
        ([0.4, 0.0, COM_HEIGHT_M], [0.0, -STANCE_Y_M, 0.0], "did not reach"),
    ],
    ids=["foot_2_m_away", "com_1_5_m_high", "com_40_cm_ahead_of_both_feet"],
)
def test_unreachable_targets_raise_ik_error_and_keep_the_warm_start(
    ik: WholeBodyIK, com, right, match
) -> None:
    before = ik.last_solution
    with pytest.raises(IKError, match=match):
        ik.solve(_targets(com, [0.0, STANCE_Y_M, 0.0], right))
    assert np.array_equal(ik.last_solution, before)
    assert np.all(np.isfinite(ik.last_solution))


def test_non_finite_targets_raise_ik_error_naming_the_field() -> None:
    with pytest.raises(IKError, match="com_world"):
        _targets([np.nan, 0.0, 1.0], [0.0, 0.05, 0.0], [0.0, -0.05, 0.0])


def test_a_non_rotation_matrix_is_rejected_naming_the_field() -> None:
    with pytest.raises(IKError, match="right_foot_rotation"):
        _targets([0, 0, 1.0], [0, 0.05, 0], [0, -0.05, 0], right_rot=2 * np.eye(3))


def test_pinocchio_builds_from_the_robot_file_the_scene_includes() -> None:
    robot = load_robot_model()
    assert robot.pinocchio_path != robot.path  # the bundled robots are scenes
    assert WholeBodyIK(robot).model_path.name == robot.pinocchio_path.rsplit("/", 1)[-1]


def test_a_robot_file_pinocchio_cannot_parse_is_refused_naming_it(tmp_path) -> None:
    robot = load_robot_model()
    broken = tmp_path / "robot.xml"
    broken.write_text("<mujoco><worldbody><body><freejoint/></body></worldbody>")  # not closed
    with pytest.raises(ModelError, match="robot.xml"):
        WholeBodyIK(dataclasses.replace(robot, pinocchio_path=str(broken)))


def test_the_identity_rotation_constant_is_taken_as_is_and_solves_like_any_identity(ik):
    from walker.kinematics.ik import IDENTITY_ROTATION

    home = ik.forward_kinematics(ik.home_configuration())
    com = home.com_world + [0.02, -0.01, 0.0]
    shared = IKTargets(com, home.left_foot_position, IDENTITY_ROTATION,
                       home.right_foot_position, IDENTITY_ROTATION)  # fmt: skip
    assert shared.left_foot_rotation is IDENTITY_ROTATION
    assert shared.torso_rotation is IDENTITY_ROTATION  # the default
    assert not shared.torso_rotation.flags.writeable
    copies = _targets(com, home.left_foot_position, home.right_foot_position)
    q_shared = ik.solve(shared, ik.home_configuration())
    q_copies = ik.solve(copies, ik.home_configuration())
    np.testing.assert_array_equal(q_shared, q_copies)


# --------------------------------------------------------------------------------------------
# track: one Newton step per control tick


def _error_vector(ik: WholeBodyIK, q: np.ndarray, targets: IKTargets) -> np.ndarray:
    """The 18 task errors of ``q`` by separate forward kinematics and scipy rotation vectors."""
    reached = ik.forward_kinematics(q)
    parts = [targets.com_world - reached.com_world]
    for side in ("left", "right"):
        parts.append(
            getattr(targets, f"{side}_foot_position") - getattr(reached, f"{side}_foot_position")
        )
        relative = (
            getattr(targets, f"{side}_foot_rotation") @ getattr(reached, f"{side}_foot_rotation").T
        )
        parts.append(Rotation.from_matrix(relative).as_rotvec())
    torso = targets.torso_rotation @ reached.torso_rotation.T
    parts.append(Rotation.from_matrix(torso).as_rotvec())
    return np.concatenate(parts)


def _walk_targets(ik: WholeBodyIK, com_speed: float) -> list[IKTargets]:
    """One step at 200 Hz: left sole still, right sole on a clamped cubic spline from 0.2 m behind
    to 0.2 m ahead (peak 0.75 m/s) over a 6 cm bump, COM moving forward at ``com_speed`` and
    swaying 2 cm sideways."""
    home = ik.forward_kinematics(ik.home_configuration())
    duration = TRACK_STEP_DURATION_S
    half = TRACK_STEP_LENGTH_M / 2
    swing_x = CubicSpline([0.0, duration], [-half, half], bc_type="clamped")
    swing_z = CubicSpline([0.0, duration / 2, duration], [0.0, TRACK_SWING_HEIGHT_M, 0.0],
                          bc_type="clamped")  # fmt: skip
    targets = []
    for tick in range(round(duration / CONTROL_DT_S) + 1):
        t = tick * CONTROL_DT_S
        com = home.com_world + [
            com_speed * (t - duration / 2),
            TRACK_COM_SWAY_M * np.sin(2 * np.pi * t / duration),
            0.0,
        ]
        swing = home.right_foot_position + [float(swing_x(t)), 0.0, float(swing_z(t))]
        targets.append(dataclasses.replace(home, com_world=com, right_foot_position=swing))
    return targets


def _near_target(ik: WholeBodyIK) -> IKTargets:
    home = ik.forward_kinematics(ik.home_configuration())
    return dataclasses.replace(
        home,
        com_world=home.com_world + [0.01, 0.01, -0.005],
        right_foot_position=home.right_foot_position + [0.02, 0.0, 0.01],
        right_foot_rotation=Rotation.from_euler("y", 0.05).as_matrix(),
        torso_rotation=Rotation.from_euler("z", 0.02).as_matrix(),
    )


def test_track_reports_the_residual_at_the_configuration_it_returns(ik: WholeBodyIK) -> None:
    targets = _near_target(ik)
    result = ik.track(targets)
    errors = _error_vector(ik, result.q, targets).reshape(6, 3)
    com, left_p, left_r, right_p, right_r, torso = np.linalg.norm(errors, axis=1)
    assert result.iterations == 1
    assert result.com_error_m == pytest.approx(com, abs=RESIDUAL_TOL)
    assert result.foot_error_m == pytest.approx(max(left_p, right_p), abs=RESIDUAL_TOL)
    assert result.foot_error_rad == pytest.approx(max(left_r, right_r), abs=RESIDUAL_TOL)
    assert result.torso_error_rad == pytest.approx(torso, abs=RESIDUAL_TOL)
    assert result.foot_error_m > 1e3 * RESIDUAL_TOL  # one step from home: not converged yet
    np.testing.assert_array_equal(result.qpos_mujoco, qpos_pinocchio_to_mujoco(result.q))
    np.testing.assert_array_equal(result.joint_positions, result.q[7:])
    np.testing.assert_array_equal(ik.last_solution, result.q)


def test_track_is_one_iteration_of_solve_detailed(ik: WholeBodyIK) -> None:
    targets = _near_target(ik)
    # No tolerance can be met, so solve_detailed stops after max_iterations = 1 steps.
    one_step = WholeBodyIK(max_iterations=1, tolerance_m=0.0, tolerance_rad=0.0,
                           accept_m=1.0, accept_rad=1.0)  # fmt: skip
    expected = one_step.solve_detailed(targets)
    result = ik.track(targets)
    assert expected.iterations == 1
    np.testing.assert_allclose(result.q, expected.q, rtol=0.0, atol=ONE_STEP_TOL)
    for name in ("com_error_m", "foot_error_m", "foot_error_rad", "torso_error_rad"):
        assert getattr(result, name) == pytest.approx(getattr(expected, name), abs=ONE_STEP_TOL)


def test_track_converges_quadratically_on_a_fixed_target(ik: WholeBodyIK) -> None:
    targets = _near_target(ik)
    errors = [np.linalg.norm(_error_vector(ik, ik.last_solution, targets))]
    for _ in range(6):
        errors.append(np.linalg.norm(_error_vector(ik, ik.track(targets).q, targets)))
    assert errors[0] > 0.05  # from home: far enough for the first steps to be damped
    for before, after in itertools.pairwise(errors):
        assert after < QUADRATIC_CONSTANT * before**2 + ROUNDING_ERROR
    assert errors[4] < ROUNDING_ERROR  # 6e-2, 2e-3, 1e-5, 8e-10, 2e-16 measured


@pytest.mark.parametrize("com_speed", TRACK_COM_SPEEDS_M_S)
def test_one_track_per_tick_stays_near_the_exact_solve_along_a_step(com_speed: float) -> None:
    tracker, exact = WholeBodyIK(), WholeBodyIK()
    targets = _walk_targets(tracker, com_speed)
    tracker.solve(targets[0])  # start converged on the trajectory
    exact.solve(targets[0])
    worst_position = worst_rotation = worst_joint = 0.0
    for target in targets[1:]:
        result = tracker.track(target)
        q_exact = exact.solve(target)
        difference = _error_vector(tracker, result.q, exact.forward_kinematics(q_exact))
        positions = np.linalg.norm(difference.reshape(6, 3)[[0, 1, 3]], axis=1)
        rotations = np.linalg.norm(difference.reshape(6, 3)[[2, 4, 5]], axis=1)
        worst_position = max(worst_position, positions.max())
        worst_rotation = max(worst_rotation, rotations.max())
        worst_joint = max(worst_joint, np.abs(result.joint_positions - q_exact[7:]).max())
        assert tracker.accepts(result)
    assert worst_position < TRACK_POSITION_TOL_M
    assert worst_rotation < TRACK_ROTATION_TOL_RAD
    assert worst_joint < TRACK_JOINT_TOL_RAD


def test_track_raises_on_feet_out_of_reach_and_keeps_the_warm_start(ik: WholeBodyIK) -> None:
    before = ik.last_solution
    with pytest.raises(IKError, match="out of reach"):
        ik.track(
            _targets([0.0, 0.0, COM_HEIGHT_M], [0.0, STANCE_Y_M, 0.0], [2.0, -STANCE_Y_M, 0.0])
        )
    np.testing.assert_array_equal(ik.last_solution, before)


def test_track_arrays_raises_on_a_non_finite_target_and_the_next_track_is_unaffected(
    ik: WholeBodyIK,
) -> None:
    targets = _near_target(ik)
    fresh = WholeBodyIK()
    ik.track(targets)
    fresh.track(targets)
    before = ik.last_solution
    home = ik.forward_kinematics(ik.home_configuration())
    with pytest.raises(IKError, match="not finite"):
        ik.track_arrays(np.array([np.nan, 0.0, 1.0]), home.left_foot_position, IDENTITY_ROTATION,
                        home.right_foot_position, IDENTITY_ROTATION)  # fmt: skip
    np.testing.assert_array_equal(ik.last_solution, before)
    np.testing.assert_array_equal(ik.track(targets).q, fresh.track(targets).q)


def test_track_raises_on_normal_equations_that_are_not_positive_definite() -> None:
    # A negative damping larger than J^T J's smallest eigenvalue: Cholesky must fail.
    ik = WholeBodyIK(damping=-1e3, error_damping=0.0)
    before = ik.last_solution
    with pytest.raises(IKError, match="singular"):
        ik.track(_near_target(ik))
    np.testing.assert_array_equal(ik.last_solution, before)
    with pytest.raises(IKError, match="singular"):
        ik.solve(_near_target(ik))  # solve_detailed refuses the same system


def test_a_com_out_of_reach_keeps_the_residual_above_acceptance_tick_after_tick(
    ik: WholeBodyIK,
) -> None:
    targets = _targets([0.0, 0.0, 1.5], [0.0, STANCE_Y_M, 0.0], [0.0, -STANCE_Y_M, 0.0])
    for _ in range(UNREACHABLE_TICKS):
        result = ik.track(targets)  # track does not refuse: the caller counts the ticks
        assert not ik.accepts(result)
        assert max(result.com_error_m, result.foot_error_m) > UNREACHABLE_RESIDUAL_M
        assert np.all(np.isfinite(result.q))
        assert np.all(result.joint_positions >= ik.joint_lower_limits)
        assert np.all(result.joint_positions <= ik.joint_upper_limits)
    with pytest.raises(IKError, match="did not reach"):
        ik.solve(targets)  # where solve_detailed refuses the same target


def test_track_and_track_arrays_give_the_same_result_bit_for_bit(ik: WholeBodyIK) -> None:
    targets = _near_target(ik)
    other = WholeBodyIK()
    for _ in range(3):
        via_targets = ik.track(targets)
        via_arrays = other.track_arrays(
            targets.com_world,
            targets.left_foot_position,
            targets.left_foot_rotation,
            targets.right_foot_position,
            targets.right_foot_rotation,
            targets.torso_rotation,
        )
        for name in ("q", "qpos_mujoco", "joint_positions"):
            np.testing.assert_array_equal(getattr(via_targets, name), getattr(via_arrays, name))
        assert dataclasses.astuple(via_targets)[3:] == dataclasses.astuple(via_arrays)[3:]


def test_track_starts_from_what_a_solve_or_a_reset_left(ik: WholeBodyIK) -> None:
    walk = _walk_targets(ik, TRACK_COM_SPEEDS_M_S[1])
    fresh = WholeBodyIK()
    for target in walk[:5]:
        ik.track(target)
    ik.solve_detailed(walk[40], ik.home_configuration())
    fresh.solve_detailed(walk[40], fresh.home_configuration())
    np.testing.assert_array_equal(ik.track(walk[41]).q, fresh.track(walk[41]).q)
    ik.reset()
    untracked = WholeBodyIK()
    np.testing.assert_array_equal(ik.track(walk[0]).q, untracked.track(walk[0]).q)


def test_solve_detailed_gives_the_same_answer_after_track_calls(ik: WholeBodyIK) -> None:
    walk = _walk_targets(ik, TRACK_COM_SPEEDS_M_S[2])
    for target in walk[:10]:
        ik.track(target)
    start = ik.home_configuration()
    after_tracking = ik.solve_detailed(walk[60], start)
    untouched = WholeBodyIK().solve_detailed(walk[60], start)
    np.testing.assert_array_equal(after_tracking.q, untouched.q)
    assert after_tracking.iterations == untouched.iterations
