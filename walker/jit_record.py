"""The shipped list of kernels and signatures (``walker/data/jit_signatures.json``), recorded.

``python -m walker.jit_record --write`` runs :data:`RUNS` in this process with an empty kernel
cache and writes each kernel the walks call from Python: its module, name, argument types and
compile time. ``--check`` runs them again (with the cache as it is) and exits 1, naming the
differences, when the shipped file lists other kernels or signatures than the walks call
(``tests/test_jit_warm.py`` runs it). :mod:`walker.jit_warm` compiles from this list.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from walker.jit_warm import ENV_CHILD, SIGNATURES, Entry, load_entries, write_entries

__all__ = ["RUNS", "record", "stale", "main"]

# (scenario, backend): both bundled robots in full body, and the reduced model's walk
RUNS: tuple[tuple[str, str], ...] = (
    ("ten_steps", "mujoco"),
    ("humanoid_ten_steps", "mujoco"),
    ("ten_steps", "lipm"),
)

_NOTE = (
    "The kernels walker's walks call from Python, their argument types (numba's repr) and "
    "compile time [s] on the machine that wrote the file (orders the parallel compile only). "
    "Regenerate: python -m walker.jit_record --write"
)


def record(runs: Sequence[tuple[str, str]] = RUNS) -> list[Entry]:
    """The kernels ``runs`` call from Python, with every signature they were compiled for.

    A kernel entered from Python goes through numba's ``Dispatcher._compile_for_args`` the
    first time each signature is met (a kernel called only from kernels does not: its callers'
    compile includes it). Its time there is its compile time, or its load from the cache.
    """
    import numba.core.dispatcher as dispatcher_module

    import walker

    seen: dict[int, tuple[object, float]] = {}
    original = dispatcher_module.Dispatcher._compile_for_args

    def timed(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            spent = time.perf_counter() - start
            if self.py_func.__module__.startswith("walker."):
                previous = seen.get(id(self), (self, 0.0))[1]
                seen[id(self)] = (self, previous + spent)

    dispatcher_module.Dispatcher._compile_for_args = timed
    was = os.environ.get(ENV_CHILD)
    os.environ[ENV_CHILD] = "1"  # no parallel compile: every kernel is met here, from Python
    try:
        for scenario, backend in runs:
            walker.run(walker.load_scenario(scenario), backend)
    finally:
        dispatcher_module.Dispatcher._compile_for_args = original
        if was is None:
            del os.environ[ENV_CHILD]
        else:
            os.environ[ENV_CHILD] = was
    entries = [
        Entry(
            d.py_func.__module__,
            d.py_func.__name__,
            tuple(sorted(repr(tuple(s)) for s in d.signatures)),
            round(seconds, 2),
        )
        for d, seconds in seen.values()
    ]
    return sorted(entries, key=lambda e: (-e.seconds, e.module, e.name))


def stale(shipped: Sequence[Entry], live: Sequence[Entry]) -> list[str]:
    """How ``shipped`` differs from ``live`` in kernels and signatures ([] when it does not)."""

    def keyed(entries: Sequence[Entry]) -> dict[str, set[str]]:
        return {f"{e.module}.{e.name}": set(e.signatures) for e in entries}

    have, want = keyed(shipped), keyed(live)
    out = [f"not listed: {name}" for name in sorted(want.keys() - have.keys())]
    out += [f"no longer called: {name}" for name in sorted(have.keys() - want.keys())]
    for name in sorted(have.keys() & want.keys()):
        out += [f"{name}: signature not listed: {s}" for s in sorted(want[name] - have[name])]
        out += [f"{name}: signature no longer met: {s}" for s in sorted(have[name] - want[name])]
    return out


def _write(path: Path) -> None:
    """Record :data:`RUNS` with an empty cache (real compile times) and write ``path``."""
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="walker-record-")
    entries = record()
    write_entries(path, entries, note=_NOTE)
    print(f"wrote {len(entries)} kernels to {path}")


def main(argv: Sequence[str] | None = None) -> int:
    """``--write`` the shipped file or ``--check`` it against a live run; the exit status."""
    parser = argparse.ArgumentParser(prog="python -m walker.jit_record", description=__doc__)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", action="store_true", help="record and write the file")
    group.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    parser.add_argument("--path", type=Path, default=SIGNATURES, help="the file")
    args = parser.parse_args(argv)
    if args.write:
        _write(args.path)
        return 0
    problems = stale(load_entries(args.path), record())
    for line in problems:
        print(line)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
