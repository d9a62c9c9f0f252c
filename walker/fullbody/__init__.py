"""The full-body layers: the stabilizer, and the backend that joins it to a robot.

The robot interface they drive (``Robot``, ``RobotDescription``, ``SensorReadings``,
``JointCommand``) lives in ``walker.interfaces``. Nothing here imports MuJoCo or ``walker.sim``:
``walker.sim.mujoco_backend.MujocoRobot`` is one robot.
"""

from walker.fullbody.backend import FullBodyBackend
from walker.fullbody.stabilizer import Stabilizer, StabilizerGains

__all__ = ["FullBodyBackend", "Stabilizer", "StabilizerGains"]
