"""Run plots: real PNG files from a short lipm run, written atomically, fast."""

import numpy as np
import pytest

import walker
from walker.plots import support_bounds, write_run_plots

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
    lo, hi = support_bounds(left, right, swing, axis=1, foot_width_m=0.08)
    np.testing.assert_allclose(lo, [-0.09, -0.09])
    np.testing.assert_allclose(hi, [0.09, -0.01])
    lo, hi = support_bounds(left, right, swing, axis=0, foot_length_m=0.2)
    np.testing.assert_allclose(lo, [-0.1, 0.1])
    np.testing.assert_allclose(hi, [0.1, 0.3])
