import numpy as np
import pytest

from walker.control import LipmModel, landing_offset, omega_for_height, predict_end_of_step_dcm

OMEGA = omega_for_height(1.0)
MAX = np.array([0.15, 0.1])


def test_predicted_end_of_step_dcm_is_where_the_lipm_takes_it_with_the_zmp_held():
    m = LipmModel.create(OMEGA, 0.001)
    state = np.array([0.0, 0.04])
    p = 0.0
    for _ in range(400):
        state = m.a_discrete @ state + m.b_discrete[:, 0] * p
    predicted = predict_end_of_step_dcm(np.array([0.04]), np.array([p]), 0.4, OMEGA)  # eq. (11)
    assert predicted[0] == pytest.approx(state[1], abs=1e-12)


def test_no_offset_inside_the_compliance_margin():
    off = landing_offset(np.array([0.02, -0.025]), 0.025, 1.2, MAX)
    np.testing.assert_array_equal(off, [0.0, 0.0])


def test_offset_is_the_slope_times_the_error_beyond_the_margin_in_its_direction():
    off = landing_offset(np.array([0.075, -0.045]), 0.025, 1.2, MAX)
    np.testing.assert_allclose(off, [1.2 * 0.05, -1.2 * 0.02], atol=1e-15)


def test_offset_saturates_at_the_leg_reach():
    off = landing_offset(np.array([1.0, -1.0]), 0.025, 1.2, MAX)
    np.testing.assert_array_equal(off, [0.15, -0.1])
