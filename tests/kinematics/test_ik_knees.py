"""``keep_knees_bent``'s sweep of each knee: the ankle's reach at every angle is the one
``framesForwardKinematics`` and ``ndarray.dot`` give, bit for bit."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from walker.kinematics import WholeBodyIK
from walker.kinematics.ik import _ankle_reach
from walker.robot_model import load_robot_model

ANGLES = 721  # keep_knees_bent's grid


@pytest.mark.parametrize("robot", ("biped", "humanoid"))
def test_ankle_reach_is_the_frames_forward_kinematics_distance_bit_for_bit(robot):
    model = load_robot_model(robot)
    ik = WholeBodyIK(model)
    pinocchio_model, q_home = ik.model, ik.home_configuration()
    data = pinocchio_model.createData()
    for foot in model.feet:
        hip = pinocchio_model.getJointId(foot.leg_joints[0])
        ankle = pinocchio_model.getFrameId(foot.ankle_frame)
        for name in foot.knee_joints:
            coordinate = 7 + model.indices((name,))[0]
            angles = np.linspace(
                pinocchio_model.lowerPositionLimit[coordinate],
                pinocchio_model.upperPositionLimit[coordinate],
                ANGLES,
            )
            q = q_home.copy()
            expected = []
            for angle in angles:
                q[coordinate] = angle
                pin.framesForwardKinematics(pinocchio_model, data, q)
                offset = data.oMf[ankle].translation - data.oMi[hip].translation
                expected.append(float(offset.dot(offset)))
            got = _ankle_reach(pinocchio_model, data, q_home, coordinate, angles, hip, ankle)
            assert got.tobytes() == np.array(expected).tobytes()
            assert np.ptp(got) > 0.0  # the sweep moves the ankle
