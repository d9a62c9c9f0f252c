"""The momentum preview on the full body: the offset predicted from the plan is the one the
robot makes, and planning for it keeps a fast gait's ZMP on its soles."""

import numpy as np
import pytest

from walker import load_scenario
from walker.envelope import meets_criteria
from walker.runner import Walk, run

pytestmark = pytest.mark.slow

# a fast gait that misses the criteria without the preview (its sagittal DCM runs ahead of the
# plan after every lift-off and the ZMP demand is outside the support polygon a fifth of the time)
FAST = [
    "gait.steps=12",
    "gait.step_length=0.28",
    "gait.step_lateral=-0.04",
    "gait.step_width=0.16",
    "gait.step_duration=0.63",
    "gait.double_support_duration=0.24",
    "gait.swing_height=0.03",
]
WALKING = slice(200, None)  # from the first step on (the first second stands)


def test_the_predicted_offset_is_the_one_the_robot_makes():
    """Predicted from the plan before the walk, compared with MuJoCo's own angular momentum of
    the walk (no preview): the sagittal offset, 0.1 m RMS on this gait, has the same size and a
    correlation above 0.85."""
    walk = Walk(load_scenario("ten_steps", [*FAST, "controller.momentum_preview=0"]), "mujoco")
    predicted = walk._sim.predicted_zmp_offsets(walk._ctrl.nominal_plan)
    measured = walk.finish().log["zmp_offset"]
    n = min(len(predicted), len(measured))
    p, m = predicted[:n][WALKING, 0], measured[:n][WALKING, 0]
    assert 0.08 < m.std() < 0.12
    assert np.corrcoef(p, m)[0, 1] > 0.85
    assert 0.8 < p.std() / m.std() < 1.25


def test_planning_for_the_offset_keeps_a_fast_gaits_zmp_on_its_soles():
    on = run(load_scenario("ten_steps", [*FAST, "controller.momentum_preview=1"]), "mujoco")
    off = run(load_scenario("ten_steps", [*FAST, "controller.momentum_preview=0"]), "mujoco")
    assert meets_criteria(on.summary) and not meets_criteria(off.summary)
    assert on.log["demand_outside_support"].mean() < 0.01
    assert off.log["demand_outside_support"].mean() > 0.1
    rms_on, rms_off = on.summary["rms_dcm_error_m"]["x"], off.summary["rms_dcm_error_m"]["x"]
    assert rms_on < 0.5 * rms_off
    # the DCM it tracks is the plan's shifted for the offset: the shift is what the summary says
    shift = on.summary["rms_dcm_preview_m"]["x"]
    assert 0.01 < shift < 0.04
    assert off.summary["rms_dcm_preview_m"] == {"x": 0.0, "y": 0.0}


def test_a_prediction_is_kept_per_process_and_equals_a_fresh_one_bit_for_bit():
    from walker.fullbody import preview

    walk = Walk(load_scenario("ten_steps"), "mujoco")  # predicts, and keeps it
    stabilizer, plan = walk._sim.stabilizer, walk._ctrl.nominal_plan
    kept = walk._sim.predicted_zmp_offsets(plan)
    np.testing.assert_array_equal(kept, preview._predict(stabilizer, plan))
    # the same gait pushed (and recovered by step adjustment): the same plan, the same key
    pushed = Walk(load_scenario("step_adjust_push_120"), "mujoco")
    assert preview._key(pushed._sim.stabilizer, pushed._ctrl.nominal_plan) == preview._key(
        stabilizer, plan
    )
    longer = Walk(load_scenario("ten_steps", ["gait.steps=11"]), "mujoco")
    assert preview._key(longer._sim.stabilizer, longer._ctrl.nominal_plan) != preview._key(
        stabilizer, plan
    )
