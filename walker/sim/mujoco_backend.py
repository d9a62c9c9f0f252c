"""The robot in MuJoCo, playing the robot: joint commands in, physics and pushes, sensor readings out.

``MujocoRobot`` implements ``walker.interfaces.Robot``. It never decides how to balance (that is
``walker.fullbody.stabilizer``): each control tick it takes one joint impedance command, holds it
over the tick's physics steps with one ``mujoco.mj_step(model, data, n)`` call (split only where a
push starts or ends inside the tick), and reports what a robot's sensors would: joint encoders,
the base pose and IMU, and each foot's force/torque sensor.

The model is the robot's own file (``walker.robot_model.make_spec``: with walker's ground plane
when it has no floor, and sites at the sole and ankle frames), at walker's ``simulation.dt``
(``walker.sim.mujoco_model`` builds it). How a command reaches the joints is the robot's
``drive``:

- ``servo`` (the default): the actuators are the model's, unmodified. A position servo of gain
  ``kp`` and damping ``kv`` is sent the reference that makes it exert the commanded torque at the
  tick's start, ``q + (kp_c (q_des - q) + kd_c (qd_des - qdot) + tau_ff + kv qdot) / kp``; with
  the servo's own gains commanded that is ``q_des + (tau_ff + kv qd_des) / kp``, the reference
  offset of a feed-forward torque. A motor is sent the commanded torque. Both within the
  actuator's control range.
- ``impedance``: drives that take an impedance command every tick. Each actuator becomes, at load
  time, a servo on a target that MuJoCo itself ramps: its activation integrates ``ctrl``
  (``dyntype="integrator"``), so with the activation set to the tick's start target and ``ctrl``
  to the target velocity, the force over the tick is ``tau = kp (q_des + qd_des (t - t0) - q) +
  kd (qd_des - qdot) + tau_ff`` (gain ``kp``, bias ``kd qd_des + tau_ff - kp q - kd qdot``, set
  per command). A target held constant over the tick would make stiff servos pulse at the tick
  rate (on the bundled biped the stance foot's load would jump by about 50 N, a sixth of it, on
  every tick's first step). MuJoCo's implicit integration sees exactly the commanded damping ``kd``: a
  torque-controlled ankle (``kp = kd = 0``) carries no servo damping.

Fall: a robot geom other than the feet's touches the floor, or the base drops below
``MIN_BASE_HEIGHT`` of the model's COM height. Divergence: a non-finite state or any MuJoCo
warning.
"""

from __future__ import annotations

import copy
import threading
from dataclasses import replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from walker.control import GRAVITY
from walker.interfaces import (
    JointCommand,
    PushSchedule,
    SensorReadings,
    TrueState,
    frozen_from,
    true_state_of,
)
from walker.memory import address_of
from walker.scenario import Scenario
from walker.sim import mujoco_kernels as k
from walker.sim.mujoco_kernels import after_tick_at, controls_at
from walker.sim.mujoco_model import ServoActuators, build_model, reset_home, root_body

__all__ = ["MujocoRobot", "MIN_BASE_HEIGHT"]

MIN_BASE_HEIGHT = 0.6  # of the model's COM height at home: below it the base has fallen
SETTLE_TIME = 2.0  # [s] standing still on the initial targets before t = 0


class MujocoRobot:
    """The full-body robot in MuJoCo (see the module docstring)."""

    name = "mujoco"
    # truth()'s arrays are views of one block that starts with TrueState's fields packed in
    # order (``walker.interfaces.true_state_of``): the runner's compiled log reads it whole
    packed_truth = True

    def __init__(self, scenario: Scenario) -> None:
        """The robot of ``scenario`` on its compiled model."""
        self.scenario, self.robot_model = scenario, scenario.robot_model
        robot = self.robot_model
        built = build_model(scenario, robot)
        self.model, self.description, self.payload_mass = (
            built.model, built.description, built.payload_mass,
        )  # fmt: skip
        self._impedance = self.description.drive == "impedance"
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.dt = m.opt.timestep
        self.control_dt = scenario.controller.control_dt
        self.substeps = int(round(self.control_dt / self.dt))
        self._base = root_body(m)
        d = self.description
        joints = [m.joint(n).id for n in d.joint_names]
        self._qpos_index = m.jnt_qposadr[joints].astype(np.intp)
        self._qvel_index = m.jnt_dofadr[joints].astype(np.intp)
        self._actuators = np.array(
            [robot.joints[i].actuator.index for i in range(len(joints))], dtype=np.intp
        )
        if self._impedance:
            m.actuator_ctrllimited[self._actuators] = 0
        self._joint_ints, self._joint_floats = _joint_tables(m, robot, joints, self._actuators, d)
        # The same selections as slices where they are runs (the usual model order): basic
        # indexing costs a fraction of fancy indexing and reads or writes the same entries.
        self._qpos_select = _as_slice(self._qpos_index)
        self._qvel_select = _as_slice(self._qvel_index)
        self._foot_body_ids = np.array([m.body(f.body).id for f in robot.feet])
        self._sole_ids = np.array([m.site(f.sole_frame).id for f in d.feet])
        self._left_body, self._right_body = (int(b) for b in self._foot_body_ids)
        self._left_sole, self._right_sole = (int(i) for i in self._sole_ids)
        feet = {m.geom(name).id for f in robot.feet for name in f.collision_geoms}
        robot_geoms = m.body_rootid[m.geom_bodyid] == self._base
        self._bad_geom = robot_geoms.copy()
        self._bad_geom[list(feet)] = False
        # mj_step computes cfrc_ext only for sensors that need it (force/torque sensors)
        needs = (mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE)
        self._rne_post = not any(t in needs for t in m.sensor_type)
        self._mass = float(m.body_subtreemass[self._base])  # with any payload: the real robot
        self._force = np.zeros(6)
        # after_tick's packed numbers (``walker.sim.mujoco_kernels``' layout)
        self._tick_ints, self._tick_floats = _tick_arrays(self, robot.com_height)
        self._no_contact = int(np.flatnonzero(~self._bad_geom)[0])  # a geom that is no fall
        self._settling: _Settle | None = None  # a reset's settle running on a second thread
        self._make_views()

    # the attributes that are views of ``data``, of the model or of the tick's own arrays, and
    # the tuples of them (made again on a copy, whose data, model and arrays are new)
    _DATA_VIEWS = (
        "_joint_q", "_joint_qd", "_base_position", "_base_xmat", "_base_rotation",
        "_base_omega", "_base_angmom", "_warnings", "_qpos",
        "_foot_force", "_foot_moment", "_zmp", "_zmp_offset", "_contact_row", "_vertical",
        "_after_args", "_readings", "_state", "_yaws", "_addresses", "_contact",
    )  # fmt: skip

    def _make_views(self) -> None:
        """Views of the MjData arrays each tick reads (MuJoCo allocates them once per MjData):
        indexing them costs a fraction of reaching them through ``data`` every tick."""
        d, base = self.data, self._base
        # the joints' entries, where they are a run (else read through the index every tick)
        runs = isinstance(self._qpos_select, slice) and isinstance(self._qvel_select, slice)
        self._joint_q = d.qpos[self._qpos_select] if runs else None
        self._joint_qd = d.qvel[self._qvel_select] if runs else None
        self._base_position, self._base_omega = d.qpos[:3], d.qvel[3:6]
        self._base_xmat = d.xmat[base]
        self._base_rotation = self._base_xmat.reshape(3, 3)  # a view: the row is contiguous
        self._base_angmom = d.subtree_angmom[base]
        self._warnings = d.warning.number
        self._qpos = d.qpos  # ``qpos_view``'s (each ``data.x`` makes a new view, ~0.3 us)
        # the contacts: the bindings' list reads the data's contacts and their count at each
        # access (its ``geom`` is the contacts there are then), so one serves every tick
        self._contact = d.contact
        # views of the robot's own tick array (made again on a copy, whose array is new)
        floats = self._tick_floats
        self._foot_force = floats[k.FOOT_FORCE : k.FOOT_FORCE + 6].reshape(2, 3)
        self._foot_moment = floats[k.FOOT_MOMENT : k.FOOT_MOMENT + 6].reshape(2, 3)
        self._vertical = floats[k.VERTICAL : k.VERTICAL + 2]
        self._yaws = floats[k.YAWS : k.TRUTH_END]
        self._zmp, self._zmp_offset = (
            floats[k.ZMP : k.ZMP + 2],
            floats[k.ZMP_OFFSET : k.ZMP_OFFSET + 2],
        )
        # the kernels' arrays (the data's and the model's: a copy has its own of both, and its
        # own tick and joint arrays): where they are
        self._addresses = _data_addresses(self)
        self._after_args = (self._addresses, self._tick_ints, self._tick_floats)
        # fewer than two contacts go through this (1, 2) view, strided as MuJoCo's are
        self._contact_row = np.zeros((1, 4), dtype=np.int32)[:, ::2]
        self._state = true_state_of(floats)  # truth(): its arrays live, its floats refreshed
        self._readings = None if self._joint_q is None else _live_readings(self)

    def __deepcopy__(self, memo: dict) -> MujocoRobot:
        """A copy on its own MjData (a walk forked at a push, ``walker.runner.Walk.fork``), its
        views made on that data."""
        new = object.__new__(type(self))
        memo[id(self)] = new
        for key, value in self.__dict__.items():
            if key not in self._DATA_VIEWS:
                setattr(new, key, copy.deepcopy(value, memo))
        new._make_views()
        return new

    # -- the Robot interface ---------------------------------------------------------------------
    def reset(
        self,
        base_position: NDArray[np.float64] | None = None,
        base_quaternion_wxyz: NDArray[np.float64] | None = None,
        joint_positions: NDArray[np.float64] | None = None,
        joint_torques: NDArray[np.float64] | None = None,
        background: bool = False,
    ) -> None:
        """Stand in the given configuration (default: the model's home posture) and let the
        servos settle on it for ``SETTLE_TIME``, holding ``joint_torques`` [N m] by feed-forward
        (what standing needs: soft servos would sag to the floor without it), so the walk does
        not begin with the drop onto the floor and the servo sag. Time restarts at 0.

        ``background``: the settle's ``mj_step`` (no GIL held) runs on a second thread, and
        ``settled`` finishes the reset: nothing may read or drive the robot before it."""
        m, d = self.model, self.data
        reset_home(self.robot_model, m, d)
        if base_position is not None:
            d.qpos[:3] = base_position
        if base_quaternion_wxyz is not None:
            d.qpos[3:7] = base_quaternion_wxyz
        if joint_positions is not None:
            d.qpos[self._qpos_index] = joint_positions
        q = d.qpos[self._qpos_index].copy()
        desc = self.description
        zero = np.zeros_like(q)
        tau = zero if joint_torques is None else np.asarray(joint_torques, dtype=float)
        self.apply(JointCommand(q, zero, desc.joint_kp, desc.joint_kd, tau))
        steps = int(round(SETTLE_TIME / self.dt))
        if background:
            self._settling = _Settle(m, d, steps)
            return
        mujoco.mj_step(m, d, steps)
        self._after_settle()

    def settled(self) -> None:
        """Finish a reset whose settle runs on a second thread (``reset(background=True)``):
        wait for its physics (raising its error), read the settled state; else nothing."""
        settling = self._settling
        if settling is None:
            return
        self._settling = None
        settling.wait()
        self._after_settle()

    def _after_settle(self) -> None:
        """The reset's end, once the settle's physics is done: time 0 and the tick's readings."""
        m, d = self.model, self.data
        d.time = 0.0
        mujoco.mj_forward(m, d)
        if self._rne_post:
            mujoco.mj_rnePostConstraint(m, d)
        self._step = 0
        self._pushed = False
        self._tick_ints[k.FOOT_PUSHED] = 0
        self._failure: tuple[str, str] | None = None
        mujoco.mj_subtreeVel(m, d)
        self._zmp[:] = d.subtree_com[self._base][:2]  # kept while no foot touches the floor
        self._after_tick()  # the feet's wrenches and the ZMP; the momentum kept, as it is now
        self._zmp_offset[:] = 0.0

    def apply(self, command: JointCommand) -> None:
        """The command as the drive takes it (module doc): an ``impedance`` drive's gains,
        bias, ramp start and rate; a ``servo`` drive's references (and motors' torques) that
        give the commanded torque now, at the tick's mean target, through the model's own
        actuators."""
        c = command
        if c.q_des is self._joint_q:  # the first tick's ramp starts at the live readings'
            command = replace(c, q_des=c.q_des.copy())  # kept as sent, not as the joints move
        self.command = command  # the last one sent, for a recording (``walker.rerun_log``)
        controls_at(self._addresses, c.q_des, c.qd_des, c.kp, c.kd, c.tau_ff)

    def advance(self, pushes: PushSchedule) -> None:
        m, d, n = self.model, self.data, self.substeps
        first, end = self._step, self._step + n
        if pushes.acts_during(first, n):
            cuts = {first, end}
            for w in pushes.windows:
                cuts.update(s for s in (w.first_step, w.first_step + w.n_steps) if first < s < end)
            edges = sorted(cuts)
            for a, b in zip(edges[:-1], edges[1:], strict=True):
                self._apply_pushes(pushes, a)
                mujoco.mj_step(m, d, b - a)
            self._clear_pushes()
        else:
            mujoco.mj_step(m, d, n)
        self._step = end
        if self._rne_post:
            mujoco.mj_rnePostConstraint(m, d)
        mujoco.mj_subtreeVel(m, d)
        code = self._after_tick()
        if code != -1:
            self._failure = _failure_of(self.model, self._warnings, self._tick_floats, code)

    def sensors(self) -> SensorReadings:
        """What the sensors read now: one record of live views of the data and the tick array,
        its time set now (read it within the tick; the next ``advance`` changes it), or, where
        the joints are not a run of MuJoCo's arrays, a record of copies."""
        readings = self._readings
        if readings is not None:
            readings.__dict__["time"] = self._step * self.dt
            return readings
        return _copied_readings(self)

    def foot_forces(self) -> NDArray[np.float64]:
        """The feet's vertical forces (left, right) [N]: a live view, as ``truth``'s arrays."""
        return self._vertical

    def truth(self) -> TrueState:
        """The state the last tick's readings hold (``after_tick``: the headings of the soles'
        and the root's x axes about world z): one record, its arrays live views of the tick
        array (``packed_truth``), its headings set now. Read it within the tick."""
        state = self._state
        fields = state.__dict__
        fields["left_foot_yaw"], fields["right_foot_yaw"], fields["heading"] = self._yaws.tolist()
        return state

    def failure(self) -> tuple[str, str] | None:
        return self._failure

    @property
    def qpos(self) -> NDArray[np.float64]:
        return self.data.qpos.copy()

    @property
    def qpos_view(self) -> NDArray[np.float64]:
        """``qpos`` uncopied: MuJoCo's array, which each step changes (read it, never keep it)."""
        return self._qpos

    # -- internals -------------------------------------------------------------------------------
    def _clear_pushes(self) -> None:
        if self._pushed:
            self.data.xfrc_applied[:] = 0.0
            self._pushed = False
            self._tick_ints[k.FOOT_PUSHED] = 0

    def _apply_pushes(self, pushes: PushSchedule, step: int) -> None:
        """The pushes acting at physics step ``step`` as body wrenches (cleared first)."""
        d = self.data
        self._clear_pushes()
        for w in pushes.active(step):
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
            if body in self._foot_body_ids:
                self._tick_ints[k.FOOT_PUSHED] = 1

    def _after_tick(self) -> int:
        """The feet's wrenches (the force/torque sensors' readings, moved to the sole points),
        the ZMP of their sum, the momentum's ZMP offset (-Ldot_y, Ldot_x) / (m g) and what
        ended the tick (``walker.sim.mujoco_kernels.after_tick_at`` on the data's table: its
        code)."""
        geoms = self._contact.geom
        if geoms.shape[0] < 2:  # numpy calls this view contiguous: copied to a strided one
            row = self._contact_row
            row[0] = geoms[0] if geoms.shape[0] else self._no_contact
            geoms = row
        return after_tick_at(*self._after_args, geoms)


class _Settle:
    """``mujoco.mj_step(model, data, steps)`` on a second thread (it releases the GIL)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> None:
        self._error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._run, args=(model, data, steps), name="walker-settle", daemon=True
        )
        self._thread.start()

    def _run(self, model: mujoco.MjModel, data: mujoco.MjData, steps: int) -> None:
        try:
            mujoco.mj_step(model, data, steps)
        except BaseException as exc:  # raised by ``wait``, on the caller's thread
            self._error = exc

    def wait(self) -> None:
        """Until the steps are done; their error, if any, raised here."""
        self._thread.join()
        if self._error is not None:
            raise self._error


def _tick_arrays(robot: MujocoRobot, com_height: float) -> tuple[NDArray, NDArray]:
    """``after_tick``'s int and float arrays for ``robot`` (its bodies, sites and geom marks;
    the tick's constants, ``com_height`` [m] the model's COM height at home)."""
    ints = np.zeros(k.BAD_GEOMS + robot.model.ngeom, dtype=np.intp)
    ints[: k.FOOT_PUSHED] = (
        robot._base, robot._left_body, robot._right_body, robot._left_sole, robot._right_sole
    )  # fmt: skip
    ints[k.BAD_GEOMS :] = robot._bad_geom
    floats = np.zeros(k.TICK_FLOATS)
    floats[k.PERIOD] = robot.substeps * robot.dt
    floats[k.WEIGHT] = robot._mass * GRAVITY
    floats[k.MIN_BASE_HEIGHT] = MIN_BASE_HEIGHT * com_height
    floats[k.HALF_TICK] = 0.5 * robot.control_dt
    return ints, floats


def _data_addresses(robot: MujocoRobot) -> NDArray[np.int64]:
    """``after_tick_at``'s and ``controls_at``'s table (``mujoco_kernels.ADDRESSES``) of
    ``robot``: the addresses of the data's and the model's arrays they read and write, of the
    robot's joint tables and tick floats, and their sizes.

    Raises:
        ValueError: an array is not laid out as the kernels read it (C order, float64 but the
            joints' int table; the warnings as (lastinfo, number) int32 pairs).
    """
    d, m = robot.data, robot.model
    read = (
        d.subtree_com, d.subtree_linvel, d.cfrc_ext, d.xfrc_applied, d.xipos, d.xpos, d.xmat,
        d.site_xpos, d.site_xmat, robot._base_angmom, d.qpos, d.qvel,
    )  # fmt: skip
    written = (
        d.ctrl, d.act, m.actuator_gainprm, m.actuator_biasprm, robot._joint_ints,
        robot._joint_floats, robot._tick_floats,
    )  # fmt: skip
    warning = d.warning
    pairs = (warning.lastinfo.strides, warning.number.strides) == ((8,), (8,)) and address_of(
        warning.number
    ) == address_of(warning.lastinfo) + 4
    floats = (*read, *written[:4], *written[5:])
    laid_out = all(a.dtype == np.float64 and a.flags.c_contiguous for a in floats)
    ints = robot._joint_ints
    if not (pairs and laid_out and ints.dtype == np.int64 and ints.flags.c_contiguous):
        raise ValueError("the robot's arrays are not laid out as its kernels read them")
    out = np.zeros(k.ADDRESSES, dtype=np.int64)
    out[: k.WARNING] = [address_of(a) for a in read]
    out[k.WARNING] = address_of(warning.lastinfo)
    out[k.NBODY : k.CTRL_AT] = (m.nbody, m.nsite, m.nq, m.nv, warning.number.size)
    out[k.CTRL_AT : k.NU] = [address_of(a) for a in written]
    gains, biases = m.actuator_gainprm.shape[1], m.actuator_biasprm.shape[1]
    out[k.NU :] = (m.nu, m.na, gains, biases, ints.shape[0], robot._impedance)
    return out


def _copied_readings(robot: MujocoRobot) -> SensorReadings:
    """``robot``'s sensor readings as copies (its joints not a run: fancy indexing copies)."""
    d = robot.data
    return frozen_from(  # every field: without the frozen dataclass's __setattr__s
        SensorReadings,
        {
            "time": robot._step * robot.dt,
            "joint_positions": d.qpos[robot._qpos_select],
            "joint_velocities": d.qvel[robot._qvel_select],
            "base_position": robot._base_position.copy(),
            "base_orientation": robot._base_rotation.copy(),
            "base_angular_velocity": robot._base_omega.copy(),
            "foot_force": robot._foot_force.copy(),
            "foot_moment": robot._foot_moment.copy(),
        },
    )


def _live_readings(robot: MujocoRobot) -> SensorReadings:
    """``robot``'s sensor readings as views of its data and tick array (its joints a run)."""
    return frozen_from(  # every field: without the frozen dataclass's __setattr__s
        SensorReadings,
        {
            "time": 0.0,
            "joint_positions": robot._joint_q,
            "joint_velocities": robot._joint_qd,
            "base_position": robot._base_position,
            "base_orientation": robot._base_rotation,
            "base_angular_velocity": robot._base_omega,
            "foot_force": robot._foot_force,
            "foot_moment": robot._foot_moment,
        },
    )


def _failure_of(
    model: mujoco.MjModel, warnings: NDArray[np.int32], floats: NDArray[np.float64], code: int
) -> tuple[str, str]:
    """(status, reason) of ``after_tick``'s ``code`` (not -1), from the model's geom names,
    MuJoCo's warning counts and the tick's floats (the base's least height)."""
    if code == -3:
        return ("diverged", "the MuJoCo state is not finite")
    if code == -2:
        which = [mujoco.mjtWarning(i).name for i in np.flatnonzero(warnings)]
        return ("diverged", "MuJoCo warning " + ", ".join(which))
    if code >= 0:
        return ("fell", f"{model.geom(code).name or f'geom {code}'} touched the floor")
    return ("fell", f"the base dropped below {floats[k.MIN_BASE_HEIGHT]:g} m")


def _as_slice(index: NDArray[np.intp]) -> slice | NDArray[np.intp]:
    """``index`` as the equivalent slice when it is a run of consecutive integers."""
    first = int(index[0]) if index.size else 0
    if index.size and np.array_equal(index, np.arange(first, first + index.size)):
        return slice(first, first + index.size)
    return index


def _joint_tables(
    m: mujoco.MjModel, robot, joints: list[int], actuators: NDArray[np.intp], description
):
    """The kernels' (joints, ``JOINT_INTS``) int and (joints, ``JOINT_FLOATS``) float rows of
    the joints ``joints`` (model ids, command order) and their ``actuators``: their qpos and
    qvel addresses, actuator, activation address, whether a motor drives it; the servo's gains,
    gear and control range (``ServoActuators``), the joint's range, and the last gains written
    (NaN: none yet, unequal to any command)."""
    servo = ServoActuators.of(robot)
    ints = np.zeros((len(joints), k.JOINT_INTS), dtype=np.intp)
    ints[:, k.QPOS], ints[:, k.QVEL] = m.jnt_qposadr[joints], m.jnt_dofadr[joints]
    ints[:, k.ACTUATOR], ints[:, k.ACT] = actuators, m.actuator_actadr[actuators]
    ints[:, k.IS_MOTOR] = servo.is_motor
    floats = np.full((len(joints), k.JOINT_FLOATS), np.nan)
    floats[:, k.SERVO_KP], floats[:, k.SERVO_KV], floats[:, k.GEAR] = servo.kp, servo.kv, servo.gear
    floats[:, k.CTRL_LOWER], floats[:, k.CTRL_UPPER] = servo.lower, servo.upper
    floats[:, k.LOWER], floats[:, k.UPPER] = description.joint_lower, description.joint_upper
    return ints, floats
