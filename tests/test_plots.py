"""Run plots: real PNG files from a short lipm run, written atomically, fast."""

import numpy as np
import pytest

import walker
from walker.plots import draw_feet, support_bounds, write_run_plots

pytestmark = pytest.mark.xdist_group("test_plots")  # its module fixtures once

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 10_000  # a blank 1000x800 PNG is ~5 kB; a plot with lines is well above


@pytest.fixture(scope="module")
def short_push_run():
    scenario = walker.load_scenario(
        "push_forward_45", ["gait.steps=3", "simulation.settle_time=0.5", "pushes.0.time=1.5"]
    )
    return walker.run(scenario, backend="lipm")


def test_write_run_plots_writes_three_nonempty_pngs(short_push_run, tmp_path):
    paths = write_run_plots(short_push_run, tmp_path)
    assert sorted(p.name for p in paths) == [
        "footsteps.png", "tracking_frontal.png", "tracking_sagittal.png"
    ]  # fmt: skip
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == PNG_SIGNATURE, p
        assert len(data) > MIN_PNG_BYTES, p
    assert not list(tmp_path.glob(".*.tmp")), "a temporary file was left behind"


# (no wall-clock bound here: timings belong in benchmarks/, this machine is shared and noisy)
def test_write_run_plots_accepts_a_log_and_summary_pair(short_push_run, tmp_path):
    paths = write_run_plots((short_push_run.log, short_push_run.summary), tmp_path / "new")
    assert all(p.parent == tmp_path / "new" and p.stat().st_size > 0 for p in paths)


def test_support_bounds_cover_both_feet_standing_and_the_stance_foot_in_swing():
    left = np.array([[0.0, 0.05, 0.0], [0.0, 0.05, 0.03]])
    right = np.array([[0.0, -0.05, 0.0], [0.2, -0.05, 0.0]])
    swing = np.array([0, 1])  # both down, then the left foot swings
    lo, hi = support_bounds(left, right, swing, axis=1, foot_length_m=0.2, foot_width_m=0.08)
    np.testing.assert_allclose(lo, [-0.09, -0.09])
    np.testing.assert_allclose(hi, [0.09, -0.01])
    lo, hi = support_bounds(left, right, swing, axis=0, foot_length_m=0.2, foot_width_m=0.08)
    np.testing.assert_allclose(lo, [-0.1, 0.1])
    np.testing.assert_allclose(hi, [0.1, 0.3])


def test_turned_soles_widen_the_support_band_by_their_projection():
    # one sole turned 90 deg: its 0.2 m length now lies along y, its 0.08 m width along x
    left = np.array([[0.0, 0.1, 0.0]])
    right = np.array([[0.0, -0.1, 0.0]])
    swing = np.array([-1])  # standing on the left foot
    quarter = np.array([np.pi / 2])
    lo, hi = support_bounds(left, right, swing, 0, 0.2, 0.08, quarter, np.zeros(1))
    np.testing.assert_allclose([lo[0], hi[0]], [-0.04, 0.04], atol=1e-15)
    lo, hi = support_bounds(left, right, swing, 1, 0.2, 0.08, quarter, np.zeros(1))
    np.testing.assert_allclose([lo[0], hi[0]], [0.0, 0.2], atol=1e-15)
    # at 30 deg: |cos| L / 2 + |sin| W / 2 along x
    lo, hi = support_bounds(left, right, swing, 0, 0.2, 0.08, np.radians([30.0]), np.zeros(1))
    assert hi[0] == pytest.approx(0.1 * np.cos(np.pi / 6) + 0.04 * 0.5, abs=1e-15)


def test_the_top_view_draws_each_sole_turned_to_its_heading():
    from matplotlib.figure import Figure

    from walker.planning.footsteps import sole_corners

    ax = Figure().subplots()
    centres, yaws = np.array([[0.3, 0.2], [0.5, -0.1]]), np.radians([25.0, -60.0])
    draw_feet(ax, centres, "k", "soles", (0.2, 0.08), yaws=yaws)
    for patch, centre, yaw in zip(ax.patches, centres, yaws, strict=True):
        drawn = patch.get_patch_transform().transform([[0, 0], [1, 0], [1, 1], [0, 1]])
        expected = sole_corners(centre, yaw, 0.2, 0.08)
        for corner in drawn:
            assert np.min(np.linalg.norm(expected - corner, axis=1)) < 1e-12
