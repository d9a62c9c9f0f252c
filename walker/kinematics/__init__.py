"""Kinematics of the robot with Pinocchio: MuJoCo/Pinocchio conventions and whole-body IK.

Nothing here imports MuJoCo; the simulation backend converts with ``conventions``.
"""

from walker.kinematics.conventions import (
    qpos_mujoco_to_pinocchio,
    qpos_pinocchio_to_mujoco,
    quaternion_wxyz_to_rotation,
    qvel_mujoco_to_pinocchio,
    qvel_pinocchio_to_mujoco,
)
from walker.kinematics.ik import (
    IDENTITY_ROTATION,
    POSTURE_WEIGHT,
    IKResult,
    IKTargets,
    WholeBodyIK,
)
from walker.kinematics.pinocchio_model import build_pinocchio_model

__all__ = [
    "IDENTITY_ROTATION",
    "POSTURE_WEIGHT",
    "IKResult",
    "IKTargets",
    "WholeBodyIK",
    "build_pinocchio_model",
    "qpos_mujoco_to_pinocchio",
    "qpos_pinocchio_to_mujoco",
    "quaternion_wxyz_to_rotation",
    "qvel_mujoco_to_pinocchio",
    "qvel_pinocchio_to_mujoco",
]
