"""The full-body stabilizer layer: its pieces against hand-computed truth, and the gaits it walks."""

import dataclasses
import functools
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from walker import load_scenario, run
from walker.control import Command
from walker.fullbody import Stabilizer, StabilizerGains
from walker.fullbody.stabilizer import _tilt_rotation
from walker.interfaces import SensorReadings
from walker.kinematics.whole_body import CommandKinematics
from walker.runner import make_full_body
from walker.sim.mujoco_backend import MujocoRobot

pytestmark = pytest.mark.xdist_group("test_stabilizer")  # its module fixtures once

MODEL_MASS = 30.0  # [kg] models/biped/README.md
SOLE_HALF = (0.1, 0.0475)  # [m] half length and width of the box soles
CONTACT_TOLERANCE = 1e-9
MOMENT_TOLERANCE = 1e-9  # [N m]
FF_TOLERANCE = 1e-6  # [N m] Pinocchio and MuJoCo on the same MJCF
MOMENTUM_TOLERANCE = 1e-9  # [N m s] Pinocchio and MuJoCo, the same velocities
OFFSET_TOLERANCE = 1e-9  # [m]
# The walking criteria inside the gait envelope
DCM_RMS_LIMIT = 0.015  # [m] per plane
LANDING_LIMIT = 0.015  # [m]


@pytest.fixture(scope="module")
def robot():
    r = MujocoRobot(load_scenario("ten_steps"))
    r.reset()
    return r


def _stabilizer(robot, **gains):
    return Stabilizer(
        robot.description, CommandKinematics(robot.robot_model), 0.005, StabilizerGains(**gains)
    )


def _command(zmp, swing_side=0, time=0.0):
    z = np.zeros(2)
    foot_l, foot_r = np.array([0.0, 0.05, 0.0]), np.array([0.0, -0.05, 0.0])
    return Command(
        tick=0, time=time, phase=0, zmp_reference=z, zmp_demand=np.asarray(zmp),
        zmp_desired=np.asarray(zmp, dtype=float), com_reference=z, dcm_reference=z,
        com_estimate=z, dcm_estimate=z, com_desired=z, com_velocity_desired=z,
        left_foot=foot_l, right_foot=foot_r, swing_side=swing_side,
        demand_outside_support=False, adjusted=False,
    )  # fmt: skip


def test_the_description_is_read_from_the_model_not_written_in_code(robot):
    d, model = robot.description, robot.robot_model
    assert d.mass == pytest.approx(MODEL_MASS, abs=1e-9)
    for foot, side in zip(d.feet, model.feet, strict=True):
        assert [d.joint_names[j] for j in foot.ankle_joints] == list(side.ankle_joints)
        assert [d.joint_names[j] for j in foot.leg_joints] == list(side.leg_joints)
        assert (foot.sole_half_length, foot.sole_half_width) == pytest.approx(SOLE_HALF)
        # the ankle joints are the last two of the leg, nearest the foot last
        assert foot.leg_joints[-2:] == foot.ankle_joints
    kp = [j.actuator.kp for j in model.joints]
    assert d.joint_kp.tolist() == kp and np.all(d.joint_kp > 0)


def test_the_stabilizer_layer_imports_no_mujoco():
    code = (
        "import sys; import walker.fullbody, walker.fullbody.stabilizer; "
        "sys.exit(1 if 'mujoco' in sys.modules else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_the_ankle_torques_put_each_foot_s_centre_of_pressure_on_its_target(robot):
    """The ground force at the CoP target and the ankle torques have no moment about the joints.

    With the sole flat (no tilt term), a torque tau_j = ((c - a) x e_j) . F on each ankle joint
    balances the moment (c - a) x F of a force F acting at c about the ankle point a, along
    every joint axis: the foot is in moment equilibrium only with its CoP at c.
    """
    stab = _stabilizer(robot, sole_tilt_stiffness=0.0, torso_time_constant=0.0)
    s = robot.sensors()
    zmp = np.array([0.03, 0.01])
    command = stab.update(_command(zmp, swing_side=1), s)  # standing on the right foot
    fk = stab.fk
    margin = stab.gains.cop_margin
    half = np.array(SOLE_HALF) - margin  # the CoP target stays cop_margin inside the sole
    c = fk.sole(1)[0][:2] + np.clip(zmp - fk.sole(1)[0][:2], -half, half)
    lever = np.array([c[0], c[1], fk.sole(1)[0][2]]) - fk.ankle(1)
    axes = fk.ankle_axes(1)
    idx = list(robot.description.feet[1].ankle_joints)
    tau = command.tau_ff[idx]
    force = s.foot_force[1]
    weight = stab.weights[1]
    residual = axes @ np.cross(lever, force) + tau / weight
    np.testing.assert_allclose(residual, 0.0, atol=MOMENT_TOLERANCE)
    # the swing foot carries no torque and is a soft impedance
    left = list(robot.description.feet[0].ankle_joints)
    assert np.all(command.tau_ff[left] == 0.0)
    assert np.all(command.kp[left] == StabilizerGains().swing_ankle_stiffness)


def _mujoco_at(robot, s: SensorReadings):
    """A MuJoCo state of the robot's model at the sensors' configuration (positions only)."""
    m = robot.model
    data = mujoco.MjData(m)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, s.base_orientation.flatten())
    data.qpos[:3], data.qpos[3:7] = s.base_position, quat
    joints = [m.joint(n).id for n in robot.description.joint_names]
    data.qpos[m.jnt_qposadr[joints]] = s.joint_positions
    mujoco.mj_forward(m, data)
    return data, joints


def test_the_legs_feed_forward_holds_the_swing_leg_up_and_the_stance_leg_on_its_force(robot):
    """Hips and knees: tau = g(q) - J^T f, against MuJoCo's own subtree masses and joint axes.

    Standing on the right foot with the left swinging, each left hip or knee joint holds the leg
    below it: tau_j = e_j . ((c_j - a_j) x m_j g z), with m_j, c_j the mass and COM of the
    bodies below joint j and a_j, e_j its anchor and axis. Each right joint also carries the
    stance foot's planned ground force F = m g ((c - p) / z, 1) at the CoP target r (here the
    desired ZMP): tau_j = e_j . ((c_j - a_j) x m_j g z) - e_j . ((r - a_j) x F). The swing leg's
    servos are at swing_leg_stiffness of the model's gains; the loaded stance leg's at all of them.
    """
    stab = _stabilizer(robot, torso_time_constant=0.0, swing_inertia=False)
    s = robot.sensors()
    stab.update(_command([0.0, 0.0], swing_side=1), s)  # the measured kinematics
    right = stab.fk.sole(1)[0]
    zmp = right[:2] + np.array([0.02, 0.01])  # inside the right sole, past its margins
    command = stab.update(_command(zmp, swing_side=1), s)  # left swings, com_desired at 0
    assert stab.weights[1] == 1.0  # the right foot carries the robot (two feet's load)
    m = robot.model
    data, joints = _mujoco_at(robot, s)
    weight = MODEL_MASS * 9.81
    z = stab.kinematics.com_height  # the LIPM height the IK holds the COM at
    force = weight * np.array([-zmp[0] / z, -zmp[1] / z, 1.0])
    cop = np.array([zmp[0], zmp[1], right[2]])
    d = robot.description
    ratio = StabilizerGains().swing_leg_stiffness
    for foot, loaded in zip(d.feet, (False, True), strict=True):
        for j in foot.leg_joints:
            if j in foot.ankle_joints:
                continue
            jid = joints[j]
            body = m.jnt_bodyid[jid]
            anchor, axis = data.xanchor[jid], data.xaxis[jid]
            below = data.subtree_com[body] - anchor
            expected = axis @ np.cross(below, [0.0, 0.0, m.body_subtreemass[body] * 9.81])
            if loaded:
                expected -= axis @ np.cross(cop - anchor, force)
            assert command.tau_ff[j] == pytest.approx(expected, abs=FF_TOLERANCE), d.joint_names[j]
            gain = 1.0 if loaded else ratio
            assert command.kp[j] == pytest.approx(gain * d.joint_kp[j], rel=1e-12)
            assert command.kd[j] == pytest.approx(gain * d.joint_kd[j], rel=1e-12)


def test_the_swing_leg_s_feed_forward_adds_its_own_inertia_on_the_commanded_acceleration(robot):
    """M(q) qdd of the swing leg with the base fixed, against MuJoCo's joint-space inertia
    (rotor armature included) at the same configuration: the leg's block of mj_fullM."""
    stab = _stabilizer(robot)
    s = robot.sensors()
    stab.update(_command([0.0, 0.0], swing_side=1), s)
    rng = np.random.default_rng(0)
    left = np.array(robot.description.feet[0].leg_joints)
    qdd = np.zeros(len(s.joint_positions))
    qdd[left] = rng.uniform(-5.0, 5.0, len(left))
    inertia = stab.fk.gravity_and_inertia(qdd) - stab.fk.gravity()
    m = robot.model
    data, joints = _mujoco_at(robot, s)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, full)
    dofs = m.jnt_dofadr[joints]
    expected = full[np.ix_(dofs, dofs)] @ qdd
    np.testing.assert_allclose(inertia, expected, atol=FF_TOLERANCE)
    assert np.abs(expected[left]).max() > 1.0  # an acceleration the test can see


def test_a_stance_sole_s_target_goes_to_where_it_was_latched_in_equal_steps(robot):
    """The plan puts the left sole 3 mm ahead of where it really is. Once the stance latch time
    has passed, the IK's target for it moves to the measured sole in stance_latch_ramp / dt + 1
    equal steps, never in one jump, and stays there."""
    gains = StabilizerGains()
    stab = _stabilizer(robot, torso_time_constant=0.0)
    targets = []
    track = stab.kinematics.track

    def spy(com, left, right, *rest):
        targets.append(np.array(left, dtype=float))
        return track(com, left, right, *rest)

    stab.kinematics.track = spy
    s = robot.sensors()
    stab.update(_command([0.0, 0.0], swing_side=1), s)  # the left foot swings: no latch
    sole = stab.fk.sole(0)[0]
    plan = np.array([sole[0] + 0.003, sole[1], 0.0])
    latch = round(gains.stance_latch_time / 0.005)
    ramp = round(gains.stance_latch_ramp / 0.005)
    for _ in range(latch + ramp + 3):  # the right foot swings: the left is the stance
        stab.update(dataclasses.replace(_command([0.0, 0.0], swing_side=-1), left_foot=plan), s)
    held = np.array([sole[0], sole[1], 0.0])
    seen = np.array(targets[1:])
    np.testing.assert_array_equal(seen[: latch - 1], np.tile(plan, (latch - 1, 1)))
    steps = np.diff(seen[latch - 2 : latch + ramp], axis=0)  # from the plan to the held sole
    np.testing.assert_allclose(
        steps, np.tile((held - plan) / (ramp + 1), (ramp + 1, 1)), atol=1e-15
    )
    np.testing.assert_allclose(seen[latch + ramp - 1 :], np.tile(held, (4, 1)), atol=1e-15)


def test_the_expected_zmp_offset_is_the_rate_of_the_commanded_motion_s_angular_momentum(robot):
    """The commanded motion's centroidal angular momentum against MuJoCo's (the base's
    subtree_angmom at the IK's configuration, with MuJoCo's own finite-difference velocity), and
    the expected ZMP offset (-Ldot_y, Ldot_x) / (m g) made from it, the median of the last three
    ticks'. The left sole accelerates forward below the COM: the leg's momentum about the COM
    turns nose-down ever faster (Ldot_y < 0), so the pivot falls behind the ZMP (offset x > 0),
    as it does at lift-off."""
    stab = _stabilizer(robot, torso_time_constant=0.0)
    s = robot.sensors()
    m, dt = robot.model, 0.005
    data = mujoco.MjData(m)
    base = m.body(robot.robot_model.base_body).id
    qpos_before, mujoco_momenta = None, []
    # the sole's x: held, then accelerating at 40 m/s^2
    for x in [0.0] * 3 + [0.5 * 40.0 * (k * dt) ** 2 for k in range(1, 7)]:
        foot = np.array([x, 0.05, 0.02])
        stab.update(dataclasses.replace(_command([0.0, 0.0], swing_side=1), left_foot=foot), s)
        qpos = stab.kinematics.last.qpos_mujoco
        if qpos_before is not None:
            mujoco.mj_differentiatePos(m, data.qvel, dt, qpos_before, qpos)
            data.qpos[:] = qpos
            mujoco.mj_forward(m, data)
            mujoco.mj_subtreeVel(m, data)
            mujoco_momenta.append(data.subtree_angmom[base].copy())
            np.testing.assert_allclose(
                stab.kinematics.angular_momentum(dt), mujoco_momenta[-1], atol=MOMENTUM_TOLERANCE
            )
        qpos_before = qpos.copy()
    rates = np.diff(mujoco_momenta[-4:], axis=0) / dt  # the last three ticks'
    offsets = np.column_stack([-rates[:, 1], rates[:, 0]]) / (MODEL_MASS * 9.81)
    expected = np.median(offsets, axis=0)
    np.testing.assert_allclose(stab.expected_zmp_offset, expected, atol=OFFSET_TOLERANCE)
    assert np.all(rates[:, 1] < 0.0) and stab.expected_zmp_offset[0] > 0.01  # one it can see


@pytest.mark.parametrize(
    "world, dcm_error, touched", [(True, 0.0, False), (False, 0.0, False), (True, 0.08, False),
                                  (True, 0.0, True)]
)  # fmt: skip
def test_the_swing_foot_goes_to_its_world_target_from_wherever_the_base_really_is(
    robot, world, dcm_error, touched
):
    """The base 6 mm behind and 0.5 degrees pitched from where the IK put it (a free stance ankle
    leans the robot): the swing leg's joints are corrected from the measured base, so MuJoCo's
    own forward kinematics puts the swing sole on its world target, flat (the correction is one
    warm-started Gauss-Newton step per tick, converged after these ticks); without it the sole is
    off by the base's offset and lean. So it is when the DCM is far off its plan (a push): the
    swing leg then follows the body, as it would without the correction; and a swing foot that
    already carries load (down early) stays where it touched."""
    gains = {} if world else {"swing_world_time": 0.0}
    stab = _stabilizer(robot, torso_time_constant=0.0, **gains)
    s = robot.sensors()
    leaned = _leaned(s, 1.0 if touched else 0.0)
    target = np.array([0.04, 0.1, 0.03])  # the left sole, lifted and forward
    base = _command([0.0, 0.0], swing_side=1)
    fields = {k: getattr(base, k) for k in base.__dataclass_fields__}
    command = Command(**(fields | {
        "left_foot": target,
        "com_desired": np.array([0.0, 0.02]),
        "dcm_estimate": np.array([dcm_error, 0.0]),
    }))  # fmt: skip
    assert StabilizerGains().swing_world_dcm[1] < 0.08  # the push case is past the fade
    # first order with time constant swing_world_time: 30 of them leave e^-30 of the 6 mm
    ticks = int(np.ceil(30 * StabilizerGains().swing_world_time / stab.dt)) + 20
    for _ in range(ticks):
        stab.update(command, leaned)
    joints = leaned.joint_positions.copy()
    left = np.array(robot.description.feet[0].leg_joints)
    joints[left] = stab._q_prev[left]  # where this tick's servo ramp ends
    data, _ = _mujoco_at(robot, _with(leaned, joint_positions=joints))
    site = data.site(robot.description.feet[0].sole_frame)
    error = np.linalg.norm(site.xpos - target)
    tilt = np.arccos(min(1.0, site.xmat.reshape(3, 3)[2, 2]))
    if world and not dcm_error and not touched:
        assert error < 1e-6, error
        assert tilt < 1e-6, tilt
    else:
        assert error > 5e-3, error


def test_a_leg_s_world_correction_never_jumps_and_a_loaded_leg_releases_it(robot):
    """The swing leg corrected for a base 6 mm and 0.5 degrees off the IK's: at touch-down
    (double support, the foot loaded) the offset does not vanish in one tick; it decays by
    ``1 - dt / swing_world_release`` a tick, so the leg's servo targets move by that fraction
    of it, not by all of it; the other, loaded leg never gets one."""
    stab = _stabilizer(robot, torso_time_constant=0.0)
    s = robot.sensors()
    leaned = _leaned(s)
    swing = _command([0.0, 0.0], swing_side=1)
    for _ in range(60):
        stab.update(swing, leaned)
    left, right = (np.array(f.leg_joints) for f in robot.description.feet)
    offset = stab._swing_offset[0].copy()
    assert np.abs(offset).max() > 3e-3  # a correction the test can see
    assert np.all(stab._swing_offset[1] == 0.0)
    landed = _with(leaned, foot_force=s.foot_force)  # both feet loaded
    before = stab._q_prev[left].copy()
    stab.update(_command([0.0, 0.0], swing_side=0), landed)
    g = stab.gains
    np.testing.assert_allclose(
        stab._swing_offset[0], offset * (1.0 - stab.dt / g.swing_world_release), rtol=1e-12
    )
    step = np.abs(stab._q_prev[left] - before).max()
    assert step < 0.2 * np.abs(offset).max(), step  # no jump by the whole offset
    for _ in range(int(np.ceil(20 * g.swing_world_release / stab.dt))):
        stab.update(_command([0.0, 0.0], swing_side=0), landed)
    assert np.abs(stab._swing_offset[0]).max() < 1e-8  # released: the IK's solution
    assert np.all(stab._swing_offset[1] == 0.0)


def test_a_landed_foot_that_bounces_off_the_floor_keeps_going_to_its_world_target(robot):
    """The swing leg corrected for a base 6 mm and 0.5 degrees off the IK's, then double support:
    the foot touches (its latched weight rises) and bounces off (no force). While it is off the
    floor its offset goes on toward the sole's world target, ``1 - dt / landed_world_time`` of
    the way a tick, instead of being released as a loaded foot's is (on backward steps with the
    feet 0.2 m apart, released, the landing leg's servo target stays 0.5 mm above the floor for
    the whole double support, the landing foot carries a fraction of its planned share, and the
    DCM leaves each left-foot double support centimetres off sideways). The foot force
    difference control is off: the bounced foot's missing load would otherwise move the stance
    foot's target, and with it the world target this correction goes to."""
    stab = _stabilizer(robot, torso_time_constant=0.0, dfz_gain=0.0)
    s = robot.sensors()
    leaned = _leaned(s)
    g = stab.gains
    # the fully converged correction
    reference = _stabilizer(robot, torso_time_constant=0.0, dfz_gain=0.0)
    for _ in range(int(np.ceil(40 * g.swing_world_time / stab.dt))):
        reference.update(_command([0.0, 0.0], swing_side=1), leaned)
    target = reference._swing_offset[0]
    for _ in range(40):  # 0.2 s of swing: part of the way there
        stab.update(_command([0.0, 0.0], swing_side=1), leaned)
    touched = _with(leaned, foot_force=s.foot_force * np.array([[0.5], [1.5]]))
    stab.update(_command([0.0, 0.0], swing_side=0), touched)
    assert stab.weights[0] > 0.0
    before = np.abs(stab._swing_offset[0] - target).max()
    assert before > 1e-4  # a gap the test can see
    ticks = stab._latch_ticks - 2  # before the stance foot's position is latched
    for _ in range(ticks):
        stab.update(_command([0.0, 0.0], swing_side=0), leaned)  # bounced: no force
    assert stab.weights[0] > 0.0  # still latched: the leg is a support leg
    after = np.abs(stab._swing_offset[0] - target).max()
    expected = (1.0 - stab.dt / g.landed_world_time) ** ticks
    assert after < 1.1 * expected * before, (after / before, expected)


def test_in_double_support_the_foot_that_did_not_just_land_is_not_pushed_back_to_the_floor(robot):
    """The left foot swings and lands on a base 6 mm and 0.5 degrees off the IK's; in the double
    support that follows the right foot, a support foot since the start, carries nothing (the
    plan is unloading it and it has lifted). Its leg is not corrected toward the floor: its
    offset stays zero (pushed back down, it slammed into the floor and the load went back and
    forth between the feet on a 0.26 m wide double support). The left foot, off the floor too,
    is the one that has just landed, and its correction goes on."""
    stab = _stabilizer(robot, torso_time_constant=0.0, dfz_gain=0.0)
    s = robot.sensors()
    leaned = _leaned(s)
    for _ in range(40):  # 0.2 s of the left foot's swing
        stab.update(_command([0.0, 0.0], swing_side=1), leaned)
    assert np.all(stab._swing_offset[1] == 0.0)
    landed = np.abs(stab._swing_offset[0]).max()
    assert landed > 1e-4  # a correction the test can see
    lifted = _with(leaned, foot_force=np.zeros_like(s.foot_force))  # both feet off the floor
    for _ in range(5):
        stab.update(_command([0.0, 0.0], swing_side=0), lifted)
    assert np.all(stab._swing_offset[1] == 0.0)  # the right leg: the IK's solution
    assert np.abs(stab._swing_offset[0]).max() != landed  # the left: still being corrected


def _assert_leg_gains(command, description, scales) -> None:
    """Each leg's hips and knee (not its ankles) have ``scale`` of the model's servo gains."""
    for foot, scale in zip(description.feet, scales, strict=True):
        for j in foot.leg_joints:
            if j in foot.ankle_joints:
                continue
            assert command.kp[j] == pytest.approx(scale * description.joint_kp[j], rel=1e-9)
            assert command.kd[j] == pytest.approx(scale * description.joint_kd[j], rel=1e-9)


@pytest.mark.parametrize("share_stiffness", [1.0, 0.5, 0.0])
def test_in_double_support_the_leg_the_plan_unloads_is_the_softer(robot, share_stiffness):
    """Both feet loaded, the desired ZMP at 10 % of the way from the right sole to the left:
    the left leg's planned share is 0.1, and its hips and knee get the servo gains of a leg
    that carries ``min(1, 0.1 / share_stiffness)`` of a load (0.5: 1 - 0.8 (1 - 0.1) = 0.28 of
    the model's), the right leg those of ``min(1, 0.9 / share_stiffness)`` (all of them at 0.5,
    0.91 at 1); with ``share_stiffness`` 0 both get all."""
    stab = _stabilizer(robot, torso_time_constant=0.0, share_stiffness=share_stiffness)
    s = robot.sensors()
    stab.update(_command([0.0, 0.0]), s)
    centres = [stab.fk.sole(i)[0][:2] for i in range(2)]
    zmp = centres[1] + 0.1 * (centres[0] - centres[1])
    command = stab.update(_command(zmp), s)
    np.testing.assert_allclose(stab.weights, 1.0)
    d = robot.description
    g = stab.gains
    carried = [
        min(1.0, share / share_stiffness) if share_stiffness else 1.0 for share in (0.1, 0.9)
    ]
    expected = [1.0 - (1.0 - c) * (1.0 - g.swing_leg_stiffness) for c in carried]
    _assert_leg_gains(command, d, expected)


@pytest.mark.parametrize("latch_leg", [False, True])
def test_a_support_foot_that_bounced_off_comes_back_down_on_a_soft_leg(robot, latch_leg):
    """Double support, the desired ZMP midway (each leg's planned share 0.5): both feet loaded,
    then the left one off the floor. Its latched weight stays 1, so its ankles stay torque
    sources (no impedance), but its hips and knee get the servo gains of the weight measured in
    the tick, 0: ``swing_leg_stiffness`` of the model's (with ``latch_leg_stiffness``, those of
    the latched weight, ``1 - (1 - 0.5)(1 - swing_leg_stiffness)``). The right leg keeps its
    share's."""
    stab = _stabilizer(robot, torso_time_constant=0.0, latch_leg_stiffness=latch_leg)
    s = robot.sensors()
    stab.update(_command([0.0, 0.0]), s)
    centres = [stab.fk.sole(i)[0][:2] for i in range(2)]
    zmp = 0.5 * (centres[0] + centres[1])
    stab.update(_command(zmp), s)
    force = s.foot_force.copy()
    force[0] = 0.0  # the left foot has bounced off
    command = stab.update(_command(zmp), _with(s, foot_force=force))
    np.testing.assert_allclose(stab.weights, 1.0)  # latched
    d, g = robot.description, stab.gains
    for j in d.feet[0].ankle_joints:  # torque sources still: no impedance
        assert command.kp[j] == 0.0 and command.kd[j] == 0.0
    shared = 1.0 - 0.5 * (1.0 - g.swing_leg_stiffness)
    expected = (shared if latch_leg else g.swing_leg_stiffness, shared)
    _assert_leg_gains(command, d, expected)


def test_contact_weights_ramp_with_the_measured_load_between_the_two_thresholds(robot):
    stab = _stabilizer(robot)
    s = robot.sensors()
    weight = MODEL_MASS * 9.81
    g = stab.gains
    for fz, expected in (
        (0.0, 0.0),
        (g.contact_force_low * weight, 0.0),
        (0.5 * (g.contact_force_low + g.contact_force_high) * weight, 0.5),
        (g.contact_force_high * weight, 1.0),
        (weight, 1.0),
    ):
        force = s.foot_force.copy()
        force[:, 2] = fz
        stab.update(_command([0.0, 0.0]), _with(s, foot_force=force))
        np.testing.assert_allclose(stab.weights, expected, atol=CONTACT_TOLERANCE)


@pytest.mark.parametrize("latch", [True, False])
def test_a_support_foot_s_weight_only_rises_until_the_plan_lifts_it(robot, latch):
    """Loaded, unloaded, loaded again in double support: latched, the weight stays 1 until the
    plan swings the foot (then 0, and it builds again from the force); unlatched it follows."""
    stab = _stabilizer(robot, latch_contact=latch)
    s = robot.sensors()
    weight = MODEL_MASS * 9.81
    force = s.foot_force.copy()
    seen = []
    for fz, swing in ((weight, 0), (0.0, 0), (0.0, 1), (0.0, 0), (weight, 0)):
        force[:, 2] = fz
        stab.update(_command([0.0, 0.0], swing_side=swing), _with(s, foot_force=force))
        seen.append(stab.weights[0])
    expected = [1.0, 1.0, 0.0, 0.0, 1.0] if latch else [1.0, 0.0, 0.0, 0.0, 1.0]
    np.testing.assert_allclose(seen, expected, atol=CONTACT_TOLERANCE)


@pytest.mark.parametrize("filter_time", [0.0, 0.02])
def test_force_difference_control_raises_the_foot_that_carries_more_than_its_share(
    robot, filter_time
):
    """A constant 206 N excess on the left foot with the desired ZMP midway: the error is
    low-passed (first order, dt / filter_time a tick; none at 0) and dz integrates it with its
    leak, d(dz)/dt = gain e - dz / leak, tick by tick."""
    stab = _stabilizer(robot, torso_time_constant=0.0, dfz_filter_time=filter_time)
    s = robot.sensors()
    force = s.foot_force.copy()
    force[0, 2], force[1, 2] = 250.0, 44.0  # left carries most, the desired ZMP is midway
    g, dt = stab.gains, stab.dt
    a = min(1.0, dt / filter_time) if filter_time > 0 else 1.0
    error = dz = 0.0
    for _ in range(5):
        stab.update(_command([0.0, 0.0]), _with(s, foot_force=force))
        error += a * ((250.0 - 44.0) - error)
        dz += dt * (g.dfz_gain * error - dz / g.dfz_leak_time)
        assert stab._dz == pytest.approx(dz, rel=1e-12)
    assert stab._dz > 0  # z_left - z_right: the loaded left foot is raised
    assert error == pytest.approx(206.0 * (1.0 - (1.0 - a) ** 5), rel=1e-12)


def test_the_torso_correction_rotation_is_exactly_orthonormal_and_small_angle_exact():
    r = _tilt_rotation(np.array([0.01, -0.02]))
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
    assert r[2, 1] == pytest.approx(np.sin(0.01) * np.cos(0.02), rel=1e-12)
    assert -r[2, 0] == pytest.approx(np.sin(-0.02), rel=1e-12)


def test_one_tick_ramps_the_servo_targets_from_the_last_solution_to_the_new_one(robot):
    b = make_full_body(load_scenario("ten_steps"))
    s = b.robot.sensors()
    stab = b.stabilizer
    first = stab.update(_command([0.0, 0.0]), s)
    second = stab.update(_command([0.0, 0.0]), s)
    np.testing.assert_allclose(second.q_des, stab._q_prev - second.qd_des * stab.dt, atol=1e-12)
    assert first.q_des.shape == (12,)


def _turn_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("swing_side", [1, 0])
def test_turning_the_robot_and_its_targets_about_the_vertical_leaves_the_ankle_torques_unchanged(
    robot, swing_side
):
    """The whole scene turned by psi about the world z axis: the same ankle torques, when the
    stabilizer reads each sole's CoP bounds and tilt in the sole's own frame (heading tracking).

    The desired ZMP is 6 cm to the side of the stance sole, beyond its 4.25 mm-inset half-width:
    clipped in world axes it would be cut along the wrong edge once the foot is turned.
    """
    psi = 0.7  # [rad]
    r3 = _turn_z(psi)
    r2 = r3[:2, :2]
    s = robot.sensors()
    turned = _with(
        s,
        base_position=r3 @ s.base_position,
        base_orientation=r3 @ s.base_orientation,
        foot_force=s.foot_force @ r3.T,
        foot_moment=s.foot_moment @ r3.T,
    )
    zmp = np.array([0.03, -0.05 - 0.06])  # beside the right sole
    straight = _stabilizer(robot)
    tracking = Stabilizer(
        robot.description,
        CommandKinematics(robot.robot_model),
        0.005,
        StabilizerGains(),
        heading_tracking=True,
    )
    a = straight.update(_command(zmp, swing_side=swing_side), s)
    base = _command(r2 @ zmp, swing_side=swing_side)
    command = Command(**{
        **{k: getattr(base, k) for k in base.__dataclass_fields__},
        "left_foot": r3 @ base.left_foot, "right_foot": r3 @ base.right_foot,
        "left_foot_yaw": psi, "right_foot_yaw": psi, "heading": psi,
    })  # fmt: skip
    b = tracking.update(command, turned)
    assert np.any(a.tau_ff != 0.0)
    np.testing.assert_allclose(b.tau_ff, a.tau_ff, atol=MOMENT_TOLERANCE)
    np.testing.assert_allclose(tracking.weights, straight.weights, atol=CONTACT_TOLERANCE)
    # the stance sole is held where it is, turned as it is measured
    held = tracking._held_rotation[1]
    sole = tracking.fk.sole(1)[1]
    assert np.arctan2(held[1, 0], held[0, 0]) == pytest.approx(
        np.arctan2(sole[1, 0], sole[0, 0]), abs=1e-15
    )


def _with(s: SensorReadings, **changes) -> SensorReadings:
    fields = {k: getattr(s, k) for k in s.__dataclass_fields__}
    return SensorReadings(**(fields | changes))


def _leaned(s: SensorReadings, left_load: float = 0.0) -> SensorReadings:
    """The readings with the base 6 mm and 0.5 degrees off where the IK has it, the right foot
    carrying twice its standing load and the left ``left_load`` times its own."""
    return _with(
        s,
        base_position=s.base_position + np.array([-0.006, 0.002, -0.001]),
        base_orientation=_tilt_rotation(np.array([0.003, 0.009])) @ s.base_orientation,
        foot_force=s.foot_force * np.array([[left_load], [2.0]]),
    )


# The named edge gaits (ten_steps with one change each)
EDGES = {
    "double support 0.2 s at SD 1 s": ["gait.double_support_duration=0.2"],
    "SL 0.3 m at SD 1 s": ["gait.step_length=0.3"],
    # falls without the swing leg's world correction (landings 10-30 mm short and early)
    "SL 0.3 m with 0.2 s double support": [
        "gait.step_length=0.3",
        "gait.double_support_duration=0.2",
    ],
    "SW 0.15 m": ["gait.step_width=0.15"],
    "SW 0.2 m": ["gait.step_width=0.2"],
    "SD 0.5 s with SL 0.25 m": ["gait.step_duration=0.5", "gait.step_length=0.25"],
    # falls with the legs' servo gains on the latched contact weight (latch_leg_stiffness): the
    # loads go back and forth between the feet in every double support toward the outer foot
    "slow wide backward steps with long double support": [
        "gait.steps=16",
        "gait.step_duration=1.8",
        "gait.double_support_duration=0.42",
        "gait.step_length=-0.19",
        "gait.step_lateral=-0.07",
        "gait.step_width=0.19",
        "gait.swing_height=0.1",
    ],
}


@functools.cache
def _edge_summary(name: str) -> dict:
    return run(load_scenario("ten_steps", EDGES[name]), "mujoco").summary


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EDGES))
def test_the_named_edge_gaits_walk_on_the_full_body(name):
    s = _edge_summary(name)
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == s["steps_planned"]


# SD 0.5 s / SL 0.25 m misses these without the legs' feed-forward (stabilizer step 7) and meets
# them with it.
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EDGES))
def test_the_named_edge_gaits_meet_the_walking_criteria(name):
    s = _edge_summary(name)
    assert s["status"] == "ok", s["failure_reason"]
    assert s["max_landing_error_m"] <= LANDING_LIMIT
    assert max(s["rms_dcm_error_m"].values()) <= DCM_RMS_LIMIT, s["rms_dcm_error_m"]
