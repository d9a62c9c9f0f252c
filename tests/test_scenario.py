import math

import pytest

from walker import ScenarioError, bundled_scenarios, load_scenario
from walker.scenario import parse_override

PAPER_SCENARIOS = {
    "ten_steps", "noise", "com_height_error", "step_adjust_push_120",
    *(f"push_{d}_{f}" for d in ("forward", "backward") for f in (45, 70, 90)),
}  # fmt: skip


def test_every_paper_experiment_is_bundled_and_loads_with_a_description():
    assert PAPER_SCENARIOS <= set(bundled_scenarios())
    for name in bundled_scenarios():
        s = load_scenario(name)
        assert s.description and s.name == name


def test_com_height_error_scenario_has_the_real_com_higher_than_the_assumed_one():
    s = load_scenario("com_height_error")
    assert s.robot.com_height == 1.2 and s.controller.com_height == 1.0
    assert s.gait.steps == 4 and s.gait.step_lateral != 0 and s.gait.step_length != 0


def test_overrides_set_fields_by_dotted_path_with_toml_values():
    s = load_scenario(
        "push_forward_90",
        ["pushes.0.force=[120,0,0]", "step_adjustment.enabled=true", "gait.first_swing=right"],
    )
    assert s.pushes[0].force == (120.0, 0.0, 0.0)
    assert s.step_adjustment.enabled is True and s.gait.first_swing == "right"
    s2 = load_scenario("ten_steps", {"pushes.0.time": 3.0})  # a new push with defaults
    assert s2.pushes[0].time == 3.0 and s2.pushes[0].duration == 0.01


@pytest.mark.parametrize(
    ("override", "field", "allowed"),
    [
        ("gait.steps=2.5", "gait.steps", "integer"),
        ("gait.stepz=3", "gait.stepz", "unknown key"),
        ("gait.step_duration=-1", "gait.step_duration", "[0.2, 5]"),
        ("robot.com_height=0", "robot.com_height", "(0, 3]"),
        ("controller.com_height=nan", "controller.com_height", "finite number"),
        ("noise.std=inf", "noise.std", "finite number"),
        ("controller.feedback=1", "controller.feedback", "true or false"),
        ("gait.step_length=0.5", "gait.step_length", "[-0.3, 0.3]"),
        ("pushes.0.time=99", "pushes.0.time", "within the run"),
        ("pushes.0.force=[1,2]", "pushes.0.force", "list of 3"),
        ("pushes.5.force=[1,2,3]", "pushes.5", "index from 0 to 1"),
        ("controller.com_boundary=wiggly", "controller.com_boundary", "'continuous'"),
        ("gait=3", "gait", "table"),
    ],
)
def test_bad_values_are_refused_naming_the_file_the_field_and_what_is_allowed(
    override, field, allowed
):
    with pytest.raises(ScenarioError) as info:
        load_scenario("push_forward_90", [override])
    msg = str(info.value)
    assert f"'{field}'" in msg and allowed in msg
    assert "push_forward_90.toml" in msg or msg.startswith("--set")


def test_bad_files_are_refused_with_the_file_named(tmp_path):
    cases = {
        "bad.toml": b"[gait\nsteps = 3",
        "latin1.toml": "description = 'caf\xe9'".encode("latin-1"),
        "unknown.toml": b"[gaitt]\nsteps = 3\n",
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ScenarioError, match=name):
            load_scenario(tmp_path / name)
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match="not a bundled scenario"):
        load_scenario("no_such_scenario")


def test_an_override_without_equals_sign_names_itself():
    with pytest.raises(ScenarioError, match="KEY=VALUE"):
        parse_override("gait.steps")
    assert parse_override("a.b=left") == ("a.b", "left")
    assert math.isnan(parse_override("a=nan")[1])
