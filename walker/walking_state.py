"""The walking phases as explicit states, shared by the controller, the stabilizer and the log.

A walk is a sequence of four states, each an int code (the ``walking_state`` array of
``log.npz`` holds these codes, one per control tick):

====  ==================  ===============================================================
code  state               what holds
====  ==================  ===============================================================
0     ``STANDING``        both feet down, the ZMP held between them: before the walk's
                          first weight shift and from the final stand on
1     ``DOUBLE_SUPPORT``  both feet down, the ZMP moving from one support to the next
2     ``LEFT_STANCE``     single support on the left foot (the right foot swings)
3     ``RIGHT_STANCE``    single support on the right foot (the left foot swings)
====  ==================  ===============================================================

The transitions a walk makes (``TRANSITIONS``): standing to double support (the first weight
shift), double support to single support on the foot the ZMP has reached, single support to
double support at touch-down, double support to standing after the last step. A gait without
double support (``gait.double_support_duration = 0``) goes from standing straight to the first
stance, from each stance straight to the other, and from the last stance to standing.

Sides follow the planner's convention, restated here so that this module imports nothing from
walker: a swing side of +1 is the left foot, -1 the right foot, 0 none.
"""

from __future__ import annotations

__all__ = [
    "STANDING",
    "DOUBLE_SUPPORT",
    "LEFT_STANCE",
    "RIGHT_STANCE",
    "NAMES",
    "TRANSITIONS",
    "SWING_SIDE",
    "STANCE_SIDE",
    "from_swing_side",
    "phase_state",
    "is_single_support",
]

STANDING = 0
DOUBLE_SUPPORT = 1
LEFT_STANCE = 2
RIGHT_STANCE = 3

NAMES = ("standing", "double_support", "left_stance", "right_stance")

# state -> the states a walk may go to from it at the next tick (staying is always allowed)
# (the stance-to-stance and standing-to-stance ones only without double support)
TRANSITIONS: dict[int, frozenset[int]] = {
    STANDING: frozenset({DOUBLE_SUPPORT, LEFT_STANCE, RIGHT_STANCE}),
    DOUBLE_SUPPORT: frozenset({LEFT_STANCE, RIGHT_STANCE, STANDING}),
    LEFT_STANCE: frozenset({DOUBLE_SUPPORT, RIGHT_STANCE, STANDING}),
    RIGHT_STANCE: frozenset({DOUBLE_SUPPORT, LEFT_STANCE, STANDING}),
}

# per state: the foot that swings (+1 left, -1 right, 0 none) and the foot that stands alone
SWING_SIDE = (0, 0, -1, 1)
STANCE_SIDE = (0, 0, 1, -1)


def from_swing_side(swing_side: int, walking: bool = True) -> int:
    """The state of a tick whose swinging foot is ``swing_side``: a stance if a foot swings,
    else double support while ``walking`` and standing otherwise."""
    if swing_side > 0:
        return RIGHT_STANCE
    if swing_side < 0:
        return LEFT_STANCE
    return DOUBLE_SUPPORT if walking else STANDING


def phase_state(
    phase: int, swing_side: int, ticks_into_phase: int, hold_ticks: int, steps: int
) -> int:
    """The state of a tick of a walk of ``steps`` steps, from its phase (0: the initial stand,
    1..steps: the steps, after them the final stand and the standing tail), its swinging foot,
    and how far into the phase it is: the initial stand holds the ZMP between the feet for
    ``hold_ticks`` (the single support's duration) before it shifts the weight to the first
    stance foot, in double support."""
    if swing_side > 0:
        return RIGHT_STANCE
    if swing_side < 0:
        return LEFT_STANCE
    if 1 <= phase <= steps or (phase == 0 and ticks_into_phase >= hold_ticks):
        return DOUBLE_SUPPORT
    return STANDING


def is_single_support(state: int) -> bool:
    """Whether one foot swings in ``state``."""
    return state >= LEFT_STANCE
