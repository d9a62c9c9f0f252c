import numpy as np
import pytest

from walker.planning import LEFT, RIGHT, plan_footsteps

EXACT = 1e-12


def test_ten_step_walk_lands_each_step_one_step_length_ahead_and_closes_the_feet():
    fs = plan_footsteps(10, 0.2, 0.0, 0.1)
    assert fs.steps == 10 and fs.phases == 12
    x = fs.landings[:, 0]
    np.testing.assert_allclose(x[:9], 0.2 * np.arange(1, 10), atol=EXACT)
    assert x[9] == pytest.approx(x[8])  # the last step lands beside the stance foot
    np.testing.assert_allclose(np.abs(fs.landings[:, 1]), 0.05, atol=EXACT)
    assert np.all(fs.swing_side[::2] == LEFT) and np.all(fs.swing_side[1::2] == RIGHT)


def test_supports_start_and_end_at_the_feet_midpoint_and_alternate_between_feet():
    fs = plan_footsteps(4, 0.2, 0.0, 0.1)
    sup = fs.supports()
    np.testing.assert_allclose(sup[0], [0.0, 0.0], atol=EXACT)
    np.testing.assert_allclose(sup[1], [0.0, -0.05], atol=EXACT)  # right stance while left swings
    np.testing.assert_allclose(sup[2], [0.2, 0.05], atol=EXACT)
    np.testing.assert_allclose(sup[-1], [0.6, 0.0], atol=EXACT)


@pytest.mark.parametrize(
    ("length", "lateral", "first"),
    [(-0.1, 0.0, LEFT), (0.0, 0.05, LEFT), (0.0, -0.05, RIGHT), (0.1, 0.05, LEFT)],
)
def test_backward_sideways_and_diagonal_walks_follow_the_step_vector(length, lateral, first):
    fs = plan_footsteps(6, length, lateral, 0.1)
    assert fs.swing_side[0] == first
    mid_final = fs.supports()[-1]
    np.testing.assert_allclose(mid_final, [5 * length, 5 * lateral], atol=EXACT)
    # feet never cross: the left foot stays left of the right foot at every phase
    for k in range(fs.phases):
        left = fs.foot_at_phase_start(k, LEFT)
        right = fs.foot_at_phase_start(k, RIGHT)
        assert left[1] - right[1] > 0.1 - 1e-9 - abs(lateral)


def test_shifting_a_landing_moves_it_and_every_later_step_only():
    fs = plan_footsteps(5, 0.2, 0.0, 0.1)
    before = fs.landings.copy()
    fs.shift_from(3, np.array([0.05, -0.01]))
    np.testing.assert_allclose(fs.landings[:2], before[:2])
    np.testing.assert_allclose(fs.landings[2:], before[2:] + [0.05, -0.01])
