"""MuJoCo's view of a robot at a given state, for the checks that compare it with Pinocchio's.

``walker.guards`` (before a full-body run) and ``walker.model_check`` (``walker model``) ask
MuJoCo, through this module, for the robot's mass, COM, COM velocity and frames, at home or at a
random in-range state: they never import ``mujoco`` themselves.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from walker.sim.mujoco_model import compile_robot

if TYPE_CHECKING:
    from walker.robot_model import RobotModel

__all__ = ["MujocoProbe", "mujoco_version"]

_BASE_POSITION_SPREAD_M = 0.5
_BASE_VELOCITY_SPREAD = 1.0  # [m/s] and [rad/s]
_JOINT_VELOCITY_SPREAD_RADPS = 3.0
_UNLIMITED_SPREAD_RAD = math.pi  # a joint without a range is drawn within +-pi


def mujoco_version() -> str:
    """The installed MuJoCo's version string."""
    return mujoco.__version__


class MujocoProbe:
    """The robot compiled as walker simulates it (``compile_robot``), at the timestep ``dt``
    [s], and one state of it."""

    def __init__(self, robot: RobotModel, dt: float) -> None:
        self.model = compile_robot(robot, dt)
        self.data = mujoco.MjData(self.model)
        self.base = self.model.body(robot.base_body).id
        self.root = int(self.model.body_rootid[self.base])

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def total_mass(self) -> float:
        """The robot's mass [kg]: everything from its root body down."""
        return float(self.model.body_subtreemass[self.root])

    @property
    def base_mass(self) -> float:
        """The mass below the base body [kg]."""
        return float(self.model.body_subtreemass[self.base])

    def bodies(self) -> list[dict[str, float | str]]:
        """The robot's bodies (below the world) and their masses [kg]."""
        m = self.model
        return [
            {"name": m.body(i).name, "mass_kg": float(m.body_mass[i])}
            for i in range(1, m.nbody)
            if int(m.body_rootid[i]) == self.root
        ]

    def set_state(self, qpos: NDArray[np.float64], qvel: NDArray[np.float64] | None) -> None:
        """Put the robot at ``qpos`` (moving at ``qvel``, if given) and compute its kinematics
        (and, with ``qvel``, the subtree velocities)."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        if qvel is not None:
            d.qvel[:] = qvel
        mujoco.mj_forward(m, d)
        if qvel is not None:
            mujoco.mj_subtreeVel(m, d)

    @property
    def com(self) -> NDArray[np.float64]:
        """The COM of the base's subtree at the state set [m], (3,) (a view)."""
        return self.data.subtree_com[self.base]

    @property
    def com_velocity(self) -> NDArray[np.float64]:
        """Its velocity [m/s], (3,) (a view)."""
        return self.data.subtree_linvel[self.base]

    def frame(self, name: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A site's world position [m] and rotation (3, 3) at the state set."""
        site = self.data.site(name)
        return site.xpos, site.xmat.reshape(3, 3)

    def random_state(
        self, rng: np.random.Generator, home_qpos: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A random in-range (qpos, qvel): base pose around home, hinges uniform in range."""
        model = self.model
        qpos = home_qpos.copy()
        qpos[:3] += rng.uniform(-_BASE_POSITION_SPREAD_M, _BASE_POSITION_SPREAD_M, 3)
        quat = rng.normal(size=4)
        qpos[3:7] = quat / np.linalg.norm(quat)
        hinges = range(1, model.njnt)
        lower = np.array([model.jnt_range[j, 0] if model.jnt_limited[j] else -_UNLIMITED_SPREAD_RAD
                          for j in hinges])  # fmt: skip
        upper = np.array([model.jnt_range[j, 1] if model.jnt_limited[j] else _UNLIMITED_SPREAD_RAD
                          for j in hinges])  # fmt: skip
        qpos[7:] = rng.uniform(lower, upper)
        qvel = np.concatenate(
            [
                rng.uniform(-_BASE_VELOCITY_SPREAD, _BASE_VELOCITY_SPREAD, 6),
                rng.uniform(
                    -_JOINT_VELOCITY_SPREAD_RADPS, _JOINT_VELOCITY_SPREAD_RADPS, model.nv - 6
                ),
            ]
        )
        return qpos, qvel
