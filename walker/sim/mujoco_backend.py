"""The full-body backend: the biped in MuJoCo, driven through whole-body IK and position servos.

Per control period: the command's COM, feet and torso targets go through Pinocchio IK to joint
targets; the position actuators get those targets (with velocity feed-forward so the actuators'
damping does not lag the motion), ramped over the physics steps of the period. Sensing reads the
whole-body COM and its velocity (``subtree_com``/``subtree_linvel`` of the base), the ZMP from the
feet's contact wrenches (``cfrc_ext``) summed over the period, and the sole sites.

A supporting foot's ankle actuators become torque sources that place its centre of pressure (see
``_ankle_actuation``): the backend rewrites their bias parameters at run time, so that MuJoCo's
implicit integration does not keep the position servo's damping on a torque-controlled ankle.

Fall: any robot geom other than the two foot boxes touches the floor, or the base drops below
``MIN_BASE_HEIGHT``. Divergence: a non-finite state or any MuJoCo warning.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from walker.control import GRAVITY, Command
from walker.errors import IKError, ModelError
from walker.kinematics import JOINT_NAMES
from walker.kinematics.whole_body import CommandKinematics
from walker.paths import MODEL_DIR
from walker.scenario import Scenario
from walker.sim.backend import TrueState
from walker.sim.push import PushSchedule

__all__ = ["MujocoBackend", "MIN_BASE_HEIGHT", "PAYLOAD_HEIGHT"]

SCENE = MODEL_DIR / "biped" / "scene.xml"
ROBOT = MODEL_DIR / "biped" / "biped.xml"
BASE_BODY = "pelvis"
MIN_BASE_HEIGHT = 0.6  # [m]; the base is at 0.92 m standing at home
PAYLOAD_HEIGHT = 1.6  # [m] above the floor at home: a load carried on the head
SETTLE_TIME = 2.0  # [s] standing still on the home targets before t = 0
STANCE_LATCH_TICKS = 10  # control ticks after touch-down before a stance foot's position is held
COP_MARGIN = 0.005  # [m]: CoP targets stay this far inside the sole
MIN_STANCE_FORCE = 50.0  # [N]: a supporting foot carrying less keeps its ankle position servo
LOAD_GAIN = 1e-5  # [m / (N s)]: foot height change per load-difference error, double support
LOAD_DECAY = 0.9  # per tick, outside double support
HEIGHT_LIMIT = 0.01  # [m]
BLEND_TICKS = 1  # control ticks over which an ankle servo changes between position and torque mode
IK_FAILURE_TIME = 2.0  # [s] of consecutive unreachable IK targets before the run ends ik_failed
PAYLOAD_TOLERANCE = 0.005  # [m]: robot.com_height this close to the model's means no payload


def _payload_mass(robot_mass: float, robot_com: float, target_com: float) -> float:
    """Mass at PAYLOAD_HEIGHT that lifts the whole-body COM from robot_com to target_com [kg]."""
    if abs(target_com - robot_com) < PAYLOAD_TOLERANCE:
        return 0.0
    if not robot_com < target_com < PAYLOAD_HEIGHT:
        raise ModelError(
            f"robot.com_height {target_com} m: a head payload can only raise the COM to between "
            f"{robot_com:.3f} m and {PAYLOAD_HEIGHT} m"
        )
    return robot_mass * (target_com - robot_com) / (PAYLOAD_HEIGHT - target_com)


class MujocoBackend:
    """reset / step / measure on the full-body biped."""

    name = "mujoco"

    def __init__(self, scenario: Scenario, scene: Path = SCENE, robot: Path = ROBOT) -> None:
        self.scenario = scenario
        spec = mujoco.MjSpec.from_file(str(scene))
        base_model = spec.compile()
        home = base_model.key("home").id
        data = mujoco.MjData(base_model)
        mujoco.mj_resetDataKeyframe(base_model, data, home)
        mujoco.mj_forward(base_model, data)
        robot_mass = float(base_model.body_subtreemass[base_model.body(BASE_BODY).id])
        robot_com = data.subtree_com[base_model.body(BASE_BODY).id].copy()
        # The real robot may carry an unknown payload (robot.com_height differs from the model's):
        # the controller and the IK never hear of it.
        self.payload_mass = _payload_mass(
            robot_mass, float(robot_com[2]), scenario.robot.com_height
        )
        if self.payload_mass > 0:
            base_pos = data.xpos[base_model.body(BASE_BODY).id]
            body = spec.body(BASE_BODY).add_body(
                name="payload",
                pos=[
                    robot_com[0] - base_pos[0],
                    robot_com[1] - base_pos[1],
                    PAYLOAD_HEIGHT - base_pos[2],
                ],
            )
            # the model computes no inertia from geoms: give the payload an explicit one (a
            # 0.16 x 0.16 x 0.1 m box)
            body.explicitinertial = True
            body.mass = self.payload_mass
            body.ipos = [0.0, 0.0, 0.0]
            half = np.array([0.08, 0.08, 0.05])
            body.inertia = self.payload_mass / 3.0 * (half[[1, 0, 0]] ** 2 + half[[2, 2, 1]] ** 2)
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX, size=half, rgba=[0.9, 0.6, 0.1, 1],
                contype=0, conaffinity=0, group=2,
            )  # fmt: skip
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = m.opt.timestep
        if abs(self.dt - scenario.simulation.dt) > 1e-12:
            raise ModelError(
                f"{scene}: timestep {self.dt} s differs from simulation.dt {scenario.simulation.dt} s"
            )
        self.substeps = int(round(scenario.controller.control_dt / self.dt))
        self._base = m.body(BASE_BODY).id
        self._home = m.key("home").id
        self._actuators = np.array([m.actuator(n).id for n in JOINT_NAMES])
        self._qpos_index = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        kp = m.actuator_gainprm[self._actuators, 0]
        kv = -m.actuator_biasprm[self._actuators, 2]
        self._ff_gain = (
            kv / kp
        )  # ctrl = q + (kv/kp) qdot_des gives kp (q_des - q) + kv (qd_des - qd)
        self._mass = float(m.body_subtreemass[self._base])
        feet = [m.geom("left_foot_collision").id, m.geom("right_foot_collision").id]
        self._joint_ids = np.array([m.joint(n).id for n in JOINT_NAMES])
        size = m.geom_size[m.geom("left_foot_collision").id]
        self._foot_half_length, self._foot_half_width = float(size[0]), float(size[1])
        self._side = np.array([1, -1])  # (left, right)
        self._foot_body_ids = np.array([m.body("left_foot").id, m.body("right_foot").id])
        self._sole_ids = np.array([m.site("left_sole").id, m.site("right_sole").id])
        self._ankle_site_ids = np.array([m.site("left_ankle").id, m.site("right_ankle").id])
        self._ankle_order = np.array([[4, 5], [10, 11]])  # ankle pitch, roll (JOINT_NAMES order)
        self._ankle_act_ids = self._actuators[self._ankle_order]
        self._ankle_joint_ids = self._joint_ids[self._ankle_order]
        self._ankle_kp = kp[self._ankle_order]
        self._ankle_kv = kv[self._ankle_order]
        # ankle actuators become affine (gain 1, bias set each step; see _ankle_actuation)
        m.actuator_gainprm[self._ankle_act_ids, 0] = 1.0
        m.actuator_ctrllimited[self._ankle_act_ids] = 0
        self._blend_step = 1.0 / (BLEND_TICKS * self.substeps)
        self._moment_sum = np.zeros(2)
        self._cop_half = (self._foot_half_length - COP_MARGIN, self._foot_half_width - COP_MARGIN)
        robot_geoms = m.body_rootid[m.geom_bodyid] == self._base
        self._bad_geom = robot_geoms.copy()
        self._bad_geom[feet] = False
        # mj_step computes cfrc_ext only for sensors that need it (the ankle force/torque sensors)
        needs = (mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE)
        self._rne_post = not any(t in needs for t in m.sensor_type)
        self._ctrl_low = m.actuator_ctrlrange[self._actuators, 0]
        self._ctrl_high = m.actuator_ctrlrange[self._actuators, 1]
        self.kinematics = CommandKinematics(robot)
        self._force = np.zeros(6)
        self.reset()

    # -- interface -----------------------------------------------------------------------------
    def reset(self) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self._home)
        # The robot starts standing in the plan's stance (feet step_width apart), not the model's
        # home stance: a plan whose feet are elsewhere would put the first ZMP off the real sole.
        half = 0.5 * self.scenario.gait.step_width
        stance = self.kinematics.stance(np.array([0.0, half, 0.0]), np.array([0.0, -half, 0.0]))
        d.qpos[: stance.qpos_mujoco.size] = stance.qpos_mujoco
        # Let the robot settle on its servos at the home targets before the walk starts, so the
        # controller does not begin with the drop onto the floor and the servo sag.
        home = d.qpos[self._qpos_index].copy()
        d.ctrl[self._actuators] = home
        self._foot_wrench = np.zeros((2, 6))
        self._may_load = np.zeros(2, dtype=bool)
        self._pushed = self._foot_pushed = False
        self._set_ankle_modes(np.zeros(2))  # all ankles position servos
        self._ankle_actuation(home)
        for _ in range(int(round(SETTLE_TIME / self.dt))):
            mujoco.mj_step(m, d)
        d.time = 0.0
        mujoco.mj_forward(m, d)
        if self._rne_post:
            mujoco.mj_rnePostConstraint(m, d)
        self._q_target = home
        self.kinematics.reset()
        self._step = 0
        self._zmp = d.subtree_com[self._base][:2].copy()
        self._failure: tuple[str, str] | None = None
        self._stance: dict[int, NDArray[np.float64] | None] = {1: None, -1: None}
        mujoco.mj_subtreeVel(m, d)
        self._momentum = d.subtree_angmom[self._base].copy()
        self._zmp_offset = np.zeros(2)
        self._height_diff = 0.0  # left sole target height minus right [m]
        self.ik_failures = 0
        self._fz_sum = 0.0
        self._read_feet()
        self._ik_misses = 0
        self._stance_ticks = {1: STANCE_LATCH_TICKS, -1: STANCE_LATCH_TICKS}

    def step(self, command: Command, pushes: PushSchedule) -> None:
        m, d = self.model, self.data
        # A stance foot is held where it really is, so that small slips and landing errors do not
        # accumulate into the COM placement. Its position is latched once it has settled
        # (STANCE_LATCH_TICKS after touch-down); until then it keeps the swing's landing target.
        held = {}
        for side, site in zip((1, -1), self._sole_ids, strict=True):
            if command.swing_side == side:
                self._stance_ticks[side] = 0
                self._stance[side] = None
                continue
            self._stance_ticks[side] += 1
            if self._stance[side] is None and self._stance_ticks[side] >= STANCE_LATCH_TICKS:
                self._stance[side] = np.array([*d.site_xpos[site][:2], 0.0])
            held[side] = self._stance[side]
        # Double support: the load split between the feet follows the desired ZMP through the
        # feet's heights (a foot pressed down takes more of the weight).
        self._load_split_control(command)
        for side in (1, -1):
            if held.get(side) is not None:
                held[side] = held[side] + np.array([0.0, 0.0, side * 0.5 * self._height_diff])
        try:
            q_new = self.kinematics.solve(command, held.get(1), held.get(-1))
            self._ik_misses = 0
        except IKError as exc:
            # Unreachable targets: hold the last joint targets and let the physics go on, so a
            # robot that is falling is reported as fallen; persistent misses end the run.
            self.ik_failures += 1
            self._ik_misses += 1
            if self._ik_misses * self.substeps * self.dt >= IK_FAILURE_TIME:
                self._failure = ("ik_failed", str(exc))
                return
            q_new = self._q_target
        n = self.substeps
        period = n * self.dt
        q_old = self._q_target
        ramp = (q_new - q_old) / n
        # ramped targets plus the velocity feed-forward
        start = q_old + self._ff_gain * (ramp / self.dt)
        self._may_load = self._side != command.swing_side  # a swing foot stays a position servo
        self._plan_ankles(command.zmp_desired)
        self._moment_sum[:] = 0.0
        self._fz_sum = 0.0
        steps = np.arange(1.0, n + 1.0)[:, None]  # every physics step's targets at once
        ctrls = np.minimum(np.maximum(start + ramp * steps, self._ctrl_low), self._ctrl_high)
        for ctrl in ctrls:
            d.ctrl[self._actuators] = ctrl
            self._ankle_actuation(ctrl)
            self._apply_pushes(pushes)
            mujoco.mj_step(m, d)
            if self._rne_post:
                mujoco.mj_rnePostConstraint(m, d)
            self._step += 1
            bad = self._read_feet()
            if bad is not None:
                self._failure = ("fell", f"{bad} touched the floor")
                break
        self._clear_pushes()
        self._q_target = q_new
        # What the centroidal angular momentum adds to the ZMP: (-Ldot_y, Ldot_x) / (m g).
        mujoco.mj_subtreeVel(m, d)
        momentum = d.subtree_angmom[self._base].copy()
        rate = (momentum - self._momentum) / period
        self._momentum = momentum
        self._zmp_offset = np.array([-rate[1], rate[0]]) / (self._mass * GRAVITY)
        if self._fz_sum > 1e-9:
            # the ZMP: the floor point about which the feet's summed wrench has no horizontal moment
            self._zmp = np.array([-self._moment_sum[1], self._moment_sum[0]]) / self._fz_sum
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            self._failure = ("diverged", "the MuJoCo state is not finite")
        elif d.warning.number.any():
            which = [mujoco.mjtWarning(i).name for i in np.flatnonzero(d.warning.number)]
            self._failure = ("diverged", "MuJoCo warning " + ", ".join(which))
        elif self._failure is None and d.xpos[self._base][2] < MIN_BASE_HEIGHT:
            self._failure = ("fell", f"the base dropped below {MIN_BASE_HEIGHT} m")

    def measure(self) -> TrueState:
        m, d = self.model, self.data
        mujoco.mj_subtreeVel(m, d)
        return TrueState(
            d.subtree_com[self._base][:2].copy(),
            d.subtree_linvel[self._base][:2].copy(),
            self._zmp.copy(),
            d.site_xpos[self._sole_ids[0]].copy(),
            d.site_xpos[self._sole_ids[1]].copy(),
            self._zmp_offset.copy(),
        )

    def failure(self) -> tuple[str, str] | None:
        return self._failure

    @property
    def qpos(self) -> NDArray[np.float64]:
        return self.data.qpos.copy()

    # -- internals -------------------------------------------------------------------------------
    def _clear_pushes(self) -> None:
        if self._pushed:
            self.data.xfrc_applied[:] = 0.0
            self._pushed = self._foot_pushed = False

    def _apply_pushes(self, pushes: PushSchedule) -> None:
        d = self.data
        self._clear_pushes()
        for w in pushes.active(self._step):
            body = self._base if w.point == "com" else self.model.body(w.point).id
            self._force[:3] = w.force
            self._force[3:] = 0.0
            if w.point == "com":
                # xfrc_applied acts at the body's COM; add the torque that moves the point of
                # application to the whole-body COM.
                lever = d.subtree_com[self._base] - d.xipos[body]
                self._force[3:] = np.cross(lever, w.force)
            d.xfrc_applied[body] += self._force
            self._pushed = True
            self._foot_pushed |= body in self._foot_body_ids

    def _load_split_control(self, command: Command) -> None:
        """Integrate the left-minus-right foot height from the error of the load difference."""
        if command.swing_side != 0 or LOAD_GAIN <= 0:
            self._height_diff *= LOAD_DECAY
            return
        d = self.data
        f_left, f_right = self._foot_wrench[:, 5]
        total = f_left + f_right
        if total < MIN_STANCE_FORCE:
            return
        c_left, c_right = d.site_xpos[self._sole_ids, :2]
        axis = c_left - c_right
        share = float(np.clip((command.zmp_desired - c_right) @ axis / (axis @ axis), 0.0, 1.0))
        want = (2.0 * share - 1.0) * total  # desired F_left - F_right
        got = f_left - f_right
        period = self.substeps * self.dt
        self._height_diff = float(
            np.clip(
                self._height_diff + LOAD_GAIN * period * (got - want), -HEIGHT_LIMIT, HEIGHT_LIMIT
            )
        )

    def _plan_ankles(self, zmp: NDArray[np.float64]) -> None:
        """Once per control period: where each foot's CoP goes, as torque per unit ground force.

        Each loaded foot i carries the vertical force F_i it carries (set by the posture); the total
        CoP is sum F_i c_i / sum F_i. Shifting every foot's CoP c_i by the same offset from its
        centre moves the total by that offset, so the offset is zmp minus the load-weighted centre
        (loads as the period starts). The ground force F acting at c has the moment (c - a) x F
        about the ankle a; the ankle joint j with axis e_j supplies its opposite,
        tau_j = -((c - a) x F) . e_j = ((c - a) x e_j) . F: a row G_j with tau = G F, which
        ``_ankle_actuation`` applies to the force of each physics step.
        """
        # a dozen small products: plain floats cost less than numpy calls here
        d = self.data
        fz = self._foot_wrench[:, 5].tolist()
        load = [
            f if f > MIN_STANCE_FORCE and ok else 0.0
            for f, ok in zip(fz, self._may_load, strict=True)
        ]
        centres = d.site_xpos[self._sole_ids, :2].tolist()
        ankles = d.site_xpos[self._ankle_site_ids].tolist()
        axes = d.xaxis[self._ankle_joint_ids].tolist()  # (foot, joint, 3)
        total = load[0] + load[1]
        (c0x, c0y), (c1x, c1y) = centres
        if total > 0:
            nominal = (
                (load[0] * c0x + load[1] * c1x) / total,
                (load[0] * c0y + load[1] * c1y) / total,
            )
        else:
            nominal = ((c0x + c1x) / 2, (c0y + c1y) / 2)
        half_x, half_y = self._cop_half
        off_x = min(max(float(zmp[0]) - nominal[0], -half_x), half_x)
        off_y = min(max(float(zmp[1]) - nominal[1], -half_y), half_y)
        gain = []
        for (cx, cy), (ax, ay, az), foot_axes in zip(centres, ankles, axes, strict=True):
            rx, ry, rz = cx + off_x - ax, cy + off_y - ay, -az  # CoP target (on the floor) - ankle
            gain.append([
                [ry * e[2] - rz * e[1], rz * e[0] - rx * e[2], rx * e[1] - ry * e[0]]
                for e in foot_axes
            ])  # fmt: skip
        self._cop_gain = np.array(gain)

    def _ankle_actuation(self, ctrl: NDArray[np.float64]) -> None:
        """Make the loaded feet's ankle actuators torque sources that put the CoP where
        ``_plan_ankles`` said, for the ground force of the last physics step.

        An ankle actuator in mode w (0: position servo, 1: torque source) gives
        (1 - w) (kp (ctrl - q) - kv qdot) + w tau. It is written as the affine actuator
        ctrl' + b1 q + b2 qdot, with b1 = -(1 - w) kp and b2 = -(1 - w) kv, so that MuJoCo's
        implicit integration sees only the servo's share of the damping: a position servo turned
        torque source by offsetting its target would keep kv dt (2 kg m^2 here) of implicit inertia
        on the ankle, which couples the foot to the rolling leg and rocks it on its edges.
        """
        wrench = self._foot_wrench
        loaded = (wrench[:, 5] > MIN_STANCE_FORCE) & self._may_load
        w = self._torque_weight
        change = np.minimum(np.maximum(loaded - w, -self._blend_step), self._blend_step)
        if change.any():
            self._set_ankle_modes(w + change)
        act = self._ankle_keep_kp * ctrl[self._ankle_order]
        if self._torque_weight.any():
            act += self._ankle_w * (self._cop_gain @ wrench[:, 3:, None])[:, :, 0]
        self.data.ctrl[self._ankle_act_ids] = act

    def _set_ankle_modes(self, w: NDArray[np.float64]) -> None:
        """Each foot's ankle actuators in mode w (0: position servo, 1: torque source), (foot,)."""
        self._torque_weight = w
        keep = 1.0 - w[:, None]
        self.model.actuator_biasprm[self._ankle_act_ids, 1] = -keep * self._ankle_kp
        self.model.actuator_biasprm[self._ankle_act_ids, 2] = -keep * self._ankle_kv
        self._ankle_keep_kp = keep * self._ankle_kp
        self._ankle_w = w[:, None]

    def _read_feet(self) -> str | None:
        """Each foot's contact wrench after a step, summed into the period's ZMP; the name of a
        non-foot geom touching the floor."""
        m, d = self.model, self.data
        geoms = d.contact.geom[: d.ncon]
        if geoms.size and self._bad_geom[geoms].any():
            other = int(geoms[self._bad_geom[geoms]][0])
            return m.geom(other).name or f"geom {other}"
        # cfrc_ext: [torque, force] of the contacts on each foot, about the root's subtree COM (the
        # model's force/torque sensors make mj_step compute it)
        wrench = d.cfrc_ext[self._foot_body_ids]
        ref = d.subtree_com[self._base]
        if self._foot_pushed:  # cfrc_ext includes xfrc_applied: leave only the contacts
            applied = d.xfrc_applied[self._foot_body_ids]
            lever = d.xipos[self._foot_body_ids] - ref
            wrench[:, 3:] -= applied[:, :3]
            wrench[:, :3] -= applied[:, 3:] + np.cross(lever, applied[:, :3])
        self._foot_wrench = wrench
        total = wrench[0] + wrench[1]
        # moment about the world origin: n + ref x F (x and y)
        self._moment_sum[0] += total[0] + ref[1] * total[5] - ref[2] * total[4]
        self._moment_sum[1] += total[1] + ref[2] * total[3] - ref[0] * total[5]
        self._fz_sum += total[5]
        return None
