"""The issue's criteria for the bundled scenarios that turn, shared by the two backends' tests
(``tests/test_walking_lipm.py``, ``tests/sim/test_mujoco_walking.py``)."""

from __future__ import annotations

from walker import bundled_scenarios, load_scenario


def _turns(name: str) -> bool:
    s = load_scenario(name)
    return s.gait.turn != 0 or any(f.yaw for f in s.footsteps)


# every bundled scenario whose plan turns: a turning gait or a footstep list with headings
TURN_SCENARIOS = tuple(name for name in sorted(bundled_scenarios()) if _turns(name))
TURN_LANDING_LIMIT = 0.01  # [m] every foot within 1 cm of its plan
TURN_HEADING_LIMIT = 2.0  # [deg] every landing's heading, and the base's at the end


def check_turning_walk(s: dict) -> None:
    """A turning walk's summary meets the criteria: walked its steps, every foot within
    ``TURN_LANDING_LIMIT`` and ``TURN_HEADING_LIMIT`` of its plan, the base within the latter at
    the end."""
    assert s["status"] == "ok", s["failure_reason"]
    assert s["steps_taken"] == s["steps_planned"]
    assert s["max_landing_error_m"] <= TURN_LANDING_LIMIT, s["landing_errors_m"]
    assert s["max_landing_heading_error_deg"] <= TURN_HEADING_LIMIT
    assert s["final_heading_error_deg"] < TURN_HEADING_LIMIT
