"""The summary of a finished walk (``summary.json``): how it ended and how well it tracked."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from walker.planning.footsteps import wrap_angle
from walker.versions import machine, versions

if TYPE_CHECKING:
    from walker.control import WalkingController
    from walker.interfaces import PushSchedule
    from walker.scenario import Scenario
    from walker.walk_log import Landing

__all__ = ["Outcome", "walk_summary"]


@dataclass(frozen=True)
class Outcome:
    """How a walk ended and what it took."""

    status: str  # "ok", "fell" or "diverged"
    reason: str
    fail_time: float | None  # [s]
    demand_left_time: float | None  # when the ZMP demand first left the support [s]
    ticks: int  # control ticks simulated
    wall_time: float  # [s]


def _rms(x: NDArray) -> dict[str, float]:
    r = np.sqrt(np.mean(x**2, axis=0)) if x.size else np.zeros(2)
    return {"x": float(r[0]), "y": float(r[1])}


def _tracking(log: dict[str, NDArray]) -> dict[str, Any]:
    """The RMS and largest errors of the logged signals against their references [m]."""
    dcm_err = log["dcm_true"] - log["dcm_reference"]
    return {
        "rms_dcm_error_m": _rms(dcm_err),
        # against the LIPM's plan without the momentum preview's shift, and that shift
        "rms_dcm_error_lipm_plan_m": _rms(dcm_err + log["dcm_preview"]),
        "rms_dcm_preview_m": _rms(log["dcm_preview"]),
        "max_dcm_error_m": float(np.max(np.abs(dcm_err))) if dcm_err.size else 0.0,
        "rms_com_error_m": _rms(log["com_true"] - log["com_reference"]),
        "rms_zmp_error_m": _rms(log["zmp_desired"] - log["zmp_reference"]),
        "rms_zmp_measured_vs_desired_m": _rms(log["zmp_measured"] - log["zmp_desired"]),
        "rms_dcm_estimate_error_m": _rms(log["dcm_estimate"] - log["dcm_true"]),
        "rms_dcm_measurement_error_m": _rms(log["dcm_measured"] - log["dcm_true"]),
    }


def _landings(
    log: dict[str, NDArray], ctrl: WalkingController, landings: list[Landing], ticks: int
) -> dict[str, Any]:
    """Where the feet landed against the plan, and the heading the walk ended at."""
    landing_errors = [float(np.linalg.norm(lnd[3] - lnd[2])) for lnd in landings]
    heading_errors = [abs(math.degrees(wrap_angle(lnd[5] - lnd[4]))) for lnd in landings]
    final_heading = float(log["heading"][-1]) if ticks else 0.0
    planned_heading = ctrl.footsteps.final_heading()
    return {
        "landing_errors_m": landing_errors,
        "max_landing_error_m": max(landing_errors, default=0.0),
        "plan_turns": ctrl.footsteps.turns,
        "landing_heading_errors_deg": heading_errors,
        "max_landing_heading_error_deg": max(heading_errors, default=0.0),
        "final_heading_deg": math.degrees(final_heading),
        "planned_final_heading_deg": math.degrees(planned_heading),
        "final_heading_error_deg": abs(math.degrees(wrap_angle(final_heading - planned_heading))),
    }


def walk_summary(
    scenario: Scenario,
    backend: str,
    ctrl: WalkingController,
    pushes: PushSchedule,
    log: dict[str, NDArray],
    landings: list[Landing],
    outcome: Outcome,
) -> dict[str, Any]:
    """The JSON-ready summary of a walk on ``backend`` that ended as ``outcome``."""
    sim_time = outcome.ticks * ctrl.dt
    wall = outcome.wall_time
    offsets = np.array([off for _, _, off in ctrl.adjustments]).reshape(-1, 2)
    robot = scenario.robot
    summary = {
        "scenario": scenario.name,
        "description": scenario.description,
        "backend": backend,
        "seed": scenario.simulation.seed,
        "status": outcome.status,
        "fell": outcome.status == "fell",
        "diverged": outcome.status == "diverged",
        "fall_time_s": outcome.fail_time,
        "failure_reason": outcome.reason,
        "sim_time_s": sim_time,
        "wall_time_s": wall,
        "realtime_factor": sim_time / wall if wall > 0 else None,
        "control_dt_s": ctrl.dt,
        "physics_dt_s": scenario.simulation.dt,
        "steps_planned": scenario.gait.steps,
        "steps_taken": len(landings),
        **_tracking(log),
        **_landings(log, ctrl, landings, outcome.ticks),
        "zmp_demand_left_support": outcome.demand_left_time is not None,
        "zmp_demand_left_support_time_s": outcome.demand_left_time,
        "robot": {
            "model": robot.model,
            "mass_kg": robot.mass,
            "com_height_m": robot.com_height,
            "foot_length_m": robot.foot_length,
            "foot_width_m": robot.foot_width,
        },
        "pushes": pushes.summary(),
        "step_adjustments": {
            "count": len(ctrl.adjustments),
            "steps_adjusted": sorted({k for _, k, _ in ctrl.adjustments}),
            "max_offset_m": float(np.max(np.abs(offsets))) if offsets.size else 0.0,
        },
        "versions": versions(),  # what made this result
        "machine": machine(),  # and where: the CPU and its BLAS kernels
    }
    if scenario.controller.touchdown_force > 0:
        summary["early_touchdowns"] = [[round(t, 6), k, round(e, 6)] for t, k, e in ctrl.touchdowns]
    if scenario.step_adjustment.timing:
        summary["step_adjustments"]["retimings"] = len(ctrl.retimings)
        summary["step_adjustments"]["steps_retimed"] = sorted({k for _, k, _ in ctrl.retimings})
    return summary
