"""pymunkbed: fluidization of a 2D bed of particles, on pymunk and on a
spring-dashpot DEM engine.

Pipeline: scenario → scene → engine step loop → samples → results → figures.
"""

__version__ = "0.1.0"

from .scenario import Scenario, ScenarioError, load_scenario  # noqa: E402
from .scene import Scene, build_scene  # noqa: E402
from .runner import RunResult, run  # noqa: E402

__all__ = ["Scenario", "ScenarioError", "load_scenario", "Scene", "build_scene", "RunResult", "run", "__version__"]
