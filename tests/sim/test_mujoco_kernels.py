"""The MuJoCo robot's kernels give the Python floats' and numpy's answers bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from walker.sim import mujoco_kernels as k
from walker.sim.mujoco_kernels import (
    after_tick,
    after_tick_at,
    controls_at,
    impedance_controls,
    read_tick,
    servo_controls,
)

BODIES, SITES, GEOMS = 8, 6, 8
IDS = np.array([1, 4, 6, 2, 5], dtype=np.intp)  # root, left foot, right foot, left sole, right sole
CASES = 30


def _ints(pushed: bool, bad: np.ndarray | None = None) -> np.ndarray:
    """The kernels' packed int array: ``IDS``, whether a foot is pushed, the bad geoms."""
    ints = np.zeros(k.BAD_GEOMS + GEOMS, dtype=np.intp)
    ints[: k.FOOT_PUSHED] = IDS
    ints[k.FOOT_PUSHED] = pushed
    if bad is not None:
        ints[k.BAD_GEOMS :] = bad
    return ints


def _feet(floats: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The foot forces, moments and ZMP in the packed float array."""
    force = floats[k.FOOT_FORCE : k.FOOT_FORCE + 6].reshape(2, 3)
    moment = floats[k.FOOT_MOMENT : k.FOOT_MOMENT + 6].reshape(2, 3)
    return force, moment, floats[k.ZMP : k.ZMP + 2]


def _wrench_in_floats(d: dict, body: int, c: list[float], pushed: bool) -> list[float]:
    """MujocoRobot's contact wrench as written in Python floats."""
    t0, t1, t2, f0, f1, f2 = d["cfrc_ext"][body].tolist()
    if not pushed:
        return [t0, t1, t2, f0, f1, f2]
    af0, af1, af2, at0, at1, at2 = d["xfrc_applied"][body].tolist()
    x0, x1, x2 = d["xipos"][body].tolist()
    l0, l1, l2 = x0 - c[0], x1 - c[1], x2 - c[2]
    return [
        t0 - (at0 + (l1 * af2 - l2 * af1)),
        t1 - (at1 + (l2 * af0 - l0 * af2)),
        t2 - (at2 + (l0 * af1 - l1 * af0)),
        f0 - af0,
        f1 - af1,
        f2 - af2,
    ]


def _feet_in_floats(d: dict, pushed: bool, zmp: np.ndarray):
    """MujocoRobot's foot forces, moments about the soles and ZMP as written in Python floats."""
    c0, c1, c2 = c = d["subtree_com"][IDS[0]].tolist()
    lt0, lt1, lt2, lf0, lf1, lf2 = _wrench_in_floats(d, IDS[1], c, pushed)
    rt0, rt1, rt2, rf0, rf1, rf2 = _wrench_in_floats(d, IDS[2], c, pushed)
    ls0, ls1, ls2 = d["site_xpos"][IDS[3]].tolist()
    rs0, rs1, rs2 = d["site_xpos"][IDS[4]].tolist()
    force = np.array([[lf0, lf1, lf2], [rf0, rf1, rf2]])
    a0, a1, a2 = c0 - ls0, c1 - ls1, c2 - ls2
    b0, b1, b2 = c0 - rs0, c1 - rs1, c2 - rs2
    moment = np.array([
        [lt0 + (a1 * lf2 - a2 * lf1), lt1 + (a2 * lf0 - a0 * lf2), lt2 + (a0 * lf1 - a1 * lf0)],
        [rt0 + (b1 * rf2 - b2 * rf1), rt1 + (b2 * rf0 - b0 * rf2), rt2 + (b0 * rf1 - b1 * rf0)],
    ])  # fmt: skip
    total_z = lf2 + rf2
    if total_z > 1e-9:
        moment_x = (lt0 + (c1 * lf2 - c2 * lf1)) + (rt0 + (c1 * rf2 - c2 * rf1))
        moment_y = (lt1 + (c2 * lf0 - c0 * lf2)) + (rt1 + (c2 * rf0 - c0 * rf2))
        zmp = np.array([-moment_y / total_z, moment_x / total_z])
    return force, moment, zmp


@pytest.mark.parametrize("pushed", (False, True))
def test_read_tick_is_the_python_floats_foot_wrenches_and_zmp(pushed):
    rng = np.random.default_rng(1)
    for case in range(CASES):
        d = {
            "subtree_com": rng.normal(size=(BODIES, 3)),
            "cfrc_ext": rng.normal(scale=100.0, size=(BODIES, 6)),
            "xfrc_applied": rng.normal(scale=50.0, size=(BODIES, 6)),
            "xipos": rng.normal(size=(BODIES, 3)),
            "site_xpos": rng.normal(size=(SITES, 3)),
        }
        if case % 3 == 0:  # no load on either foot: the ZMP is kept
            d["cfrc_ext"][IDS[1:3], 5] = 0.0
            d["xfrc_applied"][IDS[1:3], 2] = 0.0
        previous = rng.normal(size=2)
        force, moment, zmp = _feet_in_floats(d, pushed, previous.copy())
        for fn in (read_tick, read_tick.py_func):
            floats = np.zeros(k.TICK_FLOATS)
            floats[k.ZMP : k.ZMP + 2] = previous
            fn(d["subtree_com"], d["cfrc_ext"], d["xfrc_applied"], d["xipos"], d["site_xpos"],
               _ints(pushed), floats)  # fmt: skip
            for got, expected in zip(_feet(floats), (force, moment, zmp), strict=True):
                np.testing.assert_array_equal(got, expected)
            np.testing.assert_array_equal(floats[k.VERTICAL : k.VERTICAL + 2], force[:, 2])


def test_servo_controls_are_the_numpy_servo_references_and_motor_torques():
    rng = np.random.default_rng(2)
    n = 12
    qpos, qvel = rng.normal(size=n + 7), rng.normal(size=n + 6)
    qpos_index, qvel_index = np.arange(7, n + 7), np.arange(6, n + 6)
    actuators = rng.permutation(n).astype(np.intp)
    is_motor = rng.uniform(size=n) < 0.3
    servo_kp, servo_kv = rng.uniform(20, 200, size=n), rng.uniform(1, 5, size=n)
    gear = rng.uniform(0.5, 2.0, size=n)
    lower, upper = -rng.uniform(1, 50, size=n), rng.uniform(1, 50, size=n)
    lower[0], upper[0] = -np.inf, np.inf
    half_tick = 0.0025
    for _ in range(CASES):
        q_des, qd_des, tau_ff = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        kp, kd = rng.uniform(0, 300, size=n), rng.uniform(0, 10, size=n)
        q, qd = qpos[qpos_index], qvel[qvel_index]
        target = q_des + half_tick * qd_des
        torque = kp * (target - q) + kd * (qd_des - qd) + tau_ff
        reference = q + (torque + servo_kv * qd) / servo_kp
        expected = np.zeros(n)
        expected[actuators] = np.clip(np.where(is_motor, torque, reference) * gear, lower, upper)
        ints = np.zeros((n, k.JOINT_INTS), dtype=np.intp)
        ints[:, k.QPOS], ints[:, k.QVEL], ints[:, k.ACTUATOR] = qpos_index, qvel_index, actuators
        ints[:, k.IS_MOTOR] = is_motor
        floats = np.full((n, k.JOINT_FLOATS), np.nan)
        floats[:, k.SERVO_KP], floats[:, k.SERVO_KV], floats[:, k.GEAR] = servo_kp, servo_kv, gear
        floats[:, k.CTRL_LOWER], floats[:, k.CTRL_UPPER] = lower, upper
        for fn in (servo_controls, servo_controls.py_func):
            ctrl = np.full(n, np.nan)
            fn(qpos, qvel, ctrl, half_tick, ints, floats, q_des, qd_des, kp, kd, tau_ff)
            np.testing.assert_array_equal(ctrl, expected)


def test_impedance_controls_write_what_the_numpy_command_wrote_and_gains_only_on_change():
    rng = np.random.default_rng(3)
    n, nu = 12, 14
    actuators = rng.permutation(nu)[:n].astype(np.intp)
    act_index = rng.permutation(nu)[:n].astype(np.intp)
    lower, upper = -rng.uniform(0.5, 2, size=n), rng.uniform(0.5, 2, size=n)
    kd = np.full(n, 2.0)
    ints = np.zeros((n, k.JOINT_INTS), dtype=np.intp)
    ints[:, k.ACTUATOR], ints[:, k.ACT] = actuators, act_index
    for fn in (impedance_controls, impedance_controls.py_func):
        gainprm, biasprm = np.zeros((nu, 10)), np.zeros((nu, 10))
        act, ctrl = np.zeros(nu), np.zeros(nu)
        floats = np.full((n, k.JOINT_FLOATS), np.nan)  # the last gains: none yet
        floats[:, k.LOWER], floats[:, k.UPPER] = lower, upper
        for _ in range(CASES):
            q_des, qd_des, tau_ff = rng.normal(size=(3, n))
            kp = rng.uniform(0, 300, size=n)
            fn(gainprm, biasprm, act, ctrl, ints, floats, q_des, qd_des, kp, kd, tau_ff)
            np.testing.assert_array_equal(gainprm[actuators, 0], kp)
            np.testing.assert_array_equal(biasprm[actuators, 1], -kp)
            np.testing.assert_array_equal(biasprm[actuators, 2], -kd)
            np.testing.assert_array_equal(biasprm[actuators, 0], kd * qd_des + tau_ff)
            np.testing.assert_array_equal(
                act[act_index], np.minimum(np.maximum(q_des, lower), upper)
            )
            np.testing.assert_array_equal(ctrl[actuators], qd_des)
            # the same gains again: left as they are (a marker written over them stays)
            gainprm[actuators, 0] = -1.0
            biasprm[actuators, 2] = -1.0
            fn(gainprm, biasprm, act, ctrl, ints, floats, q_des, qd_des, kp, kd, tau_ff)
            assert (gainprm[actuators, 0] == -1.0).all() and (biasprm[actuators, 2] == -1.0).all()
            biasprm[actuators, 2] = -kd


def _failure_code(fn, pairs: np.ndarray, bad: np.ndarray, qpos=None, qvel=None) -> int:
    """``fn``'s (``after_tick``'s) code on a quiet tick with contacts ``pairs`` and marks ``bad``."""
    rng = np.random.default_rng(6)
    a = rng.normal(size=(BODIES, 3))
    floats = np.ones(k.TICK_FLOATS)  # a nonzero period and weight; the base above its height
    floats[k.MIN_BASE_HEIGHT] = -np.inf
    qpos = np.zeros(4) if qpos is None else qpos
    qvel = np.zeros(3) if qvel is None else qvel
    return fn(
        a, a, np.zeros((BODIES, 6)), np.zeros((BODIES, 6)), a, a, np.zeros((BODIES, 9)),
        np.zeros((SITES, 3)), np.zeros((SITES, 9)), np.zeros(3), qpos, qvel,
        np.zeros(8, dtype=np.int32), _ints(False, bad), floats, pairs,
    )  # fmt: skip


def test_the_failure_code_is_the_first_marked_geom_in_row_order():
    bad = np.zeros(GEOMS, dtype=bool)
    bad[[4, 7]] = True
    pairs = [[0, 1], [0, 2], [7, 0], [4, 0]]
    for fn in (after_tick, after_tick.py_func):
        assert _failure_code(fn, _strided(pairs), bad) == 7
        assert _failure_code(fn, _strided(pairs[:2]), bad) == -1
        assert _failure_code(fn, _strided(pairs[3:]), bad) == 4
        assert _failure_code(fn, _strided([[1, 2]]), bad) == -1  # as the robot hands none


def test_the_failure_code_finds_a_nan_or_an_inf_in_qpos_or_qvel():
    bad, pairs = np.zeros(GEOMS, dtype=bool), _strided([[0, 1], [0, 2]])
    for fn in (after_tick, after_tick.py_func):
        for value in (np.nan, np.inf, -np.inf):
            for which in ("qpos", "qvel"):
                arrays = {"qpos": np.zeros(4), "qvel": np.zeros(3)}
                arrays[which][2] = value
                assert _failure_code(fn, pairs, bad, **arrays) == -3


def _strided(pairs: list[list[int]]) -> np.ndarray:
    """Contact geom pairs in a strided view, as MuJoCo's contact structs hold them."""
    out = np.zeros((len(pairs), 4), dtype=np.int32)[:, ::2]
    out[:] = pairs
    return out


def _rotations(rng: np.random.Generator, rows: int) -> np.ndarray:
    """``rows`` rotation matrices, row-major (9,) each, as MuJoCo's ``xmat``."""
    q, _ = np.linalg.qr(rng.normal(size=(rows, 3, 3)))
    return q.reshape(rows, 9)


def test_after_tick_is_read_tick_the_python_floats_true_state_offset_and_failure_code():
    rng = np.random.default_rng(4)
    period, weight, min_height = 0.005, 321.0, 0.4
    bad = np.zeros(GEOMS, dtype=bool)
    bad[0] = True
    for case in range(CASES):
        d = {
            "subtree_com": rng.normal(size=(BODIES, 3)),
            "cfrc_ext": rng.normal(scale=100.0, size=(BODIES, 6)),
            "xfrc_applied": rng.normal(scale=50.0, size=(BODIES, 6)),
            "xipos": rng.normal(size=(BODIES, 3)),
            "site_xpos": rng.normal(size=(SITES, 3)),
        }
        linvel, xpos = rng.normal(size=(BODIES, 3)), rng.uniform(0.0, 1.0, size=(BODIES, 3))
        xmat, site_xmat = _rotations(rng, BODIES), _rotations(rng, SITES)
        momentum, before = rng.normal(size=3), rng.normal(size=3)
        now, was = momentum.tolist(), before.tolist()  # MujocoRobot.advance's floats
        rate_x, rate_y = (now[0] - was[0]) / period, (now[1] - was[1]) / period
        offset = [-rate_y / weight, rate_x / weight]
        # the base too low; geom 0 is bad; then a warning; then a non-finite state: each
        # outranks the one before
        qpos, qvel, warnings = np.zeros(4), np.zeros(3), np.zeros(8, dtype=np.int32)
        pairs = _strided([[1, 2], [case % 2, 1]])
        low = xpos[IDS[0], 2] < min_height
        code = 0 if case % 2 == 0 else (-4 if low else -1)
        if case % 3 == 1:
            warnings[5], code = 2, -2
        if case % 4 == 3:
            qvel[1], code = np.inf, -3
        ints = _ints(False, bad)
        expected = np.zeros(k.TICK_FLOATS)
        read_tick(d["subtree_com"], d["cfrc_ext"], d["xfrc_applied"], d["xipos"],
                  d["site_xpos"], ints, expected)  # fmt: skip
        root, left, right = IDS[0], IDS[3], IDS[4]
        truth = [*d["subtree_com"][root, :2], *linvel[root, :2], *expected[k.ZMP : k.ZMP + 2]]
        truth += [*d["site_xpos"][left], *d["site_xpos"][right], *offset]
        truth += [math.atan2(r[3], r[0]) for r in (site_xmat[left], site_xmat[right], xmat[root])]
        for fn in (after_tick, after_tick.py_func):
            floats = np.zeros(k.TICK_FLOATS)
            floats[k.MOMENTUM : k.MOMENTUM + 3] = before
            floats[k.PERIOD], floats[k.WEIGHT], floats[k.MIN_BASE_HEIGHT] = (
                period,
                weight,
                min_height,
            )
            got = fn(
                d["subtree_com"], linvel, d["cfrc_ext"], d["xfrc_applied"], d["xipos"], xpos,
                xmat, d["site_xpos"], site_xmat, momentum, qpos, qvel, warnings, ints, floats,
                pairs,
            )  # fmt: skip
            for value, want in zip(_feet(floats), _feet(expected), strict=True):
                np.testing.assert_array_equal(value, want)
            np.testing.assert_array_equal(floats[k.MOMENTUM : k.MOMENTUM + 3], momentum)
            assert floats[k.TRUTH : k.TRUTH_END].tolist() == truth  # the same bits
            assert got == code


def test_after_tick_compiles_once_for_the_robot_s_contacts_however_many():
    """The robot hands MuJoCo's strided contact view, or a strided copy of fewer than two."""
    import mujoco

    from walker import load_scenario
    from walker.sim.mujoco_backend import MujocoRobot

    if not hasattr(after_tick, "signatures"):
        pytest.skip("WALKER_NO_JIT: nothing is compiled")
    robot = MujocoRobot(load_scenario("ten_steps"))
    robot.reset()
    m, d = robot.model, robot.data
    for lift in (0.0, 0.5):  # standing (several contacts), then in the air (none)
        d.qpos[2] += lift
        mujoco.mj_forward(m, d)
        robot._after_tick()
    assert d.ncon == 0
    assert {str(s[-1]) for s in after_tick_at.signatures} == {"array(int32, 2d, A)"}


def _walked_robot(name: str, ticks: int, pushed: bool):
    """A ``name`` robot after ``ticks`` control ticks of a walk (a push on the left foot over
    them with ``pushed``): MjData arrays of a tick, contacts and all."""
    from walker import load_scenario
    from walker.runner import Walk

    foot = load_scenario(name).robot_model.feet[0].body
    push = ["pushes.0.time=0.3", "pushes.0.duration=0.5", "pushes.0.force=[40,20,5]"]
    scenario = load_scenario(name, [*push, f"pushes.0.point='{foot}'"] if pushed else [])
    walk = Walk(scenario, "mujoco")
    walk.run_until(ticks * scenario.controller.control_dt)
    return walk.simulator.robot


@pytest.mark.parametrize(
    ("name", "ticks", "pushed"),
    [("ten_steps", 40, False), ("humanoid_ten_steps", 70, False), ("ten_steps", 80, True)],
    ids=("biped", "humanoid", "biped-foot-pushed"),
)
def test_after_tick_at_reads_the_robot_s_data_where_it_is_as_after_tick_takes_it(
    name, ticks, pushed
):
    """The address table's arrays are the MjData's own: the same floats and code, bit for bit,
    compiled and as Python (which makes the arrays through ctypes)."""
    robot = _walked_robot(name, ticks, pushed)
    d = robot.data
    geoms = d.contact.geom
    assert geoms.shape[0] >= 2
    expected = robot._tick_floats.copy()
    code = after_tick.py_func(
        d.subtree_com, d.subtree_linvel, d.cfrc_ext, d.xfrc_applied, d.xipos, d.xpos, d.xmat,
        d.site_xpos, d.site_xmat, d.subtree_angmom[robot._base], d.qpos, d.qvel,
        d.warning.number, robot._tick_ints, expected, geoms,
    )  # fmt: skip
    for fn in (after_tick_at, after_tick_at.py_func):
        floats = robot._tick_floats.copy()
        assert fn(robot._addresses, robot._tick_ints, floats, geoms) == code
        assert floats.tobytes() == expected.tobytes()
    d.warning.number[3] = 1  # a warning counts, read through the table
    for fn in (after_tick_at, after_tick_at.py_func):
        assert fn(robot._addresses, robot._tick_ints, robot._tick_floats.copy(), geoms) == -2
    d.warning.number[3] = 0


def test_a_copied_robot_s_table_is_its_own_data_s():
    import copy

    robot = _walked_robot("ten_steps", 5, False)
    twin = copy.deepcopy(robot)
    assert twin._addresses[k.QPOS_AT] == twin.data.qpos.__array_interface__["data"][0]
    assert twin._addresses[k.QPOS_AT] != robot._addresses[k.QPOS_AT]
    sizes = [*range(k.NBODY, k.CTRL_AT), *range(k.NU, k.ADDRESSES)]
    assert (twin._addresses[sizes] == robot._addresses[sizes]).all()
    own = twin._joint_floats.__array_interface__["data"][0]
    assert twin._addresses[k.JOINT_FLOATS_AT] == own != robot._addresses[k.JOINT_FLOATS_AT]


@pytest.mark.parametrize("name", ["ten_steps", "humanoid_ten_steps"])
def test_controls_at_write_the_drive_s_controls_where_the_robot_s_arrays_are(name):
    """``controls_at`` on the table is the drive's own kernel on the arrays (the biped's drive
    is ``impedance``, the humanoid's ``servo``), compiled and as Python, bit for bit: controls,
    activations, gains, biases and the last gains written."""
    robot = _walked_robot(name, 30, False)
    m, d = robot.model, robot.data
    c = robot.command
    rng = np.random.default_rng(9)
    written = (d.ctrl, d.act, m.actuator_gainprm, m.actuator_biasprm, robot._joint_floats)
    before = [a.copy() for a in written]
    for case in range(3):
        scale = 1.0 + 0.1 * rng.normal(size=c.kp.shape) if case else 1.0  # new gains: rewritten
        args = (c.q_des + 0.01 * case, c.qd_des, c.kp * scale, c.kd * scale, c.tau_ff)
        ctrl, act, gain, bias, joint_floats = (a.copy() for a in before)
        if robot._impedance:
            impedance_controls.py_func(gain, bias, act, ctrl, robot._joint_ints, joint_floats,
                                       *args)  # fmt: skip
        else:
            half = 0.5 * robot.control_dt
            servo_controls.py_func(d.qpos, d.qvel, ctrl, half, robot._joint_ints, joint_floats,
                                   *args)  # fmt: skip
        for fn in (controls_at, controls_at.py_func):
            for array, value in zip(written, before, strict=True):
                array[:] = value
            fn(robot._addresses, *args)
            expected = (ctrl, act, gain, bias, joint_floats)
            for array, want in zip(written, expected, strict=True):
                assert array.tobytes() == want.tobytes()
    assert robot._impedance == (name == "ten_steps")
