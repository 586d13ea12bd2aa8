"""Operations: what runs between engine steps, every N steps (LAMMPS's fixes with
their every-N setting, HOOMD-blue's updaters with a periodic trigger).

An operation has ``every`` (engine steps) and ``apply(sim) -> bool | None``; it
returns True to stop the run there. The :class:`~pymunkbed.simulation.Simulation`
applies it at step 0 and then every ``every`` steps, unless the engine takes it
into its own loop (``engine.fuse(operation)``), as both built-in engines do with
the refresh of their scene's drag.
"""

from __future__ import annotations

import math

import numpy as np

#: A state-dependent drag is re-linearised so that n·dt ≤ τ_p/100 …
DRAG_REFRESH_FRACTION = 0.01
#: … and at least every this many steps.
DRAG_REFRESH_MAX = 10


class Operation:
    """Base class: ``every`` engine steps, :meth:`apply` is called with the simulation."""

    every: int = 1

    def apply(self, sim) -> bool | None:
        raise NotImplementedError


def drag_refresh_interval(mass: np.ndarray, coefficient: np.ndarray, dt: float) -> int:
    """Steps between re-linearisations of a drag F = K (u − v) whose K and u follow
    the bed: n·dt ≤ τ_p/100 with τ_p = min m/K (s), and 1 ≤ n ≤ 10. K and u change
    on the particles' relaxation time, far longer than a contact step."""
    tau = float(np.min(np.asarray(mass) / np.asarray(coefficient)))
    if not math.isfinite(tau):
        return DRAG_REFRESH_MAX
    return int(min(DRAG_REFRESH_MAX, max(1, DRAG_REFRESH_FRACTION * tau // dt)))


class DragRefresh(Operation):
    """Re-linearise a state-dependent drag law as F = K (u − v), per particle, and
    hand K (kg/s) and u (m/s) to the engine through ``engine.set_drag``.

    ``drag`` is anything with ``coefficients(positions, velocities) -> (K, u)``."""

    def __init__(self, drag, every: int = 1):
        self.drag, self.every = drag, max(1, int(every))

    @classmethod
    def for_scene(cls, scene, dt: float) -> DragRefresh | None:
        """The refresh the scene's drag needs at step ``dt`` (s), or None when its K
        and u do not follow the state (Stokes drag) or there is no drag."""
        drag = scene.drag
        if drag is None or not getattr(drag, "varies_with_state", False):
            return None
        k, _ = drag.coefficients(scene.positions, scene.velocities)
        return cls(drag, drag_refresh_interval(scene.mass, k, dt))

    def apply(self, sim) -> None:
        k, u = self.drag.coefficients(sim.engine.positions(), sim.engine.velocities())
        sim.engine.set_drag(k, u)
