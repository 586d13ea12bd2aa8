"""``[flow] coupling = "none"``, the default: the fluid's flow imposed, as in the
paper. Every particle feels the scenario's drag law (``[flow] drag``) in a fluid
moving up at the run's superficial velocity, whatever the bed does to it: Stokes
drag F = 3πμd (u − v), or a bed law (Schiller–Naumann, Di Felice, Gidaspow) on
the local voidage, re-linearised as the bed moves (:class:`DragRefresh`).
"""

from __future__ import annotations

from ..drag import BedDrag
from ..forces import StokesDrag
from ..operations import DragRefresh
from . import register
from .base import FluidModel


class ImposedFlow(FluidModel):
    """The flow imposed: the scene's drag law at the run's velocity (see the module notes)."""

    def __init__(self, forces=()):
        self.forces = list(forces)

    @classmethod
    def build(cls, scenario, fluid, radius, volume, velocity: float, given: bool) -> ImposedFlow:
        self = cls()
        self.fluid_velocity = velocity
        if fluid is None:
            return self
        if scenario.drag == "stokes":
            self.forces = [StokesDrag.for_particles(fluid.viscosity, radius, (0.0, velocity))]
        else:
            # Bed laws need a voidage grid: 2 d cells resolve a bed a few rows deep,
            # and cloud-in-cell weights spread each particle over 4 d.
            box, diameter = scenario.box, 2 * radius
            cell = scenario.voidage_cell or min(2 * float(diameter.max()), box.width)
            self.forces = [
                BedDrag(
                    scenario.drag,
                    fluid.density,
                    fluid.viscosity,
                    diameter,
                    (0.0, velocity),
                    (box.width, box.height),
                    cell,
                    scenario.voidage_model,
                )
            ]
        return self

    def grid_fields(self, scene, positions, velocities=None, sim=None):
        """A bed law's voidage grid and the interstitial velocity U/ε on it (its own
        ``grid_fields``); None for a drag without one (Stokes)."""
        grid = getattr(scene.drag, "grid_fields", None)
        return None if grid is None else grid(positions, velocities)

    def operations(self, scene, dt: float) -> list:
        refresh = DragRefresh.for_scene(scene, dt)
        return [] if refresh is None else [refresh]


register("none", ImposedFlow)
