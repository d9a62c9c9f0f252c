"""From a controller command to joint targets: whole-body IK on COM, feet and torso."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from functools import partial

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from walker.kinematics.ik import (
    IDENTITY_ROTATION,
    IKResult,
    IKTargets,
    WholeBodyIK,
    advance_rows,
    copy_attributes,
)
from walker.kinematics.ik_kernels import (
    correction_configuration,
    leg_limits_hit,
    measured_configuration,
)
from walker.kinematics.whole_body_kernels import contact_torques, sole_step
from walker.linalg import solve
from walker.robot_model import RobotModel

__all__ = ["CommandKinematics", "MeasuredKinematics"]

_FLAT = IDENTITY_ROTATION  # read-only; IKTargets takes it without re-checking it
# a ``CommandKinematics`` track: its configuration, its residual and whether it is accepted
_Track = tuple[NDArray[np.float64], tuple, bool]


class CommandKinematics:
    """Turns each command (COM, swing-foot and torso targets) into the joint positions.

    The COM height target is the model's own COM height at home, above its soles: the
    controller's assumed COM height is a belief about the robot, the IK holds the posture the
    model was built for.

    Args:
        robot: the robot (``walker.robot_model``).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.ik = WholeBodyIK(robot)
        home = self.ik.home_configuration()
        self.com_height = float(self.ik.center_of_mass(home)[2]) - robot.ground_offset
        # the last three tracks, earliest first, each None or (configuration, residual,
        # accepted): the configuration the IK's warm start became (never written), the step's
        # residual (``IKTracker.step_floats``), whether it is within the IK's acceptance bounds
        # (``WholeBodyIK.accepts``)
        self._tracks: tuple[_Track | None, _Track | None, _Track | None] = (None, None, None)
        self._result: tuple[_Track | None, IKResult | None] = (None, None)  # ``last``'s
        self._momentum_data = self.ik.model.createData()
        # (earlier, later, dt, velocity) of the last pairs of tracks' configurations whose
        # velocity ``_velocity`` computed or the step formed
        self._velocities: list[
            tuple[NDArray[np.float64], NDArray[np.float64], float, NDArray[np.float64]]
        ] = []
        self._start = home
        self._com = np.array([0.0, 0.0, self.com_height])
        self._tracker = self.ik._tracker
        self._step = self._tracker.step_floats  # bound once (a deep copy binds its own IK's)

    def stance(self, left_foot: NDArray[np.float64], right_foot: NDArray[np.float64]) -> IKResult:
        """Standing upright with the soles at ``left_foot``/``right_foot`` and the COM over their
        midpoint; the result becomes the warm start that ``reset`` returns to."""
        mid = 0.5 * (left_foot + right_foot)
        targets = IKTargets(
            com_world=np.array([mid[0], mid[1], self.com_height]),
            left_foot_position=left_foot,
            left_foot_rotation=_FLAT,
            right_foot_position=right_foot,
            right_foot_rotation=_FLAT,
            torso_rotation=_FLAT,
        )
        result = self.ik.solve_detailed(targets, self.ik.home_configuration())
        self._start = result.q.copy()
        return result

    def standing_torques(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The joint torques [N m] that hold configuration ``q`` (Pinocchio order) standing on
        both soles at rest: gravity against the least-norm pair of sole wrenches that carry the
        floating base, ``tau = g(q) - J^T f`` (inverse dynamics with the contact wrenches)."""
        model, data = self.ik.model, self._momentum_data
        gravity = pin.computeGeneralizedGravity(model, data, q).copy()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        ids = (self.ik._left_id, self.ik._right_id)
        jacobian = np.vstack(
            [pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED) for i in ids]
        )
        wrenches = np.linalg.lstsq(jacobian[:, :6].T, gravity[:6], rcond=None)[0]
        return (gravity - jacobian.T @ wrenches)[6:]

    @property
    def start_configuration(self) -> NDArray[np.float64]:
        """The configuration ``reset`` returns to (the last ``stance``, else ``home``)."""
        return self._start

    def reset(self) -> None:
        self.ik.reset(self._start)
        self._tracks = (None, None, None)
        self._velocities = []

    @property
    def last(self) -> IKResult | None:
        """The last ``track``'s result (None before one since ``reset``), made when asked for:
        the per-tick callers read its floats through ``converged`` and the momenta."""
        track = self._tracks[2]
        made, result = self._result
        if track is None or made is track:
            return result if track is not None else None
        result = IKResult.of_step(track[0].copy(), track[1])  # its own copy
        self._result = (track, result)
        return result

    def acceleration(self, dt: float) -> NDArray[np.float64] | None:
        """The commanded motion's acceleration (nv: the base's, in its own frame, and the
        joints') over the last three tracks, ``dt`` [s] apart; None until three have run."""
        earlier, before, last = self._tracks
        if last is None or before is None or earlier is None:
            return None
        if not (earlier[2] and before[2] and last[2]):
            return None
        v_before = self._velocity(earlier[0], before[0], dt)
        v_last = self._velocity(before[0], last[0], dt)
        return (v_last - v_before) / dt

    def angular_momentum(self, dt: float) -> NDArray[np.float64] | None:
        """The centroidal angular momentum [N m s] (world axes, about the COM) of the commanded
        motion: the whole body at the last ``track``'s configuration, moving as it did from the
        one before it over ``dt`` [s]. None until two tracks have run since ``reset``."""
        _, before, last = self._tracks
        if last is None or before is None:
            return None
        q = last[0]
        v = self._velocity(before[0], q, dt)
        hg = pin.computeCentroidalMomentum(self.ik.model, self._momentum_data, q, v)
        return hg.angular.copy()

    def momentum_between(
        self, earlier: NDArray[np.float64], later: NDArray[np.float64], dt: float
    ) -> list[float]:
        """``angular_momentum``'s three floats [N m s] for configurations ``earlier`` and
        ``later`` (Pinocchio order) ``dt`` [s] apart, without its bookkeeping (the preview's)."""
        model = self.ik.model
        v = pin.difference(model, earlier, later)
        v /= dt
        return pin.computeCentroidalMomentum(model, self._momentum_data, later, v).angular.tolist()

    def plan_stepper(self, dt: float) -> Callable[..., list[float] | None]:
        """``advance`` then ``momentum_between`` of the configurations it reached at the row
        before and at this one, ``dt`` [s] apart, as one function of a row's targets (``advance``'s
        arguments), for a run along a whole plan (``walker.fullbody.preview``): the same floats,
        with the layers between resolved once and the velocity the step's kernel forms (the IK
        forms it from here on, ``IKTracker.velocity_over``). The function returns the angular
        momentum [N m s], or None at its first row (no row before it)."""
        model, data, com_world = self.ik.model, self._momentum_data, self._com
        tracker = self.ik._tracker  # the row's step: its warm start is the row before's
        tracker.velocity_over(dt)
        advance, momentum_between = tracker.advance, self.momentum_between
        centroidal = pin.computeCentroidalMomentum
        before: list[NDArray[np.float64] | None] = [None]  # the last row's configuration

        def row(
            com: Sequence[float],
            left_foot: NDArray[np.float64],
            right_foot: NDArray[np.float64],
            torso_rotation: NDArray[np.float64],
            left_foot_rotation: NDArray[np.float64],
            right_foot_rotation: NDArray[np.float64],
        ) -> list[float] | None:
            com_world[0] = com[0]
            com_world[1] = com[1]
            q = advance(
                com_world, left_foot, left_foot_rotation, right_foot, right_foot_rotation,
                torso_rotation,
            )  # fmt: skip
            earlier = before[0]
            before[0] = q
            if earlier is None:
                return None
            if tracker.velocity_ready:  # pin.difference(model, earlier, q) / dt
                return centroidal(model, data, q, tracker.velocity).angular.tolist()
            return momentum_between(earlier, q, dt)

        return row

    def plan_momenta(
        self,
        com_rows: NDArray[np.float64],
        left_rows: NDArray[np.float64],
        right_rows: NDArray[np.float64],
        dt: float,
    ) -> Iterator[list[float] | None]:
        """``plan_stepper``'s function along rows of upright targets (the soles and the torso
        upright, ``dt`` [s] apart): the COM's x and y (n, 2) [m] (at the model's COM height, as
        ``track`` takes it) and the soles' positions (n, 3) [m]; one angular momentum
        [N m s] (or None, at the first row) yielded a row: the same floats, with the layers
        between resolved once for the whole sequence (``walker.kinematics.ik.advance_rows``)."""
        model, data = self.ik.model, self._momentum_data
        tracker = self._tracker  # the row's step: its warm start is the row before's
        tracker.velocity_over(dt)
        centroidal, velocity = pin.computeCentroidalMomentum, tracker.velocity
        angular = data.hg.angular  # a view of the momentum ``centroidal`` writes in ``data``
        com = np.empty((len(com_rows), 3))
        com[:, :2] = com_rows[:, :2]
        com[:, 2] = self._com[2]
        earlier = None  # the last row's configuration
        for q in advance_rows(tracker, com, left_rows, right_rows):
            if earlier is None:
                momentum = None
            elif tracker.velocity_ready:  # pin.difference(model, earlier, q) / dt
                centroidal(model, data, q, velocity)
                momentum = angular.tolist()
            else:
                momentum = self.momentum_between(earlier, q, dt)
            earlier = q
            yield momentum

    def _velocity(
        self, earlier: NDArray[np.float64], later: NDArray[np.float64], dt: float
    ) -> NDArray[np.float64]:
        """The velocity (nv) that moves configuration ``earlier`` (a track's) to ``later`` in
        ``dt`` [s]: computed once per pair of tracks, as ``acceleration`` and
        ``angular_momentum`` read the same pair in a tick and ``acceleration`` the last tick's
        pair again (read-only)."""
        for pair in self._velocities:
            if pair[0] is earlier and pair[1] is later and pair[2] == dt:
                return pair[3]
        v = pin.difference(self.ik.model, earlier, later)
        v /= dt  # in place: the same quotients, no second array
        if dt != self._tracker.velocity_dt:  # the IK's next steps form their pair's velocity
            self._tracker.velocity_over(dt)
        # the last three pairs: this tick's, the last tick's, and one of another ``dt``
        self._velocities = [(earlier, later, dt, v), *self._velocities[:2]]
        return v

    def track(
        self,
        com: NDArray[np.float64],
        left_foot: NDArray[np.float64],
        right_foot: NDArray[np.float64],
        torso_rotation: NDArray[np.float64] = _FLAT,
        left_foot_rotation: NDArray[np.float64] = _FLAT,
        right_foot_rotation: NDArray[np.float64] = _FLAT,
        yielding: int = -1,
    ) -> NDArray[np.float64]:
        """One warm-started IK iteration toward the COM (x, y at the model's COM height), the
        soles (flat unless given their orientation, sole to world) and the torso orientation:
        the joint positions [rad] it reaches (a view of the IK's new warm start: read, never
        written).

        At the control rate the targets move little between ticks, so one Newton step keeps the
        solution within tens of micrometres of the exact one (``WholeBodyIK.track``);
        ``converged`` says whether the residual is within the IK's acceptance bounds.
        """
        com_world = self._com
        com_world[0] = com[0]
        com_world[1] = com[1]
        ik = self.ik
        warm = ik._q_last
        q, residual = self._step(  # ``WholeBodyIK.track_arrays``, without its ``IKResult``
            com_world, left_foot, left_foot_rotation, right_foot, right_foot_rotation,
            torso_rotation, yielding,
        )  # fmt: skip
        # ``WholeBodyIK.accepts`` on the residual's floats (max(a, b): a unless b is larger)
        c, foot_m, foot_rad, torso = residual[0], residual[1], residual[2], residual[3]
        accepted = (foot_m if foot_m > c else c) <= ik.accept_m and (
            torso if torso > foot_rad else foot_rad
        ) <= ik.accept_rad
        _, before, last = self._tracks
        self._tracks = (before, last, (q, residual, accepted))
        tracker = self._tracker
        if tracker.velocity_ready and last is not None and warm is last[0]:
            # the step's velocity from its warm start, the last track's configuration, to this
            # one's: ``_velocity``'s pin.difference over the same dt, bit for bit
            pair = (warm, q, tracker.velocity_dt, tracker.velocity.copy())
            self._velocities = [pair, *self._velocities[:2]]
        return q[7:]

    def advance(
        self,
        com: NDArray[np.float64],
        left_foot: NDArray[np.float64],
        right_foot: NDArray[np.float64],
        torso_rotation: NDArray[np.float64],
        left_foot_rotation: NDArray[np.float64],
        right_foot_rotation: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """``track``'s Newton step (``yielding`` -1) without its bookkeeping, for a run along a
        whole plan (``walker.fullbody.preview``): no reach check (``WholeBodyIK``'s ``FootReach``
        is the caller's to make), no residual, no ``IKResult`` and neither ``last`` nor
        ``converged`` updated. Returns the configuration (Pinocchio order; the IK's warm start,
        read-only)."""
        com_world = self._com
        com_world[0] = com[0]
        com_world[1] = com[1]
        return self.ik.advance(
            com_world, left_foot, left_foot_rotation, right_foot, right_foot_rotation,
            torso_rotation,
        )  # fmt: skip

    @property
    def converged(self) -> bool:
        """Whether the last ``track`` met the IK's acceptance bounds."""
        last = self._tracks[2]
        return last is not None and last[2]

    def residual_text(self) -> str:
        """The last solve's residual, for a failure reason."""
        r = self.last
        if r is None:
            return "no IK solution"
        return (
            f"IK targets out of reach: COM error {r.com_error_m:.4f} m, foot error "
            f"{r.foot_error_m:.4f} m / {r.foot_error_rad:.4f} rad"
        )


class MeasuredKinematics:
    """Forward kinematics of the measured robot: where the soles, ankles and ankle axes are.

    The stabilizer knows the robot only from its sensors: the estimated base pose and the joint
    encoders give, through the model, each sole's pose and each ankle joint's point and axis, which
    turn a desired centre of pressure into ankle torques.

    Args:
        ik: the whole-body IK whose Pinocchio model (built from the robot's MJCF) is used.
        sole_frames: the sole sites, (left, right).
        ankle_frames: the ankle sites, (left, right).
        ankle_joints: per foot, the names of the joints between shank and foot.
    """

    def __init__(
        self,
        ik: WholeBodyIK,
        sole_frames: tuple[str, str],
        ankle_frames: tuple[str, str],
        ankle_joints: tuple[tuple[str, ...], tuple[str, ...]],
    ) -> None:
        self._model = ik.model
        self._data = self._model.createData()
        model = self._model
        self._sole_ids = [model.getFrameId(f) for f in sole_frames]
        self._ankle_ids = [model.getFrameId(f) for f in ankle_frames]
        self._joint_ids = [[model.getJointId(n) for n in names] for names in ankle_joints]
        # each ankle joint's axis in its own frame, from its Jacobian column at home
        q = ik.home_configuration()
        pin.computeJointJacobians(model, self._data, q)
        self._axes_local = [
            [
                pin.getJointJacobian(model, self._data, j, pin.LOCAL)[3:, model.joints[j].idx_v]
                for j in ids
            ]
            for ids in self._joint_ids
        ]
        # an axis that is a coordinate axis of its joint's frame is a column of the joint's
        # world rotation (the product with a unit vector, without the product)
        self._axis_columns = [
            [_unit_axis(axis) for axis in axes] for axes in self._axes_local
        ]  # fmt: skip
        # each ankle joint's velocity column; with every ankle axis a coordinate axis of its
        # joint's frame, the joint Jacobians' angular rows there are the world axes (Pinocchio
        # forms a revolute joint's column as its world rotation's column: the same floats), so
        # ``update`` computes them (``computeJointJacobians``: the same placements as
        # ``forwardKinematics``) and ``axis_table`` is that matrix; else a table of its own
        self._ankle_columns = [[model.joints[j].idx_v for j in ids] for ids in self._joint_ids]
        self._axes_in_jacobian = all(
            column is not None for columns in self._axis_columns for column in columns
        )
        self._axis_table = np.zeros((6, model.nv), order="F")
        self._q = q.copy()
        self._data_dynamics = self._model.createData()
        self._v0 = np.zeros(self._model.nv)
        self._a = np.zeros(self._model.nv)
        self._dynamics = _ContactDynamicsBuffers(self._model.nv)
        self._ankle_axes = [np.zeros((len(ids), 3)) for ids in self._joint_ids]
        # the sole correction's own data and buffers, on this object's measured configuration
        self.correction = SoleCorrection(model, self._q, self._sole_ids)
        self._make_views()

    def _make_views(self) -> None:
        """Views of each ankle joint's world rotation in the measured kinematics' Pinocchio data
        (eigenpy maps its storage without a copy; made again on a deep copy, whose data is new):
        reading them costs a tenth of ``data.oMi[j].rotation``."""
        oMi = self._data.oMi
        self._joint_jacobians = self._data.J  # a view, (6, nv) Fortran order
        self._joint_rotations = [[oMi[j].rotation for j in ids] for ids in self._joint_ids]
        # each sole's and ankle's placement in the measured data, as views
        oMf = self._data.oMf
        self._sole_poses = [(oMf[i].translation, oMf[i].rotation) for i in self._sole_ids]
        self._ankle_points = [oMf[i].translation for i in self._ankle_ids]
        # per ankle joint, where its world axis comes from: a view of its rotation's column
        # (a coordinate axis, ``_axis_columns``) with no local axis, or the rotation and the axis
        self._axis_sources = [
            [
                (rotation[:, column], None) if column is not None else (rotation, axis)
                for rotation, axis, column in zip(rotations, axes, columns, strict=True)
            ]
            for rotations, axes, columns in zip(
                self._joint_rotations, self._axes_local, self._axis_columns, strict=True
            )
        ]

    def __deepcopy__(self, memo: dict) -> MeasuredKinematics:
        """A copy on its own Pinocchio data, its views made on that data (a walk forked at a
        push, ``walker.runner.Walk.fork``, relies on it)."""
        new = copy_attributes(self, memo)
        new._make_views()
        return new

    def update(
        self,
        base_position: NDArray[np.float64],
        base_rotation: NDArray[np.float64],
        joints: NDArray[np.float64],
    ) -> None:
        """Forward kinematics at the measured configuration."""
        q = self._q
        # [position, pin.Quaternion(base_rotation).coeffs(), joints], bit for bit
        measured_configuration(q, base_position, base_rotation, joints)
        if self._axes_in_jacobian:  # the placements and the joint Jacobians (see __init__)
            pin.computeJointJacobians(self._model, self._data, q)
        else:
            pin.forwardKinematics(self._model, self._data, q)

    def gravity(self) -> NDArray[np.float64]:
        """The joint torques that hold the measured configuration against gravity with the base
        fixed [N m], joint order (each leg's entries: what its servos carry of the leg below)."""
        return pin.computeGeneralizedGravity(self._model, self._data, self._q)[6:]

    def gravity_and_inertia(self, joint_acceleration: NDArray[np.float64]) -> NDArray[np.float64]:
        """``gravity()`` plus the joint torques that give the joints ``joint_acceleration``
        [rad/s^2] from rest with the base fixed [N m]: ``g(q) + M(q) qdd`` (Pinocchio's RNEA)."""
        a = self._a
        a[6:] = joint_acceleration
        return pin.rnea(self._model, self._data, self._q, self._v0, a)[6:]

    def contact_inverse_dynamics(
        self,
        acceleration: NDArray[np.float64],
        feet: list[int],
        wrenches: list[NDArray[np.float64]],
    ) -> NDArray[np.float64]:
        """The joint torques [N m] of the commanded motion ``acceleration`` (nv: the base's and
        the joints', from rest) at the measured configuration, with the soles of ``feet`` on the
        floor carrying ``wrenches`` as near as the base's motion allows: the six base rows of
        ``M a + g = S^T tau + J^T f`` fix the sum of the wrenches, so the planned ones are
        corrected by the least-norm change that makes them carry the base as commanded (a swing
        leg's yaw reaction, say, then rests on the stance sole's friction, not on the hips), and
        ``tau = M_j a + g_j - (J^T f)_j``."""
        model, data, q, buffers = self._model, self._data_dynamics, self._q, self._dynamics
        upper = pin.crba(model, data, q)  # the upper triangle
        gravity = pin.computeGeneralizedGravity(model, data, q)
        k = len(feet)
        first = second = buffers.unused_jacobian
        first_wrench = second_wrench = buffers.unused_wrench
        if k:
            first, first_wrench = self.sole_jacobian(feet[0]), wrenches[0]
            if k == 2:
                second, second_wrench = self.sole_jacobian(feet[1]), wrenches[1]
        info = contact_torques(
            upper, buffers.mass, acceleration, gravity, buffers.generalized, first, second,
            first_wrench, second_wrench, *buffers.solve_arrays[k],
        )  # fmt: skip
        if info != 0:
            raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")
        return buffers.generalized[6:]

    def leg_calls(self) -> tuple[Callable[[], NDArray[np.float64]], ...]:
        """The Pinocchio calls of ``gravity``, ``gravity_and_inertia`` and ``sole_jacobian``
        bound to their arguments, for a caller that makes them each tick without the methods:
        ``gravity()[6:]`` is ``gravity()``'s, ``inertia()[6:]`` is ``gravity_and_inertia``'s
        for the acceleration ``joint_acceleration`` holds, ``left()`` and ``right()`` are
        ``sole_jacobian(0)`` and ``sole_jacobian(1)``. On this object's data: a copy's calls
        are the copy's ``leg_calls``."""
        model, data, q = self._model, self._data, self._q
        left, right = (
            partial(pin.computeFrameJacobian, model, data, q, i, pin.LOCAL_WORLD_ALIGNED)
            for i in self._sole_ids
        )
        gravity = partial(pin.computeGeneralizedGravity, model, data, q)
        return gravity, partial(pin.rnea, model, data, q, self._v0, self._a), left, right

    def frames_call(self) -> Callable[[], None]:
        """``place_frames``' Pinocchio call bound to its arguments (its views: ``frame_views``),
        for a caller that places the frames each tick without the method; on this object's
        data (a copy's is the copy's ``frames_call``)."""
        return partial(pin.updateFramePlacements, self._model, self._data)

    @property
    def joint_acceleration(self) -> NDArray[np.float64]:
        """The joints' part of the acceleration ``gravity_and_inertia`` and ``leg_calls``' RNEA
        give the joints [rad/s^2] (a view, written in place)."""
        return self._a[6:]

    @property
    def axes_in_jacobian(self) -> bool:
        """Whether ``axis_table`` is the measured joint Jacobians themselves (one view until a
        copy), rather than a table it fills each call."""
        return self._axes_in_jacobian

    def sole_jacobian(self, foot: int) -> NDArray[np.float64]:
        """The sole frame's Jacobian at the measured configuration, (6, nv): rows the linear then
        angular velocity in world-aligned axes at the sole centre; ``J.T @ [F; M]`` is the
        generalized force of a ground wrench ``F, M`` (world frame, about the sole centre)."""
        return pin.computeFrameJacobian(
            self._model, self._data, self._q, self._sole_ids[foot], pin.LOCAL_WORLD_ALIGNED
        )

    @property
    def sole_correction(self) -> Callable[..., NDArray[np.float64]]:
        """``SoleCorrection.sole_correction`` of this object's ``correction``: a sole's damped
        Gauss-Newton step toward a world target on the measured base pose."""
        return self.correction.sole_correction

    def sole(self, foot: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World position [m] and rotation of foot ``foot``'s sole (0 left, 1 right)."""
        pin.updateFramePlacement(self._model, self._data, self._sole_ids[foot])
        translation, rotation = self._sole_poses[foot]
        return translation.copy(), rotation.copy()

    def place_frames(
        self,
    ) -> tuple[list[tuple[NDArray[np.float64], NDArray[np.float64]]], list[NDArray[np.float64]]]:
        """Every frame placed at the measured configuration, in one pass: the soles' (world
        position [m], rotation) and the ankle points [m] (0 left, 1 right) as views of the
        measured kinematics' data, valid until the next ``update`` (``sole`` and ``ankle`` copy
        or place one frame at a time)."""
        pin.updateFramePlacements(self._model, self._data)
        return self.frame_views()

    def frame_views(
        self,
    ) -> tuple[list[tuple[NDArray[np.float64], NDArray[np.float64]]], list[NDArray[np.float64]]]:
        """``place_frames``' views without placing the frames: the arrays Pinocchio writes the
        soles' and ankles' placements into (the same objects until a deep copy)."""
        return self._sole_poses, self._ankle_points

    def ankle(self, foot: int) -> NDArray[np.float64]:
        """World position of the ankle point [m]: a view of the measured kinematics' data, valid
        until the next ``update``."""
        pin.updateFramePlacement(self._model, self._data, self._ankle_ids[foot])
        return self._ankle_points[foot]

    @property
    def ankle_columns(self) -> list[list[int]]:
        """Per foot (0 left, 1 right), each ankle joint's velocity column (its index in nv)."""
        return [list(columns) for columns in self._ankle_columns]

    def axis_table(self) -> NDArray[np.float64]:
        """The ankle joints' world axes at the measured configuration as a (6, nv) Fortran-ordered
        matrix: rows 3 to 5 of each ankle joint's column (``ankle_columns``) its axis, the rows
        of ``ankle_axes`` (the other entries are not these axes). The measured joint Jacobians
        themselves when every ankle axis is a coordinate axis of its joint (valid until the
        next ``update``), else an array of this object's, rewritten by the next call."""
        if self._axes_in_jacobian:
            return self._joint_jacobians
        table = self._axis_table
        for foot, columns in enumerate(self._ankle_columns):
            table[3:, columns] = self.ankle_axes(foot).T
        return table

    def ankle_axes(self, foot: int) -> NDArray[np.float64]:
        """World axes of the ankle joints, (joint, 3): an array of this object's, rewritten by the
        next call for the same foot."""
        axes = self._ankle_axes[foot]
        for j, (source, axis) in enumerate(self._axis_sources[foot]):
            axes[j] = source if axis is None else source.dot(axis)
        return axes


class SoleCorrection:
    """A sole moved toward a world target by the leg's joints, on the measured base pose: one
    damped Gauss-Newton step on the sole's 6-D error (``sole_correction``; ``leg_correction``
    for the legs ``bind_legs`` holds), on Pinocchio data of its own.

    Args:
        model: the Pinocchio model.
        measured: the measured configuration (nq), an array the caller updates: the base pose
            the correction starts from.
        sole_ids: the sole frames' ids, (left, right).
    """

    def __init__(
        self, model: pin.Model, measured: NDArray[np.float64], sole_ids: list[int]
    ) -> None:
        self._model, self._q, self._sole_ids = model, measured, sole_ids
        self._data_correction = model.createData()
        self._q_correction = measured.copy()
        # sole_correction's 6-D error and, per number of leg joints, its Jacobian (Fortran
        # order, as the column selection of Pinocchio's Jacobian is: BLAS forms J^T J from it
        # the same way)
        self._error = np.zeros(6)
        self._leg_jacobians = {
            n: np.zeros((6, n), order="F") for n in range(1, model.nv - 5)
        }  # fmt: skip
        # and ``sole_step``'s normal matrix (Fortran order, LAPACK's), step, pivots and held
        # joints; empty bounds for a correction without limits
        legs = self._leg_jacobians
        self._normals = {n: np.zeros((n, n), order="F") for n in legs}
        self._steps = {n: np.zeros(n) for n in legs}
        self._pivots = {n: np.zeros(n, dtype=np.int32) for n in legs}
        self._held = {n: np.zeros(n, dtype=bool) for n in legs}
        self._no_limits = (np.zeros(0), np.zeros(0))
        self._legs: tuple | None = None  # ``bind_legs``' arguments
        self._make_views()

    def _make_views(self) -> None:
        """Views of the correction's Pinocchio data (made again on a deep copy, whose data is
        new), and ``leg_correction``'s arguments on them."""
        # each sole's placement in the correction's data, as (translation, rotation) views
        oMf = self._data_correction.oMf
        self._correction_poses = [(oMf[i].translation, oMf[i].rotation) for i in self._sole_ids]
        self._joints_correction = self._q_correction[7:]  # a view of the correction's joints
        # and each sole's R^T, a C-ordered view (Pinocchio's matrices are Fortran's)
        self._correction_transposed = [oMf[i].rotation.T for i in self._sole_ids]
        self._bind_legs()

    def __deepcopy__(self, memo: dict) -> SoleCorrection:
        """A copy on its own Pinocchio data, its views made on that data."""
        new = copy_attributes(self, memo)
        new._make_views()
        return new

    def bind_legs(self, legs, limits, offsets, steps) -> None:
        """Hold ``leg_correction``'s arguments, per foot (0 left, 1 right): its leg's joints
        (indices into the joint order), their lower and upper limits [rad] (a pair of arrays),
        the leg's offsets [rad] (``sole_correction``'s ``leg_joints`` offsets) and the array
        the step goes to (its ``out``): arrays the caller keeps, bound again after a copy."""
        self._legs = (legs, limits, offsets, steps)
        self._bind_legs()

    def _bind_legs(self) -> None:
        """``leg_correction``'s argument tuples, on this object's arrays and views."""
        if self._legs is None:
            return
        legs, limits, offsets, steps = self._legs
        self._leg_arguments = []
        for foot, leg in enumerate(legs):
            n = len(leg)
            translation, now = self._correction_poses[foot]
            tail = (
                leg, self._leg_jacobians[n], self._normals[n], steps[foot], self._pivots[n],
                1e-3**2, self._joints_correction, *limits[foot], self._held[n],
            )  # fmt: skip
            head = (leg, offsets[foot], translation, self._correction_transposed[foot], now)
            self._leg_arguments.append((*head, self._sole_ids[foot], tail))

    def leg_correction(
        self,
        foot: int,
        joints: NDArray[np.float64],
        q: NDArray[np.float64],
        position: NDArray[np.float64],
        rotation: NDArray[np.float64],
    ) -> None:
        """``sole_correction(foot, joints, leg, position, rotation, limits=limits,
        leg_joints=(q, offsets), out=step)`` with the leg, its limits, offsets and step array
        that ``bind_legs`` holds for ``foot``: the same floats into the step array, in fewer
        Python steps. A step that meets a limit (or a singular system) is made by
        ``sole_correction`` itself, from the start."""
        leg, offsets, translation, transposed, now, frame, tail = self._leg_arguments[foot]
        q_correction = self._q_correction
        correction_configuration(q_correction, self._q, joints, leg, q, offsets, True)
        full = pin.computeFrameJacobian(
            self._model, self._data_correction, q_correction, frame, pin.LOCAL_WORLD_ALIGNED
        )
        if rotation is not IDENTITY_ROTATION:  # log3(I R^T) is log3(R^T) bit for bit
            transposed = rotation @ now.T
        if sole_step(self._error, position, translation, transposed, full, *tail) != 0:
            legs, limits, _, steps = self._legs
            self.sole_correction(
                foot, joints, leg, position, rotation, limits=limits[foot],
                leg_joints=(q, offsets), out=steps[foot],
            )  # fmt: skip

    def sole_correction(
        self,
        foot: int,
        joints: NDArray[np.float64],
        leg: NDArray[np.intp],
        position: NDArray[np.float64],
        rotation: NDArray[np.float64],
        damping: float = 1e-3,
        limits: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        leg_joints: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """The change of the ``leg`` joints (indices into the joint order) that moves foot
        ``foot``'s sole from where ``joints`` put it, on the measured base pose of the last
        ``update``, to ``position`` and ``rotation`` (world): one damped Gauss-Newton step on the
        sole's 6-D error, its own Pinocchio data (the measured kinematics are left untouched).
        With ``leg_joints`` ``(base, offsets)``, the leg's own joints are ``base[leg] + offsets``
        (``offsets`` in the order of ``leg``) and the others ``joints``'.

        With ``limits`` (the leg joints' lower and upper bounds), a joint the step would take
        past one is held and the others make the step (an active set, as ``WholeBodyIK.track``
        does): a correction that moved a held knee would leave the rest of the leg moved for a
        knee that does not move, and the sole off its target.

        Returns the change [rad], a new array, or ``out`` (contiguous, ``len(leg)``) with it."""
        model, data, q = self._model, self._data_correction, self._q_correction
        if leg_joints is None:
            correction_configuration(q, self._q, joints, leg, joints, joints, False)
        else:
            correction_configuration(q, self._q, joints, leg, *leg_joints, True)
        joints = self._joints_correction  # q[7:], the joints the step starts from
        frame = self._sole_ids[foot]
        # one kinematics pass: the frame Jacobian at q also places the frame (data.oMf)
        full = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        translation, now = self._correction_poses[foot]
        # log3(I R^T) is log3(R^T) bit for bit: no product for an upright target
        upright = rotation is IDENTITY_ROTATION
        n = len(leg)
        error, jac, held = self._error, self._leg_jacobians[n], self._held[n]
        bounds = self._no_limits if limits is None else limits
        step = self._steps[n] if out is None else out
        status = sole_step(
            error, position, translation,
            self._correction_transposed[foot] if upright else rotation @ now.T, full, leg, jac,
            self._normals[n], step, self._pivots[n], damping**2, joints, *bounds, held,
        )  # fmt: skip
        if status < 0:
            raise np.linalg.LinAlgError("Singular matrix")
        if status == 0:
            return step.copy() if out is None else out
        # a joint the step takes past its limit (``held``): the others make the step
        for round_ in range(n):
            if round_ and not leg_limits_hit(joints, leg, step, limits[0], limits[1], held):
                break
            free = ~held
            step = np.zeros(n)
            if free.any():
                columns = jac[:, free]
                sub = columns.T @ columns
                sub.ravel()[:: int(free.sum()) + 1] += damping**2
                step[free] = solve(sub, columns.T @ error)
        if out is not None:
            out[:] = step
            return out
        return step


def _unit_axis(axis: NDArray[np.float64]) -> int | None:
    """The index of the coordinate axis ``axis`` is exactly, or None."""
    nonzero = np.flatnonzero(axis)
    if nonzero.size == 1 and axis[nonzero[0]] == 1.0:
        return int(nonzero[0])
    return None


class _ContactDynamicsBuffers:
    """``contact_inverse_dynamics``'s arrays, for ``nv`` velocities and up to two soles."""

    def __init__(self, nv: int) -> None:
        self.mass = np.zeros((nv, nv))  # the full inertia matrix, C order
        self.generalized = np.zeros(nv)  # M a + g, then less J^T f
        self.reaction = np.zeros(nv)  # J^T f
        # per number of soles k: the stacked Jacobian (6 k, nv) C-ordered as np.vstack makes
        # it, the wrenches (6 k), the (6, 6 k) base block (C-ordered, as numpy's product copies
        # it, and Fortran-ordered for LAPACK), dgelsd's right-hand side and answer (6 k) and
        # np.linalg.lstsq's default rcond for the base block
        self.stacked = [np.zeros((6 * k, nv)) for k in range(3)]
        self.planned = [np.zeros(6 * k) for k in range(3)]
        self.base = [np.zeros((6, 6 * k)) for k in range(3)]
        self.factor = [np.zeros((6, 6 * k), order="F") for k in range(3)]
        self.work = [np.zeros(max(6, 6 * k)) for k in range(3)]
        self.rcond = [np.finfo(np.float64).eps * max(6, 6 * k) for k in range(3)]
        self.singular = np.zeros(6)  # dgelsd's singular values
        self.rank = np.zeros(1, dtype=np.int32)  # and the base block's rank
        # the arguments of an absent sole, never read (C-ordered, as Pinocchio's Jacobians:
        # one compiled signature)
        self.unused_jacobian = np.zeros((6, nv))
        self.unused_wrench = np.zeros(6)
        # per k, contact_torques' arguments after the wrenches, in its order
        self.solve_arrays = [
            (
                self.stacked[k], self.planned[k], self.base[k], self.factor[k], self.work[k],
                self.singular, self.rank, self.rcond[k], self.reaction,
            )
            for k in range(3)
        ]  # fmt: skip
