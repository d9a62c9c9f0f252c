"""Compiled kernels: numba's ``njit`` with walker's cache directory and the ``WALKER_NO_JIT`` switch.

The per-tick arithmetic that pays to compile (the stabilizer's, the IK's, the MuJoCo robot's) is
written as plain functions of floats and NumPy arrays in the ``*_kernels`` modules and decorated
with :func:`kernel`. With numba (a dependency: wheels for Linux, macOS and Windows, no compiler at
install) each becomes a machine-code function, compiled on its first call and cached on disk, so
that later processes load it instead of compiling it again.

- **The cache** is a user cache directory (``platformdirs.user_cache_dir("walker")``, under it
  ``numba/``), never the installed package's own directory, so that a read-only install works.
  ``NUMBA_CACHE_DIR``, when set, wins (numba's own variable).
- **``WALKER_NO_JIT=1``** runs the same functions as interpreted Python: numba is not imported at
  all. The kernels use only IEEE arithmetic in a fixed order (no ``fastmath``) and, where a
  kernel solves or multiplies matrices, the BLAS and LAPACK routines NumPy itself calls on the
  same operands (``walker.kinematics.lapack``), so both ways give the same floats; the tests run
  a small case both ways and compare each such kernel with its interpreted self bit for bit.

numba is imported by the first module that defines kernels, not by ``import walker``: a command
that never reaches the full-body loop (``walker list``, bad input) does not pay for it.

- **A cold cache** (the first run after install, or after an upgrade) is compiled on all usable
  cores: as a full-body walk is built, :mod:`walker.jit_warm` looks up the kernels listed in
  ``walker/data/jit_signatures.json`` (their argument types, recorded from live walks of both
  bundled robots by ``python -m walker.jit_record --write``; a test fails when the list is
  stale) and, if more than a couple of seconds of compiling are missing, starts helper processes
  that compile a share each into the same cache while the walking process compiles the rest.
  A warm cache costs the lookup only (a few milliseconds); anything the list lacks compiles at
  its first call, as above. The cached machine code, hence every float, is the same either way.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

__all__ = ["ENV_NO_JIT", "jit_enabled", "cache_dir", "kernel", "inline"]

ENV_NO_JIT = "WALKER_NO_JIT"

F = TypeVar("F", bound=Callable)


def jit_enabled() -> bool:
    """False when ``WALKER_NO_JIT`` is set to anything but ``""`` or ``"0"``."""
    return os.environ.get(ENV_NO_JIT, "").strip() in ("", "0")


def cache_dir() -> Path:
    """Where compiled kernels are cached: ``NUMBA_CACHE_DIR`` if set, else the user cache dir."""
    explicit = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    if explicit:
        return Path(explicit)
    import platformdirs

    return Path(platformdirs.user_cache_dir("walker", appauthor=False)) / "numba"


_configured = False


def _numba():
    """numba, with its cache pointed at :func:`cache_dir` (once per process)."""
    global _configured
    import numba

    if not _configured:
        path = cache_dir()
        path.mkdir(parents=True, exist_ok=True)
        # numba reads config.CACHE_DIR when a cached function is decorated, not only at import
        numba.config.CACHE_DIR = str(path)
        _configured = True
    return numba


def kernel(fn: F) -> F:
    """``fn`` compiled by numba (nopython, cached on disk), or ``fn`` itself under WALKER_NO_JIT.

    Compilation happens at the first call with a new argument signature; the cached machine code
    makes later processes skip it. The function keeps its Python original as ``.py_func`` either
    way, for tests that compare the two.
    """
    if not jit_enabled():
        fn.py_func = fn  # type: ignore[attr-defined]
        return fn
    return _numba().njit(cache=True, nogil=True)(fn)


def inline(fn: F) -> F:
    """A part of a kernel: numba compiles ``fn`` into each kernel that calls it (inlined: one
    compile and one cache entry for the caller, not one more for each part; a fifth less
    compile time for ``control_tick``), and ``fn`` stays callable on its own (compiled then,
    uncached, for the tests); under WALKER_NO_JIT the plain function, with ``.py_func`` as
    :func:`kernel` gives it."""
    if not jit_enabled():
        fn.py_func = fn  # type: ignore[attr-defined]
        return fn
    return _numba().njit(inline="always")(fn)
