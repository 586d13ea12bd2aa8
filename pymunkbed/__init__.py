"""pymunkbed: fluidization of a 2D bed of particles, on pymunk and on a
spring-dashpot DEM engine.

Pipeline: scenario → scene → engine step loop → samples → results → figures.

The names below load their modules on first use, so that ``import pymunkbed``
(and the ``pymunkbed`` command's start) is quick, and a Ctrl-C while numpy and
the engines load is caught by the command.
"""

from importlib import import_module

__version__ = "0.2.0"

_WHERE = {
    "Scenario": "scenario",
    "ScenarioError": "scenario",
    "load_scenario": "scenario",
    "Scene": "scene",
    "build_scene": "scene",
    "RunResult": "runner",
    "run": "runner",
}


def __getattr__(name):
    if name in _WHERE:
        return getattr(import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Scenario", "ScenarioError", "load_scenario", "Scene", "build_scene", "RunResult", "run", "__version__"]
