"""From a controller command to joint targets: whole-body IK on COM, feet and torso."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from walker.control import Command
from walker.kinematics.ik import IDENTITY_ROTATION, IKResult, IKTargets, WholeBodyIK

__all__ = ["CommandKinematics"]

_FLAT = IDENTITY_ROTATION  # read-only; IKTargets takes it without re-checking it


class CommandKinematics:
    """Turns each command (COM, swing-foot and torso targets) into the 12 joint positions.

    The COM height target is the model's own COM height at ``home``: the controller's assumed COM
    height is a belief about the robot, the IK holds the posture the model was built for.

    Args:
        robot_path: the robot MJCF Pinocchio reads.
    """

    def __init__(self, robot_path: str | Path) -> None:
        self.ik = WholeBodyIK(robot_path)
        home = self.ik.home_configuration()
        self.com_height = float(self.ik.center_of_mass(home)[2])
        self.last: IKResult | None = None
        self._start = home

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

    def reset(self) -> None:
        self.ik.reset(self._start)

    def solve(
        self,
        command: Command,
        left_foot: NDArray[np.float64] | None = None,
        right_foot: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Joint positions [rad] (WholeBodyIK.joint_names order); raises IKError if unreachable.

        ``left_foot``/``right_foot`` replace the command's sole targets, e.g. with where a stance
        foot really is, so that the COM is placed relative to the real support.
        """
        com = command.com_desired
        targets = IKTargets(
            com_world=np.array([com[0], com[1], self.com_height]),
            left_foot_position=command.left_foot if left_foot is None else left_foot,
            left_foot_rotation=_FLAT,
            right_foot_position=command.right_foot if right_foot is None else right_foot,
            right_foot_rotation=_FLAT,
            torso_rotation=_FLAT,
        )
        self.last = self.ik.solve_detailed(targets)
        return self.last.joint_positions
