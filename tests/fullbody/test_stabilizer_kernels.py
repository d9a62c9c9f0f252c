"""The stabilizer's kernels: compiled against their own Python (bit for bit) and against the
arithmetic they stand for."""

import copy
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from walker.control import fade_out
from walker.fullbody import stabilizer_kernels as k

DT = 0.005  # [s]
WEIGHT = 30.0 * 9.81  # [N]
HALF = (0.095, 0.0425)  # [m] half length and width of a sole less the CoP margin
N_JOINTS = 14  # two legs of six, a waist of two
LEGS = [list(range(6)), list(range(6, 12))]
ANKLES = [[4, 5], [10, 11]]
POSTURE = [12, 13]


def _params(heading=False, torso=True, latch=True):
    params = k.new_params()
    p = k.named(params)
    p["f_low"], p["f_span"] = 0.05 * WEIGHT, 0.12 * WEIGHT
    p["latch_contact"], p["latch_ticks"], p["ramp_ticks"] = latch, 10, 4
    p["heading"] = heading
    p["cop_half"] = [HALF, HALF]
    p["tilt_stiffness"] = 100.0
    p["torso_on"], p["torso_rate"] = torso, DT / 0.1
    p["weight"] = WEIGHT
    p["swing_ankle_stiffness"], p["swing_leg_stiffness"], p["share_stiffness"] = 300.0, 0.1, 1.0
    p["latch_leg_stiffness"], p["loaded_release"], p["dt"] = False, 1.0 - DT / 0.1, DT
    p["dcm_low"], p["dcm_high"], p["world_release"] = 0.03, 0.06, 0.1
    p["world_rate"], p["landed_rate"] = DT / 0.1, DT / 0.02
    p["world_on"], p["com_height"] = True, 1.0
    p["difference"] = _difference_params()
    return params


def _difference_params():
    params = k.new_params(k.DIFFERENCE_PARAMS)
    p = k.named(params, k.DIFFERENCE_PARAMS)
    p["gain"], p["limit"], p["leak_time"], p["release_time"] = 1e-4, 0.01, 0.15, 0.047
    p["filtered"], p["blend"], p["dt"] = True, DT / 0.04, DT
    return params


def _index():
    upper = [[j for j in leg if j not in a] for leg, a in zip(LEGS, ANKLES, strict=True)]
    ankles = {j for a in ANKLES for j in a}
    body = [j for j in range(N_JOINTS) if j not in ankles]
    return k.index_table(ANKLES + upper + LEGS + [POSTURE, body])


def _rotation(rng, yaw_range=0.0):
    """A rotation near the upright (small roll and pitch), turned by a random yaw."""
    roll, pitch = rng.uniform(-0.05, 0.05, 2)
    yaw = rng.uniform(-yaw_range, yaw_range)
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (np.cos, np.sin))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _support_case(rng, swing, heading):
    """One tick's inputs and the stabilizer's tables (``new_state``) for the support kernels."""
    force = np.column_stack([rng.normal(0, 20, 2), rng.normal(0, 20, 2), rng.uniform(-5, 300, 2)])
    left, right = np.array([0.01, 0.05, 0.0]), np.array([-0.02, -0.05, 0.001])
    inputs = (swing, force, left + rng.normal(0, 0.01, 3), right + rng.normal(0, 0.01, 3),
              _rotation(rng, 3.0 if heading else 0.0), _rotation(rng, 3.0 if heading else 0.0),
              rng.normal(0, 0.05, 2))  # fmt: skip
    state, ticks = k.new_state()
    view = k.state_views(state, ticks)
    view["weights"][:] = rng.uniform(0, 1, 2)
    view["stance_ticks"][:] = rng.integers(0, 20, 2)
    view["held"][:] = rng.normal(0, 0.05, (2, 3))
    view["held_on"][:] = rng.integers(0, 2, 2)
    view["tilt_correction"][:] = rng.normal(0, 0.01, 2)
    view["difference"][:] = (0.002, 30.0)
    dcm = (rng.normal(0, 0.04, 2), rng.normal(0, 0.01, 2))  # the estimate, the reference
    return {"inputs": inputs, "dcm": dcm, "state": state, "ticks": ticks}


def _support(fn, params, case, left_ankle, right_ankle, command):
    """``support`` on a case: the tick's inputs first, then the placements and the tables."""
    swing, force, left, right, left_rotation, right_rotation, zmp = case["inputs"]
    return fn(
        swing, force, zmp, *command, *case["dcm"], left, right, left_rotation, right_rotation,
        left_ankle, right_ankle, params, case["state"], case["ticks"],
    )  # fmt: skip


def _view(case, name):
    """One array of a case's tables."""
    return k.state_views(case["state"], case["ticks"])[name]


def _distribution(fn, params, case):
    return fn(*case["inputs"], *case["dcm"], params, case["state"], case["ticks"])


def _target_inputs(rng):
    """Step 3 to 7's inputs but the distribution's: the ankle points, the command's COM and
    soles, the base's orientation."""
    return (rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 2),
            rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3), _rotation(rng))  # fmt: skip


def _targets(fn, params, case, rng_state):
    left_ankle, right_ankle, *command = _target_inputs(np.random.default_rng(rng_state))
    swing, force, zmp = case["inputs"][0], case["inputs"][1], case["inputs"][6]
    return fn(
        swing, 250.0, force, left_ankle, right_ankle, zmp, *command, params, case["state"],
        case["ticks"],
    )  # fmt: skip


def _same_bits(a, b) -> bool:
    return np.asarray(a).tobytes() == np.asarray(b).tobytes()


@pytest.mark.parametrize("heading", [False, True])
@pytest.mark.parametrize("swing", [1, 0, -1])
def test_the_compiled_support_kernels_are_their_python_to_the_bit(swing, heading):
    for seed in range(20):
        rng = np.random.default_rng(seed)
        params = _params(heading=heading, latch=bool(seed % 2))
        case = _support_case(rng, swing, heading)
        twin = copy.deepcopy(case)
        total = _distribution(k.contact_and_distribution, params, case)
        expected = _distribution(k.contact_and_distribution.py_func, params, twin)
        assert _same_bits(total, expected)
        assert _same_bits(case["state"], twin["state"])
        assert _same_bits(case["ticks"], twin["ticks"])
        dz = _targets(k.torques_and_targets, params, case, seed)
        dz_py = _targets(k.torques_and_targets.py_func, params, twin, seed)
        assert _same_bits(dz, dz_py)
        assert _same_bits(case["state"], twin["state"])
        assert _same_bits(case["ticks"], twin["ticks"])
        assert dz == _view(case, "difference")[0]


def _joints_case(rng):
    n = N_JOINTS
    table = k.new_joint_table(n)
    view = k.joint_views(table, 6)
    view["limits"][:] = (-0.5 * np.ones(n), 0.5 * np.ones(n))
    view["steps"][:], view["offsets"][:] = rng.normal(0, 0.01, (2, 6)), rng.normal(0, 0.01, (2, 6))
    state, ticks = k.new_state()  # the support kernels' decisions: the left leg decays, the
    world = k.state_views(state, ticks)  # right one corrects, the DCM fade on part way
    world["fade"][:], world["rates"][:], world["modes"][:] = (0.7, 0.99), (0.05, 0.1), (0, 1)
    view["previous"][:] = rng.uniform(-0.5, 0.5, n), rng.normal(0, 1, n)  # the last q, qd
    world["momentum"][:], world["recent"][:] = rng.normal(0, 1, 3), rng.normal(0, 0.01, (3, 2))
    world["momentum_held"][:] = 1  # the expected offset's filter holds a last momentum
    return {
        "inputs": (rng.uniform(-0.6, 0.6, n), True, 0, rng.normal(0, 1, 3), k.MOMENTUM_GIVEN),
        "out": np.zeros((2, n)), "table": table, "state": state, "ticks": ticks,
    }  # fmt: skip


def _joints(fn, case):
    fn(*case["inputs"], case["out"], _params(), _index(), case["table"], case["state"],
       case["ticks"])  # fmt: skip


def test_the_compiled_joint_targets_are_their_python_to_the_bit():
    for seed in range(20):
        case = _joints_case(np.random.default_rng(seed))
        twin = copy.deepcopy(case)
        _joints(k.joint_targets, case)
        _joints(k.joint_targets.py_func, twin)
        assert _same_bits(case["out"], twin["out"])
        assert _same_bits(case["table"], twin["table"])


def test_a_loaded_leg_s_offset_decays_and_a_free_one_s_steps_then_lets_go_within_limits():
    case = _joints_case(np.random.default_rng(0))
    params = _params()
    view = k.joint_views(case["table"], 6)
    steps, offsets, qdd, accel = view["steps"], view["offsets"], view["qdd"], view["accel"]
    before = offsets.copy()
    q_prev, qd_prev = view["previous"].copy()
    _joints(k.joint_targets, case)
    q_ik = case["inputs"][0]
    world = k.state_views(case["state"], case["ticks"])
    assert world["modes"].tolist() == [k.DECAY, k.CORRECT]
    (_, rate), (_, free_release) = world["rates"], world["fade"]
    loaded = before[0] * k.named(params)["loaded_release"]
    free = (before[1] + rate * steps[1]) * free_release
    np.testing.assert_array_equal(offsets, [loaded, free])
    q, qd = case["out"]
    legs = np.array(LEGS)
    np.testing.assert_array_equal(q[legs], np.clip(q_ik[legs] + offsets, -0.5, 0.5))
    np.testing.assert_array_equal(q[POSTURE], q_ik[POSTURE])
    np.testing.assert_array_equal(qd, (q - q_prev) / DT)
    np.testing.assert_array_equal(qdd, (qd - qd_prev) / DT)
    upper = [0, 1, 2, 3]  # the left leg's hips and knee: the commanded acceleration
    np.testing.assert_array_equal(accel[upper], qdd[upper])
    assert np.all(np.delete(accel, upper) == 0.0)
    np.testing.assert_array_equal(view["previous"], [q, qd])  # the next tick ramps from them


def test_the_joint_kernel_filters_the_momentum_as_momentum_offset_does():
    """Its expected ZMP offset, tick by tick, is ``MomentumOffset.update``'s on the same
    momenta (a tick without one forgets the last, a tick the IK refused changes nothing)."""
    from walker.fullbody.stabilizer import MomentumOffset

    rng = np.random.default_rng(3)
    case = _joints_case(rng)
    world = k.state_views(case["state"], case["ticks"])
    world["momentum_held"][:], world["recent"][:] = 0, 0.0  # as the stabilizer's reset leaves it
    params = _params()
    reference = MomentumOffset(30.0, DT)
    k.named(params)["momentum_scale"] = reference._scale
    expected = np.zeros(2)
    modes = [k.MOMENTUM_GIVEN] * 5 + [k.MOMENTUM_NONE] + [k.MOMENTUM_GIVEN] * 4
    modes += [k.MOMENTUM_KEPT] + [k.MOMENTUM_GIVEN] * 3
    for mode in modes:
        momentum = rng.normal(0, 2.0, 3)
        q_ik, has_qd, accel_leg = case["inputs"][:3]
        for fn in (k.joint_targets, k.joint_targets.py_func):
            state, ticks = case["state"].copy(), case["ticks"].copy()
            table = case["table"].copy()
            fn(q_ik, has_qd, accel_leg, momentum, mode, case["out"], params, _index(), table,
               state, ticks)  # fmt: skip
            result = (state, ticks, table)
            if fn is k.joint_targets:
                compiled = result
        assert all(_same_bits(a, b) for a, b in zip(compiled, result, strict=True))
        case["state"][:], case["ticks"][:], case["table"][:] = compiled
        if mode == k.MOMENTUM_NONE:
            reference.update(None)
        elif mode == k.MOMENTUM_GIVEN:
            offset = reference.update(momentum)
            if offset is not None:
                expected[:] = offset
        assert _same_bits(k.state_views(case["state"], case["ticks"])["expected"], expected)
    assert np.any(expected != 0.0)


def _axes(rng, joints=2):
    """A foot's ankle joint axes (a unit row each, world frame) as ``ankle_axes`` gives them."""
    axes = rng.normal(0, 1, (joints, 3))
    return axes / np.linalg.norm(axes, axis=1, keepdims=True)


def _axis_table(left_axes, right_axes):
    """The axes as ``MeasuredKinematics.axis_table`` holds them: rows 3 to 5 of each ankle
    joint's velocity column (6 + its joint index), (6, nv) Fortran order."""
    table = np.zeros((6, N_JOINTS + 6), order="F")
    for axes, ankles in zip((left_axes, right_axes), ANKLES, strict=True):
        table[3:, [6 + j for j in ankles]] = axes.T
    return table


def _legs_case(rng, fixed, swing):
    n = N_JOINTS
    nv = n + 6
    gains = np.array([rng.uniform(50, 300, n), rng.uniform(1, 5, n), rng.uniform(0.1, 1, n)])
    share = np.array([0.3, 0.7]) if swing == 0 else np.array([swing == -1, swing == 1], float)
    left_axes, right_axes = _axes(rng), _axes(rng)
    # the feed-forward and each sole's Jacobian (C order, as Pinocchio's frame Jacobians)
    inputs = (swing, rng.normal(0, 10, n), rng.normal(0, 1, (6, nv)), rng.normal(0, 1, (6, nv)))
    state, ticks = k.new_state()
    view = k.state_views(state, ticks)
    view["weights"][:], view["contact"][:] = rng.uniform(0, 1, 2), rng.uniform(0, 1, 2)
    view["share"][:] = share
    view["moments"][:] = rng.normal(0, 20, (2, 3))
    view["wrenches"][:] = rng.normal(0, 100, (2, 6))
    return {
        "inputs": inputs, "out": np.empty((3, n)),
        "arrays": (_params(), _index(), gains, fixed, state),
        "axes": (left_axes, right_axes), "table": _axis_table(left_axes, right_axes),
        "generalized": np.zeros((2, nv)), "weights": view["weights"],
        "contact": view["contact"], "share": view["share"], "wrenches": view["wrenches"],
    }  # fmt: skip


def _legs(fn, case):
    fn(*case["inputs"], case["out"], *case["arrays"], case["table"], case["generalized"])


@pytest.mark.parametrize("fixed", [False, True])
@pytest.mark.parametrize("swing", [1, 0, -1])
def test_the_compiled_leg_commands_are_their_python_to_the_bit(fixed, swing):
    for seed in range(10):
        case = _legs_case(np.random.default_rng(seed), fixed, swing)
        twin = copy.deepcopy(case)
        _legs(k.leg_commands, case)
        _legs(k.leg_commands.py_func, twin)
        assert _same_bits(case["out"], twin["out"])
        assert _same_bits(case["generalized"], twin["generalized"])


def test_fixed_servos_make_a_loaded_ankle_a_torque_source_and_carry_the_inverse_dynamics():
    case = _legs_case(np.random.default_rng(1), True, 1)
    _legs(k.leg_commands, case)
    ff = case["inputs"][1]
    kp, kd, tau = case["out"]
    gains, weights = case["arrays"][2], case["weights"]
    moments = k.state_views(case["arrays"][-1], k.new_state()[1])["moments"]
    for i, axes in enumerate(case["axes"]):
        torques = axes.dot(moments[i])  # step 3: (c - a) x e_j . F = e_j . m
        a = ANKLES[i]
        free = 1.0 - weights[i]
        np.testing.assert_allclose(kp[a], free * gains[0, a], rtol=1e-15)
        np.testing.assert_allclose(tau[a], weights[i] * torques + free * ff[a], rtol=1e-12)
    body = [j for j in range(N_JOINTS) if j not in ANKLES[0] + ANKLES[1]]
    np.testing.assert_array_equal(tau[body], ff[body])
    np.testing.assert_array_equal(kp[body], gains[0, body])


def test_the_ankle_torques_are_numpy_s_product_of_the_axes_and_the_moment_to_the_bit():
    """The kernel forms ``axes.dot(moment)`` as OpenBLAS's dgemv does (``walker.fma``), for
    moments of any size and sign and axes with zeros among them (a loaded foot of weight 1:
    its ankles' torques are the products themselves)."""
    rng = np.random.default_rng(11)
    for seed in range(500):
        case = _legs_case(rng, False, 1 - seed % 3)
        params, index, gains, fixed, state = case["arrays"]
        view = k.state_views(state, k.new_state()[1])
        view["weights"][:] = (1.0, 1.0)
        view["moments"][:] = rng.normal(0, 1, (2, 3)) * 10.0 ** rng.uniform(-4, 4, (2, 3))
        view["moments"][rng.random((2, 3)) < 0.1] = 0.0
        axes = [_axes(rng), _axes(rng)]
        axes[seed % 2][rng.integers(2), rng.integers(3)] = 0.0
        table = _axis_table(*axes)
        for fn in (k.leg_commands, k.leg_commands.py_func):
            out = np.zeros_like(case["out"])
            fn(*case["inputs"], out, params, index, gains, fixed, state, table,
               case["generalized"])  # fmt: skip
            for i in range(2):
                expected = axes[i].dot(view["moments"][i])
                assert _same_bits(out[2, ANKLES[i]], expected), (seed, fn)


def test_a_foot_s_planned_wrench_goes_through_numpy_s_product_with_its_jacobian_to_the_bit():
    """Each foot with a share gets ``J.T.dot(f)`` (numpy's dgemv on Pinocchio's C-ordered
    Jacobian), of Jacobians of several widths and wrenches of any size;
    a foot without a share leaves its row as it was."""
    rng = np.random.default_rng(12)
    for seed in range(400):
        case = _legs_case(rng, False, 1 - seed % 3)
        nv = (N_JOINTS + 6, 26, 41)[seed % 3]  # the test's joints, the humanoid's, more
        wide = [rng.normal(0, 1, (6, nv)) * 10.0 ** rng.uniform(-3, 1) for _ in range(2)]
        case["inputs"] = (*case["inputs"][:2], *wide)
        case["generalized"] = np.full((2, nv), np.nan)
        case["wrenches"][:] = rng.normal(0, 1, (2, 6)) * 10.0 ** rng.uniform(-2, 3, (2, 6))
        table = np.zeros((6, nv), order="F")
        table[:, : N_JOINTS + 6] = case["table"]
        case["table"] = table
        for fn in (k.leg_commands, k.leg_commands.py_func):
            _legs(fn, case)
            for i in range(2):
                if case["share"][i] > 0.0:
                    expected = wide[i].T.dot(case["wrenches"][i])
                    assert _same_bits(case["generalized"][i], expected), (seed, fn)
                else:
                    assert np.all(np.isnan(case["generalized"][i]))


def test_impedance_legs_carry_gravity_less_their_planned_wrench_on_gains_of_their_load():
    case = _legs_case(np.random.default_rng(2), False, 0)
    _legs(k.leg_commands, case)
    _, gravity, left_jacobian, right_jacobian = case["inputs"]
    kp, kd, tau = case["out"]
    gains, weights, contact, share = (
        case["arrays"][2],
        case["weights"],
        case["contact"],
        case["share"],
    )
    left_jtf, right_jtf = (
        j.T @ w for j, w in zip((left_jacobian, right_jacobian), case["wrenches"], strict=True)
    )
    for i, jtf in enumerate((left_jtf, right_jtf)):
        upper = [j for j in LEGS[i] if j not in ANKLES[i]]
        np.testing.assert_allclose(tau[upper], gravity[upper] - jtf[6:][upper], rtol=1e-12)
        scale = 1.0 - (1.0 - contact[i] * share[i]) * (1.0 - 0.1)
        np.testing.assert_allclose(kp[upper], scale * gains[0, upper], rtol=1e-12)
        np.testing.assert_allclose(kd[ANKLES[i]], (1 - weights[i]) * gains[2, ANKLES[i]])
    expected = gravity[POSTURE] - left_jtf[6:][POSTURE] - right_jtf[6:][POSTURE]
    np.testing.assert_allclose(tau[POSTURE], expected, rtol=1e-12)


def test_double_support_puts_the_load_weighted_centre_of_pressure_on_the_desired_zmp():
    rng = np.random.default_rng(3)
    params = _params()
    case = _support_case(rng, 0, False)
    swing, force, left, right, lr, rr, _ = case["inputs"]
    force[:, 2] = (200.0, 100.0)  # both above the high threshold: weight 1 each
    zmp = 0.5 * (left[:2] + right[:2]) + np.array([0.01, 0.003])  # inside both soles' bounds
    case["inputs"] = (swing, force, left, right, lr, rr, zmp)
    total = _distribution(k.contact_and_distribution, params, case)
    np.testing.assert_array_equal(_view(case, "weights"), 1.0)
    assert total == 300.0
    cops = _view(case, "cops")
    cop = (200.0 * cops[0] + 100.0 * cops[1]) / 300.0
    np.testing.assert_allclose(cop, zmp, atol=1e-15)
    # each CoP is its sole centre plus one common offset
    np.testing.assert_allclose(cops[0] - left[:2], cops[1] - right[:2], atol=1e-15)


def test_single_support_puts_the_stance_centre_of_pressure_on_the_zmp_within_its_margin():
    rng = np.random.default_rng(4)
    params = _params()
    case = _support_case(rng, 1, False)  # the left foot swings
    swing, force, left, right, lr, rr, _ = case["inputs"]
    force[:, 2] = (0.0, 200.0)
    zmp = right[:2] + np.array([0.2, -0.01])  # past the right sole's toe
    case["inputs"] = (swing, force, left, right, lr, rr, zmp)
    _distribution(k.contact_and_distribution, params, case)
    assert _view(case, "weights")[0] == 0.0 and _view(case, "stance_ticks")[0] == 0
    np.testing.assert_allclose(_view(case, "cops")[1], right[:2] + [HALF[0], -0.01], atol=1e-15)


@pytest.mark.parametrize("filtered", [False, True])
def test_force_difference_integrates_the_error_with_its_leak_as_the_python_does(filtered):
    params = _difference_params()
    k.named(params, k.DIFFERENCE_PARAMS)["filtered"] = filtered
    state, twin = np.zeros(2), np.zeros(2)
    p = k.named(params, k.DIFFERENCE_PARAMS)
    dz = error = 0.0
    for _ in range(50):
        got = k.force_difference(params, state, True, 0.4, 250.0, 100.0)
        assert got == k.force_difference.py_func(params, twin, True, 0.4, 250.0, 100.0)
        e = (250.0 - 100.0) - (2 * 0.4 - 1) * 350.0
        error = error + p["blend"] * (e - error) if filtered else e
        dz = min(max(dz + DT * (p["gain"] * error - dz / p["leak_time"]), -0.01), 0.01)
        assert got == pytest.approx(dz, rel=1e-12)


@pytest.mark.parametrize("swing", [1, 0, -1])
def test_support_is_the_distribution_then_the_targets_in_one_call(swing):
    for seed in range(10):
        rng = np.random.default_rng(seed)
        params = _params()
        case = _support_case(rng, swing, False)
        left_ankle, right_ankle, *command = _target_inputs(np.random.default_rng(100 + seed))
        for fn in (k.support, k.support.py_func):
            one, two = copy.deepcopy(case), copy.deepcopy(case)
            dz = _support(fn, params, one, left_ankle, right_ankle, command)
            total = _distribution(k.contact_and_distribution, params, two)
            dz_two = k.torques_and_targets(
                swing, total, two["inputs"][1], left_ankle, right_ankle, two["inputs"][6],
                *command, params, two["state"], two["ticks"],
            )  # fmt: skip
            assert _same_bits(dz, dz_two)
            assert _same_bits(one["state"], two["state"])
            assert _same_bits(one["ticks"], two["ticks"])


@pytest.mark.parametrize("swing", [1, 0, -1])
def test_the_support_kernels_leave_the_world_corrections_decisions_in_the_tables(swing):
    seen = set()
    for seed in range(40):
        rng = np.random.default_rng(seed)
        params = _params()
        case = _support_case(rng, swing, False)
        case["inputs"][1][:, 2] = rng.uniform(0.0, 2.0 * k.named(params)["f_low"], 2)
        left_ankle, right_ankle, *command = _target_inputs(np.random.default_rng(200 + seed))
        _support(k.support, params, case, left_ankle, right_ankle, command)
        view = k.state_views(case["state"], case["ticks"])
        expected = k.world_modes.py_func(
            swing, *case["dcm"], case["inputs"][1], view["stance_ticks"], params
        )
        got = (*view["fade"], *view["modes"], *view["rates"])
        assert all(_same_bits(a, b) for a, b in zip(got, expected, strict=True)), seed
        seen.add(tuple(view["modes"]))
    assert len(seen) > 1  # the cases reach more than one mode


@pytest.mark.parametrize(("dtype", "prefix"), [(k.PARAMS, "P_"), (k.DIFFERENCE_PARAMS, "D_")])
def test_each_constant_s_index_is_where_its_named_field_writes(dtype, prefix):
    params = k.new_params(dtype)
    record = k.named(params, dtype)
    for n, name in enumerate(dtype.names, start=1):
        record[name] = n  # every entry of a nested field (cop_half) too
    for n, name in enumerate(dtype.names, start=1):
        assert params[getattr(k, prefix + name.upper())] == n, name
    assert np.all(params != 0.0)  # the fields cover the array


def test_the_state_views_are_disjoint_blocks_that_cover_the_tables():
    """Each of the stabilizer's arrays its own entries of the two tables, and no entry left
    unused but the pairs' third column."""
    state, ticks = k.new_state()
    for n, view in enumerate(k.state_views(state, ticks).values(), start=1):
        table = state if view.dtype == np.float64 else ticks
        assert np.shares_memory(view, table)
        assert np.all(view == 0), "overlaps an earlier view"
        view[...] = n
    pairs = [k.ROW_WEIGHTS, k.ROW_CONTACT, k.ROW_SHARE, k.ROW_TILT_CORRECTION, k.ROW_DIFFERENCE]
    pairs += [k.ROW_TILT, k.ROW_TILT + 1, k.ROW_COPS, k.ROW_COPS + 1, k.ROW_LOCAL, k.ROW_LOCAL + 1]
    pairs += [k.ROW_WORLD, k.ROW_RATES, k.ROW_RECENT, k.ROW_RECENT + 1, k.ROW_RECENT + 2]
    pairs += [k.ROW_EXPECTED]
    unused = np.zeros(state.shape, dtype=bool)
    unused[pairs, 2] = True
    unused_ticks = np.zeros(ticks.shape, dtype=bool)
    unused_ticks[k.TICK_MOMENTUM, 1] = True  # a flag
    assert np.all((state == 0) == unused) and np.all((ticks == 0) == unused_ticks)


WALK_DIGEST = """
import hashlib, numpy as np, walker
r = walker.run(walker.load_scenario({name!r}, ["gait.steps=2"]), "mujoco")
h = hashlib.sha1()
for key in sorted(r.log):
    h.update(key.encode()); h.update(np.ascontiguousarray(r.log[key]).tobytes())
print(r.summary["status"], h.hexdigest())
"""


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ten_steps", "humanoid_turn_in_place_90"])
def test_a_walk_logs_the_same_bits_with_the_kernels_compiled_and_interpreted(name):
    """Both robots (impedance and servo drives), with and without heading tracking."""
    runs = []
    for no_jit in ("0", "1"):
        env = {k: v for k, v in os.environ.items() if k != "WALKER_NO_JIT"}
        env["WALKER_NO_JIT"] = no_jit
        out = subprocess.run(
            [sys.executable, "-c", WALK_DIGEST.format(name=name)],
            env=env, capture_output=True, text=True, check=True, timeout=600,
        )  # fmt: skip
        runs.append(out.stdout.strip().splitlines()[-1])
    assert runs[0].startswith("ok ") and runs[0] == runs[1], runs


def test_a_deep_copy_of_the_stabilizer_hands_its_kernels_its_own_arrays():
    """A forked walk (``walker.runner.Walk.fork``) deep-copies the stabilizer: its views must be
    of the copy's tables, and the joint kernel's tuple hold the copy's arrays."""
    from walker import load_scenario
    from walker.runner import make_full_body

    original = make_full_body(load_scenario("ten_steps")).stabilizer
    forked = copy.deepcopy(original)
    assert forked._state is not original._state and forked._ticks is not original._ticks
    for name in k.state_views(forked._state, forked._ticks):
        view = getattr(forked, "_" + name)
        assert np.shares_memory(view, forked._state) or np.shares_memory(view, forked._ticks)
        assert not np.shares_memory(view, getattr(original, "_" + name)), name
    assert forked.force_difference.state is forked._difference
    for mine, theirs in zip(forked._joint_arrays, original._joint_arrays, strict=True):
        assert mine is not theirs
    assert forked._joint_arrays[2] is forked._joint_table
    for view in (forked.world.offsets, forked.world.steps, forked.legs.accel, forked._qdd):
        assert np.shares_memory(view, forked._joint_table)
        assert not np.shares_memory(view, original._joint_table)
    assert forked.legs._constants[0] is forked._params
    # the support kernel's persistent arrays: the copy's placements' views and tables
    ((left, left_rotation), (right, right_rotation)), ankles = forked.fk.frame_views()
    placements = (left, right, left_rotation, right_rotation, *ankles)
    assert all(a is b for a, b in zip(forked._support_arrays[:6], placements, strict=True))
    assert forked._support_arrays[6:] == (forked._params, forked._state, forked._ticks)
    for mine, theirs in zip(forked._support_arrays, original._support_arrays, strict=True):
        assert not np.shares_memory(mine, theirs)
    assert not np.shares_memory(forked.fk.axis_table(), original.fk.axis_table())
    # the leg servos' Pinocchio calls, bound to the copy's measured data and arrays
    legs = forked.legs
    assert legs._axes is forked.fk.axis_table()  # the biped's axes are its joint Jacobians
    for call in (legs._gravity, legs._inertia_at_rest, *legs._sole_jacobians):
        assert call.args[1] is forked.fk._data and call.args[2] is forked.fk._q
    assert np.shares_memory(legs._joint_acceleration, legs._inertia_at_rest.args[4])
    # and the legs' world correction's arguments, to the copy's step and offset rows
    for foot, bound in enumerate(forked.fk.correction._leg_arguments):
        assert bound[1] is forked.world.leg_offsets()[foot]
        assert np.shares_memory(bound[-1][3], forked.world.steps)
    assert not np.shares_memory(forked.legs._generalized, original.legs._generalized)


def _world_modes_in_python(swing, estimate, reference, force, ticks, p):
    """``LegWorldCorrection.prepare``'s decisions as floats and builtins (``fade_out``)."""
    fade = 1.0
    if p["dcm_high"] > 0:
        (ex, ey), (rx, ry) = estimate.tolist(), reference.tolist()
        mx, my = ex - rx, ey - ry
        fade = fade_out(math.sqrt(mx * mx + my * my), float(p["dcm_low"]), float(p["dcm_high"]))
    free_release = max(0.0, 1.0 - (1.0 - fade) * float(p["dt"]) / float(p["world_release"]))
    modes, rates = [k.DECAY, k.DECAY], [0.0, 0.0]
    ticks = ticks.tolist()
    for i, side in enumerate((1, -1)):
        off_floor = force[i, 2] < p["f_low"]
        landing = ticks[i] < ticks[1 - i]
        if not (swing == side or (swing == 0 and off_floor and landing)):
            continue
        if not off_floor:
            modes[i] = k.HOLD
        else:
            modes[i] = k.CORRECT
            if fade > 0.0:
                rate = float(p["world_rate"] if swing == side else p["landed_rate"])
                rates[i] = rate * fade
    return (fade, free_release, *modes, *rates)


def test_world_modes_are_the_corrections_decisions_in_python_to_the_bit():
    params = _params()
    p = k.named(params)
    rng = np.random.default_rng(41)
    seen = set()
    for n in range(3000):
        if n == 2000:
            p["dcm_high"] = 0.0  # no DCM fade
        swing = int(rng.integers(-1, 2))
        estimate, reference = rng.normal(0, 0.04, 2), rng.normal(0, 0.01, 2)
        force = rng.normal(0, 1, (2, 3))
        force[:, 2] = rng.uniform(0.0, 2.0 * p["f_low"], 2)
        ticks = rng.integers(0, 4, 2)
        expected = _world_modes_in_python(swing, estimate, reference, force, ticks, p)
        for fn in (k.world_modes, k.world_modes.py_func):
            got = fn(swing, estimate, reference, force, ticks, params)
            assert all(_same_bits(a, b) for a, b in zip(got, expected, strict=True)), (n, got)
        seen.add(expected[2:4])
    # at most one leg is free in a tick: each of the two holds or corrects while the other decays
    assert seen == {(0, 0), (1, 0), (2, 0), (0, 1), (0, 2)}
