"""The full-body layers: the robot interface, the stabilizer, and the backend that joins them.

Nothing here imports MuJoCo: ``walker.sim.mujoco_backend.MujocoRobot`` is one robot.
"""

from walker.fullbody.backend import FullBodyBackend
from walker.fullbody.robot import (
    FootDescription,
    JointCommand,
    Robot,
    RobotDescription,
    SensorReadings,
)
from walker.fullbody.stabilizer import Stabilizer, StabilizerGains

__all__ = [
    "FootDescription",
    "FullBodyBackend",
    "JointCommand",
    "Robot",
    "RobotDescription",
    "SensorReadings",
    "Stabilizer",
    "StabilizerGains",
]
