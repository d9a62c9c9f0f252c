"""Reference planners: footsteps, ZMP (eq. 4), COM (eq. 5), DCM (eq. 2), swing-foot splines."""

from walker.planning.com import ComPhase, com_eq5, solve_com_phase
from walker.planning.dcm import dcm_from_com
from walker.planning.footsteps import (
    LEFT,
    RIGHT,
    FootstepPlan,
    footsteps_from_list,
    plan_footsteps,
    sole_clearance,
)
from walker.planning.reference import COM_BOUNDARY_MODES, Plan, ReferencePlanner, SwingState
from walker.planning.swing import HORIZONTAL_FRACTION, swing_trajectory, swing_yaw
from walker.planning.zmp import zmp_at, zmp_segments

__all__ = [
    "COM_BOUNDARY_MODES",
    "HORIZONTAL_FRACTION",
    "ComPhase",
    "FootstepPlan",
    "LEFT",
    "Plan",
    "RIGHT",
    "ReferencePlanner",
    "SwingState",
    "com_eq5",
    "dcm_from_com",
    "footsteps_from_list",
    "plan_footsteps",
    "sole_clearance",
    "solve_com_phase",
    "swing_trajectory",
    "swing_yaw",
    "zmp_at",
    "zmp_segments",
]
