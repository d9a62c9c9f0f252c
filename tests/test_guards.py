"""The checks before a full-body run: MuJoCo version, and MuJoCo vs Pinocchio mass and COM."""

import contextlib
import dataclasses
import io
import re
import shutil
import time
from pathlib import Path

import pytest

from walker.cli import main
from walker.errors import BackendUnavailableError, ModelError
from walker.guards import (
    MASS_TOLERANCE_KG,
    check_full_body,
    check_model_consistency,
    check_mujoco_version,
    parse_version,
)
from walker.robot_model import load_robot_model

ROBOT = load_robot_model()  # the bundled default
MODEL_DIR = Path(ROBOT.path).parent
ROBOT_FILE = Path(ROBOT.pinocchio_path).name
CHECK_BUDGET_S = 0.2
EXTRA_MASS_KG = 10 * MASS_TOLERANCE_KG


@pytest.mark.parametrize(
    ("text", "parsed"),
    [("4.0.1", (4, 0, 1)), ("3.3.7", (3, 3, 7)), ("4.1", (4, 1)), ("4.0.1rc2", (4, 0, 1)),
     ("10.0.0.dev0", (10, 0, 0))],
)  # fmt: skip
def test_versions_parse_to_their_release_numbers(text, parsed):
    assert parse_version(text) == parsed


@pytest.mark.parametrize("version", ["4.0.1", "4.0.2", "4.1", "4.1.0", "5.0.0", "4.0.1.post1"])
def test_mujoco_4_0_1_and_newer_are_accepted(version):
    check_mujoco_version(version)


@pytest.mark.parametrize("version", ["4.0.0", "4.0", "3.3.7", "2.3.7", "0.9"])
def test_a_mujoco_older_than_4_0_1_is_refused_naming_both_versions(version):
    with pytest.raises(BackendUnavailableError, match=rf"mujoco {re.escape(version)} .*>= 4\.0\.1"):
        check_mujoco_version(version)


def test_an_unreadable_version_is_refused():
    with pytest.raises(BackendUnavailableError, match="cannot read the MuJoCo version"):
        check_mujoco_version("unknown")


def test_the_bundled_model_passes_and_the_check_is_cheap():
    check_model_consistency.cache_clear()
    start = time.perf_counter()
    check_model_consistency(ROBOT)
    elapsed = time.perf_counter() - start
    assert elapsed < CHECK_BUDGET_S, elapsed
    check_full_body()  # the installed MuJoCo and the bundled model


def _copy_model(tmp_path: Path) -> Path:
    copy = tmp_path / "robot"
    shutil.copytree(MODEL_DIR, copy)
    return copy


def _mismatched(copy: Path):
    """The copy as MuJoCo reads it, with Pinocchio reading the bundled, unchanged robot file."""
    robot = load_robot_model(str(copy / Path(ROBOT.path).name))
    return dataclasses.replace(robot, pinocchio_path=ROBOT.pinocchio_path)


def test_a_robot_file_with_a_changed_mass_is_refused_naming_both_files_and_the_mass(tmp_path):
    copy = _copy_model(tmp_path)
    robot = copy / ROBOT_FILE
    text = robot.read_text()
    first_mass = re.search(r'<inertial [^>]*mass="([0-9.eE+-]+)"', text)
    assert first_mass is not None
    heavier = float(first_mass.group(1)) + EXTRA_MASS_KG
    robot.write_text(text[: first_mass.start(1)] + repr(heavier) + text[first_mass.end(1) :])
    # MuJoCo simulates the modified robot, Pinocchio plans with the bundled one
    mismatched = _mismatched(copy)
    with pytest.raises(ModelError) as err:
        check_model_consistency(mismatched)
    message = str(err.value)
    assert mismatched.path in message and ROBOT.pinocchio_path in message
    assert "total mass" in message


def test_a_moved_com_with_the_same_mass_is_refused(tmp_path):
    copy = _copy_model(tmp_path)
    robot = copy / ROBOT_FILE
    text = robot.read_text()
    # shift the first explicit inertial frame: same mass, different COM
    first = re.search(r'<inertial pos="([^"]+)"', text)
    assert first is not None
    x, y, z = (float(v) for v in first.group(1).split())
    robot.write_text(text[: first.start(1)] + f"{x + 0.01} {y} {z}" + text[first.end(1) :])
    with pytest.raises(ModelError, match="home COM"):
        check_model_consistency(_mismatched(copy))


def test_walker_run_and_model_exit_two_on_a_refused_mujoco(monkeypatch, tmp_path):
    import mujoco

    monkeypatch.setattr(mujoco, "__version__", "3.3.7")
    for argv in (["run", "--out", str(tmp_path / "o")], ["model"]):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
        assert rc == 2
        assert err.getvalue().startswith("walker: error: mujoco 3.3.7 is installed")
        assert err.getvalue().count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_walker_run_exits_two_on_a_model_mismatch(monkeypatch, tmp_path):
    import walker.guards

    def refuse(robot):
        raise ModelError(f"{robot.path} (MuJoCo) and x (Pinocchio) disagree on the total mass")

    monkeypatch.setattr(walker.guards, "check_model_consistency", refuse)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["run", "--out", str(tmp_path / "o")])
    assert rc == 2 and "scene.xml (MuJoCo)" in err.getvalue() and "total mass" in err.getvalue()
    assert not (tmp_path / "o").exists()
