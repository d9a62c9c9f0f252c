"""What made a result: ``walker --version`` and the ``versions`` of every run's summary."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import mujoco
import numpy as np
import pinocchio
import pytest

import walker
from walker.versions import format_machine, machine, versions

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
    lines = [f"{name} {v}" for name, v in versions().items()]
    lines += [f"cpu {machine()['cpu']}", *(f"blas {b}" for b in machine()["blas"])]
    assert r.stdout.splitlines() == lines
    assert r.stderr == ""


def test_a_runs_summary_records_the_versions_that_made_it():
    scenario = walker.load_scenario("ten_steps", ["gait.steps=1", "simulation.settle_time=0.5"])
    assert walker.run(scenario, backend="lipm").summary["versions"] == versions()


def test_a_runs_summary_records_the_machine_that_made_it():
    scenario = walker.load_scenario("ten_steps", ["gait.steps=1", "simulation.settle_time=0.5"])
    assert walker.run(scenario, backend="lipm").summary["machine"] == machine()


def test_the_machine_names_the_cpu_and_numpys_blas_with_its_kernel():
    found = machine()
    assert found["cpu"] and found["cpu"] != "unknown"
    numpy_blas = [b for b in found["blas"] if b.startswith("numpy: ")]
    assert len(numpy_blas) == 1, found["blas"]
    assert re.fullmatch(r"numpy: \w+ [\d.]+ \(\w+\)", numpy_blas[0]), numpy_blas
    assert format_machine(found).splitlines()[0] == f"cpu {found['cpu']}"


def test_the_blas_kernel_named_is_the_one_loaded_not_a_guess():
    # OpenBLAS picks its kernel at load time; OPENBLAS_CORETYPE forces one (it changes a walk's
    # log), and the record must say so
    if not any(b.startswith("numpy: openblas") for b in machine()["blas"]):
        pytest.skip("numpy is not linked to OpenBLAS here")
    code = "from walker.versions import machine; print(machine()['blas'])"
    env = {**os.environ, "OPENBLAS_CORETYPE": "Sandybridge"}
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert "numpy: openblas" in r.stdout and "(Sandybridge)" in r.stdout, r.stdout


def test_provenance_names_version_commit_and_machine() -> None:
    """A record's ``generated_at``: walker's version, the commit of this checkout (``+modified``
    when walker/ differs from it), and the machine."""
    import re
    import subprocess

    import walker
    from walker.versions import git_commit, machine, provenance

    stamp = provenance()
    assert stamp["version"] == walker.__version__
    assert stamp["machine"] == machine()
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"],
        capture_output=True,
        text=True,
        cwd=Path(walker.__file__).parent,
    )
    if head.returncode != 0:  # an installed wheel: no repository to name
        assert git_commit() is None
        return
    assert re.fullmatch(r"[0-9a-f]{40}(\+modified)?", stamp["commit"])
    assert stamp["commit"].split("+")[0] == head.stdout.strip()
