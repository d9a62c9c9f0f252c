"""Offscreen video from a synthetic log: H.264 MP4, real-time frame count, frames that show motion.

The full-body backend is not needed: the log's qpos is the home keyframe with the base moved along
a lipm run's COM, which is enough to exercise replay, camera, markers and encoding.
"""

import math

import numpy as np
import pytest

import walker
from walker.cli import main
from walker.video import _render_in_child, _robot_of, frame_ticks, render_video

pytestmark = pytest.mark.xdist_group("test_video")  # its module fixtures once

LOG_SECONDS = 2.5
FPS = 30
WIDTH, HEIGHT = 320, 240
FRAME_COUNT_TOLERANCE = 1  # frames, against sim_time * fps
MIN_PIXEL_STD = 10.0  # a blank frame has std ~0 (grey levels 0..255)
MIN_MEAN_ABS_CHANGE = 1.0  # first vs last frame, mean |difference| in grey levels


@pytest.fixture(scope="module")
def synthetic():

    scenario = walker.load_scenario("push_forward_90", ["pushes.0.time=1.5"])
    result = walker.run(scenario, backend="lipm")
    n = int(round(LOG_SECONDS / result.summary["control_dt_s"]))
    log = {k: (v[:n] if len(v) == len(result.log["time"]) else v) for k, v in result.log.items()}
    home = np.array(scenario.robot_model.home_qpos)
    qpos = np.tile(home, (n, 1))
    qpos[:, 0:2] = log["com_true"]  # base follows the COM: motion the camera and frames must show
    log["qpos"] = qpos
    return log, scenario


def _decode(path):
    import imageio.v2 as imageio

    reader = imageio.get_reader(path)
    meta = reader.get_meta_data()
    frames = [f for f in reader]
    reader.close()
    return meta, frames


def test_frame_i_shows_the_last_tick_at_or_before_i_over_fps():
    time = np.arange(600) * 0.005  # 0 .. 2.995 s
    rows = frame_ticks(time, 30)
    assert len(rows) == math.floor(2.995 * 30) + 1 == 90
    np.testing.assert_array_equal(rows[:4], [0, 6, 13, 20])  # 0, 1/30, 2/30, 3/30 s at 5 ms ticks
    assert np.all(time[rows] <= np.arange(90) / 30 + 1e-12)


def test_video_is_h264_with_a_real_time_frame_count_and_moving_nonblank_frames(synthetic, tmp_path):
    log, scenario = synthetic
    out = tmp_path / "walk.mp4"
    info = render_video(log, scenario, out, fps=FPS, width=WIDTH, height=HEIGHT)
    meta, frames = _decode(out)
    assert meta["codec"] == "h264"
    assert tuple(meta["size"]) == (WIDTH, HEIGHT)
    assert len(frames) == info.frames
    assert abs(len(frames) - info.sim_time_s * FPS) <= FRAME_COUNT_TOLERANCE
    assert abs(info.sim_time_s - LOG_SECONDS) < 1e-9
    grey = [f.mean(axis=2) for f in frames]
    assert min(g.std() for g in grey) > MIN_PIXEL_STD
    assert np.abs(grey[0] - grey[-1]).mean() > MIN_MEAN_ABS_CHANGE
    assert not list(tmp_path.glob(".*.tmp.mp4")), "a temporary file was left behind"


def test_the_gl_fallback_child_process_renders_the_same_frame_count(synthetic, tmp_path):
    log, scenario = synthetic
    short = {k: (v[:100] if len(v) == len(log["time"]) else v) for k, v in log.items()}  # 0.5 s
    out = tmp_path / "child.mp4"
    info = _render_in_child(
        short, out, 10.0, 160, 120, (0.2, 0.08), _robot_of(scenario), False, (3.4, -22.0), "egl"
    )
    _meta, frames = _decode(out)
    assert len(frames) == info.frames == math.floor(0.495 * 10) + 1
    assert info.gl == "egl"


def test_a_log_without_qpos_is_refused_with_a_message_naming_the_backend(synthetic, tmp_path):
    log, scenario = synthetic
    no_qpos = {k: v for k, v in log.items() if k != "qpos"}
    with pytest.raises(walker.BackendUnavailableError, match="--backend mujoco"):
        render_video(no_qpos, scenario, tmp_path / "x.mp4")


def test_odd_frame_sizes_are_refused_naming_the_field(synthetic, tmp_path):
    log, scenario = synthetic
    with pytest.raises(walker.ScenarioError, match="width"):
        render_video(log, scenario, tmp_path / "x.mp4", width=321, height=240)


def test_walker_video_on_the_lipm_backend_exits_2_and_says_it_needs_qpos(tmp_path, capsys):
    code = main(
        ["video", "ten_steps", str(tmp_path / "x.mp4"), "--backend", "lipm",
         "--set", "gait.steps=1", "--set", "simulation.settle_time=0.1"]
    )  # fmt: skip
    assert code == 2
    assert "qpos" in capsys.readouterr().err
    assert not (tmp_path / "x.mp4").exists()


def test_the_camera_turns_with_the_plan_s_heading(synthetic, tmp_path):
    """A robot standing still: the frames stay the same until the plan's heading turns.

    The heading holds for 0.3 s, then turns a quarter turn in 0.3 s. Rendered in a child process
    with EGL, as the fallback test does: a second in-process context after a failed one (a
    suite that imported mujoco before MUJOCO_GL was set) aborts the process.
    """
    log, scenario = synthetic
    n, hold = 120, 60  # 0.6 s at 5 ms, the first 0.3 s without a turn
    still = {k: (v[:n] if len(v) == len(log["time"]) else v) for k, v in log.items()}
    still["qpos"] = np.tile(log["qpos"][0], (n, 1))
    still["heading_reference"] = np.concatenate(
        [np.zeros(hold), np.linspace(0.0, 0.5 * np.pi, n - hold)]
    )
    out = tmp_path / "turning.mp4"
    _render_in_child(
        still,
        out,
        FPS,
        WIDTH,
        HEIGHT,
        (0.2, 0.095),
        _robot_of(scenario),
        False,
        (3.4, -22.0),
        "egl",
    )
    _meta, frames = _decode(out)
    grey = [f.mean(axis=2) for f in frames]
    held = int(0.3 * FPS) - 1  # the last frame before the turn starts
    assert np.abs(grey[0] - grey[held]).mean() < 0.1 * MIN_MEAN_ABS_CHANGE  # the same view
    assert np.abs(grey[held] - grey[-1]).mean() > MIN_MEAN_ABS_CHANGE  # a quarter turn round
