import math

import numpy as np
import pytest

from walker import ScenarioError, bundled_scenarios, load_scenario
from walker.feasibility import hip_yaw_limit, leg_geometry, worst_leg_extension
from walker.robot_model import MIN_KNEE_BEND, load_robot_model
from walker.scenario import Gait, Scenario, _check, parse_override

# biped.xml by hand: pelvis pos z (= home qpos[2]), hip_yaw_link pos y, shank and ankle_link pos z,
# sole site pos z; the default sole width (robot.foot_width)
BIPED_HIP_HEIGHT = 0.9198028402130  # [m]
BIPED_HIP_LATERAL = 0.05  # [m]
BIPED_THIGH = BIPED_SHANK = 0.45  # [m]
BIPED_ANKLE_HEIGHT = 0.06  # [m]
FOOT_WIDTH = 0.095  # [m]
BIPED_HIP_YAW_RANGE = 0.6  # [rad] left_hip_yaw / right_hip_yaw range="-0.6 0.6"
EXACT = 1e-12  # [m] float rounding in a hand-computed length
ROBOT = load_robot_model()  # the default: the bundled biped, whose numbers are above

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
        ("gait.step_length=5", "gait.step_length", "[-3, 3]"),
        ("gait.step_length=0.5", "gait.step_length", "beyond the leg's reach"),
        ("robot.model=no/such/robot.xml", "robot.model", "no such file"),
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


def test_the_legs_are_read_from_the_robot_model_file():
    for side in ("left", "right"):
        leg = leg_geometry(ROBOT, side)
        assert leg is not None
        assert leg.hip_lateral == pytest.approx(BIPED_HIP_LATERAL, abs=EXACT)
        assert leg.hip_height == pytest.approx(BIPED_HIP_HEIGHT, abs=EXACT)
        assert leg.thigh == pytest.approx(BIPED_THIGH, abs=EXACT)
        assert leg.shank == pytest.approx(BIPED_SHANK, abs=EXACT)
        assert leg.ankle_height == pytest.approx(BIPED_ANKLE_HEIGHT, abs=EXACT)
        # equal segments: the law of cosines is (thigh + shank) * cos(bend / 2) = 0.8930 m
        hand = (BIPED_THIGH + BIPED_SHANK) * math.cos(MIN_KNEE_BEND / 2)
        assert leg.reach == pytest.approx(hand, abs=EXACT)


def test_feet_that_would_collide_are_refused_naming_step_lateral_with_the_gap_and_the_sole():
    for lateral in (0.08, -0.08):  # 0.1 - 0.08 = 0.020 m between the sole centres < 0.095 m
        with pytest.raises(ScenarioError) as info:
            load_scenario("ten_steps", {"gait.step_width": 0.1, "gait.step_lateral": lateral})
        msg = str(info.value)
        assert "field 'gait.step_lateral'" in msg and "feet would collide" in msg
        assert "= 0.020 m" in msg and "robot.foot_width 0.095 m" in msg
        assert "|step_lateral| <= step_width - robot.foot_width = 0.005 m" in msg


def test_a_sideways_gap_of_exactly_the_sole_width_is_allowed_and_a_tenth_of_a_mm_less_is_not():
    s = load_scenario("ten_steps", {"gait.step_width": 0.195, "gait.step_lateral": 0.1})
    assert s.gait.step_width - abs(s.gait.step_lateral) == pytest.approx(FOOT_WIDTH, abs=EXACT)
    with pytest.raises(ScenarioError, match="field 'gait.step_lateral'"):
        load_scenario("ten_steps", {"gait.step_width": 0.195, "gait.step_lateral": 0.1001})


def test_without_sideways_advance_a_step_width_under_the_sole_width_names_step_width():
    with pytest.raises(ScenarioError) as info:
        load_scenario("ten_steps", {"gait.step_width": 0.09})
    msg = str(info.value)
    assert "field 'gait.step_width'" in msg
    assert "must be at least robot.foot_width (0.095 m) or the feet overlap" in msg


def test_a_step_the_leg_cannot_reach_is_refused_with_the_distance_and_the_limit():
    # 0.6 m steps, feet 0.1 m apart: the pelvis midway is 0.3 m from each ankle fore-aft, each
    # ankle under its hip (0.1 / 2 - 0.05 = 0), 0.9198 - 0.06 = 0.8598 m below it
    dz = BIPED_HIP_HEIGHT - BIPED_ANKLE_HEIGHT
    distance = math.sqrt(0.3**2 + 0.0**2 + dz**2)  # 0.9106 m
    limit = (BIPED_THIGH + BIPED_SHANK) * math.cos(MIN_KNEE_BEND / 2)  # 0.8930 m
    assert distance > limit
    with pytest.raises(ScenarioError) as info:
        _check(Scenario(gait=Gait(step_length=0.6, step_width=0.1)), "hand")
    msg = str(info.value)
    assert "field 'gait.step_length'" in msg and "beyond the leg's reach" in msg
    assert f"{distance:.3f} m" in msg and f"{limit:.3f} m" in msg
    # the longest step at this width: 2 * sqrt(limit^2 - dz^2) = 0.482 m
    assert f"|step_length| <= {2 * math.sqrt(limit**2 - dz**2):.3f} m" in msg


def test_the_corner_of_the_gait_envelope_loads_and_stretches_the_leg_to_0_8785_m():
    s = load_scenario(
        "ten_steps", {"gait.step_length": 0.3, "gait.step_lateral": 0.1, "gait.step_width": 0.2}
    )
    # landing 0.3 m ahead and 0.2 + 0.1 m aside: dx = 0.15, dy = 0.15 - 0.05, dz = 0.8598 m
    hand = math.sqrt(0.15**2 + 0.10**2 + (BIPED_HIP_HEIGHT - BIPED_ANKLE_HEIGHT) ** 2)
    leg = leg_geometry(ROBOT, "left")
    assert leg is not None
    assert worst_leg_extension(s.gait, leg) == pytest.approx(hand, abs=EXACT)
    assert hand == pytest.approx(0.8785, abs=5e-5) and hand < leg.reach


def test_step_timing_needs_step_adjustment_and_swing_bounds_around_single_support():
    with pytest.raises(ScenarioError, match="field 'step_adjustment.timing'.*enabled = true"):
        load_scenario("ten_steps", ["step_adjustment.timing=true"])
    on = ["step_adjustment.enabled=true", "step_adjustment.timing=true"]
    s = load_scenario("ten_steps", on)
    assert s.step_adjustment.timing and s.step_adjustment.min_swing_time == 0.2
    with pytest.raises(ScenarioError, match="field 'step_adjustment.min_swing_time'.*1 s"):
        load_scenario("ten_steps", [*on, "step_adjustment.min_swing_time=1.1"])
    with pytest.raises(ScenarioError, match="field 'step_adjustment.max_swing_time'.*0.8 s"):
        load_scenario(
            "ten_steps",
            [*on, "gait.double_support_duration=0.2", "step_adjustment.max_swing_time=0.7"],
        )
    # the bounds only matter with timing on
    assert load_scenario("ten_steps", ["step_adjustment.min_swing_time=1.1"])


def test_the_timing_reach_box_must_be_within_the_legs_reach_and_wider_than_the_feet_apart():
    on = ["step_adjustment.enabled=true", "step_adjustment.timing=true"]
    leg = leg_geometry(ROBOT, "left")
    assert leg is not None
    back, forward, out = load_scenario("ten_steps", on).step_adjustment.reach
    # the default's far corner (0.4 m ahead, 0.3 m out): the hip at home height midway
    far = math.hypot(0.2, 0.15 - leg.hip_lateral, BIPED_HIP_HEIGHT - BIPED_ANKLE_HEIGHT)
    assert leg.extension(forward, out) == pytest.approx(far, abs=EXACT) and far < leg.reach
    beyond = "step_adjustment.reach=[0.3, 0.6, 0.3]"  # 0.916 m from the hip
    with pytest.raises(
        ScenarioError, match=r"field 'step_adjustment.reach'.*0\.916 m from the hip"
    ):
        load_scenario("ten_steps", [*on, beyond])
    with pytest.raises(ScenarioError, match="field 'step_adjustment.reach'.*min_foot_separation"):
        load_scenario("ten_steps", [*on, "step_adjustment.reach=[0.3, 0.4, 0.05]"])
    assert load_scenario("ten_steps", [beyond])  # only timing uses it


# -- turning gaits and footstep lists ---------------------------------------------------------
TURN_SCENARIOS = ("turn_in_place_90", "circle", "footstep_list")


def test_the_turning_scenarios_load_and_end_where_their_names_say():
    assert set(TURN_SCENARIOS) <= set(bundled_scenarios())
    headings = {"turn_in_place_90": 90.0, "circle": 360.0, "footstep_list": 0.0}
    for name in TURN_SCENARIOS:
        plan = load_scenario(name).footstep_plan()
        assert math.degrees(plan.final_heading()) == pytest.approx(headings[name], abs=1e-9)
    circle = load_scenario("circle")
    assert circle.gait.steps == 21  # 20 turning steps and the closing one
    listed = load_scenario("footstep_list")
    assert listed.gait.steps == len(listed.footsteps) == listed.footstep_plan().steps
    yaws = [f.yaw for f in listed.footsteps]
    assert max(yaws) > 0 and yaws[-1] == 0.0  # it turns left, then back right


def test_the_hips_yaw_range_is_read_from_the_robot_model_file():
    assert hip_yaw_limit(ROBOT) == pytest.approx(BIPED_HIP_YAW_RANGE, abs=EXACT)


def test_a_turn_beyond_the_hips_yaw_range_is_refused_naming_gait_turn():
    limit = math.degrees(BIPED_HIP_YAW_RANGE)  # 34.4 deg
    load_scenario("turn_in_place_90", {"gait.turn": 30.0, "gait.step_width": 0.2})
    with pytest.raises(ScenarioError) as info:
        load_scenario("turn_in_place_90", {"gait.turn": limit + 0.1, "gait.step_width": 0.2})
    msg = str(info.value)
    assert "field 'gait.turn'" in msg and "hips' yaw range" in msg
    assert f"|turn| <= {limit:.1f} deg" in msg


def test_a_turn_too_sharp_for_the_step_is_refused_with_the_sharpest_one_allowed():
    # SW 0.1 m leaves 5 mm between the 0.095 m soles: the outer foot's chord cuts the inner sole
    with pytest.raises(ScenarioError) as info:
        load_scenario("circle", {"gait.step_width": 0.1})
    msg = str(info.value)
    assert "field 'gait.turn'" in msg and "turn too sharp for the step" in msg
    assert "feet would collide" in msg and "stance foot's frame" in msg
    allowed = float(msg.split("allowed: |turn| <= ")[1].split(" deg")[0])
    assert 0 < allowed < 18.0
    # the bound is tight to its rounding: allowed passes, allowed + 0.1 deg does not
    load_scenario("circle", {"gait.step_width": 0.1, "gait.turn": allowed - 0.05})
    with pytest.raises(ScenarioError, match="field 'gait.turn'"):
        load_scenario("circle", {"gait.step_width": 0.1, "gait.turn": allowed + 0.1})


def _listed(tmp_path, steps, gait=""):
    text = "[gait]\nstep_width = 0.15\n" + gait
    for x, y, yaw in steps:
        text += f"[[footsteps]]\nx = {x!r}\ny = {y!r}\nyaw = {yaw!r}\n"
    path = tmp_path / "listed.toml"
    path.write_text(text)
    return path


def test_a_footstep_list_replaces_the_generated_steps(tmp_path):
    s = load_scenario(_listed(tmp_path, [(0.1, 0.075, 10.0), (0.2, -0.075, 20.0)]))
    assert s.gait.steps == 2 and s.walk_time == 4 * s.gait.step_duration
    plan = s.footstep_plan()
    np.testing.assert_allclose(plan.landings, [[0.1, 0.075], [0.2, -0.075]])
    np.testing.assert_allclose(np.degrees(plan.landing_yaws), [10.0, 20.0])
    for key, value in (("steps", 1), ("step_length", 0.1), ("step_lateral", 0.0), ("turn", 5.0)):
        with pytest.raises(ScenarioError) as info:  # valid values, but the list gives the steps
            load_scenario(_listed(tmp_path, [(0.1, 0.075, 0.0)], f"{key} = {value}\n"))
        assert f"field 'gait.{key}'" in str(info.value) and "[[footsteps]]" in str(info.value)
    with pytest.raises(ScenarioError, match="field 'gait.steps'"):
        load_scenario("footstep_list", ["gait.steps=3"])


@pytest.mark.parametrize(
    ("steps", "field", "words"),
    [
        # 0.6 m ahead of the right foot: dx 0.3 m from the pelvis, beyond the 0.893 m reach
        ([(0.6, 0.075, 0.0)], "footsteps.0.x", "beyond the leg's reach"),
        # the right foot lands left of the left foot: through it
        ([(0.1, 0.075, 0.0), (0.3, 0.2, 0.0)], "footsteps.1.y", "placed through the other one"),
        # beside the right foot but 0.06 m from its centre: the 0.095 m soles overlap
        ([(0.0, -0.015, 0.0)], "footsteps.0.y", "feet would collide"),
        # a second step turning 40 deg from the first one's heading
        ([(0.1, 0.075, 0.0), (0.2, -0.075, 40.0)], "footsteps.1.yaw", "hips' yaw range"),
    ],
)
def test_a_footstep_the_robot_cannot_take_is_refused_naming_it(tmp_path, steps, field, words):
    with pytest.raises(ScenarioError) as info:
        load_scenario(_listed(tmp_path, steps))
    msg = str(info.value)
    assert f"field '{field}'" in msg and words in msg, msg


def test_a_footstep_without_x_or_y_is_refused_naming_it(tmp_path):
    path = tmp_path / "missing.toml"
    path.write_text("[[footsteps]]\nx = 0.1\ny = 0.05\n[[footsteps]]\ny = -0.05\n")
    with pytest.raises(ScenarioError, match="field 'footsteps.1.x': missing"):
        load_scenario(path)


def test_the_sharpest_turn_in_place_allowed_is_where_the_heels_touch():
    # SW 0.15 m, soles 0.2 x 0.095 m: 2 atan((0.15 - 0.095) / 0.2) = 30.75 deg (test_footsteps)
    with pytest.raises(ScenarioError) as info:
        load_scenario("turn_in_place_90", {"gait.turn": 34.0})
    allowed = float(str(info.value).split("allowed: |turn| <= ")[1].split(" deg")[0])
    assert allowed == pytest.approx(math.degrees(2 * math.atan(0.055 / 0.2)), abs=0.06)
