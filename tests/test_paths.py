"""The bundled models, scenarios and data: found through importlib.resources, in a wheel or a clone."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from walker import paths


def test_the_bundled_directories_exist_and_hold_the_default_robot_and_ten_steps():
    from walker.robot_model import DEFAULT_ROBOT, bundled_robots

    assert paths.MODEL_DIR.is_dir() and paths.SCENARIO_DIR.is_dir() and paths.DATA_DIR.is_dir()
    robots = bundled_robots()
    assert DEFAULT_ROBOT in robots
    for name, scene in robots.items():
        assert scene == paths.MODEL_DIR / name / "scene.xml" and scene.is_file()
    assert (paths.SCENARIO_DIR / "ten_steps.toml").is_file()
    assert (paths.DATA_DIR / "push_thresholds.json").is_file()


def test_the_package_directory_is_the_one_importlib_resources_names():
    assert paths.PACKAGE_DIR == Path(str(files("walker")))
    assert (paths.PACKAGE_DIR / "__init__.py").is_file()


def test_a_wheels_bundled_directory_is_preferred_to_the_directory_beside_the_package(tmp_path):
    package = tmp_path / "site-packages" / "walker"
    (package / "_bundled" / "models").mkdir(parents=True)
    assert paths._resource_dir(package) == package / "_bundled"


def test_an_editable_install_without_a_bundled_directory_finds_the_repositorys_top_level(
    tmp_path,
):
    package = tmp_path / "repo" / "walker"
    package.mkdir(parents=True)
    assert paths._resource_dir(package) == tmp_path / "repo"
