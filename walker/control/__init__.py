"""Control: the LIPM/DCM model (eq. 3), LQG tracking, support clipping, step adjustment and timing.

``WalkingController`` composes the units, each with its own state: ``PhaseSchedule`` (phase
starts, walking states), ``DcmEstimator`` (the Kalman pair), ``DcmTracker`` (LQR, integrator,
momentum feed-forward, COM command), ``MomentumPreview``, ``StepAdjuster`` (landing and timing)
and ``TouchdownDetector``.
"""

from walker.control.adjuster import StepAdjuster
from walker.control.controller import Command, Measurement, WalkingController, fade_out
from walker.control.estimator import DcmEstimator
from walker.control.lipm import GRAVITY, LipmModel, omega_for_height
from walker.control.lqg import (
    LqrGains,
    augmented_system,
    design_lqr,
    make_kalman_filter,
)
from walker.control.schedule import PhaseSchedule
from walker.control.step_adjustment import landing_offset, predict_end_of_step_dcm
from walker.control.step_timing import (
    StepTimingProblem,
    StepTimingSolution,
    StepTimingWeights,
    solve_step_timing,
)
from walker.control.support import SupportPolygon, foot_corners
from walker.control.touchdown import TouchdownDetector
from walker.control.tracker import DcmTracker, MomentumPreview

__all__ = [
    "GRAVITY",
    "Command",
    "DcmEstimator",
    "DcmTracker",
    "LipmModel",
    "LqrGains",
    "Measurement",
    "MomentumPreview",
    "PhaseSchedule",
    "StepAdjuster",
    "StepTimingProblem",
    "StepTimingSolution",
    "StepTimingWeights",
    "SupportPolygon",
    "TouchdownDetector",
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
