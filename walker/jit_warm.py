"""Compiling the kernels on every core when a full-body run finds the kernel cache cold.

numba compiles a kernel at its first call, one after another, on one core. The kernels a
full-body walk calls from Python, and their argument types, are listed in
``walker/data/jit_signatures.json`` (written by ``python -m walker.jit_record --write``; a test
fails when it no longer matches a live run's). :func:`warm_kernels`, called once as the full-body
walk is built, looks each listed signature up in numba's cache index; when more than a few
seconds of compiling are missing, it starts helper processes (one fewer than the usable cores, at
most :data:`MAX_HELPERS`) that compile a share each into the same cache while this process
compiles the rest, then waits for them. The shares are drawn from one list, longest compile
first, each kernel claimed by whoever gets to it first (a file created exclusively), so every
kernel is compiled once. The walk then loads the helpers' kernels from the cache at their first
call. The machine code is the same whichever process compiled it, so the run's floats are too.

- **Warm cache**: the lookup reads one small index file per kernel; no helper starts.
- **A kernel or signature the file lacks** compiles lazily at its first call, as any does.
- **A helper that fails or is killed**: what it had not cached compiles lazily in the walk.
  Helpers print nothing (their output goes to the null device), start no helpers themselves
  (``WALKER_JIT_CHILD``) and stop before their next kernel once their parent has exited.
- **Many walker processes at once** (``--jobs 2``, pytest-xdist): a process that finds the cache
  cold takes an exclusive lock (``walker-warm.lock`` in the cache directory, released by the
  operating system if it dies) for its compile; another process that finds the cache cold waits
  for that lock, then finds the kernels cached. So one cold cache has one set of helpers.
- **Cache files written by two processes**: numba writes each index and data file to a
  temporary name and renames it over the old one (``numba.core.caching._CacheFile``), so a reader
  sees a whole file. Each listed kernel is claimed by one process, so no two write its index;
  a kernel called only from kernels may be compiled by two callers' processes, for its one
  signature, and both write the same entry. (numba's index is read, extended and written back:
  two processes adding two different signatures of one function at once could lose one or
  mismatch a data file, which is why one cold cache gets one compile at a time.)
- **What it costs**: a helper spends about 1.5 s of CPU importing walker before it compiles,
  and numba's own start again; on two idle cores the first run's compile takes about 0.7 of
  its time on one. Where every core is busy with other work it cannot help (Linux shares the
  CPU between sessions, not processes, when ``sched_autogroup`` is on).
- **Nothing happens** under ``WALKER_NO_JIT``, with one usable core, without ``fcntl``
  (Windows), or when the cache directory cannot hold the lock file (read-only).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from walker.jit import cache_dir, jit_enabled

__all__ = [
    "SIGNATURES",
    "Entry",
    "load_entries",
    "write_entries",
    "missing",
    "warm_kernels",
    "compile_entries",
]

SIGNATURES = Path(__file__).with_name("data") / "jit_signatures.json"
ENV_CHILD = "WALKER_JIT_CHILD"
MAX_HELPERS = 3
MIN_MISSING_S = 2.0  # less compiling than this [s] does not pay for a helper's start (~1.5 s)
LOCK_NAME = "walker-warm.lock"
LOCK_WAIT_S = 600.0  # longest wait for another process's compile [s]; then compile lazily
HELPER_WAIT_S = 120.0  # longest wait for the helpers once this share is done [s]; then stopped
LOCK_POLL_S = 0.05

try:
    import fcntl
except ImportError:  # Windows: no parallel compile
    fcntl = None  # type: ignore[assignment]


@dataclass(frozen=True)
class Entry:
    """A kernel a walk calls from Python: where it is, its signatures, its compile time.

    Attributes:
        module: the module that defines it, e.g. ``walker.sim.mujoco_kernels``.
        name: its name in that module.
        signatures: each argument-type tuple as ``repr`` gives it (numba types).
        seconds: its compile time when the file was written [s] (orders the shares only).
    """

    module: str
    name: str
    signatures: tuple[str, ...]
    seconds: float


def load_entries(path: Path = SIGNATURES) -> list[Entry]:
    """The kernels of ``path`` (default: the shipped file; ``write_entries``' format), longest
    compile first (a stable sort: a list written in that order reads back in it)."""
    rows = json.loads(path.read_text())["kernels"]
    entries = [Entry(r["module"], r["name"], tuple(r["signatures"]), r["seconds"]) for r in rows]
    return sorted(entries, key=lambda e: -e.seconds)


def write_entries(path: Path, entries: Sequence[Entry], **extra: str) -> None:
    """Write ``entries`` to ``path`` as ``load_entries`` reads them, with ``extra`` fields."""
    document = {**extra, "kernels": [asdict(e) for e in entries]}
    path.write_text(json.dumps(document, indent=1) + "\n")


def _dispatcher(entry: Entry):
    """The entry's numba dispatcher, or None (gone, renamed, or not a cached kernel)."""
    try:
        obj = getattr(importlib.import_module(entry.module), entry.name)
    except (ImportError, AttributeError):
        return None
    cache = getattr(obj, "_cache", None)
    return obj if getattr(cache, "_cache_file", None) is not None else None


def parse_signature(text: str) -> tuple:
    """An argument-type tuple from its ``repr`` (evaluated among ``numba.core.types``' names)."""
    from numba.core import types

    value = eval(text, {"__builtins__": {}}, vars(types))  # noqa: S307 (walker's own data file)
    return tuple(value)


def _cached(dispatcher, signature: tuple) -> bool:
    """Whether numba's cache holds ``signature`` of ``dispatcher`` (for this source and CPU)."""
    cache = dispatcher._cache
    key = cache._index_key(signature, dispatcher.targetctx.codegen())
    return key in cache._cache_file._load_index()


def missing(entries: Sequence[Entry]) -> list[Entry]:
    """The entries with a signature the cache lacks ([] when numba's cache cannot be read)."""
    out = []
    try:
        for entry in entries:
            dispatcher = _dispatcher(entry)
            if dispatcher is not None and not all(
                _cached(dispatcher, parse_signature(s)) for s in entry.signatures
            ):
                out.append(entry)
    except Exception:  # numba's cache internals are not its API: then compile lazily
        return []
    return out


def _claim(claims: Path, index: int) -> bool:
    """True for the first process that claims kernel ``index`` of a compile."""
    try:
        os.close(os.open(claims / f"{index}.claim", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def compile_entries(
    entries: Sequence[Entry],
    claims: Path | None = None,
    go_on: Callable[[], bool] = lambda: True,
) -> None:
    """Compile (or load from the cache) each entry's signatures, in order.

    Args:
        entries: the kernels.
        claims: a directory shared with other processes compiling the same list: an entry is
            compiled only by the process that claims it first. None: compile all.
        go_on: asked before each entry; False stops.
    """
    for index, entry in enumerate(entries):
        if not go_on():
            return
        if claims is not None and not _claim(claims, index):
            continue
        dispatcher = _dispatcher(entry)
        for text in entry.signatures if dispatcher is not None else ():
            try:
                dispatcher.compile(parse_signature(text))
            except Exception:  # a stale signature: the walk's own call compiles what it needs
                continue


def _usable_cores() -> int:
    """The cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@contextlib.contextmanager
def _cache_lock() -> Iterator[bool]:
    """The cache directory's warm lock, held while the block runs; False if it cannot be had."""
    try:
        path = cache_dir()
        path.mkdir(parents=True, exist_ok=True)
        handle = open(path / LOCK_NAME, "a")  # noqa: SIM115 (held across the yield)
    except OSError:
        yield False
        return
    try:
        deadline = time.monotonic() + LOCK_WAIT_S
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except OSError:
                if time.monotonic() > deadline:
                    yield False
                    return
                time.sleep(LOCK_POLL_S)
        yield True
    finally:
        handle.close()  # releases the lock


def _worth_helpers(todo: Sequence[Entry]) -> bool:
    """Enough missing compile time for helpers to pay."""
    return len(todo) > 1 and sum(e.seconds for e in todo) >= MIN_MISSING_S


_WARM: set[str] = set()  # the cache directories this process has found or made warm


def warm_kernels() -> None:
    """Compile the listed kernels the cache lacks on all usable cores (see the module doc).

    Once per cache directory and process: looking the kernels up costs a few milliseconds,
    which the many walks of one push search or map would pay each."""
    if not jit_enabled() or os.environ.get(ENV_CHILD) or fcntl is None:
        return
    where = str(cache_dir())
    if where in _WARM:
        return
    _WARM.add(where)
    helpers = min(_usable_cores() - 1, MAX_HELPERS)
    if helpers < 1:
        return
    try:
        entries = load_entries()
    except (OSError, ValueError, KeyError, TypeError):
        return
    if not _worth_helpers(missing(entries)):
        return
    with _cache_lock() as locked:
        todo = missing(entries) if locked else []  # another process may have compiled them
        if _worth_helpers(todo):
            _compile_in_parallel(todo, helpers)


_CHILD_CODE = (
    "import sys; sys.path.insert(0, sys.argv[1]); "
    "from walker.jit_warm import _child_main; _child_main(sys.argv[2:])"
)


def _compile_in_parallel(todo: Sequence[Entry], helpers: int) -> None:
    """Compile ``todo`` here and in ``helpers`` child processes, and wait for them."""
    claims = Path(tempfile.mkdtemp(prefix="walker-warm-"))
    procs: list[subprocess.Popen] = []
    try:
        write_entries(claims / "entries.json", todo)
        root = str(Path(__file__).resolve().parent.parent)  # the walker this process runs
        env = os.environ | {ENV_CHILD: "1", "NUMBA_CACHE_DIR": str(cache_dir())}
        for _ in range(helpers):
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-c", _CHILD_CODE, root, str(claims), str(os.getpid())],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    env=env,
                    close_fds=True,
                )
            )
        compile_entries(todo, claims)
        deadline = time.monotonic() + HELPER_WAIT_S
        for proc in procs:
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
    except OSError:  # no helper could start, or no claims directory: compile lazily
        pass
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        shutil.rmtree(claims, ignore_errors=True)


def _child_main(argv: Sequence[str]) -> None:
    """A helper: compile the claims directory's entries that no other process claims first."""
    claims, parent = Path(argv[0]), int(argv[1])
    entries = load_entries(claims / "entries.json")  # in the parent's order
    compile_entries(entries, claims, go_on=lambda: os.getppid() == parent and claims.is_dir())
