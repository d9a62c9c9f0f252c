"""What made a result: walker's version, those of the libraries that decide its numbers, and the
machine's CPU and BLAS kernels.

``walker --version`` prints them and every run's ``summary.json`` records them (``versions``,
``machine``), so a result can be traced to the software that computed it. Versions are read from
the installed distributions' metadata (``importlib.metadata``), without importing MuJoCo or
Pinocchio.

The machine matters too: OpenBLAS picks its kernels by CPU at load time, and their last bits
move a pushed walk's log. Most push thresholds do not notice, but a step-timing map cell, one
transition in a band hundreds of newtons wide, does: on an AMD EPYC (AVX2, no AVX-512) 10 of the
recorded map's 64 step-timing cells differ by 5-160 N from the record, and
``OPENBLAS_CORETYPE=Sandybridge`` changes the logs themselves. ``machine`` names the
CPU and, through threadpoolctl (which reads the loaded BLAS libraries, as scikit-learn does),
each BLAS library's version and kernel.
"""

from __future__ import annotations

import platform
import subprocess
from functools import cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

__all__ = [
    "DISTRIBUTIONS",
    "versions",
    "format_versions",
    "machine",
    "format_machine",
    "cpu_model",
    "git_commit",
    "provenance",
]

# name -> the distributions that may provide it (Pinocchio's wheel on PyPI is ``pin``; conda and
# source builds install it as ``pinocchio``)
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    "walker": ("walker",),
    "mujoco": ("mujoco",),
    "pin": ("pin", "pinocchio"),
    "numpy": ("numpy",),
}


def _version(candidates: tuple[str, ...]) -> str:
    for name in candidates:
        try:
            return version(name)
        except PackageNotFoundError:
            continue
    return "not installed"


@cache
def _versions() -> tuple[tuple[str, str], ...]:
    # read once a process: importlib.metadata reads them from disk each time (about 9 ms, a tenth
    # of a reduced-model run), and the installed distributions do not change under a process
    return tuple((name, _version(candidates)) for name, candidates in DISTRIBUTIONS.items())


def versions() -> dict[str, str]:
    """walker's, MuJoCo's, Pinocchio's (``pin``) and NumPy's version, by those names."""
    return dict(_versions())


def format_versions(found: dict[str, str]) -> str:
    """One ``name version`` line each, walker first."""
    return "\n".join(f"{name} {v}" for name, v in found.items())


def cpu_model() -> str:
    """The CPU's name (``/proc/cpuinfo``'s model name, else ``platform.processor()``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


@cache
def _machine() -> tuple[str, tuple[str, ...]]:
    import numpy  # noqa: F401  (their BLAS libraries are loaded when they are imported)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    blas = []
    for lib in threadpool_info():
        if lib.get("user_api") != "blas":
            continue
        owner = Path(lib.get("filepath", "")).parent.name.removesuffix(".libs")
        kernel = lib.get("architecture") or "kernel unknown"
        blas.append(f"{owner or lib['prefix']}: {lib['internal_api']} {lib['version']} ({kernel})")
    return cpu_model(), tuple(sorted(blas))


def machine() -> dict[str, Any]:
    """The CPU and every loaded BLAS library as ``owner: library version (kernel)``, e.g.
    ``numpy: openblas 0.3.31.188.0 (Haswell)``."""
    cpu, blas = _machine()
    return {"cpu": cpu, "blas": list(blas)}


def format_machine(found: dict[str, Any]) -> str:
    """``cpu NAME`` and one ``blas LIBRARY`` line each."""
    return "\n".join([f"cpu {found['cpu']}", *(f"blas {b}" for b in found["blas"])])


def git_commit() -> str | None:
    """The git commit of the checkout walker is imported from, ``+modified`` appended if its
    ``walker/`` has uncommitted changes; None for an installed wheel (no git) or without git."""
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():  # a directory, or a worktree's file
        return None
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "walker"], cwd=root,
                               capture_output=True, text=True, timeout=10, check=True).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+modified" if dirty.strip() else "")


def provenance() -> dict[str, Any]:
    """What a recorded result was generated with: walker's version, the git commit of its code
    (``git_commit``) and the machine (``machine``), as ``generated_at`` of a record."""
    return {"version": versions()["walker"], "commit": git_commit(), "machine": machine()}
