"""walker: DCM/LQG biped walking (Kasaei, Lau, Pereira, IROS 2019) on a LIPM and a MuJoCo biped.

The public API, as the CLI uses it::

    import walker
    scenario = walker.load_scenario("ten_steps", ["pushes.0.force=[120, 0, 0]"])
    result = walker.run(scenario, backend="lipm")
    result.summary["fell"], result.log["dcm_true"]
"""

from walker.errors import BackendUnavailableError, IKError, ModelError, ScenarioError, WalkerError
from walker.results import save_result
from walker.runner import BACKENDS, RunResult, run
from walker.scenario import Scenario, bundled_scenarios, load_scenario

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
