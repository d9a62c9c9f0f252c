"""The recorded full-body push map (walker/data/push_map_mujoco.json), checked and recomputed.

It is the default map, ``walker map ten_steps --backend mujoco --jobs 2``: 16 directions at the
four default push times of step 2, the four ablations, 5 N resolution (its ``command``). Issue 13
asks of it: every ablation that adds something survives at least what the one before it does,
less one resolution; with step timing every cell at least the fixed-footstep bound; LQG alone at
least 60 % of it, or the cells that do not named with their physical reason (README, Push
thresholds). Those claims are asserted on the record here, and a few of its cells (the closest to
breaking the order) are recomputed, from the same warm start, to the newton: the record must be
what the code makes, not what it once made.
"""

from __future__ import annotations

import json

import pytest

from walker.paths import DATA_DIR
from walker.push.map import ABLATIONS, _cell

pytestmark = pytest.mark.xdist_group("push_map_record")

MAP = json.loads((DATA_DIR / "push_map_mujoco.json").read_text())
SETTINGS = MAP["settings"]
RESOLUTION = SETTINGS["resolution_n"]
CELLS = {(c["ablation"], c["push_time_s"], c["direction_deg"]): c for c in MAP["cells"]}
PLACES = sorted({(t, d) for _, t, d in CELLS})
ORDER = tuple(ABLATIONS)  # each adds to the one before
# LQG alone below 60 % of the bound, with the reason in the README: 22.5 degrees at t = 2.875 s,
# where the swing foot lands 50-60 ms early with the DCM at the new sole's edge
LQG_BELOW_60 = {(2.875, 22.5)}


def test_the_record_is_the_default_map_complete():
    assert SETTINGS["backend"] == "mujoco" and SETTINGS["scenario"] == "ten_steps"
    assert SETTINGS["directions"] == 16 and SETTINGS["phases"] == 4 and RESOLUTION == 5.0
    assert tuple(SETTINGS["ablations"]) == ORDER
    assert len(PLACES) == 64 and len(CELLS) == 4 * 64 and MAP["failed"] == []


@pytest.mark.parametrize(("before", "after"), list(zip(ORDER[1:], ORDER[2:], strict=False)))
def test_no_ablation_that_adds_something_survives_less_than_the_one_before_it(before, after):
    worse = []
    for t, d in PLACES:
        a, b = CELLS[(before, t, d)]["max_force_n"], CELLS[(after, t, d)]["max_force_n"]
        if b < a - RESOLUTION:
            worse.append((d, t, a, b))
    assert worse == []


def test_feed_forward_alone_falls_before_any_push():
    assert all(CELLS[("feed_forward", t, d)]["falls_without_push"] for t, d in PLACES)


def test_with_step_timing_every_cell_survives_at_least_the_fixed_footstep_bound():
    least = min(CELLS[("lqg_step_timing", t, d)]["fraction_of_bound"] for t, d in PLACES)
    assert least >= 1.0


def test_lqg_alone_reaches_60_percent_of_the_bound_but_in_the_cells_explained():
    below = {(t, d) for t, d in PLACES if CELLS[("lqg", t, d)]["fraction_of_bound"] < 0.6}
    assert below == LQG_BELOW_60


def _closest_to_the_order():
    """The cells where step adjustment is closest to LQG alone, and timing to step adjustment."""
    margins = []
    for before, after in zip(ORDER[1:], ORDER[2:], strict=False):
        for t, d in PLACES:
            gap = CELLS[(after, t, d)]["max_force_n"] - CELLS[(before, t, d)]["max_force_n"]
            margins.append((gap, after, t, d))
    margins.sort()
    return [m[1:] for m in margins[:2]]


@pytest.mark.slow
@pytest.mark.parametrize(("ablation", "time", "direction"), _closest_to_the_order())
def test_the_cells_closest_to_breaking_the_order_are_what_the_code_makes(ablation, time, direction):
    cell = CELLS[(ablation, time, direction)]
    again = _cell(
        SETTINGS["scenario"],
        tuple(SETTINGS["overrides"]),
        ablation,
        time,
        direction,
        SETTINGS["duration_s"],
        SETTINGS["backend"],
        RESOLUTION,
        True,
        cell["guess_n"],
    )
    assert again["max_force_n"] == cell["max_force_n"]
    assert again["status_at_max_plus_resolution"] == cell["status_at_max_plus_resolution"]
