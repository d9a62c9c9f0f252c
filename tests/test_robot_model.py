"""The robot as data: what walker reads from an MJCF, checked against the model itself, and the
robots it refuses, by name, each with a message that names the file and what is wrong."""

from __future__ import annotations

import contextlib
import io
import math
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
from robot_variants import Variant, write_variant

from walker.cli import main
from walker.errors import ModelError, ScenarioError
from walker.robot_model import (
    MIN_KNEE_BEND,
    bundled_robots,
    load_robot_model,
    make_spec,
)
from walker.scenario import load_scenario

pytestmark = pytest.mark.xdist_group("test_robot_model")  # its module fixtures once

FRAME_TOLERANCE = 1e-9  # [m] walker's frames against MuJoCo's kinematics
POLYGON_TOLERANCE = 1e-9  # [m]
ROBOTS = sorted(bundled_robots())


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return load_robot_model(request.param)


def _home(robot):
    spec = make_spec(robot)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = robot.home_qpos
    mujoco.mj_forward(model, data)
    return model, data


def test_every_bundled_robot_loads_with_two_feet_six_joint_legs_and_actuated_joints(robot):
    assert robot.left.body != robot.right.body
    for foot in robot.feet:
        assert len(foot.leg_joints) >= 6 and foot.ankle_joints == foot.leg_joints[-2:]
        assert foot.hip_joints == foot.leg_joints[:3]
    legs = {j for f in robot.feet for j in f.leg_joints}
    assert set(robot.posture_joints) == set(robot.joint_names) - legs
    assert all(j.actuator.kind in ("position", "motor") for j in robot.joints)


def test_the_left_foot_is_on_the_bases_left_and_the_soles_are_flat_on_the_floor_at_home(robot):
    model, data = _home(robot)
    base = model.body(robot.base_body).id
    rotation = data.xmat[base].reshape(3, 3)
    for foot in robot.feet:
        site = data.site(foot.sole_frame)
        lateral = (rotation.T @ (site.xpos - data.xpos[base]))[1]
        assert np.sign(lateral) == foot.sign
        assert abs(site.xpos[2] - robot.ground_offset) < 1e-6  # on the floor
        assert np.allclose(site.xmat.reshape(3, 3)[:, 2], [0.0, 0.0, 1.0], atol=1e-6)  # flat


def test_the_sole_polygon_holds_every_floor_contact_point_of_the_foot_standing_at_home(robot):
    """Step the home posture: every contact of a foot with the floor lies inside its polygon."""
    model, data = _home(robot)
    for _ in range(200):  # the servos on their home targets: the contacts settle
        data.ctrl[:] = [j.home * j.actuator.gear for j in robot.joints]
        mujoco.mj_step(model, data)
    for foot in robot.feet:
        site = data.site(foot.sole_frame)
        rotation = site.xmat.reshape(3, 3)
        geoms = {model.geom(name).id for name in foot.collision_geoms}
        polygon = np.array(foot.sole_polygon)
        points = [
            (rotation.T @ (c.pos - site.xpos))[:2]
            for c in data.contact[: data.ncon]
            if c.geom1 in geoms or c.geom2 in geoms
        ]
        assert points, f"the {foot.side} foot does not touch the floor"
        lo, hi = polygon.min(axis=0), polygon.max(axis=0)
        for p in points:
            assert np.all(p >= lo - 2e-3) and np.all(p <= hi + 2e-3), (p, lo, hi)


def test_the_ankle_point_lies_on_both_ankle_axes(robot):
    model, data = _home(robot)
    for foot in robot.feet:
        ankle = data.site(foot.ankle_frame).xpos
        for name in foot.ankle_joints:
            j = model.joint(name).id
            anchor, axis = data.xanchor[j], data.xaxis[j]
            off = ankle - anchor
            assert np.linalg.norm(off - (off @ axis) * axis) < 1e-6, name


def test_the_legs_reach_is_the_law_of_cosines_about_the_knee_and_holds_the_home_stance(robot):
    for foot in robot.feet:
        leg = foot.leg
        a, b, s = leg.thigh, leg.shank, leg.knee_offset
        assert leg.reach == pytest.approx(
            math.sqrt(s * s + a * a + b * b + 2 * a * b * math.cos(MIN_KNEE_BEND))
        )
        assert leg.reach < leg.length
        # at home the hip stands above the ankle, within the reach
        assert leg.hip_height - leg.ankle_height < leg.reach


def test_mass_and_com_height_are_the_models_own(robot):
    model, data = _home(robot)
    base = model.body(robot.base_body).id
    assert robot.mass_exact == pytest.approx(float(model.body_subtreemass[base]), abs=1e-12)
    com = float(data.subtree_com[base][2]) - robot.ground_offset
    assert robot.com_height_exact == pytest.approx(com, abs=1e-12)
    assert robot.com_height == round(com, 4)


def test_the_second_humanoid_is_unlike_the_biped_as_its_readme_says():
    h = load_robot_model("humanoid")
    assert 30.0 <= h.mass <= 40.0 and 0.6 <= h.com_height <= 0.7
    assert h.drive == "servo" and h.timestep != 0.001
    axes = [mujoco.mjtGeom.mjGEOM_CAPSULE]  # noqa: F841 - the soles are capsules, in pairs:
    model = make_spec(h).compile()
    for foot in h.feet:
        for name in foot.sole_geoms:
            g = model.geom(name).id
            assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
        assert [n.split("_")[-1] for n in foot.hip_joints] == ["pitch", "roll", "yaw"]
    assert len(h.posture_joints) >= 7  # waist, head and two 3-joint arms
    leg_kp = [j.actuator.kp for j in h.joints if j.name in h.left.leg_joints[:4]]
    ankle_kp = [j.actuator.kp for j in h.joints if j.name in h.left.ankle_joints]
    assert all(75 <= k <= 200 for k in leg_kp) and all(20 <= k <= 40 for k in ankle_kp)
    assert not any("_sole" in s or "_ankle" in s for s in _site_names(model) if "walker" not in s)


def _site_names(model):
    return [model.site(i).name for i in range(model.nsite)]


# -- robots walker refuses -------------------------------------------------------------------
BIPED_DIR = Path(bundled_robots()["biped"]).parent
HUMANOID_DIR = Path(bundled_robots()["humanoid"]).parent


def _copy(tmp_path: Path, source: Path) -> Path:
    target = tmp_path / source.name
    shutil.copytree(source, target)
    return target


def _edit(path: Path, edit) -> Path:
    tree = ET.parse(path)
    edit(tree.getroot())
    tree.write(path)
    return path


def _refused(model: Path | str, *match: str, **feet) -> str:
    with pytest.raises(ModelError) as info:
        load_robot_model(str(model), feet.get("left"), feet.get("right"))
    message = str(info.value)
    for needle in match:
        assert re.search(needle, message), (needle, message)
    return message


def test_a_missing_file_is_refused_naming_it(tmp_path):
    _refused(tmp_path / "nowhere.xml", "nowhere.xml", "no such file")


def test_an_mjcf_that_does_not_compile_is_refused_with_mujocos_reason(tmp_path):
    bad = tmp_path / "robot.xml"
    bad.write_text(
        '<mujoco><worldbody><body><geom class="nosuchclass"/></body></worldbody></mujoco>'
    )
    _refused(bad, "robot.xml", "MuJoCo cannot (read|compile)")


def test_a_keyframe_of_the_wrong_size_is_refused(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def shorten(root):
        key = root.find(".//key[@name='home']")
        key.set("qpos", " ".join(key.get("qpos").split()[:-1]))

    _edit(robot, shorten)
    _refused(robot, "biped.xml", "keyframe 'home' has 18 qpos values", "nq 19")


def test_a_joint_without_an_actuator_is_refused_naming_it(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def drop(root):
        actuators = root.find("actuator")
        actuators.remove(actuators.find("position[@joint='right_knee']"))
        del root.find(".//key[@name='home']").attrib["ctrl"]

    _edit(robot, drop)
    _refused(robot, "biped.xml", "joints without an actuator: right_knee")


def test_a_leg_with_fewer_than_six_joints_is_refused(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def merge(root):
        foot = root.find(".//body[@name='left_foot']")
        foot.remove(foot.find("joint"))
        actuators = root.find("actuator")
        actuators.remove(actuators.find("position[@joint='left_ankle_roll']"))
        key = root.find(".//key[@name='home']")
        qpos = key.get("qpos").split()
        key.set("qpos", " ".join(qpos[:12] + qpos[13:]))  # the left ankle roll's: 7 + 5
        del key.attrib["ctrl"]

    _edit(robot, merge)
    _refused(robot, "biped.xml", "the left leg .* has 5 joints", "at least 6")


def test_a_named_foot_without_collision_geometry_is_refused(tmp_path):
    _refused("biped", "biped", "no collision geometry", left="left_ankle_link", right="right_foot")


def test_a_named_foot_that_does_not_exist_is_refused_naming_the_bodies(tmp_path):
    message = _refused("biped", "robot.left_foot", "no body named 'left_toe'", left="left_toe")
    assert "pelvis" in message


def test_soles_that_cannot_touch_the_floor_are_refused(tmp_path):
    scene = _copy(tmp_path, BIPED_DIR) / "scene.xml"

    def untouchable(root):
        floor = root.find(".//geom[@name='floor']")
        floor.set("contype", "0")
        floor.set("conaffinity", "0")

    _edit(scene, untouchable)
    _refused(scene, "scene.xml", "sole .* has no contact with the floor")


def test_three_legs_make_the_feet_ambiguous_and_naming_them_settles_it(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def third_leg(root):
        pelvis = root.find(".//body[@name='pelvis']")
        leg = ET.fromstring(ET.tostring(pelvis.find("body[@name='left_hip_yaw_link']")))
        for element in leg.iter():
            if element.get("name"):
                element.set("name", element.get("name").replace("left_", "middle_"))
        leg.set("pos", "0 0 0")
        pelvis.append(leg)
        actuators = root.find("actuator")
        for a in list(actuators):
            if a.get("joint", "").startswith("left_"):
                new = ET.SubElement(actuators, a.tag, dict(a.attrib))
                new.set("name", a.get("name").replace("left_", "middle_"))
                new.set("joint", a.get("joint").replace("left_", "middle_"))
        key = root.find(".//key[@name='home']")
        bend = "0 0 -0.3 0.6 -0.3 0"
        key.set("qpos", key.get("qpos") + " " + bend)
        key.set("ctrl", key.get("ctrl") + " " + bend)

    _edit(robot, third_leg)
    _refused(robot, "biped.xml", "cannot tell the two feet apart", "robot.left_foot")
    named = load_robot_model(str(robot), "left_foot", "right_foot")
    assert (named.left.body, named.right.body) == ("left_foot", "right_foot")
    assert "middle_knee" in named.posture_joints


def test_actuators_too_weak_to_hold_the_robot_at_home_are_refused(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def weaken(root):
        for position in root.iter("position"):
            if position.get("forcerange"):
                position.set("forcerange", "-5 5")

    _edit(robot, weaken)
    _refused(robot, "biped.xml", "cannot hold the robot at home", "knee")


def test_an_actuator_that_is_neither_a_servo_nor_a_motor_is_refused(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def velocity(root):
        actuators = root.find("actuator")
        servo = actuators.find("position[@joint='left_hip_yaw']")
        actuators.remove(servo)
        ET.SubElement(actuators, "velocity", {"name": "left_hip_yaw", "joint": "left_hip_yaw"})

    _edit(robot, velocity)
    _refused(
        robot, "biped.xml", "actuator 'left_hip_yaw'", "neither a position servo .* nor a motor"
    )


def test_a_robot_mixing_servos_and_motors_is_refused_naming_the_motors(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def motor(root):
        actuators = root.find("actuator")
        actuators.remove(actuators.find("position[@joint='left_knee']"))
        ET.SubElement(actuators, "motor", {"name": "left_knee", "joint": "left_knee",
                                           "ctrlrange": "-200 200"})  # fmt: skip

    _edit(robot, motor)
    _refused(robot, "biped.xml", "mix position servos and torque motors", "motors: left_knee")


def test_servos_too_soft_to_hold_the_robot_within_their_control_range_are_refused(tmp_path):
    """A position servo driven as it is exerts at most kp times the room its reference has
    before the end of its control range: kp 1 N m/rad cannot hold a knee."""
    robot = _copy(tmp_path, HUMANOID_DIR) / "humanoid.xml"

    def soften(root):
        for position in root.iter("position"):
            if position.get("kp"):
                position.set("kp", "1")
                position.set("kv", "0.1")

    _edit(robot, soften)
    _refused(robot.with_name("scene.xml"), "scene.xml", "cannot hold the robot at home",
             r"a servo of kp 1 N m/rad")  # fmt: skip


def test_ankles_that_cannot_move_the_centre_of_pressure_over_the_soles_middle_are_refused(tmp_path):
    """The bundled humanoid with every servo 0.3 as stiff: it stands, but a stance ankle (kp 12
    N m/rad, 1.2 rad from its range's end) cannot carry the weight a quarter of the way to the
    sole's front edge; let through, it falls at 1.1 s. At 0.4 as stiff it is accepted and walks
    (tests/test_robot_variants.py)."""
    robot = _copy(tmp_path, HUMANOID_DIR) / "humanoid.xml"
    write_variant(robot, robot, Variant(stiffness=0.3))
    _refused(robot.with_name("scene.xml"), "scene.xml", "the ankles cannot balance the robot on "
             "one foot", "at the front of the sole's middle", "ankle_pitch")  # fmt: skip


def test_a_bad_robot_exits_two_from_the_command_line_naming_robot_model_and_the_file(tmp_path):
    robot = _copy(tmp_path, BIPED_DIR) / "biped.xml"

    def drop(root):
        root.find("actuator").remove(root.find("actuator")[0])
        del root.find(".//key[@name='home']").attrib["ctrl"]

    _edit(robot, drop)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["run", "--set", f'robot.model="{robot}"', "--out", str(tmp_path / "out")])
    assert rc == 2
    line = err.getvalue()
    assert "field 'robot.model'" in line and str(robot) in line and "without an actuator" in line
    assert line.count("\n") == 1 and not (tmp_path / "out").exists()


# -- where the model comes from --------------------------------------------------------------
def test_a_relative_robot_model_starts_at_the_scenario_file(tmp_path):
    copy = _copy(tmp_path, BIPED_DIR)
    scenario = tmp_path / "walk.toml"
    scenario.write_text(f'[robot]\nmodel = "{copy.name}/scene.xml"\n[gait]\nsteps = 2\n')
    s = load_scenario(scenario)
    assert s.robot.model == str((copy / "scene.xml").resolve())
    with pytest.raises(ScenarioError, match="field 'robot.model'"):
        load_scenario(scenario, ["robot.model=nowhere/scene.xml"])


def test_a_robot_file_without_a_floor_gets_walkers_ground_plane(tmp_path):
    robot = load_robot_model(str(BIPED_DIR / "biped.xml"))
    assert not robot.has_floor
    model = make_spec(robot).compile()
    assert model.geom("walker_floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    assert robot.mass == load_robot_model("biped").mass


def test_a_model_without_a_keyframe_gets_a_home_posture_with_the_knees_bent(tmp_path):
    robot = _copy(tmp_path, HUMANOID_DIR) / "humanoid.xml"
    _edit(robot, lambda root: root.remove(root.find("keyframe")))
    model = load_robot_model(str(robot.parent / "scene.xml"))
    assert model.home_source == "computed" and model.home_keyframe is None
    for foot in model.feet:
        knee = model.joints[model.joint_index(foot.knee_joints[0])]
        assert abs(knee.home) >= MIN_KNEE_BEND
    assert abs(model.ground_offset) < 1e-6  # it stands on the floor
