"""Where the bundled scenarios and models live (the repository beside the package)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["REPO_ROOT", "SCENARIO_DIR", "MODEL_DIR"]

REPO_ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = REPO_ROOT / "scenarios"
MODEL_DIR = REPO_ROOT / "models"
