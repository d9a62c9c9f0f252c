"""Checks made before a full-body run: a new enough MuJoCo, and one model as both libraries see it.

The controller and the IK plan with Pinocchio's idea of the robot (its robot file) while MuJoCo
simulates the file walker was given (a scene may include the robot). If the two disagree on total
mass or COM, every number a run reports is wrong in a way no test of the controller would notice,
so ``walker`` refuses to start instead.
"""

from __future__ import annotations

import functools
import re
from typing import TYPE_CHECKING

from walker.errors import BackendUnavailableError, ModelError

if TYPE_CHECKING:
    from walker.robot_model import RobotModel

__all__ = [
    "MIN_MUJOCO_VERSION",
    "MASS_TOLERANCE_KG",
    "COM_TOLERANCE_M",
    "parse_version",
    "check_mujoco_version",
    "check_model_consistency",
    "check_full_body",
]

MIN_MUJOCO_VERSION = (4, 0, 1)
MASS_TOLERANCE_KG = 1e-6
COM_TOLERANCE_M = 1e-6


def parse_version(text: str) -> tuple[int, ...]:
    """``"4.0.1"`` -> ``(4, 0, 1)``; a suffix such as ``rc1`` or ``.dev0`` ends the release part.

    Raises:
        BackendUnavailableError: if ``text`` does not start with a number.
    """
    release = re.match(r"\s*v?(\d+(?:\.\d+)*)", text)
    if release is None:
        raise BackendUnavailableError(f"cannot read the MuJoCo version {text!r}")
    return tuple(int(part) for part in release.group(1).split("."))


def check_mujoco_version(version: str, minimum: tuple[int, ...] = MIN_MUJOCO_VERSION) -> None:
    """Refuse a MuJoCo older than ``minimum``.

    A pre-release of the minimum itself (``4.0.1rc1``) counts as that release: its release part
    is compared, as the suffix is not parsed.

    Raises:
        BackendUnavailableError: naming the installed and the required version.
    """
    found = parse_version(version)
    width = max(len(found), len(minimum))

    def pad(v: tuple[int, ...]) -> tuple[int, ...]:
        return v + (0,) * (width - len(v))

    if pad(found) < pad(minimum):
        need = ".".join(str(v) for v in minimum)
        raise BackendUnavailableError(
            f"mujoco {version} is installed; the full-body backend needs mujoco >= {need} "
            f"(pip install 'mujoco>={need}')"
        )


@functools.cache
def check_model_consistency(robot: RobotModel) -> None:
    """Refuse a model whose total mass or home COM differ between MuJoCo and Pinocchio.

    Cached per process and per robot: a process checks once (~60 ms, mostly reading the two
    models).

    Raises:
        ModelError: naming the files and what differs, beyond MASS_TOLERANCE_KG /
            COM_TOLERANCE_M.
    """
    import numpy as np
    import pinocchio as pin

    from walker.kinematics.conventions import qpos_mujoco_to_pinocchio
    from walker.kinematics.pinocchio_model import build_pinocchio_model
    from walker.sim.probe import MujocoProbe

    probe = MujocoProbe(robot, robot.timestep)
    pin_model = build_pinocchio_model(robot)
    probe.set_state(robot.home_qpos, None)
    mass_mujoco = probe.base_mass
    com_mujoco = probe.com.copy()
    q = qpos_mujoco_to_pinocchio(np.array(robot.home_qpos))
    pin_data = pin_model.createData()
    com_pinocchio = pin.centerOfMass(pin_model, pin_data, q)
    mass_pinocchio = float(pin_data.mass[0])

    what = f"{robot.path} (MuJoCo) and {robot.pinocchio_path} (Pinocchio) disagree on"
    if abs(mass_mujoco - mass_pinocchio) > MASS_TOLERANCE_KG:
        raise ModelError(
            f"{what} the total mass: {mass_mujoco:.6f} kg vs {mass_pinocchio:.6f} kg "
            f"(tolerance {MASS_TOLERANCE_KG:g} kg); give mesh geoms an explicit <inertial> or "
            f'mass="0" (Pinocchio computes no mesh inertia)'
        )
    gap = float(np.max(np.abs(com_mujoco - com_pinocchio)))
    if gap > COM_TOLERANCE_M:
        raise ModelError(
            f"{what} the home COM: {np.round(com_mujoco, 6).tolist()} m vs "
            f"{np.round(com_pinocchio, 6).tolist()} m (tolerance {COM_TOLERANCE_M:g} m)"
        )


def check_full_body(robot: RobotModel | None = None) -> None:
    """Both checks for a robot (default: the bundled biped): what ``walker run`` does first."""
    from walker.robot_model import load_robot_model
    from walker.sim.probe import mujoco_version

    check_mujoco_version(mujoco_version())
    check_model_consistency(robot if robot is not None else load_robot_model())
