"""Ten steps on robots no bundled file names: the bundled biped at other sizes, masses and servo
stiffnesses (``tests/robot_variants.py``), made here from its MJCF and walked on the full body with
nothing set but ``robot.model``.

The four corners of the issue's ranges that are hardest (the smallest and the largest robot at the
softest servos, 1/500 of the biped's kp and kv, and the two mass extremes at its own stiffness) and
six variants drawn from the ranges by seed. Each must walk its ten steps as the bundled robots do:
every landing within a centimetre of its plan and the DCM tracked within a centimetre RMS.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from robot_variants import STIFFNESS_RANGE, Variant, write_motor_variant, write_variant

import walker
from walker.interfaces import MOTOR_IMPEDANCE_HZ, RobotDescription
from walker.robot_model import load_robot_model

pytestmark = pytest.mark.slow

SOFTEST = STIFFNESS_RANGE[0]
VARIANTS = [
    Variant(0.7, 1.4, SOFTEST),
    Variant(1.2, 0.7, SOFTEST),
    Variant(1.2, 1.4, 1.0),
    Variant(0.7, 0.7, 1.0),
    *(Variant.drawn(seed) for seed in range(6)),
]
LANDING_LIMIT = 0.01  # [m] as the bundled scenarios on the full body (tests/sim)
DCM_RMS_LIMIT = 0.01  # [m] per plane
BIPED_FILE = Path(load_robot_model("biped").pinocchio_path)
HUMANOID = load_robot_model("humanoid")


def test_the_variants_span_the_ranges():
    scales = [v.scale for v in VARIANTS]
    masses = [v.mass for v in VARIANTS]
    assert min(scales) == 0.7 and max(scales) == 1.2
    assert min(masses) == 0.7 and max(masses) == 1.4
    assert min(v.stiffness for v in VARIANTS) == pytest.approx(1 / 500)
    assert len(set(VARIANTS)) == len(VARIANTS) >= 10


@pytest.mark.parametrize("variant", VARIANTS, ids=str)
def test_a_variant_of_the_biped_walks_ten_steps_on_its_plan(variant, tmp_path):
    model = write_variant(BIPED_FILE, tmp_path / "robot.xml", variant)
    scenario = walker.load_scenario("ten_steps", [f'robot.model="{model}"'])
    robot = scenario.robot_model
    # walker read the variant, not the biped
    assert robot.mass == pytest.approx(30.0 * variant.mass * variant.scale**3, rel=1e-3)
    assert robot.com_height == pytest.approx(variant.scale, rel=1e-3)
    s = walker.run(scenario, "mujoco").summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == 10
    assert max(s["landing_errors_m"]) < LANDING_LIMIT, s["landing_errors_m"]
    assert s["rms_dcm_error_m"]["x"] < DCM_RMS_LIMIT
    assert s["rms_dcm_error_m"]["y"] < DCM_RMS_LIMIT


@pytest.mark.parametrize(
    ("source", "base"),
    [(BIPED_FILE, "ten_steps"), (Path(HUMANOID.pinocchio_path), "humanoid_ten_steps")],
    ids=["biped", "humanoid"],
)
def test_a_robot_of_torque_motors_walks_on_walkers_own_joint_impedance(source, base, tmp_path):
    """Each bundled robot with its servos made torque motors of the same force range: walker
    drives them through its own impedance (``MOTOR_IMPEDANCE_HZ`` on each joint's inertia)."""
    write_motor_variant(source, tmp_path / source.name)
    model = tmp_path / "scene.xml"  # the robot's own scene, around the motor robot
    model.write_text(source.with_name("scene.xml").read_text())
    scenario = walker.load_scenario(base, [f'robot.model="{model}"'])
    robot = scenario.robot_model
    assert {j.actuator.kind for j in robot.joints} == {"motor"} and robot.drive == "impedance"
    kp = RobotDescription.from_model(robot).joint_kp
    for joint, gain in zip(robot.joints, kp, strict=True):
        assert gain == pytest.approx((2 * math.pi * MOTOR_IMPEDANCE_HZ) ** 2 * joint.inertia)
    s = walker.run(scenario, "mujoco").summary
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == s["steps_planned"]
    assert max(s["landing_errors_m"]) < LANDING_LIMIT, s["landing_errors_m"]


@pytest.mark.parametrize("stiffness", [0.4, 1.0])
def test_the_humanoid_with_softer_servos_that_walker_accepts_walks(stiffness, tmp_path):
    """The bundled humanoid's own servos made softer: at 0.4 of their stiffness walker still
    accepts it (its stance ankle moves the centre of pressure over the sole's middle, which at
    0.35 it cannot: refused, tests/test_robot_model.py) and it walks."""
    source = Path(HUMANOID.pinocchio_path)
    write_variant(source, tmp_path / source.name, Variant(stiffness=stiffness))
    model = tmp_path / "scene.xml"
    model.write_text(source.with_name("scene.xml").read_text())
    s = walker.run(walker.load_scenario("humanoid_ten_steps", [f'robot.model="{model}"']), "mujoco")
    assert s.summary["status"] == "ok", s.summary["failure_reason"]
    assert max(s.summary["landing_errors_m"]) < LANDING_LIMIT
