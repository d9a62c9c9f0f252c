"""Compiled kernels of the MuJoCo robot's per-tick work (``walker.jit.kernel``).

``MujocoRobot`` reads MuJoCo's arrays after each tick's physics (the feet's contact wrenches,
the ZMP, the centroidal momentum's rate, whether the state is finite) and writes the servos'
references before it. Done in Python floats and numpy calls on 3- and 12-vectors, that cost
more than the arithmetic; here each is one call on MuJoCo's own arrays, with the same IEEE
operations in the same order (no ``fastmath``), so the results are the same to the bit.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.jit import kernel

__all__ = [
    "all_finite",
    "first_bad_contact",
    "impedance_controls",
    "read_tick",
    "after_tick",
    "servo_controls",
]


@kernel
def _wrench(
    cfrc_ext: NDArray[np.float64],
    xfrc_applied: NDArray[np.float64],
    xipos: NDArray[np.float64],
    body: int,
    pushed: bool,
    c: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """[torque, force] of the contacts on a foot body about the root's subtree COM ``c`` into
    ``out`` (6): ``cfrc_ext`` (the model's force/torque sensors make ``mj_step`` compute it),
    less the push's force and moment when one acts on the foot (``cfrc_ext`` includes
    ``xfrc_applied``)."""
    for i in range(6):
        out[i] = cfrc_ext[body, i]
    if not pushed:
        return
    af0, af1, af2 = xfrc_applied[body, 0], xfrc_applied[body, 1], xfrc_applied[body, 2]
    at0, at1, at2 = xfrc_applied[body, 3], xfrc_applied[body, 4], xfrc_applied[body, 5]
    # the push's point relative to the COM
    l0, l1, l2 = xipos[body, 0] - c[0], xipos[body, 1] - c[1], xipos[body, 2] - c[2]
    out[0] = out[0] - (at0 + (l1 * af2 - l2 * af1))
    out[1] = out[1] - (at1 + (l2 * af0 - l0 * af2))
    out[2] = out[2] - (at2 + (l0 * af1 - l1 * af0))
    out[3] = out[3] - af0
    out[4] = out[4] - af1
    out[5] = out[5] - af2


@kernel
def read_tick(
    subtree_com: NDArray[np.float64],
    cfrc_ext: NDArray[np.float64],
    xfrc_applied: NDArray[np.float64],
    xipos: NDArray[np.float64],
    site_xpos: NDArray[np.float64],
    ids: NDArray[np.intp],
    foot_pushed: bool,
    wrenches: NDArray[np.float64],
    foot_force: NDArray[np.float64],
    foot_moment: NDArray[np.float64],
    zmp: NDArray[np.float64],
) -> None:
    """Each foot's contact wrench (the force/torque sensor's reading, moved to the sole point)
    into ``foot_force`` and ``foot_moment`` (2, 3), and the ZMP of their sum into ``zmp`` (kept
    while no foot carries load).

    ``ids`` are the root body, the left and right foot bodies and the left and right sole
    sites; ``wrenches`` (2, 6) is workspace.
    """
    c = subtree_com[ids[0]]
    c0, c1, c2 = c[0], c[1], c[2]
    _wrench(cfrc_ext, xfrc_applied, xipos, ids[1], foot_pushed, c, wrenches[0])
    _wrench(cfrc_ext, xfrc_applied, xipos, ids[2], foot_pushed, c, wrenches[1])
    for foot in range(2):
        t0, t1, t2 = wrenches[foot, 0], wrenches[foot, 1], wrenches[foot, 2]
        f0, f1, f2 = wrenches[foot, 3], wrenches[foot, 4], wrenches[foot, 5]
        sole = site_xpos[ids[3 + foot]]
        foot_force[foot, 0], foot_force[foot, 1], foot_force[foot, 2] = f0, f1, f2
        # the foot's moment about its sole point: torque + (ref - sole) x force
        a0, a1, a2 = c0 - sole[0], c1 - sole[1], c2 - sole[2]
        foot_moment[foot, 0] = t0 + (a1 * f2 - a2 * f1)
        foot_moment[foot, 1] = t1 + (a2 * f0 - a0 * f2)
        foot_moment[foot, 2] = t2 + (a0 * f1 - a1 * f0)
    lt0, lt1, lf0, lf1, lf2 = (
        wrenches[0, 0], wrenches[0, 1], wrenches[0, 3], wrenches[0, 4], wrenches[0, 5]
    )  # fmt: skip
    rt0, rt1, rf0, rf1, rf2 = (
        wrenches[1, 0], wrenches[1, 1], wrenches[1, 3], wrenches[1, 4], wrenches[1, 5]
    )  # fmt: skip
    total_z = lf2 + rf2
    if total_z > 1e-9:
        # the summed moment about the world origin: torque + ref x force, per foot
        moment_x = (lt0 + (c1 * lf2 - c2 * lf1)) + (rt0 + (c1 * rf2 - c2 * rf1))
        moment_y = (lt1 + (c2 * lf0 - c0 * lf2)) + (rt1 + (c2 * rf0 - c0 * rf2))
        # the ZMP: the floor point about which the feet's summed wrench has no horizontal moment
        zmp[0] = -moment_y / total_z
        zmp[1] = moment_x / total_z


@kernel
def all_finite(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    """Whether every entry of ``a`` and ``b`` is finite."""
    for i in range(a.size):
        if not math.isfinite(a[i]):
            return False
    for i in range(b.size):
        if not math.isfinite(b[i]):
            return False
    return True


@kernel
def servo_controls(
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    qpos_index: NDArray[np.intp],
    qvel_index: NDArray[np.intp],
    q_des: NDArray[np.float64],
    qd_des: NDArray[np.float64],
    kp: NDArray[np.float64],
    kd: NDArray[np.float64],
    tau_ff: NDArray[np.float64],
    half_tick: float,
    is_motor: NDArray[np.bool_],
    servo_kp: NDArray[np.float64],
    servo_kv: NDArray[np.float64],
    gear: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    actuators: NDArray[np.intp],
    ctrl: NDArray[np.float64],
) -> None:
    """A ``servo`` drive's controls into ``ctrl`` (joint order): the torque the command asks for
    at the tick's mean target, ``kp (q_des + half_tick qd_des - q) + kd (qd_des - qdot) +
    tau_ff``; a motor is sent it, a position servo the reference ``q + (torque + kv qdot) / kp``
    that makes it exert it; times the gear, within the control range. Joint ``i``'s goes to
    ``ctrl[actuators[i]]``."""
    for i in range(actuators.size):
        q, qd = qpos[qpos_index[i]], qvel[qvel_index[i]]
        target = q_des[i] + half_tick * qd_des[i]
        torque = kp[i] * (target - q) + kd[i] * (qd_des[i] - qd) + tau_ff[i]
        value = torque if is_motor[i] else q + (torque + servo_kv[i] * qd) / servo_kp[i]
        value = value * gear[i]
        if value < lower[i]:
            value = lower[i]
        elif value > upper[i]:
            value = upper[i]
        ctrl[actuators[i]] = value


@kernel
def impedance_controls(
    gainprm: NDArray[np.float64],
    biasprm: NDArray[np.float64],
    act: NDArray[np.float64],
    ctrl: NDArray[np.float64],
    actuators: NDArray[np.intp],
    act_index: NDArray[np.intp],
    q_des: NDArray[np.float64],
    qd_des: NDArray[np.float64],
    kp: NDArray[np.float64],
    kd: NDArray[np.float64],
    tau_ff: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    last_kp: NDArray[np.float64],
    last_kd: NDArray[np.float64],
) -> None:
    """An ``impedance`` drive's command into the model and data (joint ``i`` is actuator
    ``actuators[i]``, activation ``act_index[i]``): the gain ``kp`` and the bias ``-kp``, ``-kd``
    rewritten only when they differ from ``last_kp``/``last_kd`` (which then take them; NaN
    differs from everything), the bias ``kd qd_des + tau_ff``, the ramp's start ``q_des``
    within the joint's range as the activation and its rate ``qd_des`` as the control."""
    n = actuators.size
    changed = False
    for i in range(n):
        if kp[i] != last_kp[i]:
            changed = True
    if changed:
        for i in range(n):
            gainprm[actuators[i], 0] = kp[i]
            biasprm[actuators[i], 1] = -kp[i]
            last_kp[i] = kp[i]
    changed = False
    for i in range(n):
        if kd[i] != last_kd[i]:
            changed = True
    if changed:
        for i in range(n):
            biasprm[actuators[i], 2] = -kd[i]
            last_kd[i] = kd[i]
    for i in range(n):
        a = actuators[i]
        biasprm[a, 0] = kd[i] * qd_des[i] + tau_ff[i]
        x = q_des[i]
        if x < lower[i]:
            x = lower[i]
        if x > upper[i]:
            x = upper[i]
        act[act_index[i]] = x
        ctrl[a] = qd_des[i]


@kernel
def first_bad_contact(geoms: NDArray[np.int32], bad: NDArray[np.bool_]) -> int:
    """The first geom (in ``geoms``' row order, the contacts' ``geom`` pairs) that ``bad``
    marks, or -1."""
    for i in range(geoms.shape[0]):
        for j in range(geoms.shape[1]):
            if bad[geoms[i, j]]:
                return geoms[i, j]
    return -1


@kernel
def after_tick(
    subtree_com: NDArray[np.float64],
    cfrc_ext: NDArray[np.float64],
    xfrc_applied: NDArray[np.float64],
    xipos: NDArray[np.float64],
    site_xpos: NDArray[np.float64],
    ids: NDArray[np.intp],
    foot_pushed: bool,
    wrenches: NDArray[np.float64],
    foot_force: NDArray[np.float64],
    foot_moment: NDArray[np.float64],
    zmp: NDArray[np.float64],
    momentum: NDArray[np.float64],
    previous: NDArray[np.float64],
    period: float,
    weight: float,
    zmp_offset: NDArray[np.float64],
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    warnings: NDArray[np.int32],
    geoms: NDArray[np.int32],
    bad: NDArray[np.bool_],
) -> int:
    """A tick's readings in one call, after its physics: ``read_tick``; the ZMP offset the
    centroidal angular momentum makes, ``(-Ldot_y, Ldot_x) / (m g)`` into ``zmp_offset`` (2),
    its rate over ``period`` [s] from ``previous`` to ``momentum`` (the root's subtree angular
    momentum, copied into ``previous`` for the next tick), ``weight`` [N] the robot's; and
    what ended the tick, in the order ``MujocoRobot.advance`` reports it: -3 a non-finite state
    (``all_finite``), else -2 a MuJoCo warning (a nonzero count in ``warnings``), else the
    first contact's geom that ``bad`` marks (``first_bad_contact``), else -1."""
    read_tick(
        subtree_com, cfrc_ext, xfrc_applied, xipos, site_xpos, ids, foot_pushed, wrenches,
        foot_force, foot_moment, zmp,
    )  # fmt: skip
    rate_x = (momentum[0] - previous[0]) / period
    rate_y = (momentum[1] - previous[1]) / period
    for i in range(3):
        previous[i] = momentum[i]
    zmp_offset[0] = -rate_y / weight
    zmp_offset[1] = rate_x / weight
    if not all_finite(qpos, qvel):
        return -3
    for i in range(warnings.size):
        if warnings[i] != 0:
            return -2
    return first_bad_contact(geoms, bad)
