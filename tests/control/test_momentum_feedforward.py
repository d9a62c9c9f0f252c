"""The angular-momentum feed-forward: the desired ZMP carries ``controller.momentum_feedforward``
of the ZMP offset the robot's commanded motion is expected to make, within the support polygon."""

import numpy as np
import pytest

from walker import load_scenario
from walker.control import Measurement, WalkingController

EXACT = 1e-15  # [m] one addition


def _commands(gain, expected, ticks=5, feedback="true", dcm_error=0.0):
    """The first ``ticks`` commands of ``ten_steps`` standing still at its start (the DCM
    measured ``dcm_error`` ahead of it), each tick told that the commanded motion will add
    ``expected`` to the ZMP."""
    scenario = load_scenario(
        "ten_steps",
        [f"controller.momentum_feedforward={gain}", f"controller.feedback={feedback}"],
    )
    ctrl = WalkingController(scenario)
    start = ctrl.footsteps.support(0)
    out = []
    for tick in range(ticks):
        dcm = start + np.array([dcm_error, 0.0])
        m = Measurement(start.copy(), dcm, start.copy(), np.zeros(2), expected)
        out.append(ctrl.update(tick, m))
    return out


@pytest.mark.parametrize("gain", [0.0, 0.5, 1.0])
def test_the_zmp_demand_carries_the_gain_times_the_expected_offset(gain):
    """Without feedback the demand is the plan's ZMP plus gain x offset, tick by tick."""
    offset = np.array([0.012, -0.004])  # well inside the double-support polygon
    for c in _commands(gain, offset, feedback="false"):
        np.testing.assert_allclose(c.zmp_demand, c.zmp_reference + gain * offset, atol=EXACT)
        np.testing.assert_array_equal(c.zmp_desired, c.zmp_demand)
        assert not c.demand_outside_support


def test_with_feedback_the_offset_shifts_the_demand_and_nothing_else():
    """The same estimates and the same LQR output: the demand moves by gain x offset exactly on
    the first tick (later ticks differ through the COM command the CMP drives)."""
    offset = np.array([0.012, -0.004])
    with_ff = _commands(0.5, offset, ticks=1)[0]
    without = _commands(0.5, None, ticks=1)[0]
    np.testing.assert_allclose(with_ff.zmp_demand - without.zmp_demand, 0.5 * offset, atol=EXACT)
    np.testing.assert_array_equal(with_ff.dcm_estimate, without.dcm_estimate)


def test_an_offset_beyond_the_soles_leaves_the_desired_zmp_on_the_support_polygon():
    """An expected offset of 0.5 m forward cannot be followed: the demand is outside, and the
    desired ZMP is the polygon's nearest point, at the soles' front edge less the margin."""
    scenario = load_scenario("ten_steps")
    c = _commands(1.0, np.array([0.5, 0.0]), ticks=1, feedback="false")[0]
    assert c.demand_outside_support
    front = (
        max(c.left_foot[0], c.right_foot[0])
        + 0.5 * scenario.robot.foot_length
        - scenario.controller.support_margin
    )
    assert c.zmp_desired[0] == pytest.approx(front, abs=1e-12)


def test_the_feed_forward_fades_out_as_the_dcm_error_grows():
    """A DCM estimate 1 m off its plan (a push) is far past momentum_fade: the demand is the
    plan's ZMP alone, whatever motion is expected."""
    for c in _commands(1.0, np.array([0.012, -0.004]), feedback="false", dcm_error=1.0):
        assert np.hypot(*(c.dcm_estimate - c.dcm_reference)) > 0.06
        np.testing.assert_array_equal(c.zmp_demand, c.zmp_reference)
