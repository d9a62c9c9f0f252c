"""Control: the LIPM/DCM model (eq. 3), LQG tracking, support clipping, step adjustment and timing."""

from walker.control.controller import Command, Measurement, WalkingController, fade_out
from walker.control.lipm import GRAVITY, LipmModel, omega_for_height
from walker.control.lqg import (
    LqrGains,
    RepeatInverse,
    augmented_system,
    design_lqr,
    make_kalman_filter,
)
from walker.control.step_adjustment import landing_offset, predict_end_of_step_dcm
from walker.control.step_timing import (
    StepTimingProblem,
    StepTimingSolution,
    StepTimingWeights,
    solve_step_timing,
)
from walker.control.support import SupportPolygon, foot_corners

__all__ = [
    "GRAVITY",
    "Command",
    "LipmModel",
    "LqrGains",
    "Measurement",
    "RepeatInverse",
    "StepTimingProblem",
    "StepTimingSolution",
    "StepTimingWeights",
    "SupportPolygon",
    "WalkingController",
    "augmented_system",
    "design_lqr",
    "fade_out",
    "foot_corners",
    "landing_offset",
    "make_kalman_filter",
    "omega_for_height",
    "predict_end_of_step_dcm",
    "solve_step_timing",
]
