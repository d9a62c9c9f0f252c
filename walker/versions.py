"""What made a result: walker's version and those of the libraries that decide its numbers.

``walker --version`` prints them and every run's ``summary.json`` records them (``versions``), so a
result can be traced to the software that computed it. Versions are read from the installed
distributions' metadata (``importlib.metadata``), without importing MuJoCo or Pinocchio.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["DISTRIBUTIONS", "versions", "format_versions"]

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


def versions() -> dict[str, str]:
    """walker's, MuJoCo's, Pinocchio's (``pin``) and NumPy's version, by those names."""
    return {name: _version(candidates) for name, candidates in DISTRIBUTIONS.items()}


def format_versions(found: dict[str, str]) -> str:
    """One ``name version`` line each, walker first."""
    return "\n".join(f"{name} {v}" for name, v in found.items())
