"""Push-threshold maps: thresholds over push direction and push phase, for four ablations.

The cells are (ablation, push phase, direction). Ablations: feed-forward only
(``controller.feedback=false``), LQG with fixed footsteps, LQG with step adjustment, LQG with step
adjustment and step timing adaptation (``step_adjustment.timing=true``). Push times
are spread over one step of the walk (``--step``, default step 2: the paper's push at t = 2.5 s
is its middle): t = step SD + (i + 0.5) / phases SD.

``DIR/map.json`` is rewritten (atomically) after every finished cell, so an interrupted map resumes
where it stopped: a rerun with the same settings computes only the missing cells. ``DIR/map.png``
is a polar plot per push phase, one curve per ablation, with the LIPM bounds drawn in.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from walker.atomic import atomic_write_json
from walker.errors import ScenarioError
from walker.push.executors import run_cells
from walker.push.search import (
    _check_backend,
    _check_jobs,
    _check_push,
    _check_resolution,
    find_threshold,
)
from walker.scenario import Scenario

__all__ = [
    "ABLATIONS",
    "MAP_FILE",
    "PLOT_FILE",
    "MapProgress",
    "push_times",
    "map_cells",
    "compute_map",
    "plot_map",
]

# name -> (label, overrides applied after the user's --set)
# (each sets step_adjustment.timing, so that a --set of it cannot make another ablation invalid)
ABLATIONS: dict[str, tuple[str, tuple[str, ...]]] = {
    "feed_forward": (
        "feed-forward only",
        (
            "controller.feedback=false",
            "step_adjustment.enabled=false",
            "step_adjustment.timing=false",
        ),
    ),
    "lqg": (
        "LQG",
        (
            "controller.feedback=true",
            "step_adjustment.enabled=false",
            "step_adjustment.timing=false",
        ),
    ),
    "lqg_step": (
        "LQG + step adjustment",
        (
            "controller.feedback=true",
            "step_adjustment.enabled=true",
            "step_adjustment.timing=false",
        ),
    ),
    "lqg_step_timing": (
        "LQG + step adjustment + timing",
        ("controller.feedback=true", "step_adjustment.enabled=true", "step_adjustment.timing=true"),
    ),
}
MAP_FILE, PLOT_FILE = "map.json", "map.png"


def push_times(scenario: Scenario, step: int, phases: int) -> list[float]:
    """Push start times spread over step ``step`` [s]: (step + (i + 0.5) / phases) SD."""
    sd, dt = scenario.gait.step_duration, scenario.simulation.dt
    # whole physics steps, as the push schedule counts them (so resumed cells match exactly)
    return [round((step + (i + 0.5) / phases) * sd / dt) * dt for i in range(phases)]


def map_cells(directions: int, times: list[float]) -> list[tuple[str, int, float, float]]:
    """Every (ablation, phase index, push time [s], direction [deg]) of a map."""
    angles = [360.0 * j / directions for j in range(directions)]
    return [(a, i, t, d) for a in ABLATIONS for i, t in enumerate(times) for d in angles]


@dataclass(frozen=True)
class MapProgress:
    """Where a map stands (what ``compute_map``'s ``progress`` is told).

    Attributes:
        done: cells in ``map.json``, those of an earlier, resumed run included.
        total: cells in the whole map.
        current: the cell being computed, e.g. ``"lqg 45 deg t = 2.5 s"`` (with several jobs the
            earliest of those running); None once every cell is done.
    """

    done: int
    total: int
    current: str | None


def _cell_label(ablation: str, phase_index: int, time: float, direction: float) -> str:
    return f"{ablation} {direction:g} deg t = {time:g} s"


def _key(ablation: str, time: float, direction: float) -> str:
    return f"{ablation}|{time:.6f}|{direction:.6f}"


def _cell(
    name: str,
    overrides: tuple[str, ...],
    ablation: str,
    time: float,
    direction: float,
    duration: float,
    backend: str,
    resolution: float,
    fork: bool = True,
) -> dict:
    from walker.scenario import load_scenario

    full = (*overrides, *ABLATIONS[ablation][1])
    scenario = load_scenario(name, list(full))
    r = find_threshold(
        scenario,
        direction,
        time=time,
        duration=duration,
        backend=backend,
        resolution=resolution,
        overrides=full,
        fork=fork,
    )
    return {"ablation": ablation, **r.to_dict()}


def _load_existing(path: Path, settings: dict) -> dict:
    if not path.exists():
        return {"settings": settings, "cells": []}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ScenarioError(
            "--out", "out", f"{path} exists but is not a readable map: {exc}"
        ) from None
    if not isinstance(data, dict) or data.get("settings") != settings:
        raise ScenarioError(
            "--out",
            "out",
            f"{path} holds a map made with other settings; use another --out or delete it",
        )
    return data


def compute_map(
    name: str,
    out: Path,
    *,
    overrides: tuple[str, ...] = (),
    directions: int = 16,
    phases: int = 4,
    step: int = 2,
    duration: float = 0.01,
    backend: str = "lipm",
    resolution: float = 5.0,
    jobs: int = 1,
    command: str = "",
    progress: Callable[[MapProgress], None] | None = None,
    fork: bool = True,
) -> dict:
    """Compute the missing cells of ``out/map.json`` (one cell per worker), saving after each.

    ``progress`` is told a ``MapProgress`` before the first missing cell and after every cell.
    """
    from walker.scenario import load_scenario

    for value, option in ((directions, "--directions"), (phases, "--phases")):
        if not isinstance(value, int) or value < 1:
            raise ScenarioError(option, option[2:], f"must be a positive integer, got {value!r}")
    _check_resolution(resolution)
    _check_jobs(jobs)
    base = load_scenario(name, list(overrides))
    if not (1 <= step <= base.gait.steps):
        raise ScenarioError(
            "--step", "step", f"must be a step from 1 to {base.gait.steps}, got {step}"
        )
    times = push_times(base, step, phases)
    for t in times:
        _check_push(base, t, duration)
    _check_backend(base, backend)
    settings = {
        "scenario": name,
        "overrides": list(overrides),
        "backend": backend,
        "directions": directions,
        "phases": phases,
        "step": step,
        "duration_s": duration,
        "resolution_n": resolution,
        "ablations": {k: list(v[1]) for k, v in ABLATIONS.items()},
    }
    path = Path(out) / MAP_FILE
    data = _load_existing(path, settings)
    data["command"] = command or data.get("command", "")
    done = {_key(c["ablation"], c["push_time_s"], c["direction_deg"]) for c in data["cells"]}
    todo = [c for c in map_cells(directions, times) if _key(c[0], c[2], c[3]) not in done]
    total = len(map_cells(directions, times))
    if not todo:
        return data

    finished: set[int] = set()

    def report() -> None:
        if progress is not None:
            running = next((i for i in range(len(todo)) if i not in finished), None)
            current = None if running is None else _cell_label(*todo[running])
            progress(MapProgress(done=len(data["cells"]), total=total, current=current))

    report()
    args = [
        (name, tuple(overrides), a, t, d, duration, backend, resolution, fork)
        for a, _, t, d in todo
    ]
    for n, cell in run_cells(_cell, args, jobs):
        data["cells"].append({"phase_index": todo[n][1], **cell})
        atomic_write_json(path, data)
        finished.add(n)
        report()
    data["cells"].sort(
        key=lambda c: (list(ABLATIONS).index(c["ablation"]), c["push_time_s"], c["direction_deg"])
    )
    atomic_write_json(path, data)
    return data


def plot_map(data: dict, path: Path) -> None:
    """Polar plot per push phase: max force vs direction per ablation, with the LIPM bounds."""
    from matplotlib.figure import Figure  # no pyplot: no global state, renders with Agg

    from walker.atomic import atomic_write_bytes

    cells = data["cells"]
    times = sorted({c["push_time_s"] for c in cells})
    values = [
        v
        for c in cells
        for v in (c["max_force_n"], c["bound_force_n"], c["bound_force_with_step_n"])
        if v is not None
    ]
    rmax = 1.05 * max(values, default=1.0)  # one radial scale for every phase
    fig = Figure(figsize=(max(6.4, 3.6 * len(times)), 4.6), layout="constrained")

    def closed(values: list[float], angles: list[float]) -> tuple[np.ndarray, np.ndarray]:
        a = np.radians(angles)
        return np.append(a, a[:1] + 2 * math.pi), np.append(values, values[:1])

    for n, t in enumerate(times):
        ax = fig.add_subplot(1, len(times), n + 1, projection="polar")
        here = sorted((c for c in cells if c["push_time_s"] == t), key=lambda c: c["direction_deg"])
        for ablation, (label, _) in ABLATIONS.items():
            row = [c for c in here if c["ablation"] == ablation]
            if row and any(c["max_force_n"] is None for c in row):
                ax.plot([], [], label=f"{label}: falls without a push")
            elif row:
                a, v = closed([c["max_force_n"] for c in row], [c["direction_deg"] for c in row])
                ax.plot(a, v, marker="o", ms=3, label=label)
        if here:
            by_dir = {c["direction_deg"]: c for c in here}  # the bounds do not depend on ablation
            ang = sorted(by_dir)
            a, v = closed([by_dir[d]["bound_force_n"] for d in ang], ang)
            ax.plot(a, v, "k:", label="LIPM bound, fixed footsteps")
            a, v = closed([by_dir[d]["bound_force_with_step_n"] for d in ang], ang)
            ax.plot(a, v, "--", color="0.5", label="LIPM bound, one adjusted step")
        ax.set_title(f"push at t = {t:.3f} s", fontsize=10, pad=12)
        ax.set_theta_zero_location("N")  # forward up, left to the left
        ax.set_rmax(rmax)
        ax.tick_params(labelsize=7)
    s = data["settings"]
    fig.suptitle(
        f"{s['scenario']} on {s['backend']}: largest {s['duration_s'] * 1000:g} ms push survived "
        f"[N] (0 deg = forward, 90 deg = left)",
        fontsize=11,
    )
    if times:
        handles, labels = fig.axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=3, fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    atomic_write_bytes(Path(path), buf.getvalue())
