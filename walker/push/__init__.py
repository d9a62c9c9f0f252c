"""Push recovery: the LIPM bound on a short push, the threshold search and the push map.

``bound`` is the physics (no simulation), ``lattice`` the search's logic over known outcomes,
``executors`` where its simulations run (here or on worker processes), ``search`` the threshold
itself and ``map`` thresholds over direction and phase. The commands that parse and print are
``walker/threshold_cli.py`` and ``walker/map_cli.py``.
"""

from walker.push.bound import PushBound, push_bound
from walker.push.map import ABLATIONS, compute_map, map_cells, plot_map, push_times
from walker.push.search import (
    DIRECTIONS,
    MAX_FORCE_N,
    ThresholdResult,
    find_threshold,
    parse_direction,
)

__all__ = [
    "ABLATIONS",
    "DIRECTIONS",
    "MAX_FORCE_N",
    "PushBound",
    "ThresholdResult",
    "compute_map",
    "find_threshold",
    "map_cells",
    "parse_direction",
    "plot_map",
    "push_bound",
    "push_times",
]
