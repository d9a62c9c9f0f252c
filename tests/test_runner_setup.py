"""The walk's setup: the full body's stance, settled on a second thread while the controller is
built and the momentum preview computed, makes the backend a sequential construction makes; the
model's errors come first."""

from __future__ import annotations

import numpy as np
import pytest

from walker import load_scenario
from walker.errors import ModelError
from walker.runner import Walk, make_backend


def test_a_walk_settles_its_stance_beside_the_controller_as_a_sequential_backend_does_to_the_bit():
    scenario = load_scenario("ten_steps")
    sim = make_backend("mujoco", scenario, settle_later=True)
    assert sim.robot._settling is not None  # the stance settles on a second thread ...
    sim.settled()
    assert sim.robot._settling is None  # ... until settled() has waited for it
    alone = make_backend("mujoco", scenario)
    np.testing.assert_array_equal(sim.robot.data.qpos, alone.robot.data.qpos)
    np.testing.assert_array_equal(sim.robot.data.qvel, alone.robot.data.qvel)
    assert sim.robot._tick_floats.tobytes() == alone.robot._tick_floats.tobytes()
    walk = Walk(scenario, "mujoco")  # the settle waited for inside the walk's construction
    assert walk._sim.robot._settling is None
    assert walk._sim.robot._tick_floats.tobytes() == alone.robot._tick_floats.tobytes()


def test_a_model_error_is_raised_from_the_walk_before_the_controllers():
    scenario = load_scenario("ten_steps", ["robot.mass=50"])
    with pytest.raises(ModelError, match="robot.mass"):
        Walk(scenario, "mujoco")


def test_a_settle_in_the_background_ends_in_the_state_of_one_in_the_foreground():
    from walker.sim.mujoco_backend import MujocoRobot

    scenario = load_scenario("ten_steps")
    here, there = MujocoRobot(scenario), MujocoRobot(scenario)
    here.reset()
    there.reset(background=True)
    there.settled()
    there.settled()  # a second call has nothing left to do
    assert here.data.qpos.tobytes() == there.data.qpos.tobytes()
    assert here.data.qvel.tobytes() == there.data.qvel.tobytes()
    assert here._tick_floats.tobytes() == there._tick_floats.tobytes()
    assert here.data.time == there.data.time == 0.0
