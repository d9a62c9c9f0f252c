"""Failures end a run with a named status and exit 1, never as success."""

import json
import subprocess
import sys

import numpy as np
import pytest

from walker import load_scenario, run
from walker.control import Measurement, WalkingController
from walker.interfaces import PushSchedule
from walker.runner import make_full_body
from walker.sim import LipmBackend


def _first_command(scenario):
    return WalkingController(scenario).update(0, Measurement(np.zeros(2), np.zeros(2)))


def test_a_blown_up_mujoco_state_is_reported_as_diverged_with_the_warning_named(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    s = load_scenario("ten_steps")
    b = make_full_body(s)
    b.robot.data.qvel[:] = 1e12
    b.step(_first_command(s), PushSchedule((), s.simulation.dt))
    status, reason = b.failure()
    assert status == "diverged" and "mjWARN_BADQVEL" in reason


def test_a_non_finite_reduced_model_state_is_reported_as_diverged():
    s = load_scenario("ten_steps")
    b = LipmBackend(s)
    b._x[:] = np.nan
    b.step(_first_command(s), PushSchedule((), s.simulation.dt))
    assert b.failure() == ("diverged", "state is not finite")


def test_a_run_whose_backend_diverges_mid_walk_ends_diverged_at_that_time(monkeypatch):
    original = LipmBackend.step

    def step(self, command, pushes):
        original(self, command, pushes)
        if command.time >= 1.0:
            self._x[:] = np.inf
            self._failure = None
            if not np.all(np.isfinite(self._x)):
                self._failure = ("diverged", "state is not finite")

    monkeypatch.setattr(LipmBackend, "step", step)
    s = run(load_scenario("ten_steps"), "lipm").summary
    assert s["status"] == "diverged" and s["diverged"] and not s["fell"]
    assert s["fall_time_s"] == pytest.approx(1.005)


def test_a_controller_saturated_the_whole_way_is_reported_as_a_fall():
    # a 2 cm long sole leaves the ZMP no room: every demand is clipped, the LIPM runs away
    sets = ["robot.foot_length=0.05", "controller.support_margin=0.0", "pushes.0.force=[300,0,0]"]
    s = run(load_scenario("push_forward_90", sets), "lipm").summary
    assert s["status"] == "fell" and s["zmp_demand_left_support"]


@pytest.mark.slow
def test_unreachable_ik_targets_end_the_full_body_run_as_ik_failed_with_exit_one(tmp_path):
    # a 5 kN s push throws the robot into the air: its feet can no longer reach the floor targets
    cmd = [sys.executable, "-m", "walker.cli", "run", "push_forward_90", "--no-plots", "--out", "o",
           "--set", "pushes.0.force=[100000,0,100000]", "--set", "pushes.0.duration=0.05"]  # fmt: skip
    r = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "ik_failed" and "reach" in summary["failure_reason"]
