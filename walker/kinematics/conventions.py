"""Conversions between MuJoCo and Pinocchio configurations and velocities of a floating-base robot.

This is the one place where the two conventions meet. Both models are built from the same MJCF
file, so joint order agrees; only the free joint (the first 7 coordinates / 6 velocities) differs:

- Configuration: MuJoCo stores the free joint as ``[x y z qw qx qy qz]``, Pinocchio as
  ``[x y z qx qy qz qw]``. The hinge coordinates that follow are identical.
- Velocity: MuJoCo's free-joint ``qvel`` is ``[linear in world, angular in body]``, Pinocchio's
  is ``[linear in body, angular in body]``, so
  ``v_pin[:3] = R.T @ v_mj[:3]`` with ``R`` the base orientation (body to world).

Everything here is pure numpy; no MuJoCo or Pinocchio import.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "FREE_JOINT_NQ",
    "FREE_JOINT_NV",
    "qpos_mujoco_to_pinocchio",
    "qpos_pinocchio_to_mujoco",
    "qvel_mujoco_to_pinocchio",
    "qvel_pinocchio_to_mujoco",
    "quaternion_wxyz_to_rotation",
]

FREE_JOINT_NQ = 7
FREE_JOINT_NV = 6


def _as_vector(x: ArrayLike, min_size: int, name: str) -> NDArray[np.float64]:
    arr = np.array(x, dtype=np.float64)  # copy: callers' arrays are never modified
    if arr.ndim != 1 or arr.size < min_size:
        raise ValueError(
            f"{name} must be a 1-D array of at least {min_size} values, got {arr.shape}"
        )
    return arr


def quaternion_wxyz_to_rotation(quat_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix (body to world) of a quaternion in MuJoCo order ``[w x y z]``.

    The quaternion is normalised first, as MuJoCo does when it integrates a free joint.
    """
    w, x, y, z = _as_vector(quat_wxyz, 4, "quat_wxyz")[:4]
    n = np.sqrt(w * w + x * x + y * y + z * z)
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"quaternion {quat_wxyz!r} cannot be normalised")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def qpos_mujoco_to_pinocchio(qpos: ArrayLike) -> NDArray[np.float64]:
    """Pinocchio configuration ``q`` from MuJoCo ``qpos`` (free joint first).

    Args:
        qpos: ``[x y z qw qx qy qz, joints...]``  # [m, -, rad]

    Returns:
        ``[x y z qx qy qz qw, joints...]``, a new array.
    """
    q = _as_vector(qpos, FREE_JOINT_NQ, "qpos")
    q[3:7] = q[[4, 5, 6, 3]]
    return q


def qpos_pinocchio_to_mujoco(q: ArrayLike) -> NDArray[np.float64]:
    """MuJoCo ``qpos`` from a Pinocchio configuration ``q`` (free flyer first).

    Args:
        q: ``[x y z qx qy qz qw, joints...]``  # [m, -, rad]

    Returns:
        ``[x y z qw qx qy qz, joints...]``, a new array.
    """
    qpos = _as_vector(q, FREE_JOINT_NQ, "q")
    qpos[3:7] = qpos[[6, 3, 4, 5]]
    return qpos


def qvel_mujoco_to_pinocchio(qvel: ArrayLike, qpos: ArrayLike) -> NDArray[np.float64]:
    """Pinocchio velocity ``v`` from MuJoCo ``qvel``; ``qpos`` (MuJoCo order) gives the rotation.

    Args:
        qvel: ``[world linear (3), body angular (3), joints...]``  # [m/s, rad/s]
        qpos: MuJoCo configuration, only its quaternion ``qpos[3:7]`` is used.

    Returns:
        ``[body linear (3), body angular (3), joints...]``, a new array.
    """
    v = _as_vector(qvel, FREE_JOINT_NV, "qvel")
    rotation = quaternion_wxyz_to_rotation(_as_vector(qpos, FREE_JOINT_NQ, "qpos")[3:7])
    v[:3] = rotation.T @ v[:3]
    return v


def qvel_pinocchio_to_mujoco(v: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """MuJoCo ``qvel`` from Pinocchio velocity ``v``; ``q`` (Pinocchio order) gives the rotation.

    Args:
        v: ``[body linear (3), body angular (3), joints...]``  # [m/s, rad/s]
        q: Pinocchio configuration, only its quaternion ``q[3:7]`` (``[x y z w]``) is used.

    Returns:
        ``[world linear (3), body angular (3), joints...]``, a new array.
    """
    qvel = _as_vector(v, FREE_JOINT_NV, "v")
    quat_xyzw = _as_vector(q, FREE_JOINT_NQ, "q")[3:7]
    rotation = quaternion_wxyz_to_rotation(quat_xyzw[[3, 0, 1, 2]])
    qvel[:3] = rotation @ qvel[:3]
    return qvel
