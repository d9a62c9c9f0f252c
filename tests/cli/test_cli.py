"""The command line as a user runs it: a real subprocess, from a directory outside the repo."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from walker.robot_model import load_robot_model
from walker.versions import versions

WALKER = [sys.executable, "-m", "walker.cli"]


def _walker(args, cwd):
    return subprocess.run([*WALKER, *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_walker_run_with_defaults_walks_and_writes_summary_and_log(tmp_path):
    r = _walker(["run"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "walked without falling" in r.stdout
    summary = json.loads((tmp_path / "runs" / "ten_steps" / "summary.json").read_text())
    for key in (
        "scenario", "backend", "seed", "fell", "fall_time_s", "sim_time_s", "wall_time_s",
        "realtime_factor", "steps_planned", "steps_taken", "rms_dcm_error_m", "rms_zmp_error_m",
        "max_landing_error_m", "zmp_demand_left_support", "pushes", "step_adjustments",
        "versions",
    ):  # fmt: skip
        assert key in summary
    assert summary["fell"] is False and summary["steps_taken"] == 10
    assert summary["versions"] == versions()  # what made it (walker --version prints the same)
    assert (tmp_path / "runs" / "ten_steps" / "log.npz").stat().st_size > 0


def test_a_fall_exits_one_and_still_writes_the_summary(tmp_path):
    # the exit status is the CLI's, whatever the backend (the full body's falls are detected in
    # tests/sim/test_failures.py and tests/sim/test_mujoco_walking.py); lipm runs it in 1 s
    sets = ["--set", "pushes.0.force=[3000,0,0]", "--backend", "lipm", "--no-plots"]
    r = _walker(["run", "push_forward_90", *sets, "--out", "o"], tmp_path)
    assert r.returncode == 1
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["fell"] is True


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--set", "gait.steps=-3"], "gait.steps"),
        (["run", "nope"], "not a bundled scenario"),
        (["run", "--backend", "ode"], "unknown backend"),
        (["run", "--seed", "x"], "--seed"),
    ],
)
def test_bad_input_exits_two_names_the_problem_and_writes_nothing(tmp_path, args, needle):
    r = _walker([*args, "--out", "o"], tmp_path)
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert os.listdir(tmp_path) == []


def test_a_scenario_refused_as_bad_input_loads_neither_the_controller_nor_the_plots(tmp_path):
    # filterpy (scipy.stats), matplotlib, Pinocchio and MuJoCo cost seconds of imports; an
    # answer to a typo should not wait for them (about 4 s with them, 0.2 s without)
    probe = (
        "import sys; from walker.cli import main; "
        "code = main(['run', '--set', 'gait.steps=-3', '--out', 'o']); "
        "heavy = [m for m in ('filterpy', 'matplotlib', 'pinocchio', 'mujoco', 'walker.runner') "
        "if m in sys.modules]; "
        "print(code, heavy)"
    )
    r = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert r.stdout.strip() == "2 []", (r.stdout, r.stderr)
    assert "gait.steps" in r.stderr and os.listdir(tmp_path) == []


def test_walker_list_names_every_bundled_scenario_with_its_description(tmp_path):
    r = _walker(["list"], tmp_path)
    assert r.returncode == 0
    lines = r.stdout.strip().splitlines()
    assert any(line.startswith("ten_steps ") and "ten-step" in line for line in lines)
    assert len(lines) >= 10


@pytest.mark.slow
def test_walker_run_with_video_writes_an_mp4_of_the_full_body_run(tmp_path):
    import imageio

    sets = ["--set", "gait.steps=1", "--set", "simulation.settle_time=0.5"]
    r = _walker(
        ["run", "ten_steps", *sets, "--no-plots", "--video", "walk.mp4", "--out", "o"], tmp_path
    )
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    reader = imageio.get_reader(tmp_path / "walk.mp4")
    frames = sum(1 for _ in reader)
    assert reader.get_meta_data()["codec"] == "h264"
    assert abs(frames - summary["sim_time_s"] * 30) <= 1
    assert not (tmp_path / "o" / "footsteps.png").exists()  # --no-plots
    # the video is rendered from the log afterwards: the run itself is the same without it
    r2 = _walker(["run", "ten_steps", *sets, "--no-plots", "--out", "o2"], tmp_path)
    assert r2.returncode == 0, r2.stderr
    plain = json.loads((tmp_path / "o2" / "summary.json").read_text())
    wall_clock = {"wall_time_s", "realtime_factor"}
    assert {k: v for k, v in summary.items() if k not in wall_clock} == {
        k: v for k, v in plain.items() if k not in wall_clock
    }


@pytest.mark.slow
def test_walker_video_runs_the_full_body_and_writes_the_mp4(tmp_path):
    sets = ["--set", "gait.steps=1", "--set", "simulation.settle_time=0.5"]
    r = _walker(["video", "ten_steps", "walk.mp4", *sets], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "walk.mp4").stat().st_size > 0


def test_the_readmes_two_commands_walk_a_robot_of_ones_own(tmp_path):
    """README, Bring your own robot: ``walker model`` and ``walker run`` on a robot file of one's
    own (a copy of the bundled humanoid's), by a path relative to where they run."""
    shutil.copytree(Path(load_robot_model("humanoid").path).parent, tmp_path / "my_robot")
    model = 'robot.model="my_robot/scene.xml"'
    r = _walker(["model", "--set", model], tmp_path)
    assert r.returncode == 0, r.stderr
    assert str(tmp_path / "my_robot" / "scene.xml") in r.stdout and "drive: servo" in r.stdout
    r = _walker(
        ["run", "ten_steps", "--no-plots", "--set", model, "--set", "gait.steps=2"], tmp_path
    )
    assert r.returncode == 0, r.stderr
    assert "walked without falling" in r.stdout
