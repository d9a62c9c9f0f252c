"""The biped MJCF: mass, COM, MuJoCo/Pinocchio agreement, names, collisions, standing still."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from walker.kinematics import qpos_mujoco_to_pinocchio
from walker.model_check import format_model_report, model_report
from walker.paths import MODEL_DIR
from walker.robot_model import load_robot_model

pytestmark = pytest.mark.xdist_group("test_biped_model")  # its module fixtures once

SCENE = MODEL_DIR / "biped" / "scene.xml"
ROBOT = MODEL_DIR / "biped" / "biped.xml"
ALL_SCENES = sorted(MODEL_DIR.glob("*/scene.xml"))
JOINT_NAMES = tuple(
    f"{side}_{joint}"
    for side in ("left", "right")
    for joint in ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
)
FRAME_TOLERANCE = 1e-9  # [m] MuJoCo's forward kinematics vs the lengths walker reads

TOTAL_MASS_KG = 30.0
MASS_TOL_KG = 0.01
COM_HEIGHT_M = 1.00
COM_HEIGHT_TOL_M = 0.005
COM_CENTRED_TOL_M = 1e-4
AGREEMENT_TOL = 1e-9
SOLE_HEIGHT_TOL_M = 1e-9
SOLE_SEPARATION_M = 0.10  # the paper's step width SW between foot centres
STAND_DURATION_S = 5.0
STAND_FINAL_DRIFT_M = 0.005
# Joint compliance makes the robot sag ~3 mm and sway with ~3 mm amplitude (period ~0.6 s)
# before it settles; the peak is bounded separately from the settled drift.
STAND_PEAK_DRIFT_M = 0.0075
STAND_FINAL_SPEED_MPS = 0.005
RANDOM_CONTROL_DURATION_S = 1.0
RANDOM_CONTROL_HOLD_STEPS = 20


@pytest.fixture(scope="module")
def report() -> dict:
    return model_report(load_robot_model("biped"), n_random=20, seed=0)


@pytest.fixture(scope="module")
def mj_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE))


def _home_data(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def test_total_mass_is_30_kg_in_mujoco_and_pinocchio(report: dict) -> None:
    assert report["total_mass_kg"]["mujoco"] == pytest.approx(TOTAL_MASS_KG, abs=MASS_TOL_KG)
    assert report["total_mass_kg"]["pinocchio"] == pytest.approx(TOTAL_MASS_KG, abs=MASS_TOL_KG)


def test_com_is_one_metre_high_and_centred_between_the_feet_at_home(report: dict) -> None:
    com = np.array(report["com_home_m"]["mujoco"])
    assert com[2] == pytest.approx(COM_HEIGHT_M, abs=COM_HEIGHT_TOL_M)
    assert np.all(np.abs(com[:2]) < COM_CENTRED_TOL_M)
    assert np.allclose(report["com_home_m"]["pinocchio"], com, atol=AGREEMENT_TOL)


def test_mujoco_and_pinocchio_agree_on_com_and_sites_at_home_and_random_configurations(
    report: dict,
) -> None:
    agreement = report["agreement"]
    assert agreement["n_random"] == 20
    for case in ("home", "random_max"):
        for name, value in agreement[case].items():
            assert value < AGREEMENT_TOL, f"{case} {name} differs by {value}"


def test_joint_order_is_left_leg_then_right_leg_in_both_libraries(report: dict) -> None:
    assert report["joint_order_matches"]
    assert [j["name"] for j in report["joints"]] == list(JOINT_NAMES)


def test_soles_touch_the_floor_exactly_and_are_one_step_width_apart_at_home(
    report: dict, mj_model: mujoco.MjModel
) -> None:
    data = _home_data(mj_model)
    left, right = data.site("left_sole").xpos, data.site("right_sole").xpos
    assert max(abs(left[2]), abs(right[2])) < SOLE_HEIGHT_TOL_M
    assert np.linalg.norm(left - right) == pytest.approx(SOLE_SEPARATION_M, abs=1e-12)
    for side in ("left", "right"):
        foot = report["feet"][side]
        assert (foot["sole_length_m"], foot["sole_width_m"]) == pytest.approx((0.20, 0.095))
        # walker's sole frame is where the model's own sole site is
        assert foot["sole_position_in_foot_m"] == [0.0, 0.0, -0.06]


def test_pinocchio_reads_the_same_home_keyframe_as_walker() -> None:
    model = pin.buildModelFromMJCF(str(ROBOT))
    from_parser = np.array(model.referenceConfigurations["home"])
    from_walker = qpos_mujoco_to_pinocchio(np.array(load_robot_model("biped").home_qpos))
    assert np.allclose(from_parser, from_walker, atol=1e-12)


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_leg_lengths_walker_reads_match_mujocos_frames_at_home(side):
    model = mujoco.MjModel.from_xml_path(str(SCENE))
    data = _home_data(model)
    pelvis, hip, knee, ankle = (
        data.body(name).xpos.copy()
        for name in ("pelvis", f"{side}_thigh", f"{side}_shank", f"{side}_ankle_link")
    )
    sole = data.site(f"{side}_sole").xpos.copy()
    leg = load_robot_model("biped").foot(side).leg
    assert abs(sole[2]) < FRAME_TOLERANCE  # home stands on the floor: heights are above it
    assert abs(hip[2] - leg.hip_height) < FRAME_TOLERANCE
    assert abs(abs(hip[1] - pelvis[1]) - leg.hip_lateral) < FRAME_TOLERANCE
    assert abs(np.linalg.norm(hip - knee) - leg.thigh) < FRAME_TOLERANCE
    assert abs(np.linalg.norm(knee - ankle) - leg.shank) < FRAME_TOLERANCE
    assert abs(ankle[2] - sole[2] - leg.ankle_height) < FRAME_TOLERANCE
    assert leg.knee_offset == 0.0


def test_actuators_are_position_servos_named_after_their_joints_in_joint_order(
    mj_model: mujoco.MjModel,
) -> None:
    names = [mj_model.actuator(i).name for i in range(mj_model.nu)]
    joints = [mj_model.joint(mj_model.actuator_trnid[i, 0]).name for i in range(mj_model.nu)]
    assert names == joints == list(JOINT_NAMES)
    assert np.all(mj_model.actuator_gainprm[:, 0] >= 300)
    assert np.allclose(mj_model.actuator_gainprm[:, 0], -mj_model.actuator_biasprm[:, 1])
    assert np.all(mj_model.actuator_forcelimited == 1)


def test_required_sites_sensors_bodies_and_geoms_exist(mj_model: mujoco.MjModel) -> None:
    for site in ("left_sole", "right_sole", "left_ankle", "right_ankle", "imu"):
        mj_model.site(site)
    for sensor in (
        "left_foot_force",
        "left_foot_torque",
        "right_foot_force",
        "right_foot_torque",
        "imu_quat",
        "imu_gyro",
        "imu_accel",
    ):
        mj_model.sensor(sensor)
    for body in ("pelvis", "left_foot", "right_foot"):
        mj_model.body(body)
    for geom in ("floor", "left_foot_collision", "right_foot_collision"):
        mj_model.geom(geom)
    assert mj_model.opt.timestep == pytest.approx(0.001)
    assert mj_model.opt.gravity[2] == pytest.approx(-9.81)


def test_robot_geoms_can_collide_with_the_floor_only(mj_model: mujoco.MjModel) -> None:
    floor = mj_model.geom("floor").id
    robot = [g for g in range(mj_model.ngeom) if g != floor]

    def can_collide(a: int, b: int) -> bool:
        return bool(
            (mj_model.geom_contype[a] & mj_model.geom_conaffinity[b])
            or (mj_model.geom_contype[b] & mj_model.geom_conaffinity[a])
        )

    for i, a in enumerate(robot):
        for b in robot[i + 1 :]:
            assert not can_collide(a, b), (mj_model.geom(a).name, mj_model.geom(b).name)
    for foot in ("left_foot_collision", "right_foot_collision"):
        assert can_collide(floor, mj_model.geom(foot).id)
    visual = [g for g in robot if mj_model.geom_group[g] == 2]
    assert visual and all(not can_collide(floor, g) for g in visual)


@pytest.mark.parametrize("scene", ALL_SCENES, ids=lambda p: p.parent.name)
def test_every_scene_steps_one_second_with_random_controls_without_warnings(scene: Path) -> None:
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = _home_data(model)
    rng = np.random.default_rng(0)
    lower, upper = model.actuator_ctrlrange.T
    for step in range(round(RANDOM_CONTROL_DURATION_S / model.opt.timestep)):
        if step % RANDOM_CONTROL_HOLD_STEPS == 0:
            data.ctrl[:] = rng.uniform(lower, upper)
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.all(np.isfinite(data.qpos))


def test_robot_stands_still_for_five_seconds_holding_home_targets(
    mj_model: mujoco.MjModel,
) -> None:
    data = _home_data(mj_model)
    floor = mj_model.geom("floor").id
    feet = {mj_model.geom("left_foot_collision").id, mj_model.geom("right_foot_collision").id}
    start = data.qpos[:3].copy()
    peak = 0.0
    for _ in range(round(STAND_DURATION_S / mj_model.opt.timestep)):
        mujoco.mj_step(mj_model, data)
        peak = max(peak, float(np.linalg.norm(data.qpos[:3] - start)))
        for contact in data.contact[: data.ncon]:
            pair = {contact.geom1, contact.geom2}
            assert floor in pair and pair - {floor} <= feet, pair
    assert np.linalg.norm(data.qpos[:3] - start) < STAND_FINAL_DRIFT_M
    assert peak < STAND_PEAK_DRIFT_M
    assert np.linalg.norm(data.qvel[:3]) < STAND_FINAL_SPEED_MPS
    assert [w.number for w in data.warning] == [0] * len(data.warning)


def test_ankle_force_sensors_carry_the_weight_above_the_ankles_when_standing(
    mj_model: mujoco.MjModel,
) -> None:
    data = _home_data(mj_model)
    for _ in range(2000):
        mujoco.mj_step(mj_model, data)
    mujoco.mj_forward(mj_model, data)
    feet_mass = mj_model.body("left_foot").mass[0] + mj_model.body("right_foot").mass[0]
    weight_above = (TOTAL_MASS_KG - feet_mass) * 9.81
    # Force sensors report the parent-on-child force in the site frame (z up at home).
    fz = data.sensor("left_foot_force").data[2] + data.sensor("right_foot_force").data[2]
    assert abs(fz) == pytest.approx(weight_above, rel=0.01)


def test_format_model_report_names_the_key_numbers(report: dict) -> None:
    text = format_model_report(report)
    assert "30.000000" in text
    for joint in JOINT_NAMES:
        assert joint in text
