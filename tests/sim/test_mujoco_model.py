"""The simulated model: compiled once for a walk without a payload, the same bits either way."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from walker import load_scenario
from walker.sim import mujoco_model
from walker.sim.mujoco_model import (
    _add_payload,
    _ramped_servos,
    build_model,
    make_spec,
    reset_home,
    root_body,
)

SCENARIOS = ("ten_steps", "humanoid_ten_steps", "com_height_error")  # impedance, servo, payload


def _two_compiles(name: str) -> mujoco.MjModel:
    """The model as built with a compile for the home COM and another with the payload and
    the drive's servos added after it."""
    scenario = load_scenario(name)
    robot = scenario.robot_model
    spec = make_spec(robot)
    spec.option.timestep = scenario.simulation.dt
    base = spec.compile()
    root = root_body(base)
    data = mujoco.MjData(base)
    reset_home(robot, base, data)
    mujoco.mj_forward(base, data)
    payload = build_model(scenario, robot).payload_mass
    if payload > 0:
        com = data.subtree_com[root].copy()
        top = mujoco_model.PAYLOAD_HEIGHT * robot.com_height
        _add_payload(spec, base.body(root).name, data.xpos[root], com, top, payload)
    if robot.drive == "impedance":
        _ramped_servos(spec, robot)
    return spec.compile()


def _arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        value = getattr(m, name)
        if isinstance(value, np.ndarray):
            out[name] = value
    for name in dir(m.opt):
        value = getattr(m.opt, name)
        if not name.startswith("_") and isinstance(value, (np.ndarray, int, float)):
            out["opt." + name] = np.asarray(value)
    return out


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_built_model_is_the_two_compile_model_to_the_bit(name):
    scenario = load_scenario(name)
    got = _arrays(build_model(scenario, scenario.robot_model).model)
    expected = _arrays(_two_compiles(name))
    assert got.keys() == expected.keys()
    differ = [
        k
        for k in got
        if got[k].dtype != expected[k].dtype or got[k].tobytes() != expected[k].tobytes()
    ]
    assert not differ, f"model arrays that differ: {differ}"


class _CountingSpec:
    """A spec that counts its compiles (everything else is the spec's own)."""

    def __init__(self, spec: mujoco.MjSpec, counter: list[int]) -> None:
        self._spec, self._counter = spec, counter

    def __getattr__(self, name: str):
        return getattr(self._spec, name)

    def compile(self) -> mujoco.MjModel:
        self._counter[0] += 1
        return self._spec.compile()


@pytest.mark.parametrize(("name", "compiles"), [("ten_steps", 1), ("humanoid_ten_steps", 1),
                                                ("com_height_error", 2)])  # fmt: skip
def test_a_walk_compiles_its_model_once_and_twice_with_a_payload(monkeypatch, name, compiles):
    counter = [0]
    real = mujoco_model.make_spec
    monkeypatch.setattr(mujoco_model, "make_spec", lambda r: _CountingSpec(real(r), counter))
    scenario = load_scenario(name)
    built = build_model(scenario, scenario.robot_model)
    assert counter[0] == compiles
    assert (built.payload_mass > 0) == (compiles == 2)
