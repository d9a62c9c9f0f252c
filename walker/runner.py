"""The closed loop: scenario -> controller -> backend -> measurements -> controller, logged."""

from __future__ import annotations

import copy
import math
import time as _time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from walker.control import Measurement, SupportPolygon, WalkingController, foot_corners
from walker.errors import BackendUnavailableError
from walker.interfaces import PushSchedule, TrueState, frozen_from
from walker.planning import LEFT
from walker.scenario import Push, Scenario
from walker.sim import LipmBackend, bounded_gaussian
from walker.walk_log import PLANAR_SLOT, Landing, WalkLog, fill_measured, record_tick
from walker.walk_summary import Outcome, walk_summary

__all__ = [
    "BACKENDS",
    "RECOVERY_DCM_M",
    "RECOVERY_STEPS",
    "RunResult",
    "Walk",
    "make_backend",
    "make_full_body",
    "run",
]

BACKENDS = ("lipm", "mujoco")
# A pushed walk has recovered once its true DCM has stayed this close to the reference in both
# planes for this many step durations in a row (``Walk.run_until_recovered``).
RECOVERY_DCM_M = 0.015
RECOVERY_STEPS = 1


@dataclass
class RunResult:
    """A finished run: the summary (JSON-ready) and the logged arrays."""

    summary: dict
    log: dict[str, NDArray] = field(repr=False)

    @property
    def fell(self) -> bool:
        return bool(self.summary["fell"])

    @property
    def status(self) -> str:
        return str(self.summary["status"])


def make_backend(name: str, scenario: Scenario, settle_later: bool = False):
    """The backend ``name`` for ``scenario``; ``settle_later`` is ``make_full_body``'s."""
    if name == "lipm":
        return LipmBackend(scenario)
    if name == "mujoco":
        return make_full_body(scenario, settle_later)
    raise BackendUnavailableError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


def make_full_body(scenario: Scenario, settle_later: bool = False):
    """The robot in MuJoCo driven by the stabilizer, standing in the plan's initial stance.

    Args:
        scenario: the experiment.
        settle_later: the stance's settle runs on a second thread: the backend's ``settled``
            must come before anything else reads or steps it.
    """
    from walker.jit_warm import warm_kernels

    warm_kernels()  # a cold kernel cache is compiled on all cores, before the first call
    from walker.fullbody.backend import FullBodyBackend
    from walker.fullbody.stabilizer import Stabilizer
    from walker.kinematics.whole_body import CommandKinematics
    from walker.sim.mujoco_backend import MujocoRobot

    robot = MujocoRobot(scenario)
    plan = scenario.footstep_plan()
    stabilizer = Stabilizer(
        robot.description,
        CommandKinematics(scenario.robot_model),
        scenario.controller.control_dt,
        heading_tracking=plan.turns,
    )
    feet = (np.append(plan.initial_left, 0.0), np.append(plan.initial_right, 0.0))
    return FullBodyBackend(robot, stabilizer, *feet, settle_later=settle_later)


class Walk:
    """A run in progress: the backend, the controller, the pushes, the noise and the log so far.

    ``run(scenario)`` is ``Walk(scenario).finish()``. A push search forks a walk at the push
    instead of simulating the walk up to it again for every force: ``run_until(push time)`` once,
    then ``fork(pushes)`` per force, which continues a deep copy of everything the walk holds.
    A fork continues exactly as a run from t = 0 with those pushes would: nothing a push has not
    reached yet depends on it (the controller, estimator and planner never read the pushes; the
    measurement noise is drawn up front, for the whole run, from the scenario's seed), and the
    copy carries the whole simulator state (the MuJoCo model and data, the Pinocchio IK's warm
    start and buffers, the Kalman filters, the log buffers and the loop's own counters).
    """

    def __init__(self, scenario: Scenario, backend: str = "lipm", seed: int | None = None) -> None:
        """A walk at t = 0 (the robot standing in the plan's initial stance).

        Args:
            scenario: the experiment (see walker.scenario.load_scenario).
            backend: "lipm" (reduced model) or "mujoco" (full body).
            seed: overrides ``scenario.simulation.seed`` (measurement noise).
        """
        if seed is not None:
            scenario = scenario.with_seed(seed)
        self.scenario = scenario
        self.backend = backend
        self._sim, self._ctrl, controller_s = _backend_and_controller(backend, scenario)
        ctrl = self._ctrl
        wall0 = _time.perf_counter()
        self._pushes = PushSchedule(scenario.pushes, scenario.simulation.dt)
        n = ctrl.max_ticks  # step timing can make the walk longer (n_ticks: as it stands)
        self._n = n
        rng = np.random.default_rng(scenario.simulation.seed)
        # the whole run's noise, drawn now: a fork needs no generator state
        self._noise = bounded_gaussian(rng, (n, 2, 2), scenario.noise.std, scenario.noise.bound)
        qpos = getattr(self._sim, "qpos", None)  # full body: logged at every tick (for video)
        self._log = WalkLog(n, ctrl.dt, None if qpos is None else qpos.size)
        self._substeps = int(round(scenario.controller.control_dt / scenario.simulation.dt))
        self._status, self._reason, self._fail_time = "ok", "", None
        self._demand_left_time = None
        self._landings: list[Landing] = []
        self._prev_swing = 0
        self._landed_step = 0
        self._tick = 0  # control ticks done
        self._over = False  # fallen, diverged, or the walk has no ticks left
        # measure() only reads the state, so the measurement after one step is the next tick's
        self._true = self._sim.measure()
        # [s] spent on this walk outside make_backend: the controller, the preview and this
        self._wall = controller_s + _time.perf_counter() - wall0

    @property
    def time(self) -> float:
        """Simulated time so far [s]."""
        return self._tick * self._ctrl.dt

    @property
    def over(self) -> bool:
        """Whether the walk has ended (fallen, diverged, or every tick simulated)."""
        return self._over

    def run_until(self, time: float) -> None:
        """Simulate every control period that ends by ``time`` [s] (counted in whole physics
        steps, as pushes are), or until the walk ends: a push starting at ``time`` or later can
        still be added by ``fork``."""
        first_step = int(round(time / self.scenario.simulation.dt))
        self._advance(min(first_step // self._substeps, self._n))

    def run_until_recovered(
        self,
        after: float,
        tolerance: float = RECOVERY_DCM_M,
        steps: int = RECOVERY_STEPS,
    ) -> float | None:
        """Simulate until the walk has recovered from what happened before ``after`` [s]: for
        ``steps`` step durations in a row after it, the true DCM stayed within ``tolerance``
        [m] of its reference in both planes. Returns the time it had [s] (the first such
        window's end: each tick past the tolerance moves the earliest one to a full span after
        it), or None if the walk ended first (fell, diverged, or every tick simulated;
        ``finish`` tells).

        ``steps`` = 1 spans a whole step with its double support. A push search stops a pushed
        walk here: back on its plan to within the tolerance, it is walking as it does unpushed
        (the unpushed ``ten_steps`` stays within 7.7 mm sagittal, 4.3 mm sideways), and the rest
        is that walk. On the full body (pushes about the thresholds of the default map's cells,
        all three feedback ablations, run to the end) no walk that falls is within the tolerance
        at any tick after the push (its DCM error stays above 24 mm in norm), so one step is as
        safe as two there, and the default map is the same with one step as with two (every
        cell's force and simulations).
        """
        span = steps * self._ctrl.planner.ticks_per_phase
        start = max(self._tick, int(math.ceil(after / self._ctrl.dt - 1e-9)))
        dcm, ref = PLANAR_SLOT["dcm_true"], PLANAR_SLOT["dcm_reference"]
        checked, end = start, start + span  # ticks [start, checked) seen; the earliest end
        while True:
            self._advance(end)
            if self._over or self._tick < end:
                return None
            rows = self._log.planar[checked:end]
            bad = np.flatnonzero(np.max(np.abs(rows[:, dcm] - rows[:, ref]), axis=1) > tolerance)
            checked = end
            if bad.size == 0:
                return end * self._ctrl.dt
            end = end - rows.shape[0] + int(bad[-1]) + 1 + span

    def fork(self, pushes: tuple[Push, ...]) -> Walk:
        """A copy of this walk with ``pushes`` added to the scenario's, to continue from here.

        Raises:
            ValueError: a push would start before the walk's current time (it has passed).
        """
        self._check_not_passed(pushes)
        walk = copy.deepcopy(self)
        walk.add_pushes(pushes)
        return walk

    def add_pushes(self, pushes: tuple[Push, ...]) -> None:
        """Add ``pushes`` to this walk's scenario, from here on (a live push: ``walker view``).

        The walk then continues as a run of the scenario with them from t = 0 would, for the
        reason ``fork`` gives: a push starting at the next physics step or later has reached
        nothing yet.

        Raises:
            ValueError: a push would start before the walk's current time (it has passed).
        """
        self._check_not_passed(pushes)
        self.scenario = replace(self.scenario, pushes=(*self.scenario.pushes, *pushes))
        self._pushes = PushSchedule(self.scenario.pushes, self.scenario.simulation.dt)

    def _check_not_passed(self, pushes: tuple[Push, ...]) -> None:
        dt = self.scenario.simulation.dt
        now = self._tick * self._substeps  # the next physics step
        for p in pushes:
            if int(round(p.time / dt)) < now:
                raise ValueError(
                    f"a push at t = {p.time:g} s cannot be added to a walk already at "
                    f"t = {now * dt:g} s"
                )

    def step(self) -> None:
        """Simulate the next control tick, unless the walk is over (a live view's pace)."""
        self._advance(self._tick + 1)

    @property
    def tick(self) -> int:
        """Control ticks simulated so far."""
        return self._tick

    @property
    def simulator(self):
        """The backend this walk drives, to read (a view draws it), never to step."""
        return self._sim

    def snapshot(self) -> dict[str, NDArray]:
        """What the last simulated tick logged (each planar signal a (2,) array, the feet,
        the push force) and the footsteps as planned and as adjusted so far: a live view's
        markers. Empty before the first tick."""
        if self._tick == 0:
            return {}
        return self._log.snapshot(self._tick - 1, self._ctrl, len(self._landings))

    @property
    def status(self) -> tuple[str, str]:
        """(status, reason) so far: "ok" until the robot falls or the simulation diverges."""
        return self._status, self._reason

    def _advance(self, stop: int) -> None:
        """Run control ticks up to (not including) ``stop``, unless the walk ends first."""
        if self._over or self._tick >= stop:
            return
        wall0 = _time.perf_counter()
        # Locals for the loop; views made here, not kept: a deep copy of the walk holds none.
        sim, ctrl, pushes, noise = self._sim, self._ctrl, self._pushes, self._noise
        planar, poses = self._log.planar, self._log.poses
        # the phase, heading reference, swing side, walking state and demand flag buffers
        *scalar_logs, push_log, qpos_log = self._log.tick_buffers()
        slot = PLANAR_SLOT
        com_rows, dcm_rows = planar[:, slot["com_measured"]], planar[:, slot["dcm_measured"]]
        measured, record, packed = _tick_recorders(self.backend, sim)
        filled = False  # whether this tick's measured rows are written
        buffers = (planar, poses, qpos_log, *scalar_logs)
        substeps, omega = self._substeps, ctrl.omega
        prev_swing, landed_step = self._prev_swing, self._landed_step
        demand_left_time = self._demand_left_time
        step, measure, failed = sim.step, sim.measure, sim.failure
        expected_offset, foot_forces = sim.expected_zmp_offset, sim.foot_forces
        # the state the next tick measures; a packed backend's record is live, one for every
        # tick (a fork's backend is a copy: its own), measured again only for its headings (at
        # a landing, at the end), its block what the compiled log reads
        true = self._true if packed is None else measure()
        # the simulator's own configuration (a view, read after each step) if it lends one;
        # none logged: an empty one
        qpos_now = getattr(sim, "qpos_view", None) if qpos_log.shape[1] else np.empty(0)
        if packed is not None:  # the buffers, the state and the configuration: where they are
            from walker.runner_kernels import log_table

            table = log_table(*buffers[:3], noise, *buffers[3:], true.com.base, qpos_now)
        tick, schedule = self._tick, ctrl.schedule  # its n_ticks: the walk's as timed now
        while tick < stop:
            if tick == schedule.n_ticks:  # the walk's steps were shortened: it is over already
                self._over = True
                break
            # the true and measured COM and DCM, into the log's rows (the last tick's packed
            # record wrote them, on the full body); the controller is handed those rows
            if not filled:
                measured(planar, tick, true.com, true.com_velocity, true.zmp_offset, omega, noise)
            meas = frozen_from(Measurement, {
                "com": com_rows[tick], "dcm": dcm_rows[tick], "zmp": true.zmp,
                "zmp_offset": true.zmp_offset, "zmp_offset_expected": expected_offset(),
                "foot_force": foot_forces(),
            })  # fmt: skip
            cmd = ctrl.update(tick, meas)
            swing, outside = cmd.swing_side, cmd.demand_outside_support
            if outside and demand_left_time is None:
                demand_left_time = cmd.time
            if pushes.acts_during(tick * substeps, substeps):  # else zero, as preallocated
                push_log[tick] = _mean_push(pushes, tick * substeps, substeps)
            step(cmd, pushes)
            if packed is not None:  # the controller's block: its command's arrays' base
                packed(
                    table, tick, cmd.zmp_reference.base, cmd.dcm_preview, cmd.phase,
                    cmd.heading, swing, cmd.walking_state, outside, omega,
                )  # fmt: skip
                filled = True
            else:
                true = measure()
                qpos = sim.qpos if qpos_now is None else qpos_now
                _record_fields(record, buffers, tick, cmd, true, qpos)
            if prev_swing != 0 and swing != prev_swing:  # the swing foot has just landed
                self._record_landing(
                    landed_step, cmd.time, prev_swing, true if packed is None else measure()
                )
                landed_step += 1
            prev_swing = swing
            tick += 1
            failure = failed()
            if failure is not None:
                self._status, self._reason, self._fail_time = (*failure, tick * ctrl.dt)
                self._over = True
                break
        self._over = self._over or tick >= self._n
        self._tick, self._true, self._prev_swing, self._landed_step, self._demand_left_time = (
            tick, true if packed is None else measure(), prev_swing, landed_step,
            demand_left_time,
        )  # fmt: skip
        self._wall += _time.perf_counter() - wall0

    def _record_landing(self, step: int, time: float, side: int, after: TrueState) -> None:
        """Log where the swing foot of ``side`` has just landed: the 0-based ``step``'s
        landing, at ``time`` [s], against the plan as it stands."""
        footsteps = self._ctrl.footsteps
        foot = after.left_foot if side == LEFT else after.right_foot
        yaw = after.left_foot_yaw if side == LEFT else after.right_foot_yaw
        planned_yaw = float(footsteps.landing_yaws[step])
        self._landings.append(
            (step + 1, time, footsteps.landings[step].copy(), foot[:2].copy(), planned_yaw, yaw)
        )

    def finish(self) -> RunResult:
        """Simulate the rest of the walk and return its summary and log (the walk is over)."""
        self._advance(self._n)
        self._over = True
        wall0 = _time.perf_counter()
        status, reason, fail_time = self._status, self._reason, self._fail_time
        if status == "ok" and not self._capturable_at_end():
            status, reason = "fell", "the DCM is outside the final support polygon at the end"
            fail_time = self._tick * self._ctrl.dt
        wall = self._wall + _time.perf_counter() - wall0
        outcome = Outcome(status, reason, fail_time, self._demand_left_time, self._tick, wall)
        scenario, ctrl, pushes, landings = self.scenario, self._ctrl, self._pushes, self._landings
        log = self._log.finished(
            self._tick,
            ctrl,
            landings,
            pushes,
            touchdowns=scenario.controller.touchdown_force > 0,
            retimings=scenario.step_adjustment.timing,
        )
        summary = walk_summary(scenario, self.backend, ctrl, pushes, log, landings, outcome)
        return RunResult(summary, log)

    def _capturable_at_end(self) -> bool:
        """Standing at the end: whether the final double support can capture the DCM (the
        soles where they are, turned as planned: a real one is within a few degrees)."""
        ctrl, final = self._ctrl, self._true  # the state after the last step
        end = ctrl.footsteps.phases - 1
        sole = (self.scenario.robot.foot_length, self.scenario.robot.foot_width)
        feet = np.vstack([
            foot_corners(final.left_foot[:2], *sole, ctrl.footsteps.yaw_at_phase_start(end, LEFT)),
            foot_corners(final.right_foot[:2], *sole, ctrl.footsteps.yaw_at_phase_start(end, -LEFT)),
        ])  # fmt: skip
        dcm_end = final.com + final.com_velocity / ctrl.omega
        return SupportPolygon.from_points(feet).contains(dcm_end)


def _backend_and_controller(
    backend: str, scenario: Scenario
) -> tuple[object, WalkingController, float]:
    """``make_backend(backend, scenario)`` and the walk's ``WalkingController`` (compiled where
    the backend loads numba anyway, the full body; NumPy for a LIPM walk) with its momentum
    preview set, and the seconds the controller and the preview took.

    The full body's stance settles on a second thread (its one ``mj_step`` call holds no GIL)
    while this one builds the controller and computes the preview, and is waited for before
    this returns, or raises. The settle shares nothing with either, so each is what it would be
    alone, to the bit."""
    sim = make_backend(backend, scenario, settle_later=backend == "mujoco")
    settled = getattr(sim, "settled", None)  # the full body's; a LIPM settles nothing
    t0 = _time.perf_counter()
    try:
        ctrl = WalkingController(scenario, compiled=backend != "lipm")
        if scenario.controller.momentum_preview > 0.0:
            offsets = sim.predicted_zmp_offsets(ctrl.nominal_plan)
            if offsets is not None:  # the full body's; a LIPM has none
                ctrl.set_momentum_preview(offsets)
    finally:  # no settle left running, not even behind the controller's error
        if settled is not None:
            settled()
    return sim, ctrl, _time.perf_counter() - t0


def _mean_push(pushes: PushSchedule, first: int, substeps: int) -> NDArray[np.float64]:
    """The mean push force [N] (3,) over the ``substeps`` physics steps from ``first``."""
    return np.mean([pushes.force_at(first + i) for i in range(substeps)], axis=0)


def _record_fields(record, buffers, tick: int, cmd, after: TrueState, qpos) -> None:
    """``record`` (``walker.walk_log.record_tick``) of tick ``tick``: the command's planar
    signals (``COMMAND_PLANAR`` order: the step reads them, never writes them) and the state
    after the step; and the command's phase, heading, swing side, walking state and demand
    flag. ``buffers``: the log's planar, poses and configuration buffers, then those five's."""
    planar, poses, qpos_log, phase, heading, swing, state, outside = buffers
    phase[tick] = cmd.phase
    heading[tick] = cmd.heading
    swing[tick] = cmd.swing_side
    state[tick] = cmd.walking_state
    outside[tick] = cmd.demand_outside_support
    record(
        planar, poses, qpos_log, tick, cmd.zmp_reference, cmd.zmp_demand, cmd.zmp_desired,
        cmd.com_reference, cmd.dcm_reference, cmd.com_estimate, cmd.dcm_estimate,
        cmd.com_desired, cmd.dcm_preview, after.zmp, after.left_foot, after.right_foot,
        after.left_foot_yaw, after.right_foot_yaw, after.heading, qpos,
    )  # fmt: skip


def _tick_recorders(backend: str, sim):
    """``walker.walk_log``'s ``fill_measured`` and ``record_tick`` as ``backend``'s loop runs
    them, and the one compiled call that does both on a packed state (or None). A backend whose
    true state is packed (``packed_truth``: the MuJoCo robot's; the full body's controller is
    compiled, its command's arrays views of one block) and that lends its configuration
    (``qpos_view``) logs each tick with ``runner_kernels.record_at``, which fills the next
    tick's measured rows too: ``fill_measured`` is left for a run of ticks' first (the same
    floats). A lipm walk (which does not load numba) and any other backend run the two plain
    functions."""
    if (
        backend != "lipm"
        and getattr(sim, "packed_truth", False)
        and getattr(sim, "qpos_view", None) is not None
    ):
        from walker import runner_kernels

        return fill_measured, None, runner_kernels.record_at
    return fill_measured, record_tick, None


def run(scenario: Scenario, backend: str = "lipm", seed: int | None = None) -> RunResult:
    """Run ``scenario`` on ``backend`` and return the summary and log.

    Args:
        scenario: the experiment (see walker.scenario.load_scenario).
        backend: "lipm" (reduced model) or "mujoco" (full body).
        seed: overrides ``scenario.simulation.seed`` (measurement noise).
    """
    return Walk(scenario, backend, seed).finish()
