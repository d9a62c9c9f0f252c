"""Pinocchio's model of a robot: built from the robot's own MJCF, with walker's sole and ankle frames.

Pinocchio parses the robot file (``RobotModel.pinocchio_path``: the file a scene includes, as its
MJCF parser does not follow ``<include>``). walker then adds, on each foot's joint, a frame at the
sole (``Foot.sole_frame``: the sole frame of ``walker.robot_model``) and one at the ankle point
(``Foot.ankle_frame``), so no site of a particular robot is needed. MuJoCo gets the same frames as
sites (``walker.robot_model.make_spec``), so the two agree on them to the last bit.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from walker.errors import ModelError
from walker.robot_model import RobotModel

__all__ = ["build_pinocchio_model"]

# The MJCF parser bounds the free-flyer coordinates by +-1.01, which would keep the base below
# 1.01 m. Translation gets a generous box, the quaternion its true bound.
_BASE_TRANSLATION_LIMIT_M = 100.0


def build_pinocchio_model(robot: RobotModel) -> pin.Model:
    """Pinocchio's model of ``robot``: its free flyer and hinges in the model's joint order, the
    free flyer's limits opened, and walker's sole and ankle frames on each foot.

    Raises:
        ModelError: Pinocchio cannot parse the file, or its joints differ from MuJoCo's.
    """
    path = robot.pinocchio_path
    try:
        model = pin.buildModelFromMJCF(path)
    except Exception as exc:  # the parser raises plain RuntimeError/ValueError
        raise ModelError(f"{path}: Pinocchio cannot build a model from this MJCF: {exc}") from None
    names = tuple(model.names[2:])
    if model.nq != 7 + len(robot.joints) or names != robot.joint_names:
        raise ModelError(
            f"{path}: Pinocchio reads the joints {', '.join(names)} (nq {model.nq}), MuJoCo "
            f"{', '.join(robot.joint_names)} (nq {7 + len(robot.joints)}): they must agree"
        )
    model.lowerPositionLimit[:3] = -_BASE_TRANSLATION_LIMIT_M
    model.upperPositionLimit[:3] = _BASE_TRANSLATION_LIMIT_M
    model.lowerPositionLimit[3:7] = -1.0
    model.upperPositionLimit[3:7] = 1.0
    for foot in robot.feet:
        if not model.existFrame(foot.body, pin.BODY):
            raise ModelError(f"{path}: Pinocchio has no body '{foot.body}'")
        body = model.frames[model.getFrameId(foot.body, pin.BODY)]
        rotation = np.array(foot.sole_rotation)
        for name, position in (
            (foot.sole_frame, foot.sole_position),
            (foot.ankle_frame, foot.ankle_position),
        ):
            placement = body.placement * pin.SE3(rotation, np.array(position))
            model.addFrame(
                pin.Frame(name, body.parentJoint, model.getFrameId(foot.body, pin.BODY),
                          placement, pin.FrameType.OP_FRAME)
            )  # fmt: skip
    if not model.existFrame(robot.base_body, pin.BODY):
        raise ModelError(f"{path}: Pinocchio has no body '{robot.base_body}'")
    return model
