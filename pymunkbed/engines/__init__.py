"""Engines: interchangeable platforms that advance a :class:`~pymunkbed.scene.Scene`.

Every engine has the same small interface:

- ``Engine(scene, dt, **options)``
- ``advance(steps) -> str | None``: take ``steps`` steps of ``dt`` seconds;
  return ``None``, or a reason the moment a particle position is non-finite
  or outside the box (the state is then kept as it was at that step).
  ``steps_taken`` then says how many of the steps were taken.
- ``positions()``, ``velocities()``: (N, 2) arrays in particle order (m, m/s).
- ``info() -> dict``: engine settings worth recording in a summary.

Only engine modules import pymunk.
"""

from __future__ import annotations

from ..scenario import ENGINES


def make_engine(name: str, scene, dt: float, **options):
    """Build engine ``name`` (one of :data:`~pymunkbed.scenario.ENGINES`)."""
    if name == "pymunk":
        from .pymunk_engine import PymunkEngine

        return PymunkEngine(scene, dt, **options)
    if name == "spring-dashpot":
        from .spring_dashpot import SpringDashpotEngine

        return SpringDashpotEngine(scene, dt, **options)
    raise ValueError(f"unknown engine {name!r}; known: {', '.join(ENGINES)}")
