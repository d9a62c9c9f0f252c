"""Compiled kernels of the MuJoCo robot's per-tick work (``walker.jit.kernel``).

``MujocoRobot`` reads MuJoCo's arrays after each tick's physics (the feet's contact wrenches,
the ZMP, the centroidal momentum's rate, whether the state is finite) and writes the servos'
references before it. Done in Python floats and numpy calls on 3- and 12-vectors, that cost
more than the arithmetic; here each is one call on MuJoCo's own arrays, with the same IEEE
operations in the same order (no ``fastmath``), so the results are the same to the bit.

A kernel's dispatch costs about 70 ns an argument, so the robot's own numbers travel packed (and
the arguments that are the same every tick come first, for the caller to keep as one tuple): the
tick's readings and constants in one float array (``TICK_FLOATS`` entries at the offsets below)
and its body, site and geom indices in one int array (``BAD_GEOMS`` + ngeom entries); a joint's
actuator indices and limits in one row of a (joints, ``JOINT_INTS``) int and a (joints,
``JOINT_FLOATS``) float table. The tick's readings (``after_tick_at``) take MuJoCo's arrays as
one table of their addresses (``ADDRESSES``, ``walker.memory``): four arguments, not sixteen.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from walker.jit import inline, kernel
from walker.memory import floats_at, int32s_at, int64s_at

__all__ = [
    "BAD_GEOMS",
    "COM",
    "COM_VELOCITY",
    "FOOT_FORCE",
    "FOOT_MOMENT",
    "FOOT_PUSHED",
    "HALF_TICK",
    "JOINT_FLOATS",
    "JOINT_INTS",
    "LEFT_FOOT",
    "MIN_BASE_HEIGHT",
    "MOMENTUM",
    "PERIOD",
    "RIGHT_FOOT",
    "TICK_FLOATS",
    "TRUTH",
    "TRUTH_END",
    "VERTICAL",
    "WEIGHT",
    "YAWS",
    "ZMP",
    "ZMP_OFFSET",
    "ADDRESSES",
    "after_tick",
    "after_tick_at",
    "controls_at",
    "impedance_controls",
    "read_tick",
    "servo_controls",
]


# The tick's float array: the true state first (the array is the block ``TrueState``'s views
# are of, ``walker.interfaces.true_state_of``'s layout), from TRUTH to TRUTH_END in its fields'
# order, then the other readings (written each tick), then constants
TRUTH = COM = 0  # (2,) the root's subtree COM [m]
COM_VELOCITY = 2  # (2,) its velocity [m/s]
ZMP = 4  # (2,) [m], kept while no foot carries load
LEFT_FOOT, RIGHT_FOOT = 6, 9  # (3,) each: the sole sites [m]
ZMP_OFFSET = 12  # (2,) the momentum's ZMP offset [m]
YAWS = 14  # (3,) the left and right soles' headings, the root's [rad]
TRUTH_END = 17
WRENCHES = 17  # (2, 6) [torque, force] of each foot's contacts: workspace
FOOT_FORCE = 29  # (2, 3) each foot's force [N]
FOOT_MOMENT = 35  # (2, 3) its moment about the sole point [N m]
VERTICAL = 41  # (2,) the feet's vertical forces [N]
MOMENTUM = 43  # (3,) the last tick's subtree angular momentum [N m s]
PERIOD = 46  # the control tick [s]
WEIGHT = 47  # the robot's weight [N]
MIN_BASE_HEIGHT = 48  # [m]: below it the base has fallen
HALF_TICK = 49  # half the control tick [s]: a servo's torque is the mid-tick target's
TICK_FLOATS = 50
# The tick's int array: body and site ids, whether a push acts on a foot, the geoms' marks
ROOT, LEFT_BODY, RIGHT_BODY, LEFT_SOLE, RIGHT_SOLE = 0, 1, 2, 3, 4
FOOT_PUSHED = 5  # 1 while a push acts on a foot body
BAD_GEOMS = 6  # from here, one entry a geom: 1 where a contact of it is a fall
# A joint's row: qpos and qvel addresses, actuator, activation address, 1 for a motor ...
QPOS, QVEL, ACTUATOR, ACT, IS_MOTOR = 0, 1, 2, 3, 4
JOINT_INTS = 5
# ... and the servo's gains, gear and control range, the joint's range, the last gains written
SERVO_KP, SERVO_KV, GEAR, CTRL_LOWER, CTRL_UPPER, LOWER, UPPER, LAST_KP, LAST_KD = range(9)
JOINT_FLOATS = 9
# ``after_tick_at``'s and ``controls_at``'s table (``walker.memory``): the addresses of the
# MjData arrays ``after_tick`` reads, in its argument order (the root's subtree angular momentum
# is one row of ``subtree_angmom``; the warnings' counts are the second int32 of each
# ``warning`` struct, which starts with its ``lastinfo``), then the sizes they have; then the
# addresses of the arrays the controls write (the data's controls and activations, the model's
# gains and biases) and of the robot's joint tables and tick floats, their sizes, and 1 for an
# ``impedance`` drive (0: ``servo``)
(SUBTREE_COM, SUBTREE_LINVEL, CFRC_EXT, XFRC_APPLIED, XIPOS, XPOS, XMAT, SITE_XPOS, SITE_XMAT,
 ANGMOM, QPOS_AT, QVEL_AT, WARNING, NBODY, NSITE, NQ, NV, NWARNING) = range(18)  # fmt: skip
(CTRL_AT, ACT_AT, GAINPRM_AT, BIASPRM_AT, JOINT_INTS_AT, JOINT_FLOATS_AT, TICK_FLOATS_AT, NU, NA,
 NGAIN, NBIAS, NJOINTS, IMPEDANCE) = range(18, 31)  # fmt: skip
ADDRESSES = 31


@inline
def _wrench(
    cfrc_ext: NDArray[np.float64],
    xfrc_applied: NDArray[np.float64],
    xipos: NDArray[np.float64],
    body: int,
    pushed: bool,
    c: NDArray[np.float64],
    out: NDArray[np.float64],
    at: int,
) -> None:
    """[torque, force] of the contacts on a foot body about the root's subtree COM ``c`` into
    ``out[at:at + 6]``: ``cfrc_ext`` (``mj_rnePostConstraint`` computes it), less the push's
    force and moment when one acts on the foot (``cfrc_ext`` includes ``xfrc_applied``).

    Inlined into ``read_tick`` (and so into ``after_tick``): ``at`` is a runtime integer at
    every call."""
    for i in range(6):
        out[at + i] = cfrc_ext[body, i]
    if not pushed:
        return
    af0, af1, af2 = xfrc_applied[body, 0], xfrc_applied[body, 1], xfrc_applied[body, 2]
    at0, at1, at2 = xfrc_applied[body, 3], xfrc_applied[body, 4], xfrc_applied[body, 5]
    # the push's point relative to the COM
    l0, l1, l2 = xipos[body, 0] - c[0], xipos[body, 1] - c[1], xipos[body, 2] - c[2]
    out[at] = out[at] - (at0 + (l1 * af2 - l2 * af1))
    out[at + 1] = out[at + 1] - (at1 + (l2 * af0 - l0 * af2))
    out[at + 2] = out[at + 2] - (at2 + (l0 * af1 - l1 * af0))
    out[at + 3] = out[at + 3] - af0
    out[at + 4] = out[at + 4] - af1
    out[at + 5] = out[at + 5] - af2


@inline
def read_tick(
    subtree_com: NDArray[np.float64],
    cfrc_ext: NDArray[np.float64],
    xfrc_applied: NDArray[np.float64],
    xipos: NDArray[np.float64],
    site_xpos: NDArray[np.float64],
    ints: NDArray[np.intp],
    floats: NDArray[np.float64],
) -> None:
    """Each foot's contact wrench (the force/torque sensor's reading, moved to the sole point)
    into ``floats``' ``FOOT_FORCE`` and ``FOOT_MOMENT`` (2, 3), and the ZMP of their sum into
    its ``ZMP`` (kept while no foot carries load); the bodies and sites are ``ints``'."""
    c = subtree_com[ints[ROOT]]
    c0, c1, c2 = c[0], c[1], c[2]
    pushed = ints[FOOT_PUSHED] != 0
    for foot in range(2):
        body, at = ints[LEFT_BODY + foot], WRENCHES + 6 * foot
        _wrench(cfrc_ext, xfrc_applied, xipos, body, pushed, c, floats, at)
    for foot in range(2):
        w, f, m = WRENCHES + 6 * foot, FOOT_FORCE + 3 * foot, FOOT_MOMENT + 3 * foot
        t0, t1, t2 = floats[w], floats[w + 1], floats[w + 2]
        f0, f1, f2 = floats[w + 3], floats[w + 4], floats[w + 5]
        sole = site_xpos[ints[LEFT_SOLE + foot]]
        floats[f], floats[f + 1], floats[f + 2] = f0, f1, f2
        # the foot's moment about its sole point: torque + (ref - sole) x force
        a0, a1, a2 = c0 - sole[0], c1 - sole[1], c2 - sole[2]
        floats[m] = t0 + (a1 * f2 - a2 * f1)
        floats[m + 1] = t1 + (a2 * f0 - a0 * f2)
        floats[m + 2] = t2 + (a0 * f1 - a1 * f0)
        floats[VERTICAL + foot] = f2
    lt0, lt1, lf0, lf1, lf2 = (
        floats[WRENCHES], floats[WRENCHES + 1], floats[WRENCHES + 3], floats[WRENCHES + 4],
        floats[WRENCHES + 5],
    )  # fmt: skip
    rt0, rt1, rf0, rf1, rf2 = (
        floats[WRENCHES + 6], floats[WRENCHES + 7], floats[WRENCHES + 9], floats[WRENCHES + 10],
        floats[WRENCHES + 11],
    )  # fmt: skip
    total_z = lf2 + rf2
    if total_z > 1e-9:
        # the summed moment about the world origin: torque + ref x force, per foot
        moment_x = (lt0 + (c1 * lf2 - c2 * lf1)) + (rt0 + (c1 * rf2 - c2 * rf1))
        moment_y = (lt1 + (c2 * lf0 - c0 * lf2)) + (rt1 + (c2 * rf0 - c0 * rf2))
        # the ZMP: the floor point about which the feet's summed wrench has no horizontal moment
        floats[ZMP] = -moment_y / total_z
        floats[ZMP + 1] = moment_x / total_z


@inline
def servo_controls(
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    ctrl: NDArray[np.float64],
    half_tick: float,
    joint_ints: NDArray[np.intp],
    joint_floats: NDArray[np.float64],
    q_des: NDArray[np.float64],
    qd_des: NDArray[np.float64],
    kp: NDArray[np.float64],
    kd: NDArray[np.float64],
    tau_ff: NDArray[np.float64],
) -> None:
    """A ``servo`` drive's controls into ``ctrl`` (joint order): the torque the command asks for
    at the tick's mean target, ``kp (q_des + half_tick qd_des - q) + kd (qd_des - qdot) +
    tau_ff``; a motor is sent it, a position servo the reference ``q + (torque + kv qdot) / kp``
    that makes it exert it; times the gear, within the control range. Joint ``i``'s addresses
    and servo are row ``i`` of ``joint_ints`` and ``joint_floats``."""
    for i in range(joint_ints.shape[0]):
        q, qd = qpos[joint_ints[i, QPOS]], qvel[joint_ints[i, QVEL]]
        target = q_des[i] + half_tick * qd_des[i]
        torque = kp[i] * (target - q) + kd[i] * (qd_des[i] - qd) + tau_ff[i]
        if joint_ints[i, IS_MOTOR] != 0:
            value = torque
        else:
            value = q + (torque + joint_floats[i, SERVO_KV] * qd) / joint_floats[i, SERVO_KP]
        value = value * joint_floats[i, GEAR]
        if value < joint_floats[i, CTRL_LOWER]:
            value = joint_floats[i, CTRL_LOWER]
        elif value > joint_floats[i, CTRL_UPPER]:
            value = joint_floats[i, CTRL_UPPER]
        ctrl[joint_ints[i, ACTUATOR]] = value


@inline
def impedance_controls(
    gainprm: NDArray[np.float64],
    biasprm: NDArray[np.float64],
    act: NDArray[np.float64],
    ctrl: NDArray[np.float64],
    joint_ints: NDArray[np.intp],
    joint_floats: NDArray[np.float64],
    q_des: NDArray[np.float64],
    qd_des: NDArray[np.float64],
    kp: NDArray[np.float64],
    kd: NDArray[np.float64],
    tau_ff: NDArray[np.float64],
) -> None:
    """An ``impedance`` drive's command into the model and data (joint ``i``'s actuator and
    activation are row ``i`` of ``joint_ints``): the gain ``kp`` and the bias ``-kp``, ``-kd``
    rewritten only when they differ from the row's ``LAST_KP``/``LAST_KD`` (which then take
    them; NaN differs from everything), the bias ``kd qd_des + tau_ff``, the ramp's start
    ``q_des`` within the joint's range as the activation and its rate ``qd_des`` as the
    control."""
    n = joint_ints.shape[0]
    changed = False
    for i in range(n):
        if kp[i] != joint_floats[i, LAST_KP]:
            changed = True
    if changed:
        for i in range(n):
            gainprm[joint_ints[i, ACTUATOR], 0] = kp[i]
            biasprm[joint_ints[i, ACTUATOR], 1] = -kp[i]
            joint_floats[i, LAST_KP] = kp[i]
    changed = False
    for i in range(n):
        if kd[i] != joint_floats[i, LAST_KD]:
            changed = True
    if changed:
        for i in range(n):
            biasprm[joint_ints[i, ACTUATOR], 2] = -kd[i]
            joint_floats[i, LAST_KD] = kd[i]
    for i in range(n):
        a = joint_ints[i, ACTUATOR]
        biasprm[a, 0] = kd[i] * qd_des[i] + tau_ff[i]
        x = q_des[i]
        if x < joint_floats[i, LOWER]:
            x = joint_floats[i, LOWER]
        if x > joint_floats[i, UPPER]:
            x = joint_floats[i, UPPER]
        act[joint_ints[i, ACT]] = x
        ctrl[a] = qd_des[i]


@inline
def after_tick(
    subtree_com: NDArray[np.float64],
    subtree_linvel: NDArray[np.float64],
    cfrc_ext: NDArray[np.float64],
    xfrc_applied: NDArray[np.float64],
    xipos: NDArray[np.float64],
    xpos: NDArray[np.float64],
    xmat: NDArray[np.float64],
    site_xpos: NDArray[np.float64],
    site_xmat: NDArray[np.float64],
    momentum: NDArray[np.float64],
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    warnings: NDArray[np.int32],
    ints: NDArray[np.intp],
    floats: NDArray[np.float64],
    geoms: NDArray[np.int32],
) -> int:
    """A tick's readings in one call, after its physics: ``read_tick``; the true state
    (``floats`` from ``TRUTH`` to ``TRUTH_END`` is a ``TrueState`` in its fields' order: the
    root's COM and its velocity, the ZMP, the soles, the ZMP offset, and the headings of the
    soles' and the root's x axes about world z); the ZMP offset the centroidal angular
    momentum makes, ``(-Ldot_y, Ldot_x) / (m g)`` into ``floats``' ``ZMP_OFFSET``, its rate
    over ``PERIOD`` [s] from its ``MOMENTUM`` to ``momentum`` (the root's subtree angular
    momentum, copied there for the next tick), ``WEIGHT`` [N] the robot's; and what ended the
    tick, in the order ``MujocoRobot.advance`` reports it: -3 a non-finite entry in ``qpos``
    or ``qvel``, else -2 a MuJoCo warning (a nonzero count in ``warnings``), else the first
    geom (in ``geoms``' row order, the contacts' pairs) that ``ints`` marks from
    ``BAD_GEOMS`` on, else -4 the root body below ``MIN_BASE_HEIGHT``, else -1. The checks are
    written here and ``read_tick`` and ``_wrench`` are inlined: each nested kernel would be one
    more compile (inlined, the one compile is less than half of the three).

    ``geoms`` is (contacts, 2), strided in MuJoCo's contact structs: a caller passes a view of
    the same layout when there are fewer than two (numpy calls such a view contiguous, and
    numba would compile the kernel again for it).

    Inlined into ``after_tick_at``, the call a tick makes: the kernels' tests call it too.
    """
    read_tick(subtree_com, cfrc_ext, xfrc_applied, xipos, site_xpos, ints, floats)
    period, weight = floats[PERIOD], floats[WEIGHT]
    rate_x = (momentum[0] - floats[MOMENTUM]) / period
    rate_y = (momentum[1] - floats[MOMENTUM + 1]) / period
    for i in range(3):
        floats[MOMENTUM + i] = momentum[i]
    floats[ZMP_OFFSET] = -rate_y / weight
    floats[ZMP_OFFSET + 1] = rate_x / weight
    root, left, right = ints[ROOT], ints[LEFT_SOLE], ints[RIGHT_SOLE]
    for i in range(2):
        floats[COM + i] = subtree_com[root, i]
        floats[COM_VELOCITY + i] = subtree_linvel[root, i]
    for i in range(3):
        floats[LEFT_FOOT + i] = site_xpos[left, i]
        floats[RIGHT_FOOT + i] = site_xpos[right, i]
    # xmat is row-major: [0] R_xx, [3] R_yx
    floats[YAWS] = math.atan2(site_xmat[left, 3], site_xmat[left, 0])
    floats[YAWS + 1] = math.atan2(site_xmat[right, 3], site_xmat[right, 0])
    floats[YAWS + 2] = math.atan2(xmat[root, 3], xmat[root, 0])
    for i in range(qpos.size):
        if not math.isfinite(qpos[i]):
            return -3
    for i in range(qvel.size):
        if not math.isfinite(qvel[i]):
            return -3
    for i in range(warnings.size):
        if warnings[i] != 0:
            return -2
    for i in range(geoms.shape[0]):  # the first bad geom, in the contacts' order
        for j in range(2):
            if ints[BAD_GEOMS + geoms[i, j]] != 0:
                return geoms[i, j]
    if xpos[root, 2] < floats[MIN_BASE_HEIGHT]:
        return -4
    return -1


@kernel
def after_tick_at(
    addresses: NDArray[np.int64],
    ints: NDArray[np.intp],
    floats: NDArray[np.float64],
    geoms: NDArray[np.int32],
) -> int:
    """``after_tick`` on the MjData arrays at ``addresses`` (the ``ADDRESSES`` table: where
    they are and their sizes), with ``ints``, ``floats`` and ``geoms`` as ``after_tick``
    takes them: four arguments to unbox a tick, not sixteen."""
    a = addresses
    nbody, nsite = a[NBODY], a[NSITE]
    return after_tick(
        floats_at(a[SUBTREE_COM], (nbody, 3)),
        floats_at(a[SUBTREE_LINVEL], (nbody, 3)),
        floats_at(a[CFRC_EXT], (nbody, 6)),
        floats_at(a[XFRC_APPLIED], (nbody, 6)),
        floats_at(a[XIPOS], (nbody, 3)),
        floats_at(a[XPOS], (nbody, 3)),
        floats_at(a[XMAT], (nbody, 9)),
        floats_at(a[SITE_XPOS], (nsite, 3)),
        floats_at(a[SITE_XMAT], (nsite, 9)),
        floats_at(a[ANGMOM], (3,)),
        floats_at(a[QPOS_AT], (a[NQ],)),
        floats_at(a[QVEL_AT], (a[NV],)),
        int32s_at(a[WARNING], (a[NWARNING], 2))[:, 1],
        ints,
        floats,
        geoms,
    )


@kernel
def controls_at(
    addresses: NDArray[np.int64],
    q_des: NDArray[np.float64],
    qd_des: NDArray[np.float64],
    kp: NDArray[np.float64],
    kd: NDArray[np.float64],
    tau_ff: NDArray[np.float64],
) -> None:
    """The drive's controls for a joint command (``q_des`` [rad], ``qd_des`` [rad/s], ``kp``,
    ``kd``, ``tau_ff``, joint order): ``impedance_controls`` or ``servo_controls`` (with the
    tick floats' ``HALF_TICK``) as the table's ``IMPEDANCE`` says, on the arrays at its
    addresses (``ADDRESSES``): six arguments to unbox a tick, not eleven."""
    a = addresses
    n, nu = a[NJOINTS], a[NU]
    joint_ints = int64s_at(a[JOINT_INTS_AT], (n, JOINT_INTS))
    joint_floats = floats_at(a[JOINT_FLOATS_AT], (n, JOINT_FLOATS))
    ctrl = floats_at(a[CTRL_AT], (nu,))
    if a[IMPEDANCE] != 0:
        impedance_controls(
            floats_at(a[GAINPRM_AT], (nu, a[NGAIN])), floats_at(a[BIASPRM_AT], (nu, a[NBIAS])),
            floats_at(a[ACT_AT], (a[NA],)), ctrl, joint_ints, joint_floats, q_des, qd_des, kp,
            kd, tau_ff,
        )  # fmt: skip
    else:
        half_tick = floats_at(a[TICK_FLOATS_AT], (TICK_FLOATS,))[HALF_TICK]
        servo_controls(
            floats_at(a[QPOS_AT], (a[NQ],)), floats_at(a[QVEL_AT], (a[NV],)), ctrl, half_tick,
            joint_ints, joint_floats, q_des, qd_des, kp, kd, tau_ff,
        )  # fmt: skip
