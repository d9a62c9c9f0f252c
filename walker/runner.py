"""The closed loop: scenario -> controller -> backend -> measurements -> controller, logged."""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from walker.control import Measurement, SupportPolygon, WalkingController, foot_corners
from walker.errors import BackendUnavailableError
from walker.planning import LEFT
from walker.planning.footsteps import wrap_angle
from walker.scenario import Scenario
from walker.sim import LipmBackend, PushSchedule, bounded_gaussian
from walker.versions import versions

__all__ = ["RunResult", "run", "BACKENDS", "make_backend", "make_full_body"]

BACKENDS = ("lipm", "mujoco")

_LOG_PLANAR = (
    "zmp_reference", "zmp_demand", "zmp_desired", "zmp_measured",
    "com_reference", "dcm_reference", "com_true", "dcm_true",
    "com_measured", "dcm_measured", "com_estimate", "dcm_estimate", "com_command", "zmp_offset",
)  # fmt: skip
_NAN2 = np.full(2, np.nan)  # the zmp_measured slot, filled after the step
_NAN2.setflags(write=False)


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


def make_backend(name: str, scenario: Scenario):
    if name == "lipm":
        return LipmBackend(scenario)
    if name == "mujoco":
        return make_full_body(scenario)
    raise BackendUnavailableError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


def make_full_body(scenario: Scenario):
    """The MuJoCo biped driven by the stabilizer, standing in the plan's initial stance."""
    # imports mujoco and pinocchio
    from walker.fullbody import FullBodyBackend, Stabilizer
    from walker.kinematics.whole_body import CommandKinematics
    from walker.sim.mujoco_backend import ROBOT, MujocoRobot

    robot = MujocoRobot(scenario)
    plan = scenario.footstep_plan()
    stabilizer = Stabilizer(
        robot.description,
        CommandKinematics(ROBOT),
        scenario.controller.control_dt,
        heading_tracking=plan.turns,
    )
    return FullBodyBackend(
        robot, stabilizer, np.append(plan.initial_left, 0.0), np.append(plan.initial_right, 0.0)
    )


def _rms(x: NDArray) -> dict[str, float]:
    r = np.sqrt(np.mean(x**2, axis=0)) if x.size else np.zeros(2)
    return {"x": float(r[0]), "y": float(r[1])}


def run(scenario: Scenario, backend: str = "lipm", seed: int | None = None) -> RunResult:
    """Run ``scenario`` on ``backend`` and return the summary and log.

    Args:
        scenario: the experiment (see walker.scenario.load_scenario).
        backend: "lipm" (reduced model) or "mujoco" (full body).
        seed: overrides ``scenario.simulation.seed`` (measurement noise).
    """
    if seed is not None:
        scenario = scenario.with_seed(seed)
    sim = make_backend(backend, scenario)
    wall0 = _time.perf_counter()
    ctrl = WalkingController(scenario)
    pushes = PushSchedule(scenario.pushes, scenario.simulation.dt)
    n = ctrl.max_ticks  # step timing can make the walk longer (n_ticks is the walk as it stands)
    rng = np.random.default_rng(scenario.simulation.seed)
    noise = bounded_gaussian(rng, (n, 2, 2), scenario.noise.std, scenario.noise.bound)
    omega = ctrl.omega
    # The planar logs share one (tick, key, plane) buffer, filled with one assignment per tick
    # and split into the named arrays at the end.
    planar = np.full((n, len(_LOG_PLANAR), 2), np.nan)
    log: dict[str, NDArray] = dict.fromkeys(_LOG_PLANAR)  # type: ignore[arg-type]
    log["time"] = np.arange(n) * ctrl.dt
    log["phase"] = np.zeros(n, dtype=np.int64)
    log["swing_side"] = np.zeros(n, dtype=np.int64)
    log["left_foot"] = np.full((n, 3), np.nan)
    log["right_foot"] = np.full((n, 3), np.nan)
    # headings [rad]: each sole's and the base's (measured; the plan's on lipm), and the plan's
    log["left_foot_yaw"] = np.full(n, np.nan)
    log["right_foot_yaw"] = np.full(n, np.nan)
    log["heading"] = np.full(n, np.nan)
    log["heading_reference"] = np.full(n, np.nan)
    log["demand_outside_support"] = np.zeros(n, dtype=bool)
    log["push_force"] = np.zeros((n, 3))
    substeps = int(round(scenario.controller.control_dt / scenario.simulation.dt))
    qpos = getattr(sim, "qpos", None)
    if qpos is not None:  # full body: the configuration at every tick (for video)
        log["qpos"] = np.full((n, qpos.size), np.nan)
    status, reason, fail_time = "ok", "", None
    demand_left_time = None
    landings = []  # (step, time, planned, landed, planned yaw, landed yaw)
    prev_swing = 0
    landed_step = 0
    ticks_done = 0
    phase_log, swing_log = log["phase"], log["swing_side"]
    outside_log, push_log = log["demand_outside_support"], log["push_force"]
    zmp_measured = planar[:, _LOG_PLANAR.index("zmp_measured")]
    left_log, right_log, qpos_log = log["left_foot"], log["right_foot"], log.get("qpos")
    yaw_logs = (log["left_foot_yaw"], log["right_foot_yaw"], log["heading"])
    heading_reference_log = log["heading_reference"]
    # measure() only reads the state, so the measurement after one step is the next tick's
    true = sim.measure()
    for tick in range(n):
        if tick == ctrl.n_ticks:  # the walk's steps were shortened: it is over already
            break
        dcm_true = true.com + true.com_velocity / omega  # the DCM as the controller defines it
        meas = Measurement(
            true.com + noise[tick, 0], dcm_true + noise[tick, 1], true.zmp, true.zmp_offset
        )
        cmd = ctrl.update(tick, meas)
        planar[tick] = (
            cmd.zmp_reference, cmd.zmp_demand, cmd.zmp_desired, _NAN2, cmd.com_reference,
            cmd.dcm_reference, true.com, dcm_true, meas.com, meas.dcm, cmd.com_estimate,
            cmd.dcm_estimate, cmd.com_desired, true.zmp_offset,
        )  # _LOG_PLANAR order; zmp_measured is filled after the step  # fmt: skip
        phase_log[tick] = cmd.phase
        heading_reference_log[tick] = cmd.heading
        swing_log[tick] = cmd.swing_side
        outside_log[tick] = cmd.demand_outside_support
        if cmd.demand_outside_support and demand_left_time is None:
            demand_left_time = cmd.time
        first = tick * substeps
        if pushes.acts_during(first, substeps):  # else the mean force is zero, as preallocated
            push_log[tick] = np.mean([pushes.force_at(first + i) for i in range(substeps)], axis=0)
        sim.step(cmd, pushes)
        after = sim.measure()
        zmp_measured[tick] = after.zmp
        left_log[tick] = after.left_foot
        right_log[tick] = after.right_foot
        yaw_logs[0][tick] = after.left_foot_yaw
        yaw_logs[1][tick] = after.right_foot_yaw
        yaw_logs[2][tick] = after.heading
        if qpos_log is not None:
            qpos_log[tick] = sim.qpos
        if prev_swing != 0 and cmd.swing_side != prev_swing:  # the swing foot has just landed
            planned = ctrl.footsteps.landings[landed_step]
            foot = after.left_foot if prev_swing == LEFT else after.right_foot
            yaw = after.left_foot_yaw if prev_swing == LEFT else after.right_foot_yaw
            planned_yaw = float(ctrl.footsteps.landing_yaws[landed_step])
            landings.append(
                (landed_step + 1, cmd.time, planned.copy(), foot[:2].copy(), planned_yaw, yaw)
            )
            landed_step += 1
        true = after
        prev_swing = cmd.swing_side
        ticks_done = tick + 1
        failure = sim.failure()
        if failure is not None:
            status, reason = failure
            fail_time = (tick + 1) * ctrl.dt
            break
    if status == "ok":
        # Standing at the end: the DCM must be capturable by the final double support.
        final = true  # the state after the last step
        # the soles where they are, turned as planned (a real one is within a few degrees)
        end = ctrl.footsteps.phases - 1
        sole = (scenario.robot.foot_length, scenario.robot.foot_width)
        feet = np.vstack([
            foot_corners(final.left_foot[:2], *sole, ctrl.footsteps.yaw_at_phase_start(end, LEFT)),
            foot_corners(final.right_foot[:2], *sole, ctrl.footsteps.yaw_at_phase_start(end, -LEFT)),
        ])  # fmt: skip
        dcm_end = final.com + final.com_velocity / omega
        if not SupportPolygon.from_points(feet).contains(dcm_end):
            status, reason = "fell", "the DCM is outside the final support polygon at the end"
            fail_time = ticks_done * ctrl.dt
    wall = _time.perf_counter() - wall0
    sim_time = ticks_done * ctrl.dt
    done = slice(0, ticks_done)
    for key in list(log):
        if key in _LOG_PLANAR:
            log[key] = np.ascontiguousarray(planar[done, _LOG_PLANAR.index(key)])
        else:
            log[key] = log[key][done]
    for key in ("left_foot_yaw", "right_foot_yaw", "heading"):  # continuous across +-pi
        log[key] = np.unwrap(log[key]) if log[key].size else log[key]
    log["footsteps_planned"] = ctrl.nominal_footsteps.landings.copy()
    log["footsteps_final"] = ctrl.footsteps.landings.copy()
    log["footsteps_landed"] = np.array([lnd[3] for lnd in landings]).reshape(-1, 2)
    log["footsteps_planned_yaw"] = ctrl.nominal_footsteps.landing_yaws.copy()
    log["footsteps_final_yaw"] = ctrl.footsteps.landing_yaws.copy()
    log["footsteps_landed_yaw"] = np.array([lnd[5] for lnd in landings])
    log["landing_times"] = np.array([lnd[1] for lnd in landings])
    log["pushes"] = np.array([[w.time, w.duration, *w.force] for w in pushes.windows]).reshape(
        -1, 5
    )
    log["adjustments"] = np.array([[t, k, *off] for t, k, off in ctrl.adjustments]).reshape(-1, 4)
    if scenario.step_adjustment.timing:  # (time, step, touch-down time) of each re-timing [s]
        log["retimings"] = np.array(ctrl.retimings).reshape(-1, 3)
    landing_errors = [float(np.linalg.norm(lnd[3] - lnd[2])) for lnd in landings]
    heading_errors = [abs(math.degrees(wrap_angle(lnd[5] - lnd[4]))) for lnd in landings]
    final_heading = float(log["heading"][-1]) if ticks_done else 0.0
    planned_heading = ctrl.footsteps.final_heading()
    offsets = np.array([off for _, _, off in ctrl.adjustments]).reshape(-1, 2)
    adjusted_steps = sorted({k for _, k, _ in ctrl.adjustments})
    dcm_err = log["dcm_true"] - log["dcm_reference"]
    summary = {
        "scenario": scenario.name,
        "description": scenario.description,
        "backend": backend,
        "seed": scenario.simulation.seed,
        "status": status,
        "fell": status == "fell",
        "diverged": status == "diverged",
        "fall_time_s": fail_time,
        "failure_reason": reason,
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "realtime_factor": sim_time / wall if wall > 0 else None,
        "control_dt_s": ctrl.dt,
        "physics_dt_s": scenario.simulation.dt,
        "steps_planned": scenario.gait.steps,
        "steps_taken": len(landings),
        "rms_dcm_error_m": _rms(dcm_err),
        "max_dcm_error_m": float(np.max(np.abs(dcm_err))) if dcm_err.size else 0.0,
        "rms_com_error_m": _rms(log["com_true"] - log["com_reference"]),
        "rms_zmp_error_m": _rms(log["zmp_desired"] - log["zmp_reference"]),
        "rms_zmp_measured_vs_desired_m": _rms(log["zmp_measured"] - log["zmp_desired"]),
        "rms_dcm_estimate_error_m": _rms(log["dcm_estimate"] - log["dcm_true"]),
        "rms_dcm_measurement_error_m": _rms(log["dcm_measured"] - log["dcm_true"]),
        "landing_errors_m": landing_errors,
        "max_landing_error_m": max(landing_errors, default=0.0),
        "plan_turns": ctrl.footsteps.turns,
        "landing_heading_errors_deg": heading_errors,
        "max_landing_heading_error_deg": max(heading_errors, default=0.0),
        "final_heading_deg": math.degrees(final_heading),
        "planned_final_heading_deg": math.degrees(planned_heading),
        "final_heading_error_deg": abs(math.degrees(wrap_angle(final_heading - planned_heading))),
        "zmp_demand_left_support": demand_left_time is not None,
        "zmp_demand_left_support_time_s": demand_left_time,
        "pushes": pushes.summary(),
        "step_adjustments": {
            "count": len(ctrl.adjustments),
            "steps_adjusted": adjusted_steps,
            "max_offset_m": float(np.max(np.abs(offsets))) if offsets.size else 0.0,
        },
        "versions": versions(),  # what made this result
    }
    if scenario.step_adjustment.timing:
        summary["step_adjustments"]["retimings"] = len(ctrl.retimings)
        summary["step_adjustments"]["steps_retimed"] = sorted({k for _, k, _ in ctrl.retimings})
    return RunResult(summary, log)
