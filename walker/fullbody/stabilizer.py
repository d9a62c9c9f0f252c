"""The full-body stabilizer: from the walking controller's desired ZMP and COM to joint commands.

Between the LQG (which decides where the ZMP should be and where the COM goes next) and the
joints, the stabilizer decides how the two feet realise that ZMP, from sensor readings only
(``walker.fullbody.robot.SensorReadings``). Once per control tick:

1. **Contact.** A foot the plan puts in support carries load as its measured vertical force
   ``F_i`` builds: its contact weight is ``w_i = clip((F_i - F_lo) / (F_hi - F_lo), 0, 1)``
   (``contact_force_low/high``, fractions of the robot's weight). A swing foot has weight 0.
   The weight is latched (``latch_contact``): it only rises until the plan lifts the foot, so a
   foot whose load bounces in double support (the two stiff legs' closed chain passes the
   weight back and forth within tens of milliseconds) keeps its ankle torques and its part in
   the ZMP distribution. The legs' servo gains (step 7) take the weight as measured in the tick
   (``latch_leg_stiffness`` off), so a foot that has bounced off the floor comes back down on a
   soft leg instead of slamming down on a stiff one.
2. **ZMP distribution.** The desired ZMP ``p`` is shared by the loaded feet. Each foot's centre of
   pressure is its sole centre ``s_i`` plus one common offset ``o``, so the total
   ``sum w_i F_i (s_i + o) / sum w_i F_i`` is ``p`` when ``o = p - sum w_i F_i s_i / sum w_i F_i``
   (clipped so each CoP stays ``cop_margin`` inside its sole). In single support this puts the
   stance foot's CoP on ``p``; in double support it keeps the measured load split and moves both
   CoPs together.
3. **CoP tracking (ankle torques).** A loaded foot's ankle joints become torque sources: the
   ground force ``F`` acting at the CoP target ``c`` has the moment ``(c - a) x F`` about the
   ankle point ``a``; joint ``j`` with axis ``e_j`` supplies ``tau_j = ((c - a) x e_j) . F``,
   for the force measured at the start of the tick. So that a load that changes within the tick
   cannot tip the foot over an edge, a foot-flatness term ``-K_tilt (e_j . theta)`` acts against
   the sole's measured roll and pitch ``theta`` (``sole_tilt_stiffness``). An unloaded foot's ankle
   is a soft impedance on the IK's angles (``swing_ankle_stiffness``, critically damped on the
   joint's rotor inertia), so a foot that touches the floor at an angle turns flat instead of
   taking the load on one edge; the blend ``(1 - w) impedance + w torque`` hands the ankle over
   as the load builds, over the ticks the force takes to rise, never in one switch.
4. **Foot force difference control** (Kajita et al. 2010; the DFz admittance of Caron et al.
   2019): in double support the feet's height difference ``dz = z_left - z_right`` follows
   ``d(dz)/dt = dfz_gain e - dz / dfz_leak_time``, ``e`` the error ``dF - dF_des`` low-passed
   over ``dfz_filter_time``, with ``dF_des = (2 alpha - 1)(F_left + F_right)``, ``alpha`` the
   ratio at which ``p`` projects on the segment between the sole centres; in single support
   ``dz`` returns to zero with ``dfz_release_time``. At the default gains ``dz`` settles at
   ``dfz_gain * dfz_leak_time`` = 15 mm per kN of force-difference error (at most
   ``dfz_limit``). The filter is what allows that gain: the servos' velocity term turns a
   height change within one tick into a force at once, so without it a gain above about
   2e-5 m/(N s) makes the feet's loads alternate from tick to tick, and a gain low enough to
   avoid that leaves the outer foot of a wide double support with a fraction of its planned load.
5. **Torso attitude.** The base's measured roll and pitch (IMU) are integrated into a correction
   of the IK's torso target, time constant ``torso_time_constant``, so the real torso stays
   upright whatever the free stance ankle does to the leg (it also keeps the swing leg, which
   hangs from the torso, level).
6. **Kinematics.** One warm-started Pinocchio IK iteration per tick places the COM on the
   controller's command, the swing foot on its spline and each stance foot where it was latched
   ``stance_latch_time`` after touch-down (plus ``dz / 2``), reached from the plan's landing in
   equal steps over ``stance_latch_ramp`` (a millimetre jump of a target in one tick moves the
   IK's solution within the tick, and with the controller's momentum feed-forward rocks the
   stance foot onto its toe and heel), with the torso on its corrected target. On a plan that
   turns (``heading_tracking``) the stance sole is latched turned as it was measured, the swing
   sole and the torso take the plan's headings, and step 3 reads the CoP bounds and the sole
   tilt in each sole's own frame. The command ramps each target from the last tick's solution
   to this one over the tick. Each leg's joints are then corrected from the *measured* base
   pose: the free stance ankle and the torso do not put the base where the IK did, and without
   the correction the swing foot lands off its plan by that difference, short and growing every
   step, and touches down early (a straight leg is stiff vertically whatever its servo gains,
   so an early foot takes the whole weight before double support begins). The correction is a
   joint offset per leg that changes continuously: while the foot is free (swinging, or landed
   and off the floor this tick) it moves toward the sole's world target, one warm-started
   Gauss-Newton step on the sole's 6-D error per tick, first order with time constant
   ``swing_world_time`` in swing and the faster ``landed_world_time`` once the plan puts the
   foot down (a foot that touched and bounced off goes on being corrected, so that its servo
   target does not hover above the floor through a double support); once the foot carries load
   the correction stops and decays to zero with ``swing_world_release``, so the loaded leg
   returns to the IK's solution, which carries the torso correction of step 5 (an offset kept on
   a stance leg would cancel it and wind the torso correction up step after step). It never
   jumps: dropped in one tick at touch-down, the servos' velocity term on the jump of the
   landing leg's targets would kick both feet off the floor. The correction stops moving, and
   lets go as a loaded foot's does, as the DCM error grows over ``swing_world_dcm``: a pushed
   robot's swing foot follows its body and lands early where the lean takes it, which catches
   it sooner and raises the push thresholds.
7. **The legs.** The hips and knees are servos on those angles with a torque feed-forward
   ``tau = g(q) - J^T f`` (Pinocchio, at the measured configuration): ``g`` holds the leg below
   each joint against gravity, and ``f`` is the foot's share of the LIPM's ground wrench, the
   force ``m g (1, (c - p) / z)`` times the plan's share (1 on the stance foot, 0 on the swing
   foot, ``alpha`` and ``1 - alpha`` in double support) acting at the foot's CoP target; the
   swing leg's also includes its own inertia ``M(q) qdd`` on the commanded joint acceleration
   (``swing_inertia``; Pinocchio's RNEA with the base fixed, rotor armature included). The
   servo gains scale with the load the leg carries, from ``swing_leg_stiffness`` of the model's
   on an unloaded leg to all of them on a loaded one, and stay at the low end while the plan
   swings the leg. The load a leg carries is its contact weight (as measured in the tick, see
   step 1) times its planned share over ``share_stiffness`` (at most 1; at 1 a leg is fully
   stiff only when the plan puts all the load on it): in double support the leg the plan
   unloads gives way to the other, so the two stiff legs' closed chain does not decide the load
   split against the plan, and a foot that lands with no planned load yet is met by a soft leg.
   So the swing leg follows its spline on feed-forward rather than on a stiff position error (a
   foot that touches down early gives way instead of taking the load in one tick), and the
   landing foot in double support is pushed down with its planned load instead of hovering on a
   stiff position target a fraction of a millimetre above the floor.

The measurements behind each of these choices are in ``docs/stabilizer.md``. This module imports
no MuJoCo: the robot is whatever implements ``walker.fullbody.robot.Robot``.

Each tick's arithmetic runs in the compiled kernels of ``walker.fullbody.stabilizer_kernels``
(steps 1 to 5 and what the legs' world correction does this tick in one call, the expected ZMP
offset's filter, the correction and the ramp in one, the leg servos in one) on arrays allocated
once; Pinocchio's kinematics (its calls bound once to their arguments) and the products NumPy
gives to BLAS run between them, so that a walk logs the same bits with numba as without
(``WALKER_NO_JIT=1``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from walker.control import GRAVITY, Command
from walker.errors import IKError
from walker.fullbody.stabilizer_kernels import (
    CORRECT,
    DIFFERENCE_PARAMS,
    MOMENTUM_GIVEN,
    MOMENTUM_KEPT,
    MOMENTUM_NONE,
    PARAMS,
    contact_and_distribution,
    force_difference,
    index_table,
    joint_targets,
    joint_views,
    leg_commands,
    named,
    new_joint_table,
    new_params,
    new_state,
    state_views,
    support,
    torques_and_targets,
)
from walker.interfaces import JointCommand, RobotDescription, SensorReadings, frozen_from
from walker.kinematics import IDENTITY_ROTATION
from walker.kinematics.whole_body import CommandKinematics, MeasuredKinematics
from walker.planning.footsteps import rotation_2d
from walker.walking_state import SWING_SIDE

__all__ = ["StabilizerGains", "Stabilizer", "MomentumOffset", "yaw_rotation"]

_SIDES = (1, -1)  # left, right: the planner's LEFT / RIGHT
_FLAT_SOLES = (IDENTITY_ROTATION, IDENTITY_ROTATION)  # the soles' targets without headings
# the feet (0 left, 1 right) with a share of the load, by (left has one) + 2 (right has one)
_LOADED = ([], [0], [1], [0, 1])


# The robot the defaults of StabilizerGains are stated for: 30 kg, its COM 1 m up at home, soles
# 0.2 m long, legs 0.9 m from hip to ankle (the bundled biped). ``StabilizerGains.for_robot``
# scales them to another robot by dynamic similarity.
REFERENCE_MASS_KG = 30.0
REFERENCE_COM_HEIGHT_M = 1.0
REFERENCE_FOOT_LENGTH_M = 0.2
REFERENCE_LEG_M = 0.9
# A servo drive's legs follow the IK's angles with the errors a fixed, soft servo leaves (tens
# of mrad on a stance leg under a walking load), so its free foot is corrected toward its world
# target within a swing, not over it
SERVO_WORLD_TIME_S = 0.02
# Gains are scheduled (an unloaded leg at swing_leg_stiffness of its servos, a loaded ankle a
# torque source, a free one swing_ankle_stiffness) only on impedance drives whose leg servos
# are at least this many times the robot's weight times its COM height stiff [N m / rad per
# N m]: a leg at a tenth of that still holds its swing. Softer servos keep their gains, as a
# servo drive's do (the bundled biped's legs are at 170; on its variants the schedule tracks
# better down to about 20, the fixed gains below about 12).
SCHEDULED_STIFFNESS = 20.0


def fixed_gains(description: RobotDescription) -> bool:
    """Whether the stabilizer keeps the servos' own gains (a ``servo`` drive, or an impedance
    drive too soft for the gain schedule: ``SCHEDULED_STIFFNESS``)."""
    if description.drive == "servo":
        return True
    legs = sorted({j for f in description.feet for j in f.leg_joints})
    stiffness = float(np.median(description.joint_kp[legs]))
    weight_moment = description.mass * GRAVITY * description.com_height
    return stiffness < SCHEDULED_STIFFNESS * weight_moment


@dataclass(frozen=True)
class StabilizerGains:
    """The stabilizer's gains and time constants (forces as fractions of the robot's weight).

    The defaults are for the reference robot above; ``for_robot`` scales them to any other."""

    cop_margin: float = 0.005  # [m] CoP targets stay this far inside the sole
    contact_force_low: float = 0.05  # of m g: below it a foot carries no CoP torque
    contact_force_high: float = 0.17  # of m g: above it a foot's ankles are torque sources
    stance_latch_time: float = 0.05  # [s] after touch-down a stance foot's position is latched
    stance_latch_ramp: float = 0.02  # [s] its target moves from the plan's landing to it over
    swing_ankle_stiffness: float = 300.0  # [N m / rad] of an unloaded foot's ankle joints
    swing_leg_stiffness: float = 0.1  # of the servo gains, on an unloaded leg's hips and knee
    sole_tilt_stiffness: float = 100.0  # [N m / rad] of a loaded foot against its sole's tilt
    dfz_gain: float = 1e-4  # [m / (N s)] foot height difference per force difference error
    dfz_limit: float = 0.01  # [m] bound on the height difference
    dfz_leak_time: float = 0.15  # [s] leak of the height difference in double support
    dfz_release_time: float = 0.047  # [s] its return to zero in single support
    dfz_filter_time: float = 0.04  # [s] low-pass of the force difference error (0: none)
    swing_world_time: float = 0.1  # [s] time constant of a free foot's world correction
    swing_world_release: float = 0.1  # [s] time constant of its release on a loaded foot
    landed_world_time: float = 0.02  # [s] the same on a foot put down but off the floor
    swing_world_dcm: tuple[float, float] = (0.03, 0.06)  # [m] DCM errors that stop it over
    swing_inertia: bool = True  # the swing leg's feed-forward includes M(q) qdd
    share_stiffness: float = 1.0  # of the load: a leg planned to carry less is softer
    latch_contact: bool = True  # a support foot's contact weight only rises until lift-off
    latch_leg_stiffness: bool = False  # the legs' servo gains follow the latched weight too
    torso_time_constant: float = 0.1  # [s] of the torso tilt correction (0: off)
    # fixed-gain servos (the ``servo`` drive): each joint is damped to at least this ratio of
    # critical on what it moves (its servo's stiffness, its inertia at home), the extra damping
    # sent through the servo's reference each tick (at most half the inertia per tick, which
    # keeps the tick-rate damping from overshooting)
    servo_damping_ratio: float = 0.7
    ik_failure_time: float = 2.0  # [s] of unreachable IK targets before the run ends

    @classmethod
    def for_robot(cls, description: RobotDescription) -> StabilizerGains:
        """The defaults scaled to a robot by dynamic similarity with the reference robot:
        stiffnesses [N m / rad] with its weight times its COM height, the force-difference gain
        with sqrt(COM height) / mass (a length over a force and a time, time going as
        sqrt(length / g)), the CoP margin and the DCM errors with its sole's length, the foot
        height difference with its leg; forces are fractions of the weight already. A ``servo``
        drive (or a soft impedance drive: ``fixed_gains``) corrects a free foot's world error
        within ``SERVO_WORLD_TIME_S``."""
        base = cls()
        mass_ratio = description.mass / REFERENCE_MASS_KG
        height_ratio = description.com_height / REFERENCE_COM_HEIGHT_M
        leg_length = description.leg_length
        foot = min(2.0 * f.sole_half_length for f in description.feet)
        foot_ratio = foot / REFERENCE_FOOT_LENGTH_M
        stiffness = mass_ratio * height_ratio
        low, high = base.swing_world_dcm
        scaled = replace(
            base,
            cop_margin=base.cop_margin * foot_ratio,
            swing_ankle_stiffness=base.swing_ankle_stiffness * stiffness,
            sole_tilt_stiffness=base.sole_tilt_stiffness * stiffness,
            dfz_gain=base.dfz_gain * math.sqrt(height_ratio) / mass_ratio,
            dfz_limit=base.dfz_limit * (leg_length / REFERENCE_LEG_M),
            swing_world_dcm=(low * foot_ratio, high * foot_ratio),
        )
        if fixed_gains(description):
            scaled = replace(scaled, swing_world_time=SERVO_WORLD_TIME_S)
        return scaled


def _kernel_params(
    gains: StabilizerGains, description: RobotDescription, dt: float, heading_tracking: bool
) -> NDArray:
    """The stabilizer's constants as its kernels read them (``stabilizer_kernels.PARAMS``)."""
    g, d = gains, description
    weight = d.mass * GRAVITY
    params = new_params(PARAMS)
    p = named(params)
    p["f_low"] = g.contact_force_low * weight
    p["f_span"] = (g.contact_force_high - g.contact_force_low) * weight
    p["latch_contact"] = g.latch_contact
    p["latch_ticks"] = max(1, int(round(g.stance_latch_time / dt)))
    p["ramp_ticks"] = max(0, int(round(g.stance_latch_ramp / dt)))
    p["heading"] = heading_tracking
    p["cop_half"] = [
        [f.sole_half_length - g.cop_margin, f.sole_half_width - g.cop_margin] for f in d.feet
    ]
    p["tilt_stiffness"] = g.sole_tilt_stiffness
    p["torso_on"] = g.torso_time_constant > 0
    p["torso_rate"] = dt / g.torso_time_constant if g.torso_time_constant > 0 else 0.0
    p["weight"] = weight
    p["swing_ankle_stiffness"] = g.swing_ankle_stiffness
    p["swing_leg_stiffness"] = g.swing_leg_stiffness
    p["share_stiffness"] = g.share_stiffness
    p["latch_leg_stiffness"] = g.latch_leg_stiffness
    p["loaded_release"] = max(0.0, 1.0 - dt / g.swing_world_release)
    p["dt"] = dt
    p["dcm_low"], p["dcm_high"] = g.swing_world_dcm
    p["world_release"] = g.swing_world_release
    p["world_rate"] = min(1.0, dt / g.swing_world_time) if g.swing_world_time > 0 else 0.0
    p["landed_rate"] = min(1.0, dt / g.landed_world_time)
    p["world_on"] = g.swing_world_time > 0  # each leg's joints from the measured base
    p["momentum_scale"] = 1.0 / (dt * d.mass * GRAVITY)  # as MomentumOffset's
    return params


class ForceDifferenceControl:
    """Step 4, foot force difference control: the feet's height difference ``dz`` (left less
    right) from their force difference in double support, back to zero in single support.

    Its explicit state, ``state``: ``dz`` [m] and the low-passed force difference error [N]; its
    constants, ``params`` (``stabilizer_kernels.DIFFERENCE_PARAMS``). The stabilizer's tick runs
    the same kernel (``stabilizer_kernels.force_difference``) on a copy of them (the
    ``difference`` block of its own constants) and on ``state``, a view of its table."""

    def __init__(self, gains: StabilizerGains, dt: float) -> None:
        self.gains, self.dt = gains, dt
        self.params = new_params(DIFFERENCE_PARAMS)
        p = named(self.params, DIFFERENCE_PARAMS)
        p["gain"], p["limit"], p["dt"] = gains.dfz_gain, gains.dfz_limit, dt
        p["leak_time"], p["release_time"] = gains.dfz_leak_time, gains.dfz_release_time
        # the share of the new force difference error the filtered one takes each tick
        p["filtered"] = gains.dfz_filter_time > 0
        p["blend"] = min(1.0, dt / gains.dfz_filter_time) if gains.dfz_filter_time > 0 else 1.0
        self.state = np.zeros(2)
        self.reset()

    def reset(self) -> None:
        self.state[:] = 0.0

    dz = property(lambda self: float(self.state[0]), doc="the height difference [m]")
    error = property(lambda self: float(self.state[1]), doc="the filtered error [N]")

    def update(self, double_support: bool, alpha: float, fz_list: list[float]) -> float:
        """This tick's ``dz`` [m]: in (loaded) double support from the feet's vertical forces
        ``fz_list`` (left, right) [N] and the planned share ``alpha`` of the left foot."""
        return float(
            force_difference(self.params, self.state, double_support, alpha, fz_list[0], fz_list[1])
        )


class LegWorldCorrection:
    """Step 6's correction of each leg's joints from the measured base pose: a joint offset per
    leg that never jumps (a jump is a kick: the servo's velocity term on it put both feet in the
    air at touch-down). While the foot is free (swinging, or put down by the plan and off the
    floor this tick) it moves toward the sole's world target, one Gauss-Newton step a tick,
    first order with time constant ``swing_world_time`` in swing and ``landed_world_time`` once
    down; on a foot the plan has put down that is on the floor it decays with
    ``swing_world_release``, the leg back on the IK's solution.

    Its explicit state: the two legs' offsets [rad], ``offsets`` (a row per leg, in the order of
    its joints, padded with zeros). The support kernels decide each leg's mode
    (``stabilizer_kernels.world_modes``), ``prepare`` takes the Gauss-Newton steps,
    ``stabilizer_kernels.joint_targets`` applies them."""

    def __init__(self, gains, dt, fk, leg_idx, leg_limits) -> None:
        self.gains, self.dt, self.fk = gains, dt, fk
        self._leg_idx, self._leg_limits = leg_idx, leg_limits
        width = max(len(leg) for leg in leg_idx)
        # each leg's Gauss-Newton step this tick [rad], as offsets
        self.bind(np.zeros((2, width)), np.zeros((2, width)))
        self.reset()

    def bind(self, offsets: NDArray[np.float64], steps: NDArray[np.float64]) -> None:
        """Keep the offsets and the steps in these (2, width) arrays (the stabilizer's joint
        table's rows), and each leg's part of them as views."""
        self.offsets, self.steps = offsets, steps
        self._rows = [
            (offsets[i, : len(leg)], steps[i, : len(leg)]) for i, leg in enumerate(self._leg_idx)
        ]
        rows = [offsets for offsets, _ in self._rows], [steps for _, steps in self._rows]
        self.fk.correction.bind_legs(self._leg_idx, self._leg_limits, *rows)
        self._correct = self.fk.correction.leg_correction

    def reset(self) -> None:
        self.offsets[:] = 0.0

    def leg_offsets(self) -> list[NDArray[np.float64]]:
        """Each leg's offset [rad] (views)."""
        return [offsets for offsets, _ in self._rows]

    def prepare(self, joints, q, feet, soles, fade, modes) -> None:
        """The step toward its world target of a free foot off the floor into ``steps`` (on the
        measured ``joints``, the IK's ``q`` with the leg's offset), from what the correction
        does this tick (``stabilizer_kernels.world_modes``, run by the support kernels): the DCM
        fade and the free feet's release factor ``fade``, the legs' ``modes`` (a list of
        ``DECAY``, ``CORRECT`` or ``HOLD``)."""
        if fade[0] > 0.0:
            for i, mode in enumerate(modes):
                if mode == CORRECT:  # the leg's joints: the IK's with its offset (``bind``)
                    self._correct(i, joints, q, feet[i], soles[i])


class LegServos:
    """Step 7, the legs: each carries its share of the LIPM's ground force by feed-forward, on
    servos whose stiffness comes with the load the foot measures (impedance drives) or on the
    servos' own gains (``fixed_gains``). No state of its own between ticks but buffers."""

    def __init__(self, description, kinematics, fk, gains, dt, ankle_idx, params, index) -> None:
        self.description, self.kinematics, self.fk = description, kinematics, fk
        self.gains, self.dt, self._ankle_idx = gains, dt, ankle_idx
        self._params, self._index = params, index
        n = self._joints = len(description.joint_names)
        self.accel = np.zeros(n)  # the swing leg's commanded joint accelerations
        nv = kinematics.ik.model.nv
        # the Jacobian of a foot without a share (not read; C order, as Pinocchio's frame
        # Jacobians: one compiled signature) and each foot's J^T f
        self._no_jacobian = np.zeros((6, nv))
        self._no_acceleration = np.zeros(nv)  # the commanded motion's before it has one
        self._generalized = np.zeros((2, nv))
        # leg_commands forms a loaded foot's ankle torques as dgemv forms the product of two or
        # more axes with the foot's moment, and reads joint j's axis in velocity column 6 + j
        if any(len(idx) < 2 for idx in ankle_idx):
            raise ValueError("each foot needs two or more ankle joints")
        if fk.ankle_columns != [[6 + int(j) for j in idx] for idx in ankle_idx]:
            raise ValueError("the model's velocity order differs from the robot's joint order")
        # servos of fixed gains (the ``servo`` drive) keep them: the legs are as stiff as their
        # servos, an unloaded ankle is its servo, a loaded one a torque source by its reference
        self.fixed = fixed_gains(description)
        if self.fixed and description.joint_inertia is not None:
            inertia = description.joint_inertia
            wanted = 2.0 * gains.servo_damping_ratio * np.sqrt(description.joint_kp * inertia)
            servo_kd = np.maximum(description.joint_kd, np.minimum(wanted, 0.5 * inertia / dt))
        else:
            servo_kd = description.joint_kd
        # per joint: the servos' kp and kd, and a soft, critically damped ankle impedance's
        # damping on the joint's own inertia (rotor + foot)
        self._servo_gains = np.zeros((3, n))
        self._servo_gains[0], self._servo_gains[1] = description.joint_kp, servo_kd
        for idx in ankle_idx:
            swing_kd = 2.0 * np.sqrt(gains.swing_ankle_stiffness * description.joint_armature[idx])
            self._servo_gains[2, idx] = swing_kd
        self._constants = (params, index, self._servo_gains, self.fixed)
        self._inertia = not self.fixed and gains.swing_inertia  # the swing leg's, step 7
        # by the swing side (0, the planner's LEFT 1, RIGHT -1: feet 0, 1), the foot whose hips
        # and knee get the commanded acceleration in ``accel`` (the swing leg's own inertia,
        # step 7), or -1
        self.accel_legs = (-1, 0, 1) if self._inertia else (-1, -1, -1)
        self.bind()

    def bind(self) -> None:
        """The tick's Pinocchio calls on the measured kinematics, held once with their arguments
        (``MeasuredKinematics.leg_calls``; bound again on a copy, whose data is its own), and
        the ankle axes' table when it is one view of that data."""
        fk = self.fk
        self._gravity, self._inertia_at_rest, *self._sole_jacobians = fk.leg_calls()
        self._joint_acceleration = fk.joint_acceleration
        self._axes = fk.axis_table() if fk.axes_in_jacobian else None

    _BOUND = ("_gravity", "_inertia_at_rest", "_sole_jacobians", "_joint_acceleration", "_axes")

    def __getstate__(self) -> dict:
        """The attributes but ``bind``'s, which a copy binds on its own measured kinematics
        (Pinocchio's functions do not copy)."""
        return {key: value for key, value in self.__dict__.items() if key not in self._BOUND}

    def __setstate__(self, attributes: dict) -> None:
        self.__dict__.update(attributes)
        self.bind()

    def command(self, swing, accel_leg, state, share, wrenches, qdd):
        """The joints' gains and feed-forward (kp, kd, tau: rows of one new array) for this
        tick: the loaded ankles' torques (step 3: the ankle axes times each loaded foot's
        moment of ``state``) and the legs' share of the planned ``wrenches`` (per foot), on the
        contact weights and the plan's ``share`` (views of the stabilizer's ``state`` table:
        ``stabilizer_kernels.state_views``); ``accel_leg`` the foot whose leg carries its own
        inertia this tick (``accel_legs[swing]``, or -1), ``qdd`` the command's joint accelerations
        [rad/s^2]."""
        axes = self._axes  # first: the measured data as the tick's kinematics placed it
        if axes is None:
            axes = self.fk.axis_table()
        left = right = self._no_jacobian  # each foot's sole Jacobian, for its J^T f
        if self.fixed:
            feedforward = self._inverse_dynamics(share, wrenches, qdd)
        else:  # ``MeasuredKinematics.gravity_and_inertia``, ``gravity``, ``sole_jacobian``
            if accel_leg >= 0:  # the swing leg's own inertia (base fixed)
                self._joint_acceleration[:] = self.accel
                feedforward = self._inertia_at_rest()[6:]
            else:
                feedforward = self._gravity()[6:]
            left_share, right_share = share.tolist()
            if left_share > 0.0:
                left = self._sole_jacobians[0]()
            if right_share > 0.0:
                right = self._sole_jacobians[1]()
        out = np.empty((3, self._joints))
        leg_commands(
            swing, feedforward, left, right, out, *self._constants, state, axes, self._generalized
        )
        return out

    def _inverse_dynamics(self, share, wrenches, qdd) -> NDArray[np.float64]:
        """Step 7 on servos of fixed gains: every joint but the ankles (step 3's) carries the
        inverse dynamics of the commanded motion (the base's and the joints' accelerations) with
        the feet's planned wrenches, corrected to carry the base as commanded
        (``contact_inverse_dynamics``: the swing leg's reaction rests on the stance sole, not on
        the stance leg's servos); an unloaded ankle is its servo carrying the same inverse
        dynamics (without it a soft ankle let a stretched swing leg's foot hang toe down and
        catch the floor), a loaded one a torque source (step 3)."""
        acceleration = self.kinematics.acceleration(self.dt)
        if acceleration is None:  # the first ticks, or a motion the IK could not make
            acceleration = self._no_acceleration  # zeros, read only
        else:
            acceleration[6:] = qdd  # the joints', with the legs' world corrections
        left, right = share.tolist()  # the feet with a share, in order
        feet = _LOADED[(left > 0.0) + 2 * (right > 0.0)]
        return self.fk.contact_inverse_dynamics(acceleration, feet, [wrenches[i] for i in feet])


class Stabilizer:
    """Turns each walking command and sensor reading into a joint impedance command.

    One method per group of the module docstring's steps, each a kernel of
    ``walker.fullbody.stabilizer_kernels`` on arrays allocated here, with the Pinocchio calls
    between them; the force difference control (step 4), the legs' world correction (step 6)
    and the leg servos (step 7) are their own small classes.

    Args:
        description: the robot, from its model file.
        kinematics: whole-body IK on the same model (COM, soles, torso targets).
        control_dt: the control period [s].
        gains: see ``StabilizerGains``.
        heading_tracking: for plans that turn the feet: each stance sole is latched with its
            measured heading as well, the swing sole and the torso get the plan's headings,
            and the CoP targets are clipped and the sole tilt read in each foot's own frame.
            Off, every sole and the torso point along +x, exactly as before headings existed.
    """

    def __init__(
        self,
        description: RobotDescription,
        kinematics: CommandKinematics,
        control_dt: float,
        gains: StabilizerGains | None = None,
        heading_tracking: bool = False,
    ) -> None:
        self.description = description
        self.heading_tracking = heading_tracking
        self.gains = g = gains if gains is not None else StabilizerGains.for_robot(description)
        self.kinematics = kinematics
        self.dt = control_dt
        names = description.joint_names
        feet = description.feet
        if tuple(kinematics.ik.joint_names) != tuple(names):
            raise ValueError("the IK's joint order differs from the robot's")
        self.fk = MeasuredKinematics(
            kinematics.ik,
            (feet[0].sole_frame, feet[1].sole_frame),
            (feet[0].ankle_frame, feet[1].ankle_frame),
            tuple(tuple(names[j] for j in f.ankle_joints) for f in feet),
        )
        self._ankle_idx = [np.array(f.ankle_joints) for f in feet]
        leg_idx = [np.array(f.leg_joints) for f in feet]
        lower, upper = kinematics.ik.joint_lower_limits, kinematics.ik.joint_upper_limits
        leg_limits = [(lower[idx], upper[idx]) for idx in leg_idx]
        self._limits = np.array([lower, upper], dtype=np.float64)
        self._latch_ticks = max(1, int(round(g.stance_latch_time / control_dt)))
        self._ik_fail_ticks = max(1, int(round(g.ik_failure_time / control_dt)))
        self._params = _kernel_params(g, description, control_dt, heading_tracking)
        named(self._params)["com_height"] = kinematics.com_height
        self._world_on = g.swing_world_time > 0  # step 6's world correction
        self._torso_on = g.torso_time_constant > 0  # step 5's
        ankles = {j for f in feet for j in f.ankle_joints}
        self._index = index_table(
            [f.ankle_joints for f in feet]
            + [[j for j in f.leg_joints if j not in f.ankle_joints] for f in feet]
            + [f.leg_joints for f in feet]
            + [description.posture_joints, [j for j in range(len(names)) if j not in ankles]]
        )
        self.force_difference = ForceDifferenceControl(g, control_dt)
        named(self._params)["difference"] = self.force_difference.params  # step 4's, copied
        self.world = LegWorldCorrection(g, control_dt, self.fk, leg_idx, leg_limits)
        self.legs = LegServos(
            description, kinematics, self.fk, g, control_dt, self._ankle_idx, self._params,
            self._index,
        )  # fmt: skip
        self._allocate()
        self.reset()

    def _allocate(self) -> None:
        """The tick's arrays: views of the two tables the support kernels take whole
        (``stabilizer_kernels.new_state``) and of the joint table the joint kernel takes
        (``stabilizer_kernels.new_joint_table``: the joint limits, accelerations, the legs'
        world offsets and steps)."""
        self._state, self._ticks = new_state()
        self._no_momentum = np.zeros(3)  # the offset filter's argument on a tick without one
        self._joint_table = new_joint_table(self._limits.shape[1])
        self._leg_width = self.world.offsets.shape[1]
        joint_views(self._joint_table, self._leg_width)["limits"][:] = self._limits
        self._views()
        # the joint kernel's arrays, in the order of its arguments (never rebound)
        tables = (self._joint_table, self._state, self._ticks)
        self._joint_arrays = (self._params, self._index, *tables)

    def _views(self) -> None:
        """The tables' arrays as attributes (``_weights``, ``_held``, ...: see
        ``stabilizer_kernels.state_views``), step 4's state among them, and the joint table's
        (``joint_views``: the legs' world offsets and steps, the swing leg's accelerations)."""
        for name, view in state_views(self._state, self._ticks).items():
            setattr(self, "_" + name, view)
        # per foot, the rows the IK and the legs read each tick (views made once)
        self._feet_rows = (self._feet[0], self._feet[1])
        # the support kernel's arrays that persist, in its order: the measured soles' and
        # ankles' placements (views of the measured kinematics' data), the tables
        ((left, left_rotation), (right, right_rotation)), ankles = self.fk.frame_views()
        self._place_frames = self.fk.frames_call()  # the Pinocchio call that writes them
        self._support_arrays = (
            left, right, left_rotation, right_rotation, ankles[0], ankles[1], self._params,
            self._state, self._ticks,
        )  # fmt: skip
        self._wrench_rows = (self._wrenches[0], self._wrenches[1])
        self.force_difference.state = self._difference
        joints = joint_views(self._joint_table, self._leg_width)
        self._limits, self._qdd = joints["limits"], joints["qdd"]
        self._previous = joints["previous"]  # the kernel's copy of _q_prev and _qd_prev
        self.world.bind(joints["offsets"], joints["steps"])
        self.legs.accel = joints["accel"]
        # ZMP minus CMP that the commanded motion's angular momentum makes (see update, step 6),
        # written within the tick into this array, which the controller reads
        self.expected_zmp_offset = self._expected

    def __getstate__(self) -> dict:
        """The attributes but the tables' views, which a copy makes again on its own tables (a
        deep copy of a view is an array of its own)."""
        names = {"_" + name for name in state_views(self._state, self._ticks)}
        names |= {"_limits", "_qdd", "_previous", "_feet_rows", "_wrench_rows", "_support_arrays"}
        names.add("_place_frames")  # a Pinocchio function bound to the measured data
        names.add("expected_zmp_offset")
        return {key: value for key, value in self.__dict__.items() if key not in names}

    def __setstate__(self, attributes: dict) -> None:
        self.__dict__.update(attributes)
        self._views()

    def reset(self) -> None:
        self.kinematics.reset()
        self._q_prev: NDArray[np.float64] | None = None
        self._qd_prev: NDArray[np.float64] | None = None
        self._stance_ticks[:] = self._latch_ticks
        self.world.reset()  # each leg's world correction of its joints (see step 6)
        self._held_on[:] = 0
        self._held_rotation = [IDENTITY_ROTATION, IDENTITY_ROTATION]
        self.force_difference.reset()
        self._tilt_correction[:] = 0.0
        self._ik_misses = 0
        self._last_ik_error = ""  # the IK's refusal of the last tick, if it refused
        self.ik_failures = 0
        self._failure: tuple[str, str] | None = None
        self._weights[:] = 0.0
        # the expected ZMP offset's filter empty (a new ``MomentumOffset``'s state)
        self._momentum_held[:] = 0
        self._recent[:] = 0.0
        self._expected[:] = 0.0

    weights = property(lambda self: self._weights.copy(), doc="the last tick's contact weights")
    _dz = property(lambda self: self.force_difference.dz, doc="step 4's height difference [m]")
    _swing_offset = property(lambda self: self.world.leg_offsets(), doc="step 6's [rad]")

    def failure(self) -> tuple[str, str] | None:
        return self._failure

    def _expect_offset(self) -> tuple[NDArray[np.float64], int]:
        """The ZMP offset the commanded motion makes: its centroidal angular momentum's rate
        over the last two ticks, as the robot's measured offset is formed, (-Ldot_y, Ldot_x) /
        (m g), the median of the last three ticks' (per axis). It lags the command by one to two
        ticks; the controller adds part of it to the ZMP it asks for
        (``controller.momentum_feedforward``). Returns the momentum [N m s] and the filter's
        mode (``stabilizer_kernels.joint_targets``' ``momentum_mode``: the kernel forms the rate,
        the median and ``expected_zmp_offset``).

        The median: a target that jumps (a stance sole latched where it landed, a swing sole
        released from its latch at lift-off) moves the IK's solution within a tick or two, and
        the momentum of that jump is a +S, -S pair of rates of up to 0.5 m of ZMP that no body
        motion makes; passed on, each would be a one-tick kick of the ZMP to the sole's edge (wide
        backward gaits with long double supports fall with them and walk without)."""
        momentum = self.kinematics.angular_momentum(self.dt)
        if momentum is None:
            return self._no_momentum, MOMENTUM_NONE
        return momentum, MOMENTUM_GIVEN

    # -- the tick -------------------------------------------------------------------------------
    def update(self, command: Command, sensors: SensorReadings) -> JointCommand:
        """Steps 1-7 of the module's docstring for one control tick."""
        self.fk.update(sensors.base_position, sensors.base_orientation, sensors.joint_positions)
        swing = SWING_SIDE[command.walking_state]  # the walking state's swing foot, 0: none
        self._support(swing, command, sensors)  # 1. to 5.
        feet, soles, torso = self._ik_targets(command)
        q_prev = sensors.joint_positions if self._q_prev is None else self._q_prev
        q, momentum = self._kinematics(swing, command, feet, soles, torso, q_prev)  # 6.
        legs = self.legs
        accel_leg = legs.accel_legs[swing]
        qd = self._joint_targets(accel_leg, sensors, q, q_prev, feet, soles, momentum)
        kp, kd, tau = legs.command(  # 7.
            swing, accel_leg, self._state, self._share, self._wrench_rows, self._qdd
        )
        # the servo target ramps from the last tick's solution to this one over the tick
        # (every field given: without the frozen dataclass's per-field __setattr__)
        return frozen_from(
            JointCommand, {"q_des": q_prev, "qd_des": qd, "kp": kp, "kd": kd, "tau_ff": tau}
        )

    def _support(self, swing, command, sensors) -> None:
        """Steps 1 to 5 (``stabilizer_kernels.support``): the contact weights, the stance
        soles' latches, the CoP targets, the force difference control's ``dz``, the soles' and
        the torso's targets, the planned wrenches of step 7, the ankle moments of step 3 (the
        ankle axes times them are the torques: ``LegServos.command``) and what step 6's world
        correction does this tick."""
        self._place_frames()  # the measured frames, in the views ``_support_arrays`` holds
        force, zmp = sensors.foot_force, command.zmp_desired
        if not self.heading_tracking:  # one call (an unloaded foot's ankle point is not read)
            support(
                swing, force, zmp, command.com_desired, command.left_foot, command.right_foot,
                sensors.base_orientation, command.dcm_estimate, command.dcm_reference,
                *self._support_arrays,
            )  # fmt: skip
        else:  # steps 1 and 2, the soles' frames back to the world's in NumPy, steps 3 to 5
            ((left, left_rotation), (right, right_rotation)), ankles = self.fk.frame_views()
            dcm = (command.dcm_estimate, command.dcm_reference)  # for step 6's world correction
            params, state, ticks = self._params, self._state, self._ticks
            total = contact_and_distribution(
                swing, force, left, right, left_rotation, right_rotation, zmp, *dcm, params,
                state, ticks,
            )  # fmt: skip
            self._turn_back(left_rotation, right_rotation)
            targets = (command.com_desired, command.left_foot, command.right_foot)
            torques_and_targets(
                swing, total, force, ankles[0], ankles[1], zmp, *targets,
                sensors.base_orientation, params, state, ticks,
            )  # fmt: skip

    def _turn_back(self, left_rotation, right_rotation) -> None:
        """Heading tracking: each CoP target from its offset in the sole's frame, a loaded
        sole's tilt from its own axes to the world's, a sole latched this tick with its
        measured heading (flat)."""
        for i, rotation in enumerate((left_rotation, right_rotation)):
            yaw = _yaw(rotation)
            if self._latched[i]:
                self._held_rotation[i] = yaw_rotation(yaw)
            turn = rotation_2d(yaw)
            self._cops[i] = self._soles[i, :2] + turn @ self._local[i]
            if self._weights[i] != 0.0:
                self._tilt[i] = turn.dot(self._tilt[i])

    def _ik_targets(self, command):
        """The IK's targets (step 6): the soles' (views of this tick's array, read by the IK
        within the tick), turned as the plan turns or as a latched foot was measured, and the
        torso's."""
        feet = self._feet_rows
        if not self.heading_tracking:  # flat soles (a latched one too), the torso's tilt only
            return feet, _FLAT_SOLES, self._torso if self._torso_on else IDENTITY_ROTATION
        soles = [yaw_rotation(command.left_foot_yaw), yaw_rotation(command.right_foot_yaw)]
        left_held, right_held = self._held_on.tolist()
        if left_held:
            soles[0] = self._held_rotation[0]
        if right_held:
            soles[1] = self._held_rotation[1]
        torso = self._torso if self._torso_on else IDENTITY_ROTATION
        # the tilt correction is about the heading's axes
        return feet, soles, yaw_rotation(command.heading) @ torso

    def _kinematics(self, swing, command, feet, soles, torso, q_prev):
        """Step 6, one warm-started IK iteration; on unreachable targets the last joint targets
        ``q_prev`` are held and the physics goes on, so a robot that is falling is reported as
        fallen, and persistent misses end the run (``failure``). Returns the joints and the
        expected offset's input (``_expect_offset``)."""
        kinematics = self.kinematics
        momentum = (self._no_momentum, MOMENTUM_KEPT)
        try:
            yielding = -1
            if not kinematics.converged and kinematics.last is not None:
                if swing != 0:
                    yielding = _SIDES.index(swing)
                else:  # the support foot the plan unloads: the earlier of the two down
                    yielding = 0 if self._stance_ticks[0] > self._stance_ticks[1] else 1
            q = kinematics.track(
                command.com_desired, feet[0], feet[1], torso, soles[0], soles[1], yielding
            )
            self._ik_misses = 0 if kinematics.converged else self._ik_misses + 1
            self._last_ik_error = ""
            momentum = self._expect_offset()
        except IKError as exc:
            q = q_prev
            self._ik_misses += 1
            self._last_ik_error = str(exc)
        if self._ik_misses:
            self.ik_failures += 1
            if self._ik_misses >= self._ik_fail_ticks:
                reason = self._last_ik_error or kinematics.residual_text()
                self._failure = ("ik_failed", reason)
        return q, momentum

    def _joint_targets(self, accel_leg, sensors, q, q_prev, feet, soles, momentum):
        """Step 6's expected ZMP offset (of ``momentum``: ``_expect_offset``), the legs' world
        correction of the IK's joints ``q`` and the tick's ramp from ``q_prev``
        (``stabilizer_kernels.joint_targets``, which reads the last tick's targets and velocity
        from its copy of them, ``_previous``): the joint targets become the next tick's
        ``q_prev``; returns their velocity [rad/s] (the joint accelerations go to ``_qdd``, and
        with ``accel_leg`` >= 0 that foot's leg's to ``legs.accel``)."""
        modes = self._modes.tolist()
        if self._world_on and CORRECT in modes:  # legs from the measured base
            self.world.prepare(sensors.joint_positions, q, feet, soles, self._fade, modes)
        if self._q_prev is None:  # the first tick ramps from the measured joints
            self._previous[0] = q_prev
        out = np.empty((2, len(q)))  # the joint targets and their velocity
        joint_targets(q, self._qd_prev is not None, accel_leg, *momentum, out, *self._joint_arrays)
        self._q_prev, self._qd_prev = out[0], out[1]
        return self._qd_prev


class MomentumOffset:
    """The ZMP offset ``(-Ldot_y, Ldot_x) / (m g)`` of a sequence of centroidal angular momenta
    L, one a tick: the rate over the last tick, the median of the last three ticks' per axis
    (see ``Stabilizer._expect_offset`` for why the median). The stabilizer feeds it the
    commanded motion as it goes, ``walker.fullbody.preview`` the planned motion before the walk.
    """

    def __init__(self, mass: float, dt: float) -> None:
        self._scale = 1.0 / (dt * mass * GRAVITY)
        self._momentum: list[float] | None = None  # the last one, x y z [N m s]
        # the last three ticks' raw offsets, oldest first, x y each
        self._recent = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def update(self, momentum: NDArray[np.float64] | None) -> tuple[float, float] | None:
        """This tick's offset [m], or None until two momenta have been given in a row."""
        if momentum is None:
            self._momentum = None
            return None
        return self.update_floats(momentum.tolist())

    def update_floats(self, now: list[float]) -> tuple[float, float] | None:
        """``update`` for a momentum given as its three floats [N m s]."""
        before = self._momentum
        self._momentum = now
        if before is None:
            return None
        scale = self._scale  # in floats, as the arrays' entries
        rate_x, rate_y = (now[0] - before[0]) * scale, (now[1] - before[1]) * scale
        _, _, a0, a1, b0, b1 = self._recent
        c0, c1 = -rate_y, rate_x
        self._recent = (a0, a1, b0, b1, c0, c1)
        return _median3(a0, b0, c0), _median3(a1, b1, c1)


def _median3(a: float, b: float, c: float) -> float:
    """The middle one of three numbers: ``max(min(a, b), min(max(a, b), c))``, the builtins'
    choices written out."""
    low, high = (b if b < a else a), (b if b > a else a)
    middle = c if c < high else high
    return middle if middle > low else low


def _tilt_rotation(roll_pitch: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation by (roll, pitch) about world x then y, exactly orthonormal (the kernel
    ``torques_and_targets`` builds the torso's the same way)."""
    roll, pitch = float(roll_pitch[0]), float(roll_pitch[1])
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # ry @ rx written out (the product's other terms are exact zeros)
    return np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])


def _yaw(rotation: NDArray[np.float64]) -> float:
    """The heading of a rotation's x axis about world z [rad]."""
    return math.atan2(rotation[1, 0], rotation[0, 0])


def yaw_rotation(yaw: float) -> NDArray[np.float64]:
    """The rotation by ``yaw`` about world z; the identity itself at 0 (the IK's fast path)."""
    if yaw == 0.0:
        return IDENTITY_ROTATION
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
