"""The gait envelope, sampled: every gait the loader accepts inside it walks on the full body
within the walking criteria (no fall, DCM tracking RMS at most 15 mm per plane, every foot within
15 mm of its planned landing).

Hypothesis draws the gaits on the envelope's lattice (ticks of the control period, millimetres),
derandomized, with hypothesis pinned in ``pyproject.toml`` (the draw depends on its version), so
that CI runs the same 40 gaits every time: about 3.7 min of one core here. Gaits the loader
refuses (feet that would collide, a step the leg cannot reach) are bad input, tested in
``tests/test_envelope.py`` and ``tests/test_gait_envelope.py``; they are not counted here. A
failing gait is reported as drawn, not shrunk: each shrinking step would be another walk.

The envelope is not walked everywhere: of 120 gaits ``walker.envelope.sample_gaits`` drew with
seeds 1, 3 and 4, 119 meet the criteria, and the one that falls is a slow, wide backward step
with a long double support (docs/envelope.md). A draw that meets
such a gait fails here, as it should.
"""

from __future__ import annotations

import pytest
from hypothesis import assume, given
from sampling import envelope_gaits, walk_settings

from walker.envelope import _run_gait, envelope_of, gait_overrides
from walker.errors import ScenarioError
from walker.scenario import load_scenario

EXAMPLES = 40  # accepted gaits, as the stabilizer issue asks
HUMANOID = "humanoid_ten_steps"  # the second bundled robot, in its own envelope
HUMANOID_ENVELOPE = envelope_of(load_scenario(HUMANOID))


def _accepted(gait: dict, base: str = "ten_steps") -> bool:
    try:
        load_scenario(base, gait_overrides(gait))
    except ScenarioError:
        return False
    return True


@pytest.mark.slow
@walk_settings(EXAMPLES)
@given(gait=envelope_gaits())
def test_every_accepted_gait_in_the_envelope_walks_within_the_criteria_on_the_full_body(gait):
    assume(_accepted(gait))
    r = _run_gait("ten_steps", gait, "mujoco")
    assert r.status == "ok", (r.status, r.fall_time_s, r.reason)
    assert r.meets_criteria, (r.rms_dcm_error_m, r.max_landing_error_m)


@pytest.mark.slow
@walk_settings(EXAMPLES)
@given(gait=envelope_gaits(HUMANOID_ENVELOPE))
def test_every_accepted_gait_in_the_humanoids_envelope_walks_within_the_criteria(gait):
    """The same on the bundled humanoid, in the envelope scaled to its leg (0.56 m: steps of
    -0.12 to 0.19 m at up to 0.31 m/s, swings 0.02-0.07 m high, widths from its 0.08 m sole to
    twice its hips' 0.12 m)."""
    assume(_accepted(gait, HUMANOID))
    r = _run_gait(HUMANOID, gait, "mujoco")
    assert r.status == "ok", (r.status, r.fall_time_s, r.reason)
    assert r.meets_criteria, (r.rms_dcm_error_m, r.max_landing_error_m)
