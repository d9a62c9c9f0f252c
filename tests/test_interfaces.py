"""The per-tick records built without their dataclass's ``__init__`` (``frozen_from``): every
field, the instance frozen, as the dataclass builds them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import walker
from walker.interfaces import SensorReadings, TrueState, frozen_from


def _same_as_the_dataclass_s(record) -> None:
    cls = type(record)
    fields = {f.name: getattr(record, f.name) for f in dataclasses.fields(cls)}
    assert list(vars(record)) == list(fields)  # every field, no other, in field order
    again = cls(**fields)
    for name, value in fields.items():
        np.testing.assert_array_equal(getattr(again, name), value, err_msg=name)
    with pytest.raises(dataclasses.FrozenInstanceError):
        record.time = 1.0


def test_a_record_from_its_dict_is_the_dataclass_s_own_and_frozen():
    state = frozen_from(TrueState, {f.name: 0.5 for f in dataclasses.fields(TrueState)})
    _same_as_the_dataclass_s(state)


def test_the_full_body_s_command_sensors_and_state_are_the_dataclasses_own():
    from walker.control import Command, Measurement, WalkingController
    from walker.sim.mujoco_backend import MujocoRobot

    scenario = walker.load_scenario("ten_steps")
    ctrl = WalkingController(scenario, compiled=True)  # ``walker.control.tick``'s Command
    command = ctrl.update(0, Measurement(np.zeros(2), np.zeros(2)))
    assert isinstance(command, Command)
    robot = MujocoRobot(scenario)
    robot.reset()
    sensors = robot.sensors()
    assert isinstance(sensors, SensorReadings)
    for record in (command, sensors, robot.truth()):
        _same_as_the_dataclass_s(record)
