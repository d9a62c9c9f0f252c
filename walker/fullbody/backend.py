"""The full-body backend: a robot driven by the stabilizer, behind the runner's backend interface."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from walker.control import Command
from walker.fullbody.stabilizer import Stabilizer
from walker.interfaces import PushSchedule, Robot, TrueState
from walker.planning import Plan

__all__ = ["FullBodyBackend"]


class FullBodyBackend:
    """reset / step / measure: each step reads the sensors, runs the stabilizer and advances
    the robot one control period under its command."""

    def __init__(
        self,
        robot: Robot,
        stabilizer: Stabilizer,
        left_foot: NDArray[np.float64],
        right_foot: NDArray[np.float64],
        settle_later: bool = False,
    ) -> None:
        """The backend on ``robot``, standing (``reset``); ``settle_later``: the robot's settle
        runs on a second thread (a ``MujocoRobot``'s ``reset(background=True)``) and
        ``settled`` must come before anything else reads or steps the backend."""
        self.robot = robot
        self.stabilizer = stabilizer
        self.name = robot.name
        self._feet = (np.asarray(left_foot, dtype=float), np.asarray(right_foot, dtype=float))
        self.reset(settle_later)

    def reset(self, settle_later: bool = False) -> None:
        """The robot stands in the plan's initial stance (soles at ``left_foot``/``right_foot``,
        COM over their midpoint, torso upright): a plan whose feet are elsewhere than the real
        ones would put the first ZMP off the real sole.

        The servos hold the stance with the torques standing needs by feed-forward where their
        own stiffness would leave a joint further from its angle than the IK accepts
        (``accept_rad``): soft servos cannot stand without it (a 34 kg humanoid on kp 75 N m /
        rad servos sags to the floor), stiff ones hold the stance by themselves.

        ``settle_later``: the robot's settle runs on a second thread, ``settled`` finishes it."""
        kinematics = self.stabilizer.kinematics
        stance = kinematics.stance(*self._feet)
        q = stance.qpos_mujoco  # [x y z qw qx qy qz, joints]
        torques = kinematics.standing_torques(stance.q)
        sag = np.abs(torques) / np.maximum(self.stabilizer.description.joint_kp, 1e-300)
        if float(np.max(sag)) <= kinematics.ik.accept_rad:
            torques = None
        if settle_later:
            self.robot.reset(q[:3], q[3:7], stance.joint_positions, torques, background=True)
        else:
            self.robot.reset(q[:3], q[3:7], stance.joint_positions, torques)
        self.stabilizer.reset()

    def settled(self) -> None:
        """Wait for a settle left to a second thread (``reset(settle_later=True)``) and finish
        the robot's reset; nothing to do otherwise."""
        settled = getattr(self.robot, "settled", None)
        if settled is not None:
            settled()

    def step(self, command: Command, pushes: PushSchedule) -> None:
        robot, stabilizer = self.robot, self.stabilizer
        joint_command = stabilizer.update(command, robot.sensors())
        if stabilizer.failure() is not None:
            return
        robot.apply(joint_command)
        robot.advance(pushes)

    def predicted_zmp_offsets(self, plan: Plan) -> NDArray[np.float64]:
        """The ZMP offset the plan's motion will make (``walker.fullbody.preview``)."""
        from walker.fullbody.preview import predicted_zmp_offsets

        return predicted_zmp_offsets(self.stabilizer, plan)

    def measure(self) -> TrueState:
        return self.robot.truth()

    def expected_zmp_offset(self) -> NDArray[np.float64]:
        return self.stabilizer.expected_zmp_offset

    def foot_forces(self) -> NDArray[np.float64]:
        return self.robot.foot_forces()

    def failure(self) -> tuple[str, str] | None:
        return self.stabilizer.failure() or self.robot.failure()

    @property
    def packed_truth(self) -> bool:
        """Whether ``measure``'s arrays are views of one block, ``TrueState``'s fields packed
        in order (``walker.interfaces.true_state_of``): the robot's ``packed_truth``."""
        return getattr(self.robot, "packed_truth", False)

    @property
    def qpos(self) -> NDArray:
        return self.robot.qpos

    @property
    def qpos_view(self) -> NDArray | None:
        """The robot's ``qpos_view`` (a live view of its configuration: read it, never keep it),
        or None for a robot that lends none (``qpos`` copies)."""
        return getattr(self.robot, "qpos_view", None)

    @property
    def ik_failures(self) -> int:
        return self.stabilizer.ik_failures
