"""The full-body backend's setup: the robot's settle runs on a thread of its own beside the rest
of a run's setup, and nothing that uses the robot sees it unsettled."""

import copy
import pickle

import numpy as np
import pytest

from walker import load_scenario
from walker.runner import make_full_body

SHORT = ["gait.steps=2"]


def _settled_in_line(backend) -> np.ndarray:
    """The robot's state after the settle, done again on this thread from the same stance."""
    robot = copy.deepcopy(backend.robot)
    kinematics = backend.stabilizer.kinematics
    stance = kinematics.stance(*backend._feet)
    q = stance.qpos_mujoco
    torques = kinematics.standing_torques(stance.q)
    sag = np.abs(torques) / np.maximum(backend.stabilizer.description.joint_kp, 1e-300)
    if float(np.max(sag)) <= kinematics.ik.accept_rad:
        torques = None
    robot.reset(q[:3], q[3:7], stance.joint_positions, torques)
    return np.concatenate([robot.data.qpos, robot.data.qvel])


@pytest.mark.parametrize("name", ["ten_steps", "humanoid_ten_steps"])
def test_the_settled_robot_is_the_one_a_settle_in_line_makes_bit_for_bit(name):
    backend = make_full_body(load_scenario(name, SHORT))
    settled = np.concatenate([backend.robot.data.qpos, backend.robot.data.qvel])
    assert backend._settle is None  # reading the robot waited for the settle
    assert settled.tobytes() == _settled_in_line(backend).tobytes()


def test_a_copy_or_a_pickle_of_a_settling_backend_is_of_the_settled_robot():
    backend = make_full_body(load_scenario("ten_steps", SHORT))
    copied = copy.deepcopy(backend)  # may still be settling: the copy waits for it
    assert backend._settle is None and copied._settle is None
    assert copied.measure().com.tobytes() == backend.measure().com.tobytes()
    again = make_full_body(load_scenario("ten_steps", SHORT))
    restored = pickle.loads(pickle.dumps(again))
    assert restored.measure().com.tobytes() == backend.measure().com.tobytes()


def test_an_error_in_the_settle_is_raised_where_the_robot_is_next_used():
    backend = make_full_body(load_scenario("ten_steps", SHORT))
    backend.robot  # noqa: B018 (settled)

    def fails(*args):
        raise RuntimeError("the settle failed")

    backend._robot.reset = fails
    backend.reset()
    with pytest.raises(RuntimeError, match="the settle failed"):
        backend.measure()
