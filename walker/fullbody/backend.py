"""The full-body backend: a robot driven by the stabilizer, behind the runner's backend interface."""

from __future__ import annotations

import threading
from collections.abc import Callable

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
    ) -> None:
        self._robot = robot
        self._settle: _Settle | None = None  # the robot's settle, while it runs
        self.stabilizer = stabilizer
        self.name = robot.name
        self._feet = (np.asarray(left_foot, dtype=float), np.asarray(right_foot, dtype=float))
        self.reset()

    @property
    def robot(self) -> Robot:
        """The robot, settled: what reads or drives it waits for ``reset``'s settle."""
        if self._settle is not None:
            self._settle.wait()
            self._settle = None
        return self._robot

    def __getstate__(self) -> dict:
        """A copy (``Walk.fork``) or a pickle of the backend is of the settled robot."""
        self.robot  # noqa: B018 (waits for the settle)
        return self.__dict__.copy()

    def reset(self) -> None:
        """The robot stands in the plan's initial stance (soles at ``left_foot``/``right_foot``,
        COM over their midpoint, torso upright): a plan whose feet are elsewhere than the real
        ones would put the first ZMP off the real sole.

        The servos hold the stance with the torques standing needs by feed-forward where their
        own stiffness would leave a joint further from its angle than the IK accepts
        (``accept_rad``): soft servos cannot stand without it (a 34 kg humanoid on kp 75 N m /
        rad servos sags to the floor), stiff ones hold the stance by themselves."""
        kinematics = self.stabilizer.kinematics
        stance = kinematics.stance(*self._feet)
        q = stance.qpos_mujoco  # [x y z qw qx qy qz, joints]
        torques = kinematics.standing_torques(stance.q)
        sag = np.abs(torques) / np.maximum(self.stabilizer.description.joint_kp, 1e-300)
        if float(np.max(sag)) <= kinematics.ik.accept_rad:
            torques = None
        robot = self.robot  # a settle still running ends first
        self.stabilizer.reset()
        # The settle is physics alone, during which MuJoCo releases the GIL: it runs beside the
        # rest of the run's setup (the controller's planning, the momentum preview), which
        # touches neither the model nor its data.
        self._settle = _Settle(robot.reset, q[:3], q[3:7], stance.joint_positions, torques)

    def step(self, command: Command, pushes: PushSchedule) -> None:
        robot = self.robot
        joint_command = self.stabilizer.update(command, robot.sensors())
        if self.stabilizer.failure() is not None:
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
    def qpos(self) -> NDArray:
        return self.robot.qpos

    @property
    def ik_failures(self) -> int:
        return self.stabilizer.ik_failures


class _Settle(threading.Thread):
    """``reset(*args)`` on a thread of its own, started at once; ``wait`` joins it and raises
    what it raised."""

    def __init__(self, reset: Callable[..., None], *args: object) -> None:
        super().__init__(name="walker-settle", daemon=True)
        self._call = (reset, args)
        self._error: BaseException | None = None
        self.start()

    def run(self) -> None:
        reset, args = self._call
        try:
            reset(*args)
        except BaseException as error:  # raised again where the robot is next used
            self._error = error

    def wait(self) -> None:
        self.join()
        if self._error is not None:
            raise self._error
