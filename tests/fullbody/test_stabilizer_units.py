"""The stabilizer's force difference control (step 4) alone."""

import pytest

from walker.fullbody.stabilizer import ForceDifferenceControl, StabilizerGains

DT = 0.005


def test_a_held_force_difference_error_settles_at_gain_times_leak_and_is_released_in_single_support():
    g = StabilizerGains(dfz_filter_time=0.0, dfz_limit=1.0)
    control = ForceDifferenceControl(g, DT)
    # alpha 0.5: the plan wants equal loads; the left foot carries 100 N more
    for _ in range(2000):
        dz = control.update(True, 0.5, [350.0, 250.0])
    assert dz == pytest.approx(g.dfz_gain * g.dfz_leak_time * 100.0, rel=1e-9)
    assert dz > 0.0  # the loaded left foot is raised
    held = dz
    dz = control.update(False, 0.5, [600.0, 0.0])  # single support: back toward zero
    assert dz == pytest.approx(held * (1.0 - DT / g.dfz_release_time), rel=1e-12)
    assert control.error == 0.0


def test_the_height_difference_stays_within_its_limit_and_the_filter_lags():
    g = StabilizerGains()
    control = ForceDifferenceControl(g, DT)
    first = control.update(True, 0.5, [1000.0, 0.0])
    assert control.error == pytest.approx(1000.0 * DT / g.dfz_filter_time)  # low-passed
    assert 0.0 < first < g.dfz_limit
    for _ in range(2000):
        dz = control.update(True, 0.5, [1000.0, 0.0])
    assert dz == g.dfz_limit
    control.reset()
    assert (control.dz, control.error) == (0.0, 0.0)
