"""Constants of the controller that other layers check a scenario against."""

__all__ = ["REPLAN_TOLERANCE_M"]

REPLAN_TOLERANCE_M = 1e-3  # [m] a landing offset that changes by less does not re-plan
