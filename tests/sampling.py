"""Shared by the tests that walk sampled plans (``test_envelope_walks``, ``test_turning_walks``,
``test_push_gaits``, ``test_push_recovery``): the envelope's lattices and gaits as hypothesis
strategies, their settings, and a horizontal push as ``--set`` overrides."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from walker.envelope import ENVELOPE, Envelope, _ticks, _value


def lattice(lo: float, hi: float, resolution: float) -> st.SearchStrategy[float]:
    """The values ``walker.envelope.sample_gaits`` draws from: ``k * resolution`` with ``lo <= k
    resolution <= hi`` (both ends included), rounded as it rounds them."""
    return st.integers(*_ticks(lo, hi, resolution)).map(lambda k: _value(k, resolution))


def walk_settings(examples: int) -> settings:
    """``examples`` accepted plans, derandomized (hypothesis is pinned in ``pyproject.toml``, so
    CI draws the same plans every time), and no shrinking: each shrinking step would be another
    walk, so a failing plan is reported as drawn."""
    return settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        database=None,
        phases=(Phase.explicit, Phase.reuse, Phase.generate),
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )


@st.composite
def envelope_gaits(draw: st.DrawFn, e: Envelope = ENVELOPE) -> dict:
    """A gait anywhere in envelope ``e`` (the same fields and lattices as ``sample_gaits``; the
    bundled biped's by default)."""
    dres, lres = e.duration_resolution, e.length_resolution
    sd = draw(lattice(*e.step_duration, dres))
    lo, hi = e.double_support_fraction
    dsd = draw(lattice(lo * sd, hi * sd, dres))
    reach = e.max_speed * sd
    sl = draw(lattice(max(e.step_length[0], -reach), min(e.step_length[1], reach), lres))
    return {
        "steps": draw(st.integers(*e.steps)),
        "step_length": sl,
        "step_lateral": draw(lattice(*e.step_lateral, lres)),
        "step_width": draw(lattice(*e.step_width, lres)),
        "step_duration": sd,
        "double_support_duration": dsd,
        "swing_height": draw(lattice(*e.swing_height, lres)),
    }


def push_overrides(
    force: float, direction_deg: float, time: float, duration: float = 0.01
) -> list[str]:
    """``--set`` overrides for one horizontal push of ``force`` [N] toward ``direction_deg``
    (counter-clockwise from world x) at ``time`` [s] for ``duration`` [s]."""
    a = math.radians(direction_deg)
    return [
        f"pushes.0.force=[{force * math.cos(a)!r}, {force * math.sin(a)!r}, 0.0]",
        f"pushes.0.time={time!r}",
        f"pushes.0.duration={duration!r}",
    ]
