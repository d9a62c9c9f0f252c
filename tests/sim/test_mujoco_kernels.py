"""The MuJoCo robot's kernels give the Python floats' and numpy's answers bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from walker.sim.mujoco_kernels import (
    after_tick,
    all_finite,
    first_bad_contact,
    impedance_controls,
    read_tick,
    servo_controls,
)

BODIES, SITES = 8, 6
IDS = np.array([1, 4, 6, 2, 5], dtype=np.intp)  # root, left foot, right foot, left sole, right sole
CASES = 30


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
            out = np.zeros((2, 3)), np.zeros((2, 3)), previous.copy()
            fn(d["subtree_com"], d["cfrc_ext"], d["xfrc_applied"], d["xipos"], d["site_xpos"],
               IDS, pushed, np.zeros((2, 6)), *out)  # fmt: skip
            for got, expected in zip(out, (force, moment, zmp), strict=True):
                np.testing.assert_array_equal(got, expected)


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
        for fn in (servo_controls, servo_controls.py_func):
            ctrl = np.full(n, np.nan)
            fn(qpos, qvel, qpos_index, qvel_index, q_des, qd_des, kp, kd, tau_ff, half_tick,
               is_motor, servo_kp, servo_kv, gear, lower, upper, actuators, ctrl)  # fmt: skip
            np.testing.assert_array_equal(ctrl, expected)


def test_all_finite_finds_a_nan_or_an_inf_in_either_array():
    a, b = np.zeros(5), np.zeros(4)
    for fn in (all_finite, all_finite.py_func):
        assert fn(a, b)
        for bad in (np.nan, np.inf, -np.inf):
            for arr in (a, b):
                arr[2] = bad
                assert not fn(a, b)
                arr[2] = 0.0


def test_impedance_controls_write_what_the_numpy_command_wrote_and_gains_only_on_change():
    rng = np.random.default_rng(3)
    n, nu = 12, 14
    actuators = rng.permutation(nu)[:n].astype(np.intp)
    act_index = rng.permutation(nu)[:n].astype(np.intp)
    lower, upper = -rng.uniform(0.5, 2, size=n), rng.uniform(0.5, 2, size=n)
    kd = np.full(n, 2.0)
    for fn in (impedance_controls, impedance_controls.py_func):
        gainprm, biasprm = np.zeros((nu, 10)), np.zeros((nu, 10))
        act, ctrl = np.zeros(nu), np.zeros(nu)
        last_kp, last_kd = np.full(n, np.nan), np.full(n, np.nan)
        for _ in range(CASES):
            q_des, qd_des, tau_ff = rng.normal(size=(3, n))
            kp = rng.uniform(0, 300, size=n)
            fn(gainprm, biasprm, act, ctrl, actuators, act_index, q_des, qd_des, kp, kd, tau_ff,
               lower, upper, last_kp, last_kd)  # fmt: skip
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
            fn(gainprm, biasprm, act, ctrl, actuators, act_index, q_des, qd_des, kp, kd, tau_ff,
               lower, upper, last_kp, last_kd)  # fmt: skip
            assert (gainprm[actuators, 0] == -1.0).all() and (biasprm[actuators, 2] == -1.0).all()
            biasprm[actuators, 2] = -kd


def test_first_bad_contact_is_the_first_marked_geom_in_row_order():
    bad = np.zeros(10, dtype=bool)
    bad[[4, 7]] = True
    pairs = np.array([[0, 1], [0, 2], [7, 0], [4, 0]], dtype=np.int32)
    for fn in (first_bad_contact, first_bad_contact.py_func):
        assert fn(pairs, bad) == 7
        assert fn(pairs[:2], bad) == -1
        assert fn(pairs[3:], bad) == 4
        assert fn(pairs[:0], bad) == -1


def test_after_tick_is_read_tick_the_python_floats_momentum_offset_and_the_failure_code():
    rng = np.random.default_rng(4)
    period, weight = 0.005, 321.0
    bad = np.zeros(BODIES, dtype=bool)
    bad[0] = True
    for case in range(CASES):
        d = {
            "subtree_com": rng.normal(size=(BODIES, 3)),
            "cfrc_ext": rng.normal(scale=100.0, size=(BODIES, 6)),
            "xfrc_applied": rng.normal(scale=50.0, size=(BODIES, 6)),
            "xipos": rng.normal(size=(BODIES, 3)),
            "site_xpos": rng.normal(size=(SITES, 3)),
        }
        momentum, before = rng.normal(size=3), rng.normal(size=3)
        now, was = momentum.tolist(), before.tolist()  # MujocoRobot.advance's floats
        rate_x, rate_y = (now[0] - was[0]) / period, (now[1] - was[1]) / period
        offset = [-rate_y / weight, rate_x / weight]
        # geom 0 is bad; then a warning; then a non-finite state: each outranks the one before
        qpos, qvel, warnings = np.zeros(4), np.zeros(3), np.zeros(8, dtype=np.int32)
        pairs = np.array([[1, 2], [case % 2, 1]], dtype=np.int32)
        code = 0 if case % 2 == 0 else -1
        if case % 3 == 1:
            warnings[5], code = 2, -2
        if case % 4 == 3:
            qvel[1], code = np.inf, -3
        for fn in (after_tick, after_tick.py_func):
            out = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2)
            expected = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2)
            read_tick(d["subtree_com"], d["cfrc_ext"], d["xfrc_applied"], d["xipos"],
                      d["site_xpos"], IDS, False, np.zeros((2, 6)), *expected)  # fmt: skip
            previous, zmp_offset = before.copy(), np.zeros(2)
            got = fn(d["subtree_com"], d["cfrc_ext"], d["xfrc_applied"], d["xipos"],
                     d["site_xpos"], IDS, False, np.zeros((2, 6)), *out, momentum, previous,
                     period, weight, zmp_offset, qpos, qvel, warnings, pairs, bad)  # fmt: skip
            for value, want in zip(out, expected, strict=True):
                np.testing.assert_array_equal(value, want)
            np.testing.assert_array_equal(previous, momentum)
            assert zmp_offset.tolist() == offset
            assert got == code
