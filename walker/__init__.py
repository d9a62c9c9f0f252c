"""walker: DCM/LQG biped walking (Kasaei, Lau, Pereira, IROS 2019) on a LIPM and a MuJoCo biped.

The public API, as the CLI uses it::

    import walker
    scenario = walker.load_scenario("ten_steps", ["pushes.0.force=[120, 0, 0]"])
    result = walker.run(scenario, backend="lipm")
    result.summary["fell"], result.log["dcm_true"]
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from walker.errors import BackendUnavailableError, IKError, ModelError, ScenarioError, WalkerError
from walker.scenario import Scenario, bundled_scenarios, load_scenario

if TYPE_CHECKING:
    from walker.results import save_result
    from walker.runner import BACKENDS, RunResult, run

# The runner pulls in the controller, Pinocchio and MuJoCo (seconds of imports): loaded on first
# use (PEP 562), so that ``import walker.cli`` and a command refused as bad input stay quick.
_LAZY = {"save_result": "walker.results", "BACKENDS": "walker.runner", "RunResult": "walker.runner",
         "run": "walker.runner"}  # fmt: skip


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'walker' has no attribute {name!r}")


__all__ = [
    "BACKENDS",
    "BackendUnavailableError",
    "IKError",
    "ModelError",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "WalkerError",
    "bundled_scenarios",
    "load_scenario",
    "run",
    "save_result",
]
__version__ = "0.1.0"
