"""Whole-body inverse kinematics of any humanoid with Pinocchio: COM, two soles, torso, posture.

The task stacks the centre of mass (3 rows), the left and right sole frames (6 rows each), the
base's orientation (3 rows) and a posture row for each joint outside the legs (waist, arms,
head: ``RobotModel.posture_joints``, held at their home angles, weighted by
``posture_weight``): 18 + P rows against the 6 + 12 + P velocity degrees of freedom of a robot
with six-joint legs. The system is square and, away from straight knees (each knee is kept
``KNEE_MARGIN_RAD`` from straight), well conditioned, so a
Levenberg-Marquardt (damped least squares) Newton iteration converges quadratically and a solve
warm-started from the previous control tick needs one or two iterations. ``track`` takes just
one per tick: a third of the cost of ``solve_detailed``, within a few 1e-5 m of its solution on
a walking step. Legs with more than six joints are redundant; the damping picks the least-norm
step there. A QP (pink, qpsolvers) would add inequality-constrained joint limits, but it costs
a QP per iteration (measured with pin-pink 4.4: 630-730 us a call, against 60-100 us for a
``track`` step here); ``track`` holds a joint the step would take past its limit at the limit
and solves the rest again (an active set), which is all a QP would add for this square problem.

Pinocchio is built from the robot's own MJCF (``walker.kinematics.pinocchio_model``), the file
MuJoCo simulates. This module never imports MuJoCo.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dposv as _dposv

from walker.errors import IKError, ModelError
from walker.interfaces import frozen_from
from walker.kinematics.conventions import qpos_mujoco_to_pinocchio, qpos_pinocchio_to_mujoco
from walker.kinematics.ik_kernels import (
    ERROR_ONLY,
    GIVEN_SQUARED_AT,
    NEXT_ROW,
    OUT_OF_REACH,
    POSTURE_DOT_ROWS,
    REACH,
    STEP,
    SYSTEM_STEP,
    TARGETS,
    VELOCITY_DT_AT,
    bind_targets,
    clip_joints,
    track_addresses,
    track_system,
    track_tables,
    track_views,
)
from walker.kinematics.lapack import fortran_ints
from walker.kinematics.pinocchio_model import build_pinocchio_model
from walker.robot_model import RobotModel, load_robot_model

__all__ = [
    "IDENTITY_ROTATION",
    "POSTURE_WEIGHT",
    "KNEE_MARGIN_RAD",
    "YIELD_WEIGHT",
    "IKResult",
    "IKTargets",
    "WholeBodyIK",
    "copy_attributes",
]

# [m per rad] a posture joint 1 mrad off its home angle costs as much as 10 um of COM or sole error:
# the COM and the soles move the legs, not the arms
POSTURE_WEIGHT = 10.0
# [rad] the IK keeps each knee this far from straight. At a straight knee the leg cannot shorten
# at first order, so a Newton step there bends the knee by a large amount for a small gain
# elsewhere and the next step straightens it again: one tick to the next the solution jumps
# between 0 and 0.2 rad (and up to the knee's other limit) on a leg stretched by a push. It
# costs the leg (1 - cos 0.05) of its length in reach, 0.1 %; the loader's reach checks keep
# MIN_KNEE_BEND (0.25 rad), more.
KNEE_MARGIN_RAD = 0.1
# weight of the yielding sole's rows in ``track`` (``yielding``): the COM and the other sole come
# first when the targets are out of reach
YIELD_WEIGHT = 0.1
_ROTATION_ORTHONORMALITY_TOL = 1e-6
_F = NDArray[np.float64]  # the step's targets' type, for the signatures that list them all
_EYE3 = np.eye(3)
_EYE3.setflags(write=False)
# The identity as a read-only rotation target: IKTargets takes it as it is, without the copy and
# the orthonormality check every other rotation gets (the controller passes it three times a tick).
IDENTITY_ROTATION = _EYE3


def _vector3(value: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (3,):
        raise ValueError(f"IKTargets.{name} must have shape (3,), got {arr.shape}")
    if not math.isfinite(float(arr.sum())):  # a sum is finite only if every term is
        raise IKError(f"IKTargets.{name} is not finite: {arr}")
    arr.setflags(write=False)
    return arr


def _rotation(value: ArrayLike, name: str) -> NDArray[np.float64]:
    if value is IDENTITY_ROTATION:
        return IDENTITY_ROTATION
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (3, 3):
        raise ValueError(f"IKTargets.{name} must have shape (3, 3), got {arr.shape}")
    if not math.isfinite(float(arr.sum())):
        raise IKError(f"IKTargets.{name} is not finite: {arr}")
    # Targets are built every control tick: check orthonormality and det = +1 cheaply.
    (a, b, c), (d, e, f), (g, h, i) = arr.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if (
        float(np.abs(arr.T @ arr - _EYE3).max()) > _ROTATION_ORTHONORMALITY_TOL
        or abs(det - 1.0) > _ROTATION_ORTHONORMALITY_TOL
    ):
        raise IKError(f"IKTargets.{name} is not a rotation matrix: {arr}")
    arr.setflags(write=False)
    return arr


def _writable(rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """``rotation`` itself if it is the identity target or writable, else a writable copy."""
    if rotation is IDENTITY_ROTATION or rotation.flags.writeable:
        return rotation
    return rotation.copy()


@dataclass(frozen=True)
class IKTargets:
    """World-frame targets for one IK solve. Foot targets are for walker's sole frames (the sole
    centre, on the floor, ``Foot.sole_frame``).

    Attributes:
        com_world: whole-body centre of mass  # [m]
        left_foot_position: origin of the left sole frame  # [m]
        left_foot_rotation: orientation of the left sole frame (sole to world)
        right_foot_position: origin of the right sole frame  # [m]
        right_foot_rotation: orientation of the right sole frame (sole to world)
        torso_rotation: orientation of the base body (torso to world); upright by default
    """

    com_world: NDArray[np.float64]
    left_foot_position: NDArray[np.float64]
    left_foot_rotation: NDArray[np.float64]
    right_foot_position: NDArray[np.float64]
    right_foot_rotation: NDArray[np.float64]
    torso_rotation: NDArray[np.float64] = field(default_factory=lambda: IDENTITY_ROTATION)

    def __post_init__(self) -> None:
        for name in ("com_world", "left_foot_position", "right_foot_position"):
            object.__setattr__(self, name, _vector3(getattr(self, name), name))
        for name in ("left_foot_rotation", "right_foot_rotation", "torso_rotation"):
            object.__setattr__(self, name, _rotation(getattr(self, name), name))


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    Attributes:
        q: Pinocchio configuration ``[x y z qx qy qz qw, 12 joints]``  # [m, -, rad]
        joint_positions: the 12 joint angles in ``WholeBodyIK.joint_names`` order  # [rad]
            (a view of ``q``'s)
        iterations: Newton steps taken (0 when the initial guess already met the tolerance)
        com_error_m: COM position error norm  # [m]
        foot_error_m: larger of the two sole position error norms  # [m]
        foot_error_rad: larger of the two sole orientation error angles  # [rad]
        torso_error_rad: torso orientation error angle  # [rad]
    """

    q: NDArray[np.float64]
    joint_positions: NDArray[np.float64]
    iterations: int
    com_error_m: float
    foot_error_m: float
    foot_error_rad: float
    torso_error_rad: float

    @classmethod
    def of_step(cls, q: NDArray[np.float64], residual: tuple) -> IKResult:
        """A ``track`` step's result: its configuration ``q`` (the result keeps this array) and
        its residual (``IKTracker.step_floats``' floats). Every field given, so without the
        frozen dataclass's per-field __setattr__."""
        return frozen_from(
            cls,
            {
                "q": q,
                "joint_positions": q[7:],
                "iterations": 1,
                "com_error_m": residual[0],
                "foot_error_m": residual[1],
                "foot_error_rad": residual[2],
                "torso_error_rad": residual[3],
            },
        )

    @property
    def qpos_mujoco(self) -> NDArray[np.float64]:
        """The configuration in MuJoCo order ``[x y z qw qx qy qz, 12 joints]`` (a new array;
        formed on request, as the per-tick ``track`` results are never asked for it)."""
        return qpos_pinocchio_to_mujoco(self.q)


def keep_knees_bent(
    robot: RobotModel, model, data, q_home: NDArray[np.float64], joint_lower, joint_upper
) -> None:
    """Move each knee's limit on its straight side to ``KNEE_MARGIN_RAD`` from straight (in
    ``joint_lower`` / ``joint_upper``, in place; ``data`` is scratch for the model).

    Straight is the knee angle that puts the ankle furthest from the hip (the leg's first
    joint), found on the model with the other joints at home; a knee whose home is not bent
    by more than the margin keeps its limits."""
    for foot in robot.feet:
        hip = model.getJointId(foot.leg_joints[0])
        ankle = model.getFrameId(foot.ankle_frame)
        for name in foot.knee_joints:
            i = robot.indices((name,))[0]
            lower, upper = float(joint_lower[i]), float(joint_upper[i])
            angles = np.linspace(lower, upper, 721)
            reach = _ankle_reach(model, data, q_home, 7 + i, angles, hip, ankle)
            straight = float(angles[int(np.argmax(reach))])
            home = float(q_home[7 + i])
            if home > straight + KNEE_MARGIN_RAD:
                joint_lower[i] = max(lower, straight + KNEE_MARGIN_RAD)
            elif home < straight - KNEE_MARGIN_RAD:
                joint_upper[i] = min(upper, straight - KNEE_MARGIN_RAD)


def _ankle_reach(
    model, data, q_home: NDArray[np.float64], coordinate: int, angles: NDArray[np.float64],
    hip: int, ankle: int,
) -> NDArray[np.float64]:  # fmt: skip
    """The squared distance [m^2] from the ``hip`` joint's origin to the ``ankle`` frame at
    each of the knee's ``angles`` (``q_home`` with its ``coordinate`` at the angle): the
    ankle's placement from the joints' forward pass (``framesForwardKinematics`` computes it
    so), the hip's once (no joint below it moves it), the squares summed in order (as
    ``ndarray.dot`` of the difference with itself sums three terms)."""
    q = q_home.copy()
    ankles = np.empty((angles.size, 3))
    forward, place = pin.forwardKinematics, pin.updateFramePlacement
    for k, angle in enumerate(angles.tolist()):
        q[coordinate] = angle
        forward(model, data, q)
        ankles[k] = place(model, data, ankle).translation
    offset = ankles - data.oMi[hip].translation
    x, y, z = offset.T
    return x * x + y * y + z * z


class FootReach:
    """The IK's cheap necessary condition on two sole targets, so that a hopeless target fails
    fast and with a reason: the ankle points no further apart than the legs reach."""

    def __init__(self, ik: WholeBodyIK) -> None:
        robot, data = ik.robot, ik._fk_data
        # Each ankle stays within its straight leg's length of its hip point, and the two hip
        # points are the hip spacing apart, so the ankles are never further apart than the sum.
        self.max_separation_m = sum(f.leg.length for f in robot.feet) + robot.hip_spacing
        # the ankle point in the sole frame (the left foot's; a reach bound for both) [m]
        pin.framesForwardKinematics(ik.model, data, ik._q_home)
        sole = data.oMf[ik._left_id]
        ankle = data.oMf[ik._frame_ids["left_ankle"]]
        self.sole_to_ankle = sole.rotation.T @ (ankle.translation - sole.translation)
        self._offset = tuple(self.sole_to_ankle.tolist())

    def check(
        self,
        left_position: NDArray[np.float64],
        left_rotation: NDArray[np.float64],
        right_position: NDArray[np.float64],
        right_rotation: NDArray[np.float64],
    ) -> None:
        """Raise ``IKError`` if the soles' targets put the ankles further apart than the legs
        reach."""
        if left_rotation is IDENTITY_ROTATION and right_rotation is IDENTITY_ROTATION:
            # the controller's upright soles: the identity times a vector is that vector
            # exactly, so in Python floats, without the numpy calls on 3-vectors
            a0, a1, a2 = self._offset
            l0, l1, l2 = left_position.tolist()
            r0, r1, r2 = right_position.tolist()
            d0, d1, d2 = (l0 + a0) - (r0 + a0), (l1 + a1) - (r1 + a1), (l2 + a2) - (r2 + a2)
            separation = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        else:
            ankle_offset = self.sole_to_ankle
            left_offset = (
                ankle_offset if left_rotation is IDENTITY_ROTATION else left_rotation @ ankle_offset
            )
            right_offset = (
                left_offset if right_rotation is left_rotation else right_rotation @ ankle_offset
            )
            d = (left_position + left_offset) - (right_position + right_offset)
            separation = math.sqrt(d.dot(d))  # np.linalg.norm of a vector, without its overhead
        if separation > self.max_separation_m:
            self.refuse(separation)

    def refuse(self, separation: float) -> None:
        """Raise ``check``'s ``IKError`` for ankles ``separation`` [m] apart (the step's
        kernel makes the check of upright soles, ``REACH``)."""
        raise IKError(
            f"foot targets out of reach: ankles {separation:.3f} m apart, "
            f"the legs reach at most {self.max_separation_m:.3f} m"
        )

    def first_out_of_reach(
        self, left_positions: NDArray[np.float64], right_positions: NDArray[np.float64]
    ) -> int:
        """The first row of a sequence of upright sole targets (n, 3) each that ``check`` would
        refuse, or -1: ``check``'s own separations, each the same float (numpy's element-wise
        sums in ``check``'s order and its correctly rounded square root)."""
        a = self.sole_to_ankle
        d = (left_positions + a) - (right_positions + a)
        d0, d1, d2 = d[:, 0], d[:, 1], d[:, 2]
        separation = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        out = np.flatnonzero(separation > self.max_separation_m)
        return int(out[0]) if out.size else -1


class WholeBodyIK:
    """Damped-least-squares whole-body IK, warm-started from its previous solution.

    Args:
        robot: the robot (``walker.robot_model``); defaults to the bundled biped.
        max_iterations: Newton steps before giving up.
        tolerance_m: stop when every position error is below this  # [m]
        tolerance_rad: stop when every orientation error is below this  # [rad]
        accept_m: after ``max_iterations``, accept a solution within this position error  # [m]
        accept_rad: after ``max_iterations``, accept within this orientation error  # [rad]
        damping: constant Levenberg-Marquardt damping on the normal equations.
        error_damping: extra damping times the squared error norm, for far-away targets.
        posture_weight: weight of the posture rows [m / rad] (``POSTURE_WEIGHT``).

    Raises:
        ModelError: if Pinocchio cannot build the model or disagrees with MuJoCo's joints.
    """

    def __init__(
        self,
        robot: RobotModel | None = None,
        *,
        max_iterations: int = 50,
        tolerance_m: float = 1e-6,
        tolerance_rad: float = 1e-6,
        accept_m: float = 1e-4,
        accept_rad: float = 1e-3,
        damping: float = 1e-10,
        error_damping: float = 1e-2,
        posture_weight: float = POSTURE_WEIGHT,
    ) -> None:
        self.robot = robot if robot is not None else load_robot_model()
        self.model_path = Path(self.robot.pinocchio_path)
        model = build_pinocchio_model(self.robot)
        self.model = model
        self._fk_data = model.createData()
        left, right = self.robot.feet
        self._frame_ids = {
            "left_sole": model.getFrameId(left.sole_frame),
            "right_sole": model.getFrameId(right.sole_frame),
            "left_ankle": model.getFrameId(left.ankle_frame),
            "right_ankle": model.getFrameId(right.ankle_frame),
        }
        self._left_id = self._frame_ids["left_sole"]
        self._right_id = self._frame_ids["right_sole"]
        self.torso_frame = self.robot.base_body
        self._torso_id = model.getFrameId(self.torso_frame, pin.BODY)

        self.max_iterations = int(max_iterations)
        self.tolerance_m = float(tolerance_m)
        self.tolerance_rad = float(tolerance_rad)
        self.accept_m = max(float(accept_m), self.tolerance_m)
        self.accept_rad = max(float(accept_rad), self.tolerance_rad)
        self.damping = float(damping)
        self.error_damping = float(error_damping)

        self._joint_lower = model.lowerPositionLimit[7:].copy()
        self._joint_upper = model.upperPositionLimit[7:].copy()
        self._q_home = qpos_mujoco_to_pinocchio(np.array(self.robot.home_qpos))
        keep_knees_bent(
            self.robot, model, self._fk_data, self._q_home, self._joint_lower, self._joint_upper
        )
        self._q_last = self._q_home.copy()
        self._reach = FootReach(self)
        # the posture rows: w (q_home - q) on the joints outside the legs
        posture = self.robot.indices(self.robot.posture_joints)
        self._posture_q = np.array([7 + i for i in posture], dtype=np.intp)
        self._posture_v = np.array([6 + i for i in posture], dtype=np.intp)
        self._posture_home = self._q_home[self._posture_q].copy()
        self._posture_weight = float(posture_weight)
        self._rows = 18 + len(posture)

        self._solver = IKSolver(self)
        self._tracker = IKTracker(self)

    def _fill_posture_jacobian(self, jac: NDArray[np.float64]) -> None:
        """The posture rows of a stacked Jacobian (constant: the weight on each joint's column)."""
        for row, column in enumerate(self._posture_v):
            jac[18 + row, column] = self._posture_weight

    def _posture_error(self, q: NDArray[np.float64], out: NDArray[np.float64]) -> float:
        """The posture rows' error at ``q`` into ``out``; returns its squared norm."""
        if not out.size:
            return 0.0
        np.multiply(self._posture_home - q[self._posture_q], self._posture_weight, out=out)
        return float(out.dot(out))

    # ----------------------------------------------------------------------------------------
    # Configuration helpers

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The actuated joints, in configuration order (the model's)."""
        return self.robot.joint_names

    @property
    def joint_lower_limits(self) -> NDArray[np.float64]:
        """Lower joint limits, ``joint_names`` order  # [rad]"""
        return self._joint_lower.copy()

    @property
    def joint_upper_limits(self) -> NDArray[np.float64]:
        """Upper joint limits, ``joint_names`` order  # [rad]"""
        return self._joint_upper.copy()

    @property
    def last_solution(self) -> NDArray[np.float64]:
        """The configuration the next solve starts from (a copy)."""
        return self._q_last.copy()

    def home_configuration(self) -> NDArray[np.float64]:
        """Pinocchio configuration of the robot's home posture (a copy)."""
        return self._q_home.copy()

    def reset(self, q: ArrayLike | None = None) -> None:
        """Set the warm start to ``q`` (Pinocchio order), or to ``home`` when omitted."""
        self._q_last = self._checked_q(q) if q is not None else self._q_home.copy()

    def _checked_q(self, q: ArrayLike) -> NDArray[np.float64]:
        arr = np.array(q, dtype=np.float64)
        if arr.shape != (self.model.nq,):
            raise ValueError(f"q must have shape ({self.model.nq},), got {arr.shape}")
        if not math.isfinite(float(arr.sum())):
            raise IKError(f"q is not finite: {arr}")
        arr[3:7] /= np.linalg.norm(arr[3:7])
        return arr

    # ----------------------------------------------------------------------------------------
    # Forward kinematics

    def center_of_mass(self, q: ArrayLike) -> NDArray[np.float64]:
        """Whole-body COM in world for a Pinocchio configuration  # [m]"""
        return pin.centerOfMass(self.model, self._fk_data, self._checked_q(q)).copy()

    def frame_pose(
        self, q: ArrayLike, frame: str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World position [m] and rotation (frame to world) of a named frame (site or body)."""
        if not self.model.existFrame(frame):
            raise ModelError(f"{self.model_path}: no frame named '{frame}'")
        pin.framesForwardKinematics(self.model, self._fk_data, self._checked_q(q))
        placement = self._fk_data.oMf[self.model.getFrameId(frame)]
        return placement.translation.copy(), placement.rotation.copy()

    def forward_kinematics(self, q: ArrayLike) -> IKTargets:
        """The targets that ``q`` meets exactly: COM, sole poses and torso orientation."""
        qc = self._checked_q(q)
        data = self._fk_data
        com = pin.centerOfMass(self.model, data, qc).copy()
        pin.updateFramePlacements(self.model, data)
        left = data.oMf[self._left_id]
        right = data.oMf[self._right_id]
        return IKTargets(
            com_world=com,
            left_foot_position=left.translation.copy(),
            left_foot_rotation=left.rotation.copy(),
            right_foot_position=right.translation.copy(),
            right_foot_rotation=right.rotation.copy(),
            torso_rotation=data.oMf[self._torso_id].rotation.copy(),
        )

    # ----------------------------------------------------------------------------------------
    # Solve

    def solve_detailed(self, targets: IKTargets, q_init: ArrayLike | None = None) -> IKResult:
        """Solve for ``targets``, starting from ``q_init`` or else from the previous solution.

        The solution becomes the warm start of the next call; a failed solve leaves it unchanged.

        Raises:
            IKError: if the targets are unreachable (residual above ``accept_m``/``accept_rad``
                after ``max_iterations``, or feet further apart than the legs reach).
        """
        return self._solver.solve(targets, q_init)

    def solve(self, targets: IKTargets, q_init: ArrayLike | None = None) -> NDArray[np.float64]:
        """Solve for ``targets`` and return the Pinocchio configuration (see ``solve_detailed``)."""
        return self.solve_detailed(targets, q_init).q

    # ----------------------------------------------------------------------------------------
    # Track: one Newton step per control tick

    def track(self, targets: IKTargets) -> IKResult:
        """One damped Newton step towards ``targets`` from the warm start: the per-tick IK.

        ``IKTargets`` were validated when built, so this only unpacks them into ``track_arrays``,
        which documents the step, the reported residual and the errors raised. Their rotations
        are read-only: a writable copy of each but the identity goes to the kernel, which is
        compiled for the writable arrays the per-tick callers pass.
        """
        return self.track_arrays(
            targets.com_world,
            targets.left_foot_position,
            _writable(targets.left_foot_rotation),
            targets.right_foot_position,
            _writable(targets.right_foot_rotation),
            _writable(targets.torso_rotation),
        )

    def track_arrays(
        self,
        com_world: NDArray[np.float64],
        left_foot_position: NDArray[np.float64],
        left_foot_rotation: NDArray[np.float64],
        right_foot_position: NDArray[np.float64],
        right_foot_rotation: NDArray[np.float64],
        torso_rotation: NDArray[np.float64] = IDENTITY_ROTATION,
        yielding: int = -1,
    ) -> IKResult:
        """``track`` without building ``IKTargets``: the arguments are taken as they are.

        Fast path: no validation. Positions must be float64 arrays of shape (3,) [m] and
        rotations float64 rotation matrices of shape (3, 3), world frame, as in ``IKTargets``
        (pass ``IDENTITY_ROTATION`` itself for an upright target: it skips a matrix product).
        A non-finite target still raises ``IKError`` (it makes the error at the finite warm start
        non-finite, which is checked); a matrix that is not a rotation is not detected and
        steers the step towards nonsense.

        The step is one iteration of ``solve_detailed``'s damped Newton (the same errors,
        Jacobian, damping and joint clipping; equal up to rounding, as BLAS forms J^T J another
        way) from the warm start (the previous solution of either method, or what ``reset``
        set), and its result becomes the next warm start. Along targets that move smoothly at
        control rate one step per tick stays near the exact solution (within 2.2e-5 m on a step
        whose swing sole peaks at 0.75 m/s, see the tests), and on a fixed target repeated calls
        converge quadratically, as ``solve_detailed``'s iterations do.

        Residual: the ``IKResult`` errors are the exact residual *after* the step, at the
        returned configuration, against these targets. It costs no second kinematics pass: the
        pass at the new configuration is the one the next call needs for its error and Jacobian
        at its warm start, so the next call reuses it (only the error arithmetic, one kernel call
        of ``walker.kinematics.ik_kernels``, is done twice).
        ``iterations`` is 1. Unlike ``solve_detailed``, ``track`` does not refuse a large
        residual: an unreachable target shows as residuals that stay above ``accept_m`` /
        ``accept_rad`` tick after tick (``accepts(result)`` is False), for the caller to count.

        ``yielding`` (0 left, 1 right, -1 neither) weighs that sole's rows by ``YIELD_WEIGHT``:
        when the targets are out of reach, a swing foot (or the support foot about to lift)
        gives way and the COM, the other sole and the torso stay as commanded.

        Raises:
            IKError: as ``solve_detailed`` refuses, apart from the residual: feet further apart
                than the legs reach (checked before anything else), singular normal equations,
                or a non-finite configuration; and on non-finite targets. The warm start is then
                left unchanged.
        """
        return self._tracker.step(
            com_world,
            left_foot_position,
            left_foot_rotation,
            right_foot_position,
            right_foot_rotation,
            torso_rotation,
            yielding,
        )

    advance = property(
        lambda self: self._tracker.advance,
        doc="``track_arrays``'s step (``yielding`` -1) to its new configuration and nothing "
        "more, for a whole sequence of targets (``IKTracker.advance``)",
    )
    reach = property(
        lambda self: self._reach, doc="the reach check ``track`` makes first (``FootReach``)"
    )

    # the tracker's buffers and views, as the IK's own attributes (tests of a deep copy read them)
    _track_views = property(lambda self: self._tracker.views)
    _track_normal = property(lambda self: self._tracker.normal)

    def accepts(self, result: IKResult) -> bool:
        """Whether ``result``'s residual is within ``accept_m`` and ``accept_rad``.

        ``solve_detailed`` refuses any solution that is not; ``track`` returns it anyway, and
        a caller counts the ticks this is False to detect a target that stays out of reach.
        """
        return (
            max(result.com_error_m, result.foot_error_m) <= self.accept_m
            and max(result.foot_error_rad, result.torso_error_rad) <= self.accept_rad
        )

    def __deepcopy__(self, memo: dict) -> WholeBodyIK:
        """A copy that solves and tracks exactly as this one would from here on.

        Everything is deep-copied (the Pinocchio model and data, the warm start, the buffers),
        then the views are made again on the copy's own storage: a numpy view deep-copies to a
        separate array, and the eigenpy maps of Pinocchio's data would keep showing this IK's
        data. A walk forked at a push (``walker.runner.Walk.fork``) relies on it.
        """
        return copy_attributes(self, memo)  # the solver and tracker make their views again


class IKSolver:
    """``WholeBodyIK.solve_detailed``'s iterations: its own Pinocchio data and the stacked
    error and Jacobian buffers. The warm start is the IK's."""

    def __init__(self, ik: WholeBodyIK) -> None:
        self.ik = ik
        model = self.model = ik.model
        self._left_id, self._right_id, self._torso_id = ik._left_id, ik._right_id, ik._torso_id
        self.data = model.createData()
        nv = model.nv
        self.jacobian = np.zeros((ik._rows, nv))
        self.error = np.zeros(ik._rows)
        self.error_blocks = self.error[:18].reshape(6, 3)  # a view: COM, L pos, L rot, ...
        ik._fill_posture_jacobian(self.jacobian)
        self.eye = np.eye(nv)

    def __deepcopy__(self, memo: dict) -> IKSolver:
        new = copy_attributes(self, memo)
        new.error_blocks = new.error[:18].reshape(6, 3)
        return new

    def evaluate(
        self, q: NDArray[np.float64], targets: IKTargets
    ) -> tuple[float, float, float, float]:
        """Fill the stacked error at ``q`` and return its four norms (see ``fill_jacobian``)."""
        model, data, jac, err = self.model, self.data, self.jacobian, self.error
        # Forward kinematics only: jacobianCenterOfMass writes every joint's column of data.J
        # (oMi.act(S)) itself, exactly as computeJointJacobians would.
        pin.forwardKinematics(model, data, q)
        jac[0:3] = pin.jacobianCenterOfMass(model, data, False)
        pin.updateFramePlacements(model, data)
        err[0:3] = targets.com_world - data.com[0]

        left = data.oMf[self._left_id]
        err[3:6] = targets.left_foot_position - left.translation
        err[6:9] = pin.log3(targets.left_foot_rotation @ left.rotation.T)

        right = data.oMf[self._right_id]
        err[9:12] = targets.right_foot_position - right.translation
        err[12:15] = pin.log3(targets.right_foot_rotation @ right.rotation.T)

        torso = data.oMf[self._torso_id]
        err[15:18] = pin.log3(targets.torso_rotation @ torso.rotation.T)
        self.ik._posture_error(q, err[18:])

        # Norms of the six 3-row blocks at once; np.linalg.norm's overhead dominates for 3-vectors.
        blocks = self.error_blocks
        c, lp, lr, rp, rr, t = np.sqrt(np.einsum("ij,ij->i", blocks, blocks)).tolist()
        return c, max(lp, rp), max(lr, rr), t

    def fill_jacobian(self) -> None:
        """The frame rows of the stacked Jacobian at the configuration ``evaluate`` last saw.

        Only a step needs them, so the evaluation that finds the targets met skips them.
        """
        model, data, jac = self.model, self.data, self.jacobian
        jac[3:9] = pin.getFrameJacobian(model, data, self._left_id, pin.LOCAL_WORLD_ALIGNED)
        jac[9:15] = pin.getFrameJacobian(model, data, self._right_id, pin.LOCAL_WORLD_ALIGNED)
        jac[15:18] = pin.getFrameJacobian(model, data, self._torso_id, pin.LOCAL_WORLD_ALIGNED)[3:]

    def solve(self, targets: IKTargets, q_init: ArrayLike | None) -> IKResult:
        """``WholeBodyIK.solve_detailed``."""
        ik = self.ik
        ik._reach.check(
            targets.left_foot_position,
            targets.left_foot_rotation,
            targets.right_foot_position,
            targets.right_foot_rotation,
        )
        q = ik._checked_q(q_init) if q_init is not None else ik._q_last.copy()
        model, jac, err, eye = self.model, self.jacobian, self.error, self.eye
        iterations = 0
        while True:
            errors = self.evaluate(q, targets)
            position_error = max(errors[0], errors[1])
            rotation_error = max(errors[2], errors[3])
            if position_error <= ik.tolerance_m and rotation_error <= ik.tolerance_rad:
                break
            if iterations >= ik.max_iterations:
                if position_error <= ik.accept_m and rotation_error <= ik.accept_rad:
                    break
                raise IKError(
                    f"IK did not reach its targets in {iterations} iterations: COM error "
                    f"{errors[0]:.4f} m, foot error {errors[1]:.4f} m / {errors[2]:.4f} rad, torso "
                    f"error {errors[3]:.4f} rad (accepting {ik.accept_m} m / "
                    f"{ik.accept_rad} rad)"
                )
            self.fill_jacobian()
            # Levenberg-Marquardt: the damping grows with the error, so far targets take short,
            # safe steps and near targets take full Newton steps.
            lam = ik.damping + ik.error_damping * float(err @ err)
            normal = jac.T @ jac
            normal += lam * eye
            # Cholesky through LAPACK directly: a third of np.linalg.solve's overhead at 18x18.
            _, dv, info = _dposv(normal, jac.T @ err)
            if info != 0:
                raise IKError(f"IK normal equations are singular (LAPACK dposv info={info})")
            q = pin.integrate(model, q, dv)
            joints = q[7:]
            joints.clip(ik._joint_lower, ik._joint_upper, out=joints)
            iterations += 1
            if not math.isfinite(float(q.sum())):
                raise IKError("IK diverged (non-finite configuration)")
        ik._q_last = q.copy()
        return IKResult(
            q=q,
            joint_positions=q[7:],
            iterations=iterations,
            com_error_m=errors[0],
            foot_error_m=errors[1],
            foot_error_rad=errors[2],
            torso_error_rad=errors[3],
        )


class IKTracker:
    """``WholeBodyIK.track``'s per-tick step: its own Pinocchio data at the warm start, the
    error, Jacobian and normal-equation buffers, and the views ``track`` writes and reads
    through. The warm start itself is the IK's (``solve_detailed`` and ``track`` share it).

    The views alias Pinocchio's own storage (eigenpy maps it without a copy), so they show the
    kinematics of whatever configuration ``data`` last saw; the tests that compare ``track``'s
    residual with separate forward kinematics would catch a stale view.
    """

    def __init__(self, ik: WholeBodyIK) -> None:
        self.ik = ik
        model = self.model = ik.model
        self._left_id, self._right_id, self._torso_id = ik._left_id, ik._right_id, ik._torso_id
        self._rows = ik._rows
        # whether the posture rows' squared norm is the kernel's (np.dot's, for fewer rows)
        self._fused = self._rows - 18 < POSTURE_DOT_ROWS
        nv = model.nv
        data = model.createData()
        self.data = data
        self.q: NDArray[np.float64] | None = None  # the q ``data`` is at
        # which columns of the joint Jacobians move the left sole, the right sole, the torso
        columns = np.zeros((3, nv), dtype=bool)
        for row, frame in enumerate((self._left_id, self._right_id, self._torso_id)):
            for joint in model.supports[model.frames[frame].parentJoint]:
                first = model.joints[joint].idx_v
                columns[row, first : first + model.joints[joint].nv] = True
        # the error, the weighted error the step solves (``yielding``), the Jacobian, the
        # normal matrix (Fortran order lets BLAS and LAPACK work in place, without the copies
        # f2py makes), the step: ``track_system``'s tables, of which this object holds views
        self.table, self.ints = track_tables(
            self._rows, ik._posture_q, ik._posture_home, columns,
            (ik._posture_weight, YIELD_WEIGHT, ik.damping, ik.error_damping,
             *ik._reach.sole_to_ankle.tolist(), ik._reach.max_separation_m),
        )  # fmt: skip
        self._fortran = fortran_ints()  # the solve's Fortran scalars (``track_addresses``)
        self._check = ik._reach.check  # bound once (a deep copy binds its own IK's)
        pin.jacobianCenterOfMass(model, data, ik._q_home, False)
        pin.updateFramePlacements(model, data)
        self.make_views()
        ik._fill_posture_jacobian(self.jacobian)

    def make_views(self) -> None:
        """The views ``track`` writes and reads through, on this object's own tables and
        Pinocchio data (made again on a deep copy, whose tables and data are new)."""
        data = self.data
        left, right, torso = (data.oMf[i] for i in (self._left_id, self._right_id, self._torso_id))
        self.views = (
            data.com[0],
            left.translation,
            left.rotation,
            right.translation,
            right.rotation,
            torso.rotation,
            data.Jcom,
            data.J,
        )
        # R^T of the soles and the torso, C-ordered views (Pinocchio's matrices are Fortran's)
        self.transposed = (left.rotation.T, right.rotation.T, torso.rotation.T)
        named = track_views(self.table, self.ints)
        self.error, self.weighted_error = named["error"], named["weighted_error"]
        self.jacobian, self.normal = named["jacobian"], named["normal"]
        self.posture_error, self.constants = self.error[18:], named["constants"]
        # R_target R^T of the soles and torso, the step, the configuration it takes to and
        # the velocity there (``velocity_over``, when ``velocity_ready``): the kernel's
        self.products, self.rhs = named["products"], named["rhs"]
        self.configuration, self.velocity = named["configuration"], named["velocity"]
        self.velocity_ready, self.velocity_dt = False, float(self.constants[VELOCITY_DT_AT])
        # ``track_system``'s arguments that never change: the tables and the addresses of
        # Pinocchio's arrays in ``data`` (which this object keeps), of the solve's scalars and
        # of the IK's joint limits
        addresses = track_addresses(
            data.com[0], left.translation, right.translation, left.rotation, right.rotation,
            torso.rotation, data.Jcom, data.J, self._fortran, self.ik._joint_lower,
            self.ik._joint_upper,
        )  # fmt: skip
        self.head = (self.table, self.ints, addresses)
        # the targets the addresses point at (``_targets``), by slot: none yet
        self._bound: list[NDArray[np.float64] | None] = [None] * TARGETS
        self._kept: list[NDArray[np.float64] | None] = [None] * TARGETS

    def __deepcopy__(self, memo: dict) -> IKTracker:
        new = copy_attributes(self, memo)
        new.make_views()
        return new

    def velocity_over(self, dt: float) -> None:
        """From the next step on, its kernel forms ``pin.difference(model, q, q_new) / dt`` (the
        warm start to the step's configuration, ``dt`` [s]) in ``velocity``; ``velocity_ready``:
        whether the last step did (not if it clamped a joint, then solved again)."""
        self.constants[VELOCITY_DT_AT] = self.velocity_dt = dt

    def kinematics(self, q: NDArray[np.float64]) -> None:
        """Joint placements, joint Jacobians (``data.J``), COM and its Jacobian, frame placements.

        ``jacobianCenterOfMass`` with ``q`` runs the forward pass and writes every joint's column
        of ``data.J`` itself, so ``getFrameJacobian`` needs nothing more.
        """
        pin.jacobianCenterOfMass(self.model, self.data, q, False)
        pin.updateFramePlacements(self.model, self.data)

    def residual(self, q: NDArray[np.float64], identity: int) -> tuple[float, ...]:
        """Fill ``error`` at ``q``, the configuration ``kinematics`` last saw, for the targets
        ``_targets`` bound (``identity``: its bits).

        Returns the COM, foot position, foot rotation and torso errors (as ``IKResult`` reports
        them) and the squared norm of the whole error, posture rows included. Errors are laid
        out as in ``IKSolver.evaluate``: world-frame position differences and
        ``log3(R_target R^T)``.
        """
        c, foot_m, foot_rad, t, total, _, _ = track_system(*self.head, q, identity, -1, ERROR_ONLY)
        if not self._fused:  # else the kernel's sum is np.dot's
            posture_error = self.posture_error
            total += float(posture_error.dot(posture_error))
        return c, foot_m, foot_rad, t, total

    def _targets(
        self, com: _F, left: _F, left_rotation: _F, right: _F, right_rotation: _F, torso: _F
    ) -> int:
        """Point the kernel's target addresses at the targets (``bind_targets``, for those not
        bound already) and return its ``identity`` bits: log3(I R^T) is log3(R^T) bit for bit,
        so an identity target (bit k set) takes no product and is not read."""
        bound = self._bound
        if com is not bound[0] or left is not bound[1] or right is not bound[2]:
            self._bind(0, com, left, right)
        identity = IDENTITY_ROTATION
        if left_rotation is identity and right_rotation is identity and torso is identity:
            return 7  # the controller's targets
        bits = 0  # unrolled: the per-tick torso target takes this path
        if left_rotation is identity:
            bits = 1
        elif left_rotation is not bound[3]:
            self._bind(3, left_rotation)
        if right_rotation is identity:
            bits |= 2
        elif right_rotation is not bound[4]:
            self._bind(4, right_rotation)
        if torso is identity:
            bits |= 4
        elif torso is not bound[5]:
            self._bind(5, torso)
        return bits

    def _bind(self, first: int, *targets: NDArray[np.float64]) -> None:
        """``bind_targets`` from slot ``first`` on; a target it had to copy stays unbound."""
        kept = bind_targets(self.head[2], first, targets)
        for k, (given, used) in enumerate(zip(targets, kept, strict=True)):
            self._bound[first + k] = given if used is given else None
            self._kept[first + k] = used

    def step(self, *targets: Any) -> IKResult:
        """``WholeBodyIK.track_arrays`` (``step_floats``' arguments, all given): one damped
        Newton step from the IK's warm start, which it becomes, as an ``IKResult``."""
        q_new, residual = self.step_floats(*targets)
        return IKResult.of_step(q_new.copy(), residual)  # its own copy (the warm start: the IK's)

    def step_floats(
        self,
        com_world: NDArray[np.float64],
        left_foot_position: NDArray[np.float64],
        left_foot_rotation: NDArray[np.float64],
        right_foot_position: NDArray[np.float64],
        right_foot_rotation: NDArray[np.float64],
        torso_rotation: NDArray[np.float64],
        yielding: int,
    ) -> tuple[NDArray[np.float64], tuple]:
        """``step`` without its ``IKResult``, for a caller that keeps its own record: the new
        configuration (the warm start itself: never written, a caller keeps that array) and the
        residual after the step, ``track_system``'s tuple (the COM, foot position, foot
        rotation and torso errors as ``IKResult`` reports them, then the squared norm)."""
        upright = (
            left_foot_rotation is IDENTITY_ROTATION and right_foot_rotation is IDENTITY_ROTATION
        )
        if not (upright and self._fused):  # else the step's kernel checks (``REACH``)
            self._check(
                left_foot_position, left_foot_rotation, right_foot_position, right_foot_rotation
            )
        q_new, identity = self._step_to(
            com_world, left_foot_position, left_foot_rotation, right_foot_position,
            right_foot_rotation, torso_rotation, yielding, STEP | REACH if upright else STEP,
        )  # fmt: skip
        if self._fused:  # ``residual``, without its frame
            residual = track_system(*self.head, q_new, identity, -1, ERROR_ONLY)
        else:
            residual = self.residual(q_new, identity)
        # Every coordinate moves a body with mass, so the COM error is finite only if the whole
        # configuration is (the targets are): this is solve_detailed's non-finite check.
        if not math.isfinite(residual[4]):
            raise IKError("IK diverged (non-finite configuration)")
        self.ik._q_last = self.q = q_new
        return q_new, residual

    def advance(
        self,
        com_world: NDArray[np.float64],
        left_foot_position: NDArray[np.float64],
        left_foot_rotation: NDArray[np.float64],
        right_foot_position: NDArray[np.float64],
        right_foot_rotation: NDArray[np.float64],
        torso_rotation: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """``step``'s configuration without its bookkeeping, for a caller that runs a whole
        sequence of targets (``walker.fullbody.preview``): the same Newton step from the warm
        start, which it becomes, but no reach check (the caller makes it), no residual after the
        step and no ``IKResult``. Returns the new warm start itself (not a copy: never written).

        Raises:
            IKError: on non-finite targets, singular normal equations or a non-finite
                configuration, as ``step`` does.
        """
        q_new, _ = self._step_to(
            com_world, left_foot_position, left_foot_rotation, right_foot_position,
            right_foot_rotation, torso_rotation, -1,
        )  # fmt: skip
        # step's non-finite check: its residual is finite exactly when the COM is, as every
        # coordinate moves a body with mass (and a sum is finite only if every term is)
        x, y, z = self.views[0].tolist()
        if not math.isfinite(x + y + z):
            raise IKError("IK diverged (non-finite configuration)")
        self.ik._q_last = self.q = q_new
        return q_new

    def _step_to(
        self,
        com_world: NDArray[np.float64],
        left_foot_position: NDArray[np.float64],
        left_foot_rotation: NDArray[np.float64],
        right_foot_position: NDArray[np.float64],
        right_foot_rotation: NDArray[np.float64],
        torso_rotation: NDArray[np.float64],
        yielding: int,
        mode: int = STEP,
    ) -> tuple[NDArray[np.float64], int]:
        """The configuration one Newton step from the warm start takes towards the targets
        (``step``'s), with ``data`` moved to it (its kinematics, which the next step's error and
        Jacobian reuse once it becomes the warm start: until then ``q`` is None), and the
        targets' identity bits (``_targets``, which bound them: for the residual after it).
        ``mode``: the fused call's (``STEP``, and ``REACH`` for ``step``'s reach check of
        upright soles, which raises ``check``'s error first)."""
        identity = self._targets(
            com_world, left_foot_position, left_foot_rotation, right_foot_position,
            right_foot_rotation, torso_rotation,
        )  # fmt: skip
        q, model, data = self.ik._q_last, self.model, self.data
        if self.q is not q:  # a solve, a reset or a failed step since the last pass
            self.kinematics(q)
            self.q = q
        if self._fused:  # the error, the system, the step and its configuration, in one call
            solved = track_system(*self.head, q, identity, yielding, mode)
            if solved[5] == OUT_OF_REACH:
                self.ik._reach.refuse(solved[0])
            squared_error, info, clipped = solved[4:]
            solved = (info, clipped)
        else:
            squared_error = self.residual(q, identity)[4]
            info, clipped, solved = 0, True, None
        if not math.isfinite(squared_error):  # the warm start is finite, so a target is not
            raise IKError("IK targets are not finite")
        if info == 0 and not clipped:  # ``_newton_step``'s configuration, without its frame
            self.velocity_ready = True
            q_new = self.configuration.copy()
        else:
            q_new = self._newton_step(q, squared_error, yielding, solved)
        pin.jacobianCenterOfMass(model, data, q_new, False)  # ``kinematics``, without its frame
        pin.updateFramePlacements(model, data)
        self.q = None  # ``data`` now holds a configuration that is not the warm start yet
        return q_new, identity

    def _newton_step(
        self,
        q: NDArray[np.float64],
        squared_error: float,
        yielding: int,
        solved: tuple[int, bool] | None = None,
    ) -> NDArray[np.float64]:
        """The configuration one damped Newton step from ``q`` takes (joints within limits),
        from the error ``residual`` left in ``error``: the step and configuration a ``STEP``
        call of ``track_system`` solved with it (``solved``: its ``info`` and whether it clamped
        a joint), or, when ``solved`` is None, those a ``SYSTEM_STEP`` call solves now on
        ``squared_error``."""
        ik = self.ik
        # solve_detailed's normal equations, built in place (the damping's diagonal, to which
        # dsyrk adds J^T J's upper triangle, all dposv reads); a ``yielding`` sole's rows weigh
        # less (Jacobian and error): the COM and the other sole come first
        if solved is None:
            self.constants[GIVEN_SQUARED_AT] = squared_error
            solved = track_system(*self.head, q, 7, yielding, SYSTEM_STEP)[5:]
        info, clipped = solved
        if info != 0:
            raise IKError(f"IK normal equations are singular (LAPACK dposv info={info})")
        self.velocity_ready = not clipped
        if not clipped:  # pin.integrate(model, q, dv), joints clamped to their limits
            return self.configuration.copy()
        # a joint the step takes past its limit stays there and the others do its part
        dv = _step_within_limits(ik, q, self.rhs, self.jacobian, self.weighted_error, squared_error)
        q_new = pin.integrate(self.model, q, dv)
        clip_joints(q_new[7:], ik._joint_lower, ik._joint_upper)
        return q_new


def advance_rows(
    tracker: IKTracker,
    com_rows: NDArray[np.float64],
    left_rows: NDArray[np.float64],
    right_rows: NDArray[np.float64],
) -> Iterator[NDArray[np.float64]]:
    """``tracker.advance`` along a sequence of upright targets (the soles' and the torso's
    rotations the identity), row by row: the COM's and the soles' positions, (n, 3) arrays
    [m] each. Yields each row's configuration after its step (the new warm start, not a copy:
    never written), the tracker's ``velocity_ready`` set for it: ``advance``'s floats and
    errors, with the layers between resolved once for the whole sequence
    (``walker.fullbody.preview``). The tracker takes no other step until the last row: its
    kernel's target addresses are the rows' until then.

    Raises:
        ValueError: if the three do not have the same number of rows of three.
    """
    n = len(com_rows)
    if not (len(left_rows) == len(right_rows) == n):
        raise ValueError(f"advance_rows: {n}, {len(left_rows)} and {len(right_rows)} rows")
    if not tracker._fused:  # the posture's sum is np.dot's: ``advance`` sums it
        identity = IDENTITY_ROTATION
        for com, left, right in zip(com_rows, left_rows, right_rows, strict=True):
            yield tracker.advance(com, left, identity, right, identity, identity)
        return
    ik, model, data, head = tracker.ik, tracker.model, tracker.data, tracker.head
    configuration, com_now = tracker.configuration, tracker.views[0]
    jacobian_com, place = pin.jacobianCenterOfMass, pin.updateFramePlacements
    # the kernel reads each row where it is and moves on to the next (``NEXT_ROW``)
    tracker._bind(0, com_rows, left_rows, right_rows)
    tracker._bound[:3] = [None] * 3  # the addresses move on: bound to no array
    for _ in range(n):
        q = ik._q_last
        if tracker.q is not q:  # a solve, a reset or a failed step since the last pass
            tracker.kinematics(q)
            tracker.q = q
        squared_error, info, clipped = track_system(*head, q, 7, -1, STEP | NEXT_ROW)[4:]
        if not math.isfinite(squared_error):  # ``_step_to``'s checks and configuration
            raise IKError("IK targets are not finite")
        if info == 0 and not clipped:
            tracker.velocity_ready = True
            q_new = configuration.copy()
        else:
            q_new = tracker._newton_step(q, squared_error, -1, (info, clipped))
        jacobian_com(model, data, q_new, False)
        place(model, data)
        tracker.q = None
        x, y, z = com_now.tolist()  # ``advance``'s non-finite check
        if not math.isfinite(x + y + z):
            raise IKError("IK diverged (non-finite configuration)")
        ik._q_last = tracker.q = q_new
        yield q_new


def _step_within_limits(
    ik: WholeBodyIK,
    q: NDArray[np.float64],
    dv: NDArray[np.float64],
    jac: NDArray[np.float64],
    error: NDArray[np.float64],
    squared_error: float,
) -> NDArray[np.float64]:
    """``track``'s step ``dv`` from ``q`` solved again with each joint it takes past one of
    ``ik``'s limits held at that limit: the other coordinates solve what is left of the error,
    the same damped normal equations on their columns (an active set, at most a few rounds,
    on ``ik``'s damping). Clipping alone would leave the others moved for a joint that did not
    move: on a biped step near the leg's reach, centimetres off a sole the leg reaches."""
    joints, lower, upper = q[7:], ik._joint_lower, ik._joint_upper
    held = np.zeros(dv.size, dtype=bool)
    step = dv.copy()
    for _ in range(len(joints)):
        after = joints + step[6:]
        low, high = after < lower - 1e-12, after > upper + 1e-12
        if not (low.any() or high.any()):
            break
        held[6:] |= low | high
        step[6:][low] = lower[low] - joints[low]
        step[6:][high] = upper[high] - joints[high]
        free = ~held
        columns = jac[:, free]
        normal = columns.T @ columns
        normal[np.diag_indices_from(normal)] += ik.damping + ik.error_damping * squared_error
        rest = error - jac[:, held] @ step[held]
        step[free] = np.linalg.solve(normal, columns.T @ rest)
    return step


def copy_attributes(obj: object, memo: dict) -> Any:
    """A new object of ``obj``'s type holding a deep copy of each of its attributes (``memo`` as
    ``copy.deepcopy`` passes it): the start of a ``__deepcopy__`` that then makes its views of
    Pinocchio's data again on the copy's own storage."""
    import copy

    new = object.__new__(type(obj))
    memo[id(obj)] = new
    for key, value in obj.__dict__.items():
        setattr(new, key, copy.deepcopy(value, memo))
    return new
