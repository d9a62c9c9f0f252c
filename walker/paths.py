"""Where the bundled models, scenarios and data live: the one place that knows.

The repository keeps ``models/`` and ``scenarios/`` at its top level. The wheel carries them as
``walker/_bundled/models`` and ``walker/_bundled/scenarios`` (``force-include`` in
pyproject.toml), and ``walker/data`` as it is. An installed wheel finds them through
``importlib.resources``; an editable install imports the repository's own ``walker/``, which has
no ``_bundled``, and finds them beside the package (hatchling's editable wheel also copies them
into site-packages, but nothing imports from there, so an edited scenario takes effect at once).

MuJoCo and Pinocchio open MJCF files, and follow ``scene.xml``'s ``<include>``, by file name, so
these must be real directories. They are: pip unpacks a wheel onto disk, so
``importlib.resources.files("walker")`` is the package's directory (``as_file`` could not extract
a whole directory from a zip before Python 3.12, and walker is never installed zipped).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["PACKAGE_DIR", "RESOURCE_DIR", "MODEL_DIR", "SCENARIO_DIR", "DATA_DIR"]


def _resource_dir(package_dir: Path) -> Path:
    """The wheel's ``_bundled`` directory if it exists, else the repository (editable install)."""
    bundled = package_dir / "_bundled"
    return bundled if bundled.is_dir() else package_dir.parent


PACKAGE_DIR = Path(str(files("walker")))
RESOURCE_DIR = _resource_dir(PACKAGE_DIR)
MODEL_DIR = RESOURCE_DIR / "models"
SCENARIO_DIR = RESOURCE_DIR / "scenarios"
DATA_DIR = PACKAGE_DIR / "data"
