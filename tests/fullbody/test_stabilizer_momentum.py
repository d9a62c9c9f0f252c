"""The ZMP offset of the commanded motion's angular momentum (``MomentumOffset``) alone."""

import math

import numpy as np

from walker.control import GRAVITY
from walker.fullbody.stabilizer import MomentumOffset

MASS, DT = 30.0, 0.005  # [kg], [s]
DRAWS = 3000


def _bits(x: float) -> bytes:
    return np.float64(x).tobytes()


def test_the_offset_is_the_median_of_the_last_three_rates_as_the_builtins_choose():
    """Each tick's offset is, per axis, ``max(min(a, b), min(max(a, b), c))`` of the last three
    ticks' raw offsets ``(-Ldot_y, Ldot_x) / (m g)`` (zeros before the first), ties and signed
    zeros as Python's builtins choose them, bit for bit; None until two momenta in a row."""
    rng = np.random.default_rng(5)
    offsets = MomentumOffset(MASS, DT)
    scale = 1.0 / (DT * MASS * GRAVITY)
    assert offsets.update(None) is None
    # momenta that repeat (equal rates: ties) and cross zero (signed zeros among the rates)
    values = rng.choice([-1.0, -0.0, 0.0, 0.5, 1.0], size=(DRAWS, 3)) * rng.choice(
        [1.0, 1.0, 1e-3, 7.0], size=(DRAWS, 1)
    )
    raw = [(0.0, 0.0)] * 3
    before = None
    assert offsets.update_floats(values[0].tolist()) is None
    before = values[0].tolist()
    seen_ties = 0
    for now in values[1:]:
        now = now.tolist()
        rate_x, rate_y = (now[0] - before[0]) * scale, (now[1] - before[1]) * scale
        raw = [raw[1], raw[2], (-rate_y, rate_x)]
        got = offsets.update_floats(now)
        for axis in range(2):
            a, b, c = (r[axis] for r in raw)
            expected = max(min(a, b), min(max(a, b), c))
            assert _bits(got[axis]) == _bits(expected), (raw, got)
            assert got[axis] == sorted((a, b, c))[1]  # the median
            seen_ties += a == b or b == c or a == c
        before = now
    assert seen_ties > DRAWS // 10  # the draws reach the ties
    offsets.update(None)  # a gap: the next momentum starts a new pair
    assert offsets.update(np.array([1.0, 2.0, 3.0])) is None
    assert not math.isnan(offsets.update(np.array([1.5, 2.5, 3.0]))[0])
