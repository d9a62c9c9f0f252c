"""Push-threshold maps: thresholds over push direction and push phase, for four ablations.

The cells are (ablation, push phase, direction). Ablations: feed-forward only
(``controller.feedback=false``), LQG with fixed footsteps, LQG with step adjustment, LQG with step
adjustment and step timing adaptation (``step_adjustment.timing=true``). Push times
are spread over one step of the walk (``--step``, default step 2: the paper's push at t = 2.5 s
is its middle): t = step SD + (i + 0.5) / phases SD.

``DIR/map.json`` is rewritten (atomically) after every finished cell, so an interrupted map resumes
where it stopped: a rerun with the same settings computes only the missing cells, whichever
executor (worker processes or Ray) made the others. A cell whose search fails twice is listed
under ``failed`` with the reason, never as a threshold, and a rerun tries it again. ``DIR/map.png``
is a polar plot per push phase, one curve per ablation, with the LIPM bounds drawn in.

Each cell's search starts from the threshold of a neighbour that is already done (the next
direction towards direction 0, or for direction 0 the previous ablation's cell) instead of the
default first force: two simulations when the thresholds agree. Which neighbour is fixed in
advance, so the map does not depend on the order cells finish in, and it is the cold map
wherever survival is monotone in the force (``walker.push.lattice``).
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
from walker.push.executors import CellFailure, cell_pool, check_executor, run_cells
from walker.push.search import (
    _check_backend,
    _check_jobs,
    _check_push,
    _check_resolution,
    find_threshold,
)
from walker.scenario import Scenario
from walker.versions import machine, provenance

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


def map_cells(
    directions: int, times: list[float], ablations: tuple[str, ...] = tuple(ABLATIONS)
) -> list[tuple[str, int, float, float]]:
    """Every (ablation, phase index, push time [s], direction [deg]) of a map."""
    angles = [360.0 * j / directions for j in range(directions)]
    return [(a, i, t, d) for a in ablations for i, t in enumerate(times) for d in angles]


def check_ablations(ablations: tuple[str, ...]) -> tuple[str, ...]:
    """The ablations of a map, in ``ABLATIONS``' order (each adds to the one before); a name
    not among them, a repeat or none at all is bad input (``--ablations``)."""
    names = list(ABLATIONS)
    unknown = [a for a in ablations if a not in ABLATIONS]
    if unknown or not ablations or len(set(ablations)) != len(ablations):
        got = ",".join(ablations) or "nothing"
        raise ScenarioError(
            "--ablations",
            "ablations",
            f"must be distinct names from {', '.join(names)} (comma-separated), got {got}",
        )
    return tuple(sorted(ablations, key=names.index))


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
    guess: float | None = None,
    recover: bool = True,
    guess_step: float | None = None,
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
        guess_force=guess,
        recover=recover,
        guess_step=guess_step,
    )
    # where the cell was computed (a Ray cluster's nodes may differ): see walker.versions
    return {"ablation": ablation, **r.to_dict(), "machine": machine()}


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
    recover: bool = True,
    warm: bool = True,
    warm_step: float = 0.0,
    executor: str = "processes",
    address: str | None = None,
    ablations: tuple[str, ...] = tuple(ABLATIONS),
) -> dict:
    """Compute the missing cells of ``out/map.json`` (one cell per worker), saving after each.

    Args:
        fork: fork each search's walk at the push (``find_threshold``'s ``fork``).
        recover: stop a survived walk once it has recovered (``find_threshold``'s ``recover``).
        warm: start each cell's search from a finished neighbour's threshold (``_warm_source``;
            the same answers as cold searches wherever survival is monotone in the force, see
            ``walker.push.lattice``); False starts every search from the default force.
        warm_step: a warm search's first step away from its guess, as a fraction of the guess
            (0, the default: one resolution). A tenth brackets the default full-body map's cells
            in about a fifth fewer simulations; where survival is not monotone in the force it
            can name another real transition than the default does (see docs/pushes.md).
        executor: "processes" (``jobs`` worker processes; here with one job) or "ray"
            (``walker[cluster]``): on a local Ray of ``jobs`` CPUs, or on the cluster at
            ``address``. The map is the same whichever ran it, and resumes from either.
        ablations: which of ``ABLATIONS`` the map has (default all four; kept in their order).
        progress: told a ``MapProgress`` before the first missing cell and after every cell.

    A cell that fails (a simulation error, a lost worker) is tried once more, then recorded
    under ``failed`` with the reason and never as a threshold; a rerun tries it again.
    """
    from walker.scenario import load_scenario

    ablations = _check_map_options(directions, phases, resolution, jobs, ablations, warm_step)
    check_executor(executor, address)
    base = load_scenario(name, list(overrides))
    times = _map_push_times(base, step, phases, duration, backend)
    settings = _map_settings(
        name, overrides, backend, directions, phases, step, duration, resolution, ablations
    )
    if warm_step > 0.0:  # a map made without the option has no such key: it resumes as made
        settings["warm_step"] = float(warm_step)
    path = Path(out) / MAP_FILE
    data = _load_existing(path, settings)
    data["command"] = command or data.get("command", "")
    data.setdefault("failed", [])
    run = _MapRun(
        path, data, times, map_cells(directions, times, ablations), directions, ablations,
        (name, tuple(overrides)), (duration, backend, resolution, fork), recover, warm,
        warm_step, progress,
    )  # fmt: skip
    if not run.todo:
        return data
    data["generated_at"] = provenance()  # the code and machine of the run that computes cells
    run.report()
    with cell_pool(executor, jobs, address) as pool:
        for i, value in run_cells(_cell, len(run.todo), run.args_for, pool):
            run.record(i, value)
            run.report()
    _sort_cells(data, ablations)
    atomic_write_json(path, data)
    return data


def _check_map_options(
    directions: int,
    phases: int,
    resolution: float,
    jobs: int,
    ablations: tuple[str, ...],
    warm_step: float,
) -> tuple[str, ...]:
    """Refuse bad map options (``ScenarioError`` naming the option), in the order the CLI lists
    them; returns the ablations in ``ABLATIONS``' order."""
    for value, option in ((directions, "--directions"), (phases, "--phases")):
        if not isinstance(value, int) or value < 1:
            raise ScenarioError(option, option[2:], f"must be a positive integer, got {value!r}")
    _check_resolution(resolution)
    _check_jobs(jobs)
    ablations = check_ablations(tuple(ablations))
    if not (isinstance(warm_step, (int, float)) and 0.0 <= warm_step <= 1.0):
        raise ScenarioError(
            "--warm-step", "warm_step", f"must be a fraction from 0 to 1, got {warm_step!r}"
        )
    return ablations


def _map_push_times(
    base: Scenario, step: int, phases: int, duration: float, backend: str
) -> list[float]:
    """The map's push times (``push_times``), once the step, every push window and the backend
    are checked against the scenario."""
    if not (1 <= step <= base.gait.steps):
        raise ScenarioError(
            "--step", "step", f"must be a step from 1 to {base.gait.steps}, got {step}"
        )
    times = push_times(base, step, phases)
    for t in times:
        _check_push(base, t, duration)
    _check_backend(base, backend)
    return times


def _map_settings(
    name: str,
    overrides: tuple[str, ...],
    backend: str,
    directions: int,
    phases: int,
    step: int,
    duration: float,
    resolution: float,
    ablations: tuple[str, ...],
) -> dict:
    """What makes a map this map: a ``map.json`` resumes only when its settings are these."""
    return {
        "scenario": name,
        "overrides": list(overrides),
        "backend": backend,
        "directions": directions,
        "phases": phases,
        "step": step,
        "duration_s": duration,
        "resolution_n": resolution,
        "ablations": {k: list(ABLATIONS[k][1]) for k in ablations},
    }


class _MapRun:
    """The missing cells of one map, and what ``run_cells`` asks about them as they finish.

    ``args_for`` gives a cell's ``_cell`` arguments once its warm-start source is done (None
    until then), ``record`` files a finished cell (a threshold or a ``CellFailure``) and saves
    ``map.json``, ``report`` tells ``progress`` where the map stands."""

    def __init__(
        self,
        path: Path,
        data: dict,
        times: list[float],
        cells: list[tuple[str, int, float, float]],
        directions: int,
        ablations: tuple[str, ...],
        scenario: tuple[str, tuple[str, ...]],
        search: tuple[float, str, float, bool],
        recover: bool,
        warm: bool,
        warm_step: float,
        progress: Callable[[MapProgress], None] | None,
    ) -> None:
        self.path, self.data, self.times = path, data, times
        self.directions, self.ablations = directions, ablations
        self.scenario, self.search = scenario, search
        self.recover, self.warm, self.warm_step = recover, warm, warm_step
        self.progress = progress
        self.results = {
            _key(c["ablation"], c["push_time_s"], c["direction_deg"]): c for c in data["cells"]
        }
        self.todo = [c for c in cells if _key(c[0], c[2], c[3]) not in self.results]
        self.total = len(cells)
        self.angles = sorted({c[3] for c in cells})
        self.keys = [_key(a, t, d) for a, _, t, d in self.todo]
        self.unfinished = set(self.keys)
        self.failed_now: set[str] = set()

    def args_for(self, i: int) -> tuple | None:
        """Cell ``i``'s ``_cell`` arguments, with its warm start; None while its source runs
        (the guess each cell starts from is fixed in advance)."""
        ablation, phase, t, d = self.todo[i]
        guess = None
        source = (
            _warm_source(ablation, phase, self.angles.index(d), self.directions, self.ablations)
            if self.warm
            else None
        )
        if source is not None:
            s_ablation, s_phase, s_direction = source
            source_key = _key(s_ablation, self.times[s_phase], self.angles[s_direction])
            if source_key in self.unfinished:
                return None  # wait for it: the guess each cell starts from is fixed
            if source_key in self.results:  # else it failed: start cold
                guess = self.results[source_key]["max_force_n"]  # None: it fell unpushed
        warm_step = self.warm_step
        guess_step = warm_step * guess if guess is not None and warm_step > 0.0 else None
        (name, overrides), (duration, backend, resolution, fork) = self.scenario, self.search
        return (
            name, overrides, ablation, t, d, duration, backend, resolution, fork, guess,
            self.recover, guess_step,
        )  # fmt: skip

    def report(self) -> None:
        """Tell ``progress`` the cells done and the earliest one still running."""
        if self.progress is not None:
            running = next((i for i, k in enumerate(self.keys) if k in self.unfinished), None)
            current = None if running is None else _cell_label(*self.todo[running])
            done = len(self.data["cells"]) + len(self.failed_now)
            self.progress(MapProgress(done=done, total=self.total, current=current))

    def record(self, i: int, value: dict | CellFailure) -> None:
        """File cell ``i``'s outcome: a failure under ``failed`` (never as a threshold), else
        its threshold under ``cells``."""
        ablation, phase, t, d = self.todo[i]
        if isinstance(value, CellFailure):  # never written as a threshold
            record = {
                "ablation": ablation, "phase_index": phase, "push_time_s": t,
                "direction_deg": d, "failure": value.reason, "attempts": value.attempts,
            }  # fmt: skip
            self._save(self.keys[i], record, failed=True)
        else:
            self._save(self.keys[i], {"phase_index": phase, **value}, failed=False)

    def _save(self, key: str, record: dict, failed: bool) -> None:
        """Replace the cell's earlier failure (if any) by ``record`` and rewrite ``map.json``."""
        data = self.data
        self.unfinished.discard(key)
        data["failed"] = [f for f in data["failed"] if _key(*_cell_id(f)) != key]
        if failed:
            data["failed"].append(record)
            self.failed_now.add(key)
        else:
            data["cells"].append(record)
            self.results[key] = record
        atomic_write_json(self.path, data)


def _sort_cells(data: dict, ablations: tuple[str, ...]) -> None:
    """Sort the cells and failures by ablation (in the map's order), push time, direction."""
    order = list(ablations)
    for group in ("cells", "failed"):
        data[group].sort(
            key=lambda c: (order.index(c["ablation"]), c["push_time_s"], c["direction_deg"])
        )


def _cell_id(cell: dict) -> tuple[str, float, float]:
    return cell["ablation"], cell["push_time_s"], cell["direction_deg"]


def _warm_source(
    ablation: str,
    phase: int,
    direction: int,
    directions: int,
    ablations: tuple[str, ...] = tuple(ABLATIONS),
) -> tuple[str, int, int] | None:
    """The cell a map cell is warm-started from: (ablation, phase index, direction index).

    The neighbouring direction one step nearer to direction 0 (directions fan out both ways
    from it, so a map of n directions has two chains of n / 2), and for direction 0 the
    previous ablation's (of the map's ``ablations``); the first ablation's direction 0 starts
    cold. Fixed in advance, so a
    cell's guess does not depend on which cells happened to finish first.
    """
    if direction > 0:
        return (
            ablation,
            phase,
            direction - 1 if direction <= directions // 2 else (direction + 1) % directions,
        )
    index = ablations.index(ablation)
    return (ablations[index - 1], phase, 0) if index > 0 else None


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
