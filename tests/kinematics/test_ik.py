"""Whole-body IK: reaches gait-like COM and sole targets, fails loudly on unreachable ones."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from walker.errors import IKError, ModelError
from walker.kinematics import (
    JOINT_NAMES,
    IKTargets,
    WholeBodyIK,
    qpos_pinocchio_to_mujoco,
)
from walker.model_check import DEFAULT_SCENE_PATH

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


def test_joint_names_are_the_twelve_leg_joints_left_first(ik: WholeBodyIK) -> None:
    assert ik.joint_names == JOINT_NAMES
    assert len(ik.joint_names) == 12
    assert ik.joint_names[0] == "left_hip_yaw" and ik.joint_names[-1] == "right_ankle_roll"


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


def test_pinocchio_cannot_build_from_the_scene_so_the_error_says_which_file_to_use() -> None:
    with pytest.raises(ModelError, match="biped.xml"):
        WholeBodyIK(DEFAULT_SCENE_PATH)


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
