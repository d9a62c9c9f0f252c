"""The momentum preview's lean run along the plan takes the stabilizer's own per-tick steps:
the offsets it predicts are those of ``CommandKinematics.track`` then ``angular_momentum`` and
``MomentumOffset.update`` on every row, bit for bit."""

import copy
import itertools

import numpy as np
import pytest

from walker import load_scenario
from walker.fullbody import preview
from walker.fullbody.stabilizer import MomentumOffset, yaw_rotation
from walker.kinematics import IDENTITY_ROTATION
from walker.runner import Walk


def _tracked_offsets(stabilizer, plan) -> np.ndarray:
    """The prediction as the stabilizer's tick forms it: ``track`` (reach check, residual,
    ``IKResult``), ``angular_momentum`` and ``MomentumOffset.update`` on every row."""
    kinematics = copy.deepcopy(stabilizer.kinematics)
    kinematics.reset()
    dt, n = stabilizer.dt, plan.zmp.shape[0]
    offsets = MomentumOffset(stabilizer.description.mass, dt)
    com_ahead = itertools.chain(plan.com[1:n], plan.com[n - 1 : n])
    rows = zip(com_ahead, plan.left_foot[:n], plan.right_foot[:n], strict=True)
    out = np.zeros((n, 2))
    torso = left = right = IDENTITY_ROTATION
    for k, (com, left_foot, right_foot) in enumerate(rows):
        if stabilizer.heading_tracking:
            left = yaw_rotation(float(plan.left_yaw[k]))
            right = yaw_rotation(float(plan.right_yaw[k]))
            torso = yaw_rotation(float(plan.base_yaw[k]))
        kinematics.track(com, left_foot, right_foot, torso, left, right)
        offset = offsets.update(kinematics.angular_momentum(dt))
        if offset is not None:
            out[k] = offset
    return out


@pytest.mark.parametrize("scenario", ["ten_steps", "turn_in_place_90", "humanoid_ten_steps"])
def test_the_lean_preview_predicts_the_tracked_offsets_bit_for_bit(scenario):
    walk = Walk(load_scenario(scenario, ["gait.steps=2"]), "mujoco")
    stabilizer, plan = walk._sim.stabilizer, walk._ctrl.nominal_plan
    lean = preview._predict(stabilizer, plan)
    tracked = _tracked_offsets(stabilizer, plan)
    assert np.abs(tracked).max() > 0.0  # the walk moves: the comparison is not of zeros
    assert lean.tobytes() == tracked.tobytes()


def test_the_preview_refuses_a_plan_out_of_reach_as_track_would():
    """Row by row a sole target far out of reach is refused by the reach check with the same
    message; the lean run checks all the upright rows at once and raises at the same row."""
    from walker.errors import IKError

    walk = Walk(load_scenario("ten_steps", ["gait.steps=2"]), "mujoco")
    stabilizer, plan = walk._sim.stabilizer, walk._ctrl.nominal_plan
    far = copy.deepcopy(plan)
    far.left_foot[400:, 1] += 5.0  # the legs reach about 2 m apart
    with pytest.raises(IKError) as lean:
        preview._predict(stabilizer, far)
    with pytest.raises(IKError) as tracked:
        _tracked_offsets(stabilizer, far)
    assert "out of reach" in str(lean.value)
    assert str(lean.value) == str(tracked.value)


def test_momentum_offset_update_floats_is_update_on_the_arrays_floats():
    rng = np.random.default_rng(3)
    arrays, floats = MomentumOffset(30.0, 0.005), MomentumOffset(30.0, 0.005)
    for k in range(12):
        momentum = None if k == 4 else rng.normal(size=3)
        expected = arrays.update(momentum)
        got = floats.update(None) if momentum is None else floats.update_floats(momentum.tolist())
        assert expected == got
