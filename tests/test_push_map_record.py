"""The recorded full-body push maps (walker/data/push_map_mujoco.json for the bundled biped,
push_map_humanoid.json for the bundled humanoid), checked and recomputed.

Each is the default map of its robot's ten-step scenario, ``walker map SCENARIO --backend mujoco
--jobs 2``: 16 directions at the four default push times of step 2, the four ablations, 5 N
resolution (its ``command``). The claims made of the biped's: every ablation that adds something
survives at least what the one before it does, less one resolution; with step timing every cell at
least the fixed-footstep bound; LQG alone at least 60 % of it, or the cells that do not named with
their physical reason (docs/pushes.md). Those claims are asserted on each record here,
with each robot's exceptions named, and a few of its cells (the closest to breaking the order) are
recomputed, from the same warm start, to the newton: the record must be what the code makes, not
what it once made.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import pytest

from walker.paths import DATA_DIR
from walker.push.map import ABLATIONS, _cell

pytestmark = pytest.mark.xdist_group("push_map_record")

ORDER = tuple(ABLATIONS)  # each adds to the one before
HUMANOID_DIRECTIONS = [22.5 * k for k in range(16)]


@dataclass(frozen=True)
class Record:
    """A recorded map and the places (push time [s] to the ms, direction [deg]) where it falls
    short of the claims above, each set with its physical reason in docs/pushes.md."""

    file: str
    scenario: str
    lqg_below_60: frozenset = field(default_factory=frozenset)
    timing_below_bound: frozenset = field(default_factory=frozenset)
    timing_below_step: frozenset = field(default_factory=frozenset)

    @property
    def map(self) -> dict:
        return json.loads((DATA_DIR / self.file).read_text())


RECORDS = {
    # 22.5 degrees at t = 2.875 s, where the swing foot lands 50-60 ms early with the DCM at the
    # new sole's edge
    "biped": Record("push_map_mujoco.json", "ten_steps", frozenset({(2.875, 22.5)})),
    # The humanoid's step 2 has 0.1 s of double support, 2.3-2.4 s: the push at t = 2.3 s meets
    # both feet down, where the bound is the two soles' polygon, though the right foot lifts 0.1 s
    # later and the next foot down is the left, so a push to the right waits 0.9 s for a step
    # that can catch it (LQG alone 27-48 % of that bound sideways, with timing 32-52 % to the
    # right). In single support (left stance) a push toward the left, early in the swing (t =
    # 1.7 s), asks the right swing foot to cross over the stance foot: 81-87 % with timing;
    # later in the swing (1.9, 2.1 s) a push forward or backward leaves the foot too little time
    # to go where the push needs it: 89-96 %.
    "humanoid": Record(
        "push_map_humanoid.json",
        "humanoid_ten_steps",
        lqg_below_60=frozenset(
            {(2.1, 202.5)} | {(2.3, d) for d in HUMANOID_DIRECTIONS if d not in (0.0, 22.5, 180.0)}
        ),
        timing_below_bound=frozenset(
            {(1.7, d) for d in (22.5, 45.0, 67.5, 90.0, 112.5, 135.0, 157.5)}
            | {(1.9, d) for d in (0.0, 22.5, 180.0, 202.5, 337.5)}
            | {(2.1, d) for d in (0.0, 22.5, 202.5, 337.5)}
            | {(2.3, d) for d in HUMANOID_DIRECTIONS}
        ),
        timing_below_step=frozenset({(2.1, 0.0)}),  # 1255 N against 1290 N
    ),
}


def _cells(record: Record) -> dict:
    return {
        (c["ablation"], round(c["push_time_s"], 3), c["direction_deg"]): c
        for c in record.map["cells"]
    }


def _places(cells: dict) -> list:
    return sorted({(t, d) for _, t, d in cells})


MAPS = {name: (record, record.map, _cells(record)) for name, record in RECORDS.items()}
NAMES = sorted(MAPS)


@pytest.mark.parametrize("name", NAMES)
def test_the_record_is_the_default_map_complete(name):
    record, data, cells = MAPS[name]
    settings = data["settings"]
    assert settings["backend"] == "mujoco" and settings["scenario"] == record.scenario
    assert settings["directions"] == 16 and settings["phases"] == 4
    assert settings["resolution_n"] == 5.0 and tuple(settings["ablations"]) == ORDER
    assert len(_places(cells)) == 64 and len(cells) == 4 * 64 and data["failed"] == []
    assert data["command"].startswith(f"walker map {record.scenario} ")


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(("before", "after"), list(zip(ORDER[1:], ORDER[2:], strict=False)))
def test_no_ablation_that_adds_something_survives_less_than_the_one_before_it(name, before, after):
    record, data, cells = MAPS[name]
    resolution = data["settings"]["resolution_n"]
    worse = set()
    for t, d in _places(cells):
        if cells[(after, t, d)]["max_force_n"] < cells[(before, t, d)]["max_force_n"] - resolution:
            worse.add((t, d))
    assert worse == (record.timing_below_step if after == "lqg_step_timing" else set())


@pytest.mark.parametrize("name", NAMES)
def test_feed_forward_alone_falls_before_any_push(name):
    _, _, cells = MAPS[name]
    assert all(cells[("feed_forward", t, d)]["falls_without_push"] for t, d in _places(cells))


@pytest.mark.parametrize("name", NAMES)
def test_with_step_timing_every_cell_survives_the_fixed_footstep_bound_but_those_explained(name):
    record, _, cells = MAPS[name]
    below = {
        (t, d)
        for t, d in _places(cells)
        if cells[("lqg_step_timing", t, d)]["fraction_of_bound"] < 1.0
    }
    assert below == record.timing_below_bound


@pytest.mark.parametrize("name", NAMES)
def test_lqg_alone_reaches_60_percent_of_the_bound_but_in_the_cells_explained(name):
    record, _, cells = MAPS[name]
    below = {(t, d) for t, d in _places(cells) if cells[("lqg", t, d)]["fraction_of_bound"] < 0.6}
    assert below == record.lqg_below_60


def _closest_to_the_order():
    """Per map, the cells where step adjustment is closest to LQG alone, and timing to step
    adjustment (of those the order holds for)."""
    out = []
    for name in NAMES:
        record, _, cells = MAPS[name]
        margins = []
        for before, after in zip(ORDER[1:], ORDER[2:], strict=False):
            for t, d in _places(cells):
                if after == "lqg_step_timing" and (t, d) in record.timing_below_step:
                    continue
                gap = cells[(after, t, d)]["max_force_n"] - cells[(before, t, d)]["max_force_n"]
                margins.append((gap, after, t, d))
        margins.sort()
        out += [(name, *m[1:]) for m in margins[:2]]
    return out


@pytest.mark.slow
@pytest.mark.parametrize(("name", "ablation", "time", "direction"), _closest_to_the_order())
def test_the_cells_closest_to_breaking_the_order_are_what_the_code_makes(
    name, ablation, time, direction
):
    _, data, cells = MAPS[name]
    settings = data["settings"]
    cell = cells[(ablation, time, direction)]
    again = _cell(
        settings["scenario"],
        tuple(settings["overrides"]),
        ablation,
        cell["push_time_s"],
        direction,
        settings["duration_s"],
        settings["backend"],
        settings["resolution_n"],
        True,
        cell["guess_n"],
    )
    assert again["max_force_n"] == cell["max_force_n"]
    assert again["status_at_max_plus_resolution"] == cell["status_at_max_plus_resolution"]
