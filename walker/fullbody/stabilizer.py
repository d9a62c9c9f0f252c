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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from walker.control import GRAVITY, Command, fade_out
from walker.errors import IKError
from walker.interfaces import JointCommand, RobotDescription, SensorReadings
from walker.kinematics import IDENTITY_ROTATION
from walker.kinematics.whole_body import CommandKinematics, MeasuredKinematics
from walker.planning.footsteps import rotation_2d
from walker.walking_state import SWING_SIDE

__all__ = ["StabilizerGains", "Stabilizer", "MomentumOffset", "yaw_rotation"]

_SIDES = (1, -1)  # left, right: the planner's LEFT / RIGHT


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


class ForceDifferenceControl:
    """Step 4, foot force difference control: the feet's height difference ``dz`` (left less
    right) from their force difference in double support, back to zero in single support.

    Its explicit state: ``dz`` [m] and the low-passed force difference error [N]."""

    def __init__(self, gains: StabilizerGains, dt: float) -> None:
        self.gains, self.dt = gains, dt
        # the share of the new force difference error the filtered one takes each tick (None: off)
        self._blend = min(1.0, dt / gains.dfz_filter_time) if gains.dfz_filter_time > 0 else None
        self.reset()

    def reset(self) -> None:
        self.dz = 0.0
        self.error = 0.0  # the filtered force difference error [N]

    def update(self, double_support: bool, alpha: float, fz_list: list[float]) -> float:
        """This tick's ``dz`` [m]: in (loaded) double support from the feet's vertical forces
        ``fz_list`` (left, right) [N] and the planned share ``alpha`` of the left foot."""
        g = self.gains
        if double_support:
            want = (2.0 * alpha - 1.0) * (fz_list[0] + fz_list[1])
            got = fz_list[0] - fz_list[1]
            error = got - want
            if self._blend is not None:
                error = self.error + self._blend * (error - self.error)
            self.error = error
            self.dz += self.dt * (g.dfz_gain * error - self.dz / g.dfz_leak_time)
        else:  # single support: the height difference returns to zero
            self.dz -= self.dt * self.dz / g.dfz_release_time
            self.error = 0.0
        self.dz = min(max(self.dz, -g.dfz_limit), g.dfz_limit)
        return self.dz


class LegWorldCorrection:
    """Step 6's correction of each leg's joints from the measured base pose: a joint offset per
    leg that never jumps (a jump is a kick: the servo's velocity term on it put both feet in the
    air at touch-down). While the foot is free (swinging, or put down by the plan and off the
    floor this tick) it moves toward the sole's world target, one Gauss-Newton step a tick,
    first order with time constant ``swing_world_time`` in swing and ``landed_world_time`` once
    down; on a foot the plan has put down that is on the floor it decays with
    ``swing_world_release``, the leg back on the IK's solution.

    Its explicit state: the two legs' offsets [rad]."""

    def __init__(self, gains, dt, fk, leg_idx, leg_limits, f_low: float) -> None:
        self.gains, self.dt, self.fk = gains, dt, fk
        self._leg_idx, self._leg_limits, self._f_low = leg_idx, leg_limits, f_low
        self.reset()

    def reset(self) -> None:
        self.offsets = [np.zeros(len(leg)) for leg in self._leg_idx]

    def apply(self, swing, command, sensors, q, fz_list, feet, soles, stance_ticks):
        """The IK's joints ``q`` with each leg's offset, updated for this tick (a new array)."""
        g, dt = self.gains, self.dt
        rate = min(1.0, dt / g.swing_world_time)
        landed_rate = min(1.0, dt / g.landed_world_time)
        fade = 1.0
        if g.swing_world_dcm[1] > 0:  # a pushed robot's swing foot follows its body
            miss = command.dcm_estimate - command.dcm_reference
            error = math.sqrt(miss.dot(miss))  # np.linalg.norm's own sum
            fade = fade_out(error, *g.swing_world_dcm)
        loaded_release = max(0.0, 1.0 - dt / g.swing_world_release)
        free_release = max(0.0, 1.0 - (1.0 - fade) * dt / g.swing_world_release)
        q = q.copy()
        for i, side in enumerate(_SIDES):
            leg, offset = self._leg_idx[i], self.offsets[i]
            off_floor = fz_list[i] < self._f_low
            # in double support only the foot that has just landed (the later of the two to
            # become a support foot) is corrected while off the floor: the other is the one
            # the plan unloads, and pushing it back down passed the load back and forth
            landing = stance_ticks[i] < stance_ticks[1 - i]
            free = swing == side or (swing == 0 and off_floor and landing)
            if not free:  # a loaded foot's leg returns to the IK's solution
                offset *= loaded_release
            elif off_floor:  # a swing foot down early stays where it touched
                if fade > 0.0:
                    mixed = sensors.joint_positions.copy()
                    mixed[leg] = q[leg] + offset
                    step = self.fk.sole_correction(
                        i, mixed, leg, feet[i], soles[i], limits=self._leg_limits[i]
                    )
                    offset += ((rate if swing == side else landed_rate) * fade) * step
                if fade < 1.0:  # and lets go of it, as a loaded one does
                    offset *= free_release
            # within the IK's joint limits: from a base a push has carried ahead, the step
            # toward an out-of-reach sole drove a knee 0.7 rad past straight, and its servo
            # dragged the swing foot's toe along the floor
            lower, upper = self._leg_limits[i]
            target = q[leg] + offset
            if (target < lower).any() or (target > upper).any():
                # the target, not the correction: held at a hip yaw's stop, a sharp arc's
                # correction let go of what it had built up and its landings missed by 5 cm
                target = np.clip(target, lower, upper)
            q[leg] = target
        return q


class LegServos:
    """Step 7, the legs: each carries its share of the LIPM's ground force by feed-forward, on
    servos whose stiffness comes with the load the foot measures (impedance drives) or on the
    servos' own gains (``fixed_gains``). No state of its own between ticks but a buffer."""

    def __init__(self, description, kinematics, fk, gains, dt, ankle_idx) -> None:
        self.description, self.kinematics, self.fk = description, kinematics, fk
        self.gains, self.dt, self._ankle_idx = gains, dt, ankle_idx
        feet, names = description.feet, description.joint_names
        self._upper_idx = [
            np.array([j for j in f.leg_joints if j not in f.ankle_joints]) for f in feet
        ]
        # a soft, critically damped ankle impedance on the joint's own inertia (rotor + foot)
        self._swing_kd = [
            2.0 * np.sqrt(gains.swing_ankle_stiffness * description.joint_armature[i])
            for i in ankle_idx
        ]
        self._accel = np.zeros(len(names))  # the swing leg's commanded joint accelerations
        # servos of fixed gains (the ``servo`` drive) keep them: the legs are as stiff as their
        # servos, an unloaded ankle is its servo, a loaded one a torque source by its reference
        self.fixed = fixed_gains(description)
        self._posture_idx = np.array(description.posture_joints, dtype=np.intp)
        ankles = {j for idx in ankle_idx for j in idx.tolist()}
        self._body_idx = np.array(  # every joint but the ankles
            [j for j in range(len(names)) if j not in ankles], dtype=np.intp
        )
        if self.fixed and description.joint_inertia is not None:
            inertia = description.joint_inertia
            wanted = 2.0 * gains.servo_damping_ratio * np.sqrt(description.joint_kp * inertia)
            self._servo_kd = np.maximum(
                description.joint_kd, np.minimum(wanted, 0.5 * inertia / dt)
            )
        else:
            self._servo_kd = description.joint_kd

    def command(self, swing, zmp, com_desired, tau, weights, contact, share, cops, centres, qdd):
        """The legs' gains (kp, kd) for this tick; their feed-forward is added to ``tau``."""
        d = self.description
        kp = d.joint_kp.copy()
        kd = self._servo_kd.copy()
        weight = d.mass * GRAVITY
        lean_x, lean_y = ((com_desired - zmp) * (weight / self.kinematics.com_height)).tolist()
        wrenches = []  # each foot's share of the LIPM's ground wrench, at its CoP target
        for i in range(2):
            wrench = None
            if share[i] > 0.0:
                part = float(share[i])
                fx, fy, fz_ = part * lean_x, part * lean_y, part * weight
                ax, ay = (cops[i] - centres[i]).tolist()  # the arm, in the floor
                # the force at the CoP target and its moment about the sole centre, arm x f
                wrench = np.array([fx, fy, fz_, ay * fz_, -ax * fz_, ax * fy - ay * fx])
            wrenches.append(wrench)
        if self.fixed:
            self._servo_legs(tau, kp, kd, weights, wrenches, qdd)
        else:
            self._scheduled_legs(swing, tau, kp, kd, weights, contact, share, wrenches, qdd)
        return kp, kd

    def _servo_legs(self, tau, kp, kd, weights, wrenches, qdd) -> None:
        """Step 7 on servos of fixed gains: every joint but the ankles (step 3's) carries the
        inverse dynamics of the commanded motion (the base's and the joints' accelerations) with
        the feet's planned wrenches, corrected to carry the base as commanded
        (``contact_inverse_dynamics``: the swing leg's reaction rests on the stance sole, not on
        the stance leg's servos); an unloaded ankle is its servo carrying the same inverse
        dynamics (without it a soft ankle let a stretched swing leg's foot hang toe down and
        catch the floor), a loaded one a torque source (step 3)."""
        fk = self.fk
        acceleration = self.kinematics.acceleration(self.dt)
        if acceleration is None:  # the first ticks, or a motion the IK could not make
            acceleration = np.zeros(self.kinematics.ik.model.nv)
        else:
            acceleration[6:] = qdd  # the joints', with the legs' world corrections
        feet = [i for i, w in enumerate(wrenches) if w is not None]
        ff = fk.contact_inverse_dynamics(acceleration, feet, [wrenches[i] for i in feet])
        for i in range(2):
            idx = self._ankle_idx[i]
            free = 1.0 - weights[i]
            kp[idx] *= free
            kd[idx] *= free
            tau[idx] += free * ff[idx]
        body = self._body_idx
        tau[body] += ff[body]

    def _scheduled_legs(self, swing, tau, kp, kd, weights, contact, share, wrenches, qdd) -> None:
        """Step 7 on impedance drives: each leg's hips and knee carry gravity less the foot's
        planned wrench (and the swing leg its own inertia), on gains scaled with its load."""
        g, fk = self.gains, self.fk
        if g.swing_inertia and swing != 0:
            # the swing leg's own inertia on its commanded acceleration (base fixed)
            joints = self._upper_idx[_SIDES.index(swing)]
            accel = self._accel
            accel.fill(0.0)
            accel[joints] = qdd[joints]
            gravity = fk.gravity_and_inertia(accel)
        else:
            gravity = fk.gravity()
        posture = self._posture_idx  # the joints outside the legs: gravity and the feet's load
        posture_ff = gravity[posture].copy()
        for i, side in enumerate(_SIDES):
            idx = self._ankle_idx[i]
            kp[idx] = (1.0 - weights[i]) * g.swing_ankle_stiffness
            kd[idx] = (1.0 - weights[i]) * self._swing_kd[i]
            up = self._upper_idx[i]
            ff = gravity[up]
            if wrenches[i] is not None:
                generalized = fk.sole_jacobian(i).T.dot(wrenches[i])[6:]
                ff = ff - generalized[up]
                if posture.size:  # a waist between the base and the legs carries them too
                    posture_ff -= generalized[posture]
            tau[up] += ff
            # the measured weight, not the latched one: a support foot that bounces off the
            # floor in double support is met by a soft leg when it comes back down
            carried = weights[i] if g.latch_leg_stiffness else contact[i]
            if g.share_stiffness > 0:  # a leg the plan unloads gives way to the other
                carried *= min(1.0, float(share[i]) / g.share_stiffness)
            unloaded = 1.0 if swing == side else 1.0 - carried
            scale = 1.0 - unloaded * (1.0 - g.swing_leg_stiffness)
            kp[up] *= scale
            kd[up] *= scale
        if posture.size:
            tau[posture] += posture_ff


class Stabilizer:
    """Turns each walking command and sensor reading into a joint impedance command.

    One method per step of the module's docstring; the force difference control (step 4), the
    legs' world correction (step 6) and the leg servos (step 7) are their own small classes.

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
        weight = description.mass * GRAVITY
        self._f_low = g.contact_force_low * weight
        self._f_span = (g.contact_force_high - g.contact_force_low) * weight
        self._cop_half = np.array(
            [[f.sole_half_length - g.cop_margin, f.sole_half_width - g.cop_margin] for f in feet]
        )
        self._cop_half_list = self._cop_half.tolist()
        self._latch_ticks = max(1, int(round(g.stance_latch_time / control_dt)))
        self._latch_ramp_ticks = max(0, int(round(g.stance_latch_ramp / control_dt)))
        self._ik_fail_ticks = max(1, int(round(g.ik_failure_time / control_dt)))
        self.force_difference = ForceDifferenceControl(g, control_dt)
        self.world = LegWorldCorrection(g, control_dt, self.fk, leg_idx, leg_limits, self._f_low)
        self.legs = LegServos(description, kinematics, self.fk, g, control_dt, self._ankle_idx)
        self.reset()

    def reset(self) -> None:
        self.kinematics.reset()
        self._q_prev: NDArray[np.float64] | None = None
        self._qd_prev: NDArray[np.float64] | None = None
        self._stance_ticks = [self._latch_ticks, self._latch_ticks]
        self.world.reset()  # each leg's world correction of its joints (see step 6)
        self._held: list[NDArray[np.float64] | None] = [None, None]
        self._held_rotation = [IDENTITY_ROTATION, IDENTITY_ROTATION]
        self.force_difference.reset()
        self._tilt_correction = np.zeros(2)
        self._ik_misses = 0
        self._last_ik_error = ""  # the IK's refusal of the last tick, if it refused
        self.ik_failures = 0
        self._failure: tuple[str, str] | None = None
        self.weights = np.zeros(2)  # the last tick's contact weights
        # ZMP minus CMP that the commanded motion's angular momentum makes (see update, step 6)
        self.expected_zmp_offset = np.zeros(2)
        self._offsets = MomentumOffset(self.description.mass, self.dt)

    _dz = property(lambda self: self.force_difference.dz, doc="step 4's height difference [m]")
    _swing_offset = property(lambda self: self.world.offsets, doc="step 6's leg offsets [rad]")

    def failure(self) -> tuple[str, str] | None:
        return self._failure

    def _expect_offset(self) -> None:
        """The ZMP offset the commanded motion makes: its centroidal angular momentum's rate
        over the last two ticks, as the robot's measured offset is formed, (-Ldot_y, Ldot_x) /
        (m g), the median of the last three ticks' (per axis). It lags the command by one to two
        ticks; the controller adds part of it to the ZMP it asks for
        (``controller.momentum_feedforward``).

        The median: a target that jumps (a stance sole latched where it landed, a swing sole
        released from its latch at lift-off) moves the IK's solution within a tick or two, and
        the momentum of that jump is a +S, -S pair of rates of up to 0.5 m of ZMP that no body
        motion makes; passed on, each would be a one-tick kick of the ZMP to the sole's edge (wide
        backward gaits with long double supports fall with them and walk without)."""
        offset = self._offsets.update(self.kinematics.angular_momentum(self.dt))
        if offset is not None:
            self.expected_zmp_offset = np.array(offset)

    def _cop_target(self, i, centre, offset, rotation) -> NDArray[np.float64]:
        """Foot ``i``'s CoP target: its sole centre plus the common offset, kept ``cop_margin``
        inside the sole (in the sole's own frame when the plan turns)."""
        if not self.heading_tracking:  # in floats: centre + the clipped offset, entry by entry
            (hx, hy), (ox, oy), (cx, cy) = self._cop_half_list[i], offset, centre.tolist()
            return np.array([cx + min(max(ox, -hx), hx), cy + min(max(oy, -hy), hy)])
        turn = rotation_2d(_yaw(rotation))
        local = np.clip(turn.T @ offset, -self._cop_half[i], self._cop_half[i])
        return centre + turn @ local

    # -- the tick -------------------------------------------------------------------------------
    def update(self, command: Command, sensors: SensorReadings) -> JointCommand:
        """Steps 1-7 of the module's docstring for one control tick."""
        fk = self.fk
        fk.update(sensors.base_position, sensors.base_orientation, sensors.joint_positions)
        poses = [fk.sole(0), fk.sole(1)]
        force = sensors.foot_force
        fz = force[:, 2]
        fz_list = fz.tolist()
        swing = SWING_SIDE[command.walking_state]  # the walking state's swing foot, 0: none
        weights, contact = self._contact(swing, poses, fz_list)  # 1.
        zmp = command.zmp_desired
        centres, cops, total = self._distribute(zmp, weights, fz, poses)  # 2.
        tau = np.zeros(len(self.description.joint_names))
        self._ankle_torques(weights, cops, poses, force, tau)  # 3.
        share, alpha = self._shares(swing, zmp, centres)
        dz = self.force_difference.update(swing == 0 and total > 0, alpha, fz_list)  # 4.
        feet, soles = self._foot_targets(command, dz)
        torso = self._torso(command, sensors)  # 5.
        q_prev = sensors.joint_positions if self._q_prev is None else self._q_prev
        q = self._kinematics(swing, command, feet, soles, torso, q_prev)  # 6.
        if self.gains.swing_world_time > 0:  # each leg's joints from the measured base
            q = self.world.apply(
                swing, command, sensors, q, fz_list, feet, soles, self._stance_ticks
            )
        self._q_prev = q
        qd = (q - q_prev) / self.dt
        qdd = np.zeros_like(qd) if self._qd_prev is None else (qd - self._qd_prev) / self.dt
        self._qd_prev = qd
        kp, kd = self.legs.command(  # 7.
            swing, zmp, command.com_desired, tau, weights, contact, share, cops, centres, qdd
        )
        # the servo target ramps from the last tick's solution to this one over the tick
        return JointCommand(q_prev, qd, kp, kd, tau)

    def _contact(self, swing, poses, fz_list):
        """Step 1: the feet the plan puts in support carry load as their force builds. Returns
        the contact weights (latched) and the weights as measured this tick; latches each
        stance foot's position ``stance_latch_time`` after its touch-down."""
        weights = np.zeros(2)
        contact = [0.0, 0.0]  # the weights as measured this tick, not latched
        for i, side in enumerate(_SIDES):
            if swing == side:
                self._stance_ticks[i] = 0
                self._held[i] = None
                continue
            self._stance_ticks[i] += 1
            if self._held[i] is None and self._stance_ticks[i] >= self._latch_ticks:
                self._held[i] = np.array([poses[i][0][0], poses[i][0][1], 0.0])
                if self.heading_tracking:  # and its measured heading, the sole flat
                    self._held_rotation[i] = yaw_rotation(_yaw(poses[i][1]))
            measured = min(max((fz_list[i] - self._f_low) / self._f_span, 0.0), 1.0)
            # latched: a support foot's weight never falls until the plan lifts it, so a foot
            # whose load bounces keeps its ankle torques and its part in the ZMP distribution
            # (the legs' servo gains take ``contact``, the weight measured in the tick)
            weights[i] = max(self.weights[i], measured) if self.gains.latch_contact else measured
            contact[i] = measured
        self.weights = weights
        return weights, contact

    def _distribute(self, zmp, weights, fz, poses):
        """Step 2: the desired ZMP over the loaded feet, one CoP offset from the load-weighted
        centre. Returns the sole centres, the CoP targets and the weighted load [N]."""
        load = weights * np.maximum(fz, 0.0)
        total = float(load[0]) + float(load[1])  # the sum of two, as load.sum() adds them
        centres = np.array([poses[0][0][:2], poses[1][0][:2]])
        nominal = load.dot(centres) / total if total > 0 else centres.mean(axis=0)
        offset = (zmp - nominal).tolist()
        cops = [self._cop_target(i, centres[i], offset, poses[i][1]) for i in range(2)]
        return centres, cops, total

    def _ankle_torques(self, weights, cops, poses, force, tau) -> None:
        """Step 3: CoP tracking and foot flatness, the loaded feet's ankle torques into ``tau``."""
        fk, k = self.fk, self.gains.sole_tilt_stiffness
        for i in range(2):
            if weights[i] == 0.0:
                continue
            cop = cops[i]
            sole, rotation = poses[i]
            ankle = fk.ankle(i).tolist()
            lx, ly, lz = cop[0] - ankle[0], cop[1] - ankle[1], sole[2] - ankle[2]
            axes = fk.ankle_axes(i)
            # the sole's measured roll and pitch: a CoP pushed past an edge by a load that changed
            # within the tick rolls the foot back instead of tipping it over
            tx, ty = float(rotation[2, 1]), -float(rotation[2, 0])
            if self.heading_tracking:  # roll and pitch are about the sole's axes: to world
                tx, ty = rotation_2d(_yaw(rotation)).dot(np.array([tx, ty])).tolist()
            # ((c - a) x e_j) . F = e_j . (F x (c - a)): one cross product per foot
            fx, fy, fz_ = force[i].tolist()
            moment = [fy * lz - fz_ * ly, fz_ * lx - fx * lz, fx * ly - fy * lx]
            torque = axes.dot(np.array([moment[0] - k * tx, moment[1] - k * ty, moment[2]]))
            tau[self._ankle_idx[i]] = weights[i] * torque

    @staticmethod
    def _shares(swing, zmp, centres):
        """The plan's share of the load on each foot, and ``alpha`` (None in single support):
        in double support the ratio at which the desired ZMP projects on the segment between
        the sole centres."""
        share, alpha = np.zeros(2), None
        if swing == 0:
            axis = centres[0] - centres[1]
            alpha = min(max(float((zmp - centres[1]).dot(axis) / axis.dot(axis)), 0.0), 1.0)
            share[:] = (alpha, 1.0 - alpha)
        else:
            share[_SIDES.index(-swing)] = 1.0
        return share, alpha

    def _foot_targets(self, command, dz):
        """The soles' targets for the IK (step 6): the plan's, a latched stance foot where it
        was latched (reached from the plan's landing over ``stance_latch_ramp``) plus ``dz / 2``
        (step 4), turned as the plan turns or as the latched foot was measured."""
        feet = [command.left_foot, command.right_foot]
        soles = [IDENTITY_ROTATION, IDENTITY_ROTATION]
        if self.heading_tracking:
            soles = [yaw_rotation(command.left_foot_yaw), yaw_rotation(command.right_foot_yaw)]
        for i, side in enumerate(_SIDES):
            held = self._held[i]
            if held is not None:
                since = self._stance_ticks[i] - self._latch_ticks  # ticks since the latch
                if since < self._latch_ramp_ticks:  # from the plan's landing to it, in steps
                    held = feet[i] + (since + 1) / (self._latch_ramp_ticks + 1) * (held - feet[i])
                feet[i] = held + np.array([0.0, 0.0, 0.5 * side * dz])
                soles[i] = self._held_rotation[i]
        return feet, soles

    def _torso(self, command, sensors):
        """Step 5, torso attitude: the measured tilt integrated into the IK's torso target."""
        g = self.gains
        torso = IDENTITY_ROTATION
        if g.torso_time_constant > 0:
            r = sensors.base_orientation
            self._tilt_correction[0] += self.dt / g.torso_time_constant * r[2, 1]
            self._tilt_correction[1] -= self.dt / g.torso_time_constant * r[2, 0]
            torso = _tilt_rotation(-self._tilt_correction)
        if self.heading_tracking:  # the tilt correction is about the heading's axes
            torso = yaw_rotation(command.heading) @ torso
        return torso

    def _kinematics(self, swing, command, feet, soles, torso, q_prev):
        """Step 6, one warm-started IK iteration; on unreachable targets the last joint targets
        ``q_prev`` are held and the physics goes on, so a robot that is falling is reported as
        fallen, and persistent misses end the run (``failure``)."""
        kinematics = self.kinematics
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
            self._expect_offset()
        except IKError as exc:
            q = q_prev
            self._ik_misses += 1
            self._last_ik_error = str(exc)
        if self._ik_misses:
            self.ik_failures += 1
            if self._ik_misses >= self._ik_fail_ticks:
                reason = self._last_ik_error or kinematics.residual_text()
                self._failure = ("ik_failed", reason)
        return q


class MomentumOffset:
    """The ZMP offset ``(-Ldot_y, Ldot_x) / (m g)`` of a sequence of centroidal angular momenta
    L, one a tick: the rate over the last tick, the median of the last three ticks' per axis
    (see ``Stabilizer._expect_offset`` for why the median). The stabilizer feeds it the
    commanded motion as it goes, ``walker.fullbody.preview`` the planned motion before the walk.
    """

    def __init__(self, mass: float, dt: float) -> None:
        self._scale = 1.0 / (dt * mass * GRAVITY)
        self._momentum: NDArray[np.float64] | None = None
        self._recent = [[0.0, 0.0]] * 3  # the last three ticks' raw offsets

    def update(self, momentum: NDArray[np.float64] | None) -> tuple[float, float] | None:
        """This tick's offset [m], or None until two momenta have been given in a row."""
        out = None
        if momentum is not None and self._momentum is not None:
            rate_x, rate_y, _ = ((momentum - self._momentum) * self._scale).tolist()
            recent = self._recent = [self._recent[1], self._recent[2], [-rate_y, rate_x]]
            (a0, a1), (b0, b1), (c0, c1) = recent
            out = (_median3(a0, b0, c0), _median3(a1, b1, c1))
        self._momentum = momentum
        return out


def _median3(a: float, b: float, c: float) -> float:
    """The middle one of three numbers."""
    return max(min(a, b), min(max(a, b), c))


def _tilt_rotation(roll_pitch: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation by (roll, pitch) about world x then y, exactly orthonormal."""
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
