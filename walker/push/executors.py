"""Where the push searches' simulations run: in this process, or on a pool of worker processes.

Every simulation is the scenario with one extra horizontal push appended to its pushes. By
default it is forked at the push (``walker.runner.Walk.fork``): each process simulates the walk up
to the push time once, keeps it (``_WalkCache``, a few per process) and continues a copy of it
with each force, which ends exactly as a fresh ``walker.run`` from t = 0 would; ``fork=False``
runs every one from t = 0 (the cold path, for benchmarks and checks). ``SearchRunner`` runs the
forces a threshold search asks for: one at a time with one job, or, with more, keeping every
worker busy with the forces the sequential search may ask for next (``lattice.speculate``).
``run_cells`` runs the cells of a map, one cell (a whole search) per worker, on a ``cell_pool``:
in this process, on worker processes or on Ray (``--executor ray``, the optional extra
``walker[cluster]``), retrying a failed cell once.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, replace
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from walker.push.lattice import speculate
from walker.scenario import Push, Scenario

if TYPE_CHECKING:
    from walker.runner import Walk

__all__ = [
    "CELL_ATTEMPTS",
    "EXECUTORS",
    "CellFailure",
    "Outcome",
    "SearchRunner",
    "cell_pool",
    "check_executor",
    "run_cells",
    "simulate_push",
]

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
    recover: bool = False,
) -> Outcome:
    """The scenario with the extra push: (survived, status, fall time [s]).

    With ``fork`` the walk up to the push is simulated once per process and forked; without,
    every run starts at t = 0. Both give the same outcome, bit for bit. With ``recover`` a walk
    that has recovered from the push (``Walk.run_until_recovered``) stops there, as survived,
    with the status "recovered"; one that has not goes on to its end, as without ``recover``.
    """
    from walker.runner import Walk

    if fork:
        walk = _WALKS.at(scenario, backend, time).fork((_push(force, time, duration),))
    else:
        walk = Walk(_pushed(scenario, force, time, duration), backend)
    if recover and walk.run_until_recovered(time + duration) is not None:
        return True, "recovered", None
    summary = walk.finish().summary
    return summary["status"] == "ok", str(summary["status"]), summary["fall_time_s"]


def simulate_lattice_push(
    scenario: Scenario,
    direction: NDArray[np.float64],
    resolution: float,
    time: float,
    duration: float,
    backend: str,
    fork: bool,
    recover: bool,
    k: int,
) -> Outcome:
    """``simulate_push`` at the lattice force ``k * resolution`` along the unit ``direction``."""
    force = np.array([*(k * resolution * direction), 0.0])
    return simulate_push(scenario, force, time, duration, backend, fork, recover)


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
        step: int = 1,
    ) -> dict[int, Outcome]:
        """Outcomes that finished, ``needed``'s among them with one job (k -> outcome)."""
        if self._pool is None:
            return {needed: self.run_here(needed)}
        free = self.jobs - len(self._running)
        for k in speculate(outcome, start, cap, free, frozenset(self._running), guess, step):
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


# -- the cells of a map ---------------------------------------------------------------------------
EXECUTORS = ("processes", "ray")
CELL_ATTEMPTS = 2  # a cell that fails (worker lost, simulation error) is retried once
RAY_OBJECT_STORE_BYTES = 100 * 1024**2  # a local Ray's shared memory: cells return small dicts


@dataclass(frozen=True)
class CellFailure:
    """A cell that failed every attempt: why the last one did."""

    reason: str
    attempts: int


def _reason(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None)  # a Ray task error carries the worker's exception
    exc = cause if isinstance(cause, BaseException) else exc
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


class _SerialPool:
    """Cells run here, one at a time, when waited for."""

    capacity = 1

    def __init__(self) -> None:
        self._queue: dict[int, tuple[Callable[..., Any], tuple]] = {}
        self._next = 0

    def submit(self, fn: Callable[..., Any], args: tuple) -> int:
        self._next += 1
        self._queue[self._next] = (fn, args)
        return self._next

    def wait(self, handles: Sequence[int]) -> list[tuple[int, bool, Any]]:
        handle = handles[0]
        fn, args = self._queue.pop(handle)
        try:
            return [(handle, True, fn(*args))]
        except Exception as exc:  # recorded as the cell's failure; Ctrl-C is not an Exception
            return [(handle, False, _reason(exc))]

    def close(self) -> None:
        self._queue.clear()


class _ProcessPool:
    """Cells on ``jobs`` worker processes; a pool that loses a worker is replaced."""

    def __init__(self, jobs: int) -> None:
        self.capacity = jobs
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, fn: Callable[..., Any], args: tuple) -> Future:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.capacity)
        return self._pool.submit(fn, *args)

    def wait(self, handles: Sequence[Future]) -> list[tuple[Future, bool, Any]]:
        done, _ = wait(handles, return_when=FIRST_COMPLETED)
        out = []
        for f in done:
            exc = f.exception()
            if isinstance(exc, BrokenProcessPool) and self._pool is not None:
                # a worker died (killed, out of memory): every cell running with it failed
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
            out.append((f, exc is None, f.result() if exc is None else _reason(exc)))
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None


class _RayPool:
    """Cells as Ray tasks: on a local Ray of ``jobs`` CPUs, or on the cluster at ``address``."""

    def __init__(self, jobs: int, address: str | None) -> None:
        import ray  # checked by cell_pool

        _join_ray_shutdowns()  # a Ray this process stopped must be down before one starts
        self._ray = ray
        if address is None:
            ray.init(
                num_cpus=jobs,
                include_dashboard=False,
                object_store_memory=RAY_OBJECT_STORE_BYTES,
                log_to_driver=False,
                configure_logging=False,
            )
            self.capacity = jobs
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
            self.capacity = max(1, int(ray.cluster_resources().get("CPU", 1)))
        # retries are this module's (CELL_ATTEMPTS), whatever the failure: none from Ray itself
        self._call = ray.remote(max_retries=0, num_cpus=1)(_call)

    def submit(self, fn: Callable[..., Any], args: tuple) -> Any:
        return self._call.remote(fn, args)

    def wait(self, handles: Sequence[Any]) -> list[tuple[Any, bool, Any]]:
        ray = self._ray
        done, _ = ray.wait(list(handles), num_returns=1)
        out = []
        for ref in done:
            try:
                out.append((ref, True, ray.get(ref)))
            except Exception as exc:  # the task raised, or its worker or node was lost
                out.append((ref, False, _reason(exc)))
        return out

    def close(self) -> None:
        # Stopping a local Ray takes 1.1-1.4 s here (its processes end one by one): it goes on
        # in a thread while the caller writes and draws the map, and the interpreter waits for
        # it at exit (the thread is not a daemon). ray.init cannot run off the main thread (its
        # driver then loses the GCS within a minute); ray.shutdown can.
        thread = threading.Thread(target=self._ray.shutdown, name="walker-ray-shutdown")
        thread.start()
        _RAY_SHUTDOWNS.append(thread)


_RAY_SHUTDOWNS: list[threading.Thread] = []  # stops of Ray begun by _RayPool.close


def _join_ray_shutdowns() -> None:
    while _RAY_SHUTDOWNS:
        _RAY_SHUTDOWNS.pop().join()


def _call(fn: Callable[..., Any], args: tuple) -> Any:
    return fn(*args)


def check_executor(executor: str, address: str | None) -> None:
    """Refuse an unknown executor, an address without Ray, and Ray when it is not installed.

    Raises:
        ScenarioError: naming ``--executor`` or ``--address``.
    """
    from walker.errors import ScenarioError

    if executor not in EXECUTORS:
        raise ScenarioError(
            "--executor", "executor", f"must be one of {', '.join(EXECUTORS)}, got {executor!r}"
        )
    if address is not None and executor != "ray":
        raise ScenarioError("--address", "address", "joins a Ray cluster: needs --executor ray")
    if executor == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ScenarioError(
                "--executor",
                "executor",
                "ray is not installed; install it with pip install 'walker[cluster]'",
            ) from None


@contextmanager
def cell_pool(executor: str = "processes", jobs: int = 1, address: str | None = None):
    """Where a map's cells run: here (processes, one job), on worker processes, or on Ray."""
    check_executor(executor, address)
    if executor == "ray":
        pool: Any = _RayPool(jobs, address)
    elif jobs == 1:
        pool = _SerialPool()
    else:
        pool = _ProcessPool(jobs)
    try:
        yield pool
    finally:
        pool.close()


def run_cells(
    fn: Callable[..., Any],
    n: int,
    args_for: Callable[[int], tuple | None],
    pool: Any,
) -> Iterator[tuple[int, Any]]:
    """``fn(*args_for(i))`` for cells ``i`` in ``range(n)``: (i, result or ``CellFailure``).

    ``args_for(i)`` is asked when the cell could start and returns None while it must wait
    (a map cell waits for the one it is warm-started from); it sees every result yielded so far.
    Cells start in order as the pool has room, and are yielded as they finish (in order with
    one job). A cell that fails is run again, up to ``CELL_ATTEMPTS`` in all.
    """
    waiting = list(range(n))
    attempts = dict.fromkeys(waiting, 0)
    running: dict[Any, int] = {}
    while waiting or running:
        for i in list(waiting):
            if len(running) >= pool.capacity:
                break
            args = args_for(i)
            if args is not None:
                waiting.remove(i)
                attempts[i] += 1
                running[pool.submit(fn, args)] = i
        if not running:
            raise RuntimeError(f"cells {waiting} wait for cells that never finish")
        for handle, ok, value in pool.wait(list(running)):
            i = running.pop(handle)
            if ok:
                yield i, value
            elif attempts[i] < CELL_ATTEMPTS:
                waiting.insert(0, i)  # first in line again
            else:
                yield i, CellFailure(value, attempts[i])
