"""Kinematics of the biped with Pinocchio: MuJoCo/Pinocchio conventions and whole-body IK.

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
    DEFAULT_MODEL_PATH,
    IDENTITY_ROTATION,
    JOINT_NAMES,
    IKResult,
    IKTargets,
    WholeBodyIK,
    read_keyframe_qpos,
)

__all__ = [
    "DEFAULT_MODEL_PATH",
    "IDENTITY_ROTATION",
    "JOINT_NAMES",
    "IKResult",
    "IKTargets",
    "WholeBodyIK",
    "qpos_mujoco_to_pinocchio",
    "qpos_pinocchio_to_mujoco",
    "quaternion_wxyz_to_rotation",
    "qvel_mujoco_to_pinocchio",
    "qvel_pinocchio_to_mujoco",
    "read_keyframe_qpos",
]
