"""What made a result: ``walker --version`` and the ``versions`` of every run's summary."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import version

import mujoco
import numpy as np
import pinocchio

import walker
from walker.versions import versions

WALKER = [sys.executable, "-m", "walker.cli"]


def test_versions_name_walker_mujoco_pin_and_numpy_as_their_installed_metadata_says():
    found = versions()
    assert list(found) == ["walker", "mujoco", "pin", "numpy"]
    assert found["walker"] == version("walker")
    # the metadata and the imported modules agree: the versions are those of what runs
    assert found["mujoco"] == mujoco.__version__
    assert found["pin"] == pinocchio.__version__
    assert found["numpy"] == np.__version__


def test_walker_version_prints_one_line_per_library_and_exits_zero(tmp_path):
    r = subprocess.run(
        [*WALKER, "--version"], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [f"{name} {v}" for name, v in versions().items()]
    assert r.stderr == ""


def test_a_runs_summary_records_the_versions_that_made_it():
    scenario = walker.load_scenario("ten_steps", ["gait.steps=1", "simulation.settle_time=0.5"])
    assert walker.run(scenario, backend="lipm").summary["versions"] == versions()
