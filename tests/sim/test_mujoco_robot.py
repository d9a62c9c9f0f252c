"""The MuJoCo robot: a deep copy (a walk forked at a push) reads its own MjData; a fall is named."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from walker import load_scenario
from walker.interfaces import PushSchedule
from walker.sim import mujoco_kernels as k
from walker.sim.mujoco_backend import MujocoRobot

TICKS = 5


def _readings(robot: MujocoRobot) -> list[np.ndarray]:
    s, t = robot.sensors(), robot.truth()
    arrays = [s.joint_positions, s.joint_velocities, s.base_position, s.base_orientation]
    arrays += [s.base_angular_velocity, s.foot_force, s.foot_moment]
    return arrays + [np.asarray(x, dtype=float) for x in dataclasses.astuple(t)]


def test_a_deep_copy_reads_and_steps_its_own_data_and_leaves_the_original_alone():
    scenario = load_scenario("ten_steps")
    robot = MujocoRobot(scenario)
    robot.reset()
    pushes = PushSchedule((), scenario.simulation.dt)
    twin = copy.deepcopy(robot)
    before = _readings(robot)
    for _ in range(TICKS):
        twin.apply(twin.command)
        twin.advance(pushes)
    for got, expected in zip(_readings(robot), before, strict=True):
        np.testing.assert_array_equal(got, expected)  # the original did not move
    assert not np.array_equal(twin.sensors().joint_velocities, robot.sensors().joint_velocities)
    # the twin's readings are those of its own data
    np.testing.assert_array_equal(twin.sensors().base_position, twin.data.qpos[:3])
    np.testing.assert_array_equal(twin.truth().com, twin.data.subtree_com[twin._base, :2])
    for _ in range(TICKS):
        robot.apply(robot.command)
        robot.advance(pushes)
    for got, expected in zip(_readings(robot), _readings(twin), strict=True):
        np.testing.assert_array_equal(got, expected)  # the same ticks, the same bits


def test_a_robot_geom_other_than_the_feet_on_the_floor_is_named():
    import mujoco

    from walker.sim.mujoco_backend import _failure_of

    robot = MujocoRobot(load_scenario("ten_steps"))
    robot.reset()
    assert robot._after_tick() == -1  # standing: only the soles touch
    m, d = robot.model, robot.data
    d.qpos[2] -= 0.6  # the base sunk into the floor: the legs' and the trunk's geoms touch it
    mujoco.mj_forward(m, d)
    geoms = d.contact.geom[: d.ncon].ravel()
    first = int(geoms[robot._bad_geom[geoms]][0])  # the first non-foot geom in contact order
    code = robot._after_tick()
    assert code == first
    name = m.geom(first).name or f"geom {first}"
    assert _failure_of(m, robot._warnings, robot._tick_floats, code) == (
        "fell", f"{name} touched the floor"
    )  # fmt: skip


def test_the_qpos_view_is_the_data_the_robot_steps_and_a_copy_has_its_own():
    scenario = load_scenario("ten_steps")
    robot = MujocoRobot(scenario)
    robot.reset()
    twin = copy.deepcopy(robot)
    assert np.shares_memory(robot.qpos_view, robot.data.qpos)
    assert np.shares_memory(twin.qpos_view, twin.data.qpos)
    assert not np.shares_memory(twin.qpos_view, robot.data.qpos)
    before = robot.qpos
    twin.apply(twin.command)
    twin.advance(PushSchedule((), scenario.simulation.dt))
    np.testing.assert_array_equal(robot.qpos_view, before)  # the original did not move
    np.testing.assert_array_equal(twin.qpos_view, twin.data.qpos)
    assert not np.array_equal(twin.qpos_view, before)


def test_the_true_state_is_one_live_record_of_the_tick_array_in_field_order():
    from walker.interfaces import TRUE_STATE_SIZE, true_state_of

    scenario = load_scenario("ten_steps")
    robot = MujocoRobot(scenario)
    robot.reset()
    assert robot.packed_truth
    first = robot.truth()
    block = first.com.base
    assert block is robot._tick_floats and block.size >= TRUE_STATE_SIZE
    for name in ("com", "com_velocity", "zmp", "left_foot", "right_foot", "zmp_offset"):
        assert getattr(first, name).base is block, name
    again = true_state_of(block[:TRUE_STATE_SIZE].copy())
    for field in dataclasses.fields(first):
        a, b = getattr(again, field.name), getattr(first, field.name)
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes(), field.name
    robot.apply(robot.command)
    robot.advance(PushSchedule((), scenario.simulation.dt))
    after = robot.truth()
    assert after is first  # refreshed in place: the arrays are the tick's, the headings set now
    np.testing.assert_array_equal(after.com, robot.data.subtree_com[robot._base, :2])
    yaws = block[k.YAWS : k.TRUTH_END].tolist()
    assert [after.left_foot_yaw, after.right_foot_yaw, after.heading] == yaws


def test_the_sensor_readings_are_live_views_and_the_first_command_is_kept_as_sent():
    scenario = load_scenario("ten_steps")
    robot = MujocoRobot(scenario)
    robot.reset()
    readings = robot.sensors()
    d = robot.data
    assert np.shares_memory(readings.joint_positions, d.qpos)
    assert np.shares_memory(readings.base_orientation, d.xmat)
    np.testing.assert_array_equal(readings.base_position, d.qpos[:3])
    np.testing.assert_array_equal(readings.joint_positions, d.qpos[robot._qpos_index])
    np.testing.assert_array_equal(readings.joint_velocities, d.qvel[robot._qvel_index])
    command = dataclasses.replace(robot.command, q_des=readings.joint_positions)
    sent = readings.joint_positions.copy()
    robot.apply(command)  # a ramp from the measured joints (the stabilizer's first tick)
    robot.advance(PushSchedule((), scenario.simulation.dt))
    assert robot.command.q_des is not readings.joint_positions
    np.testing.assert_array_equal(robot.command.q_des, sent)
    again = robot.sensors()
    assert again is readings and again.time == robot.substeps * robot.dt
    assert not np.array_equal(again.joint_positions, sent)  # the joints moved: live


def test_the_robot_s_contact_list_is_the_data_s_contacts_at_every_tick():
    """One ``MjContactList`` serves the whole walk: its geoms are the contacts there are now,
    their count changing (standing, then lifted clear of the floor, then down again)."""
    import mujoco

    robot = MujocoRobot(load_scenario("ten_steps"))
    robot.reset()
    m, d = robot.model, robot.data
    counts = []
    for lift in (0.0, 0.5, -0.5):
        d.qpos[2] += lift
        mujoco.mj_forward(m, d)
        kept, fresh = robot._contact.geom, d.contact.geom
        counts.append(d.ncon)
        assert kept.shape == fresh.shape and (kept == fresh).all()
        if d.ncon:  # the same structs (an empty view's address is anything)
            assert kept.__array_interface__ == fresh.__array_interface__
    assert counts[0] == counts[2] > 0 == counts[1]
