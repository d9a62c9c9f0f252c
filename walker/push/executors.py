"""Where the push searches' simulations run: in this process, or on a pool of worker processes.

Every simulation is the scenario with one extra horizontal push appended to its pushes. By
default it is forked at the push (``walker.runner.Walk.fork``): each process simulates the walk up
to the push time once, keeps it (``_WalkCache``, a few per process) and continues a copy of it
with each force, which ends exactly as a fresh ``walker.run`` from t = 0 would; ``fork=False``
runs every one from t = 0 (the cold path, for benchmarks and checks). ``SearchRunner`` runs the
forces a threshold search asks for: one at a time with one job, or, with more, keeping every
worker busy with the forces the sequential search may ask for next (``lattice.speculate``).
``run_cells`` runs the cells of a map, one cell (a whole search) per worker.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, as_completed, wait
from dataclasses import replace
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from walker.push.lattice import speculate
from walker.scenario import Push, Scenario

if TYPE_CHECKING:
    from walker.runner import Walk

__all__ = ["Outcome", "simulate_push", "SearchRunner", "run_cells"]

Outcome = tuple[bool, str, float | None]  # survived, status, fall time [s]


WALKS_KEPT = 4  # walks run up to a push kept per process (a map's cell needs one)


class _WalkCache:
    """Walks run up to a push time, kept per process and forked for every force pushed there.

    Keyed by the scenario's ``repr`` (exact: it spells every float so that it reads back the
    same, and tells -0.0 from 0.0), the backend and the push's physics step; the walks kept are
    never advanced again (``Walk.fork`` copies). The least recently used goes first.
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._walks: OrderedDict[tuple, Walk] = OrderedDict()

    def at(self, scenario: Scenario, backend: str, time: float) -> Walk:
        """The scenario's walk run up to ``time`` [s] (simulated on the first call)."""
        from walker.runner import Walk

        key = (repr(scenario), backend, int(round(time / scenario.simulation.dt)))
        walk = self._walks.get(key)
        if walk is None:
            walk = Walk(scenario, backend)
            walk.run_until(time)
            self._walks[key] = walk
            while len(self._walks) > self.size:
                self._walks.popitem(last=False)
        else:
            self._walks.move_to_end(key)
        return walk


# One per process, as functools.lru_cache would be: pool and Ray workers live for many tasks.
_WALKS = _WalkCache(WALKS_KEPT)


def _push(force: NDArray, time: float, duration: float) -> Push:
    return Push(time=time, duration=duration, force=tuple(float(f) for f in force), point="com")


def _pushed(scenario: Scenario, force: NDArray, time: float, duration: float) -> Scenario:
    return replace(scenario, pushes=(*scenario.pushes, _push(force, time, duration)))


def simulate_push(
    scenario: Scenario,
    force: NDArray,
    time: float,
    duration: float,
    backend: str,
    fork: bool = True,
) -> Outcome:
    """The scenario with the extra push: (survived, status, fall time [s]).

    With ``fork`` the walk up to the push is simulated once per process and forked; without,
    every run starts at t = 0. Both give the same outcome, bit for bit.
    """
    if fork:
        walk = _WALKS.at(scenario, backend, time).fork((_push(force, time, duration),))
        summary = walk.finish().summary
    else:
        from walker.runner import run

        summary = run(_pushed(scenario, force, time, duration), backend=backend).summary
    return summary["status"] == "ok", str(summary["status"]), summary["fall_time_s"]


def simulate_lattice_push(
    scenario: Scenario,
    direction: NDArray[np.float64],
    resolution: float,
    time: float,
    duration: float,
    backend: str,
    fork: bool,
    k: int,
) -> Outcome:
    """``simulate_push`` at the lattice force ``k * resolution`` along the unit ``direction``."""
    force = np.array([*(k * resolution * direction), 0.0])
    return simulate_push(scenario, force, time, duration, backend, fork)


class SearchRunner:
    """Runs a threshold search's simulations: ``simulate(k)`` for lattice forces k.

    With ``jobs == 1`` each ``advance`` runs the force the search needs, here. With more, a pool
    of ``jobs`` processes is kept busy with what the search may ask next, and ``advance`` returns
    whatever has finished once at least one has: results of speculations it never asks for are
    true outcomes too, so they cannot mislead it. ``simulate`` must be picklable then (a
    ``functools.partial`` of a module-level function). ``sims`` counts the simulations started.
    """

    def __init__(self, simulate: Callable[[int], Outcome], jobs: int) -> None:
        self.simulate = simulate
        self.jobs = jobs
        self.sims = 0
        self._pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
        self._running: dict[int, Future] = {}

    def advance(
        self,
        outcome: dict[int, bool],
        start: int,
        cap: int,
        needed: int,
        guess: int | None = None,
    ) -> dict[int, Outcome]:
        """Outcomes that finished, ``needed``'s among them with one job (k -> outcome)."""
        if self._pool is None:
            return {needed: self.run_here(needed)}
        free = self.jobs - len(self._running)
        for k in speculate(outcome, start, cap, free, frozenset(self._running), guess):
            self._running[k] = self._pool.submit(self.simulate, k)
            self.sims += 1
        wait(self._running.values(), return_when=FIRST_COMPLETED)
        done = [k for k, f in self._running.items() if f.done()]
        return {k: self._running.pop(k).result() for k in done}

    def run_here(self, k: int) -> Outcome:
        """One simulation in this process (the search's confirmations)."""
        self.sims += 1
        return self.simulate(k)

    def close(self) -> None:
        """Stop the pool without waiting for speculations the search no longer needs."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def __enter__(self) -> SearchRunner:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def run_cells(
    fn: Callable[..., Any], cells: Sequence[tuple], jobs: int
) -> Iterator[tuple[int, Any]]:
    """``fn(*cell)`` for every cell: (index into ``cells``, result), in order with one job and as
    they finish with more (``jobs`` processes, one cell each)."""
    if jobs == 1:
        for i, cell in enumerate(cells):
            yield i, fn(*cell)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(fn, *cell): i for i, cell in enumerate(cells)}
        for f in as_completed(futures):
            yield futures[f], f.result()
