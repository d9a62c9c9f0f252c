import numpy as np
import pytest

from walker.planning import HORIZONTAL_FRACTION, swing_trajectory

HEIGHT = 0.05  # [m]
CONTINUITY_TOL = 1e-12  # [m, m/s] the re-planned swing at its first instant vs the state given


@pytest.mark.parametrize(
    ("z0", "vz0"), [(0.02, 0.3), (0.05, 0.0), (0.03, -0.2), (0.01, -2.0)], ids=str
)
def test_a_swing_replanned_from_its_state_starts_there_and_lands_on_time(z0, vz0):
    t_begin, t_land = 2.4, 2.7  # lifted off at 2.0 s, the landing time moved to 2.7 s: past apex
    start, land = np.array([0.1, -0.05]), np.array([0.45, -0.06])
    v0 = np.array([0.8, 0.01])
    t = np.linspace(t_begin, t_land, 301)
    pos, vel = swing_trajectory(
        t, t_begin, t_land, start, land, HEIGHT, v0, 2.0, start_vertical=np.array([z0, vz0])
    )
    np.testing.assert_allclose(pos[0], [*start, z0], atol=CONTINUITY_TOL)
    if vz0 >= -3 * z0 / (t_land - t_begin):  # a descent it can stop in time is kept as it is
        np.testing.assert_allclose(vel[0], [*v0, vz0], atol=CONTINUITY_TOL)
    else:  # too fast to stop above the floor: slowed to the fastest that does
        assert vel[0, 2] == pytest.approx(-3 * z0 / (t_land - t_begin))
    assert np.all(pos[:, 2] >= -CONTINUITY_TOL)
    np.testing.assert_allclose(pos[-1], [*land, 0.0], atol=CONTINUITY_TOL)
    assert vel[-1] == pytest.approx(np.zeros(3), abs=CONTINUITY_TOL)
    # over the landing point HORIZONTAL_FRACTION of the way from the re-plan to touch-down
    over = t >= t_begin + HORIZONTAL_FRACTION * (t_land - t_begin) + 1e-12
    np.testing.assert_allclose(pos[over, :2], np.tile(land, (over.sum(), 1)), atol=1e-12)
    assert np.linalg.norm(pos[~over][-2, :2] - land) > 0  # and not before


def test_without_a_start_height_the_height_keeps_its_lift_off_profile():
    t = np.linspace(2.0, 2.8, 81)
    pos, _ = swing_trajectory(t, 2.3, 2.8, np.zeros(2), np.ones(2), HEIGHT, None, 2.0)
    assert pos[40, 2] == pytest.approx(HEIGHT)  # the apex half-way from lift-off (2.0 s)


def test_a_swing_replanned_before_its_apex_still_lifts_to_the_step_height():
    """Re-planned at lift-off, at rest on the floor, it must not drag along it."""
    t = np.linspace(2.0, 2.6, 121)
    pos, vel = swing_trajectory(
        t, 2.0, 2.6, np.zeros(2), np.ones(2), HEIGHT, None, 2.0, start_vertical=np.zeros(2)
    )
    assert pos[60, 2] == pytest.approx(HEIGHT)  # the apex half-way to the new touch-down
    assert vel[60, 2] == pytest.approx(0.0, abs=1e-12)
    assert pos[0, 2] == 0.0 and pos[-1, 2] == pytest.approx(0.0, abs=CONTINUITY_TOL)


def test_a_landing_moved_late_in_the_swing_is_reached_most_of_the_way_to_touch_down():
    """Re-planned 135 ms before touch-down (lifted off 1 s before it): the foot is over its new
    landing HORIZONTAL_FRACTION of those 135 ms later, not 20 ms later, and at its peak speed
    the cubic's 1.5 x the mean."""
    t_begin, t_land = 2.865, 3.0
    start, land = np.array([0.397, -0.05]), np.array([0.322, -0.05])
    t = np.linspace(t_begin, t_land, 271)
    pos, vel = swing_trajectory(t, t_begin, t_land, start, land, HEIGHT, None, 2.0)
    t_over = t_begin + HORIZONTAL_FRACTION * (t_land - t_begin)
    over = t >= t_over - 1e-12
    np.testing.assert_allclose(pos[over, :2], np.tile(land, (over.sum(), 1)), atol=1e-12)
    assert np.linalg.norm(pos[~over][-1, :2] - land) > 0  # and not before
    peak = np.max(np.abs(vel[:, 0]))
    assert peak == pytest.approx(1.5 * 0.075 / (t_over - t_begin), rel=1e-3)


@pytest.mark.parametrize("seed", range(5))
def test_the_swing_s_spline_evaluator_gives_ppoly_s_own_floats(seed):
    """``_Evaluator`` (scipy's compiled evaluation without PPoly's call around it) against
    ``PPoly.__call__``, bit for bit: values and rates, planar and height pieces, at times
    inside, on the breakpoints of and outside the pieces."""
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    from walker.planning.swing import _Evaluator, _hermite

    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.01, 0.5, 3)) + rng.uniform(0.0, 3.0)
    planar = _hermite(x[:2], rng.standard_normal((2, 2)), rng.standard_normal((2, 2)))
    height = CubicHermiteSpline(x, rng.standard_normal(3), rng.standard_normal(3))
    clamped = CubicSpline(x, [0.0, 0.05, 0.0], bc_type="clamped")
    t = np.concatenate([x, rng.uniform(x[0] - 0.1, x[-1] + 0.1, 200)])
    for poly in (planar, height, clamped):
        for nu in (0, 1):
            ours, theirs = _Evaluator(poly)(t, nu), poly(t, nu)
            assert ours.shape == theirs.shape
            assert ours.tobytes() == theirs.tobytes()


def test_the_swing_height_spline_is_scipy_s_clamped_cubic_spline_bit_for_bit():
    """``_clamped_spline`` (the same LAPACK solve without ``CubicSpline``'s checks) against
    ``CubicSpline(bc_type="clamped")`` on random lift-offs, spans (short and long: the solve
    pivots past a second) and heights, on the control rate's grid and off it: the same
    breakpoints, coefficients and extrapolation, bit for bit."""
    from scipy.interpolate import CubicSpline

    from walker.planning.swing import _clamped_spline

    rng = np.random.default_rng(7)
    for i in range(2000):
        up = rng.uniform(-1.0, 30.0) if i % 2 else 0.005 * rng.integers(0, 6000)
        land = up + (rng.uniform(0.01, 4.0) if i % 3 else 0.005 * rng.integers(1, 800))
        height = rng.uniform(-0.05, 0.2) if i % 5 else HEIGHT
        mid = 0.5 * (up + land)
        theirs = CubicSpline([up, mid, land], [0.0, height, 0.0], bc_type="clamped")
        ours = _clamped_spline(up, mid, land, height)
        assert ours.c.shape == theirs.c.shape
        assert ours.c.tobytes() == theirs.c.tobytes()
        assert ours.x.tobytes() == theirs.x.tobytes()
        assert ours.extrapolate == theirs.extrapolate


def test_a_swing_height_without_time_is_refused_as_scipy_refuses_it():
    from walker.planning.swing import _clamped_spline

    with pytest.raises(ValueError, match="strictly increasing"):
        _clamped_spline(1.0, 1.0, 1.0, HEIGHT)
