"""A scene: particles, walls and the forces one scenario needs, as arrays.

The scene is what every engine is handed. It holds no engine objects: only
numpy arrays (SI units) and small force components.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import contact
from .drag import BedDrag
from .forces import Buoyancy, Gravity, StokesDrag, sphere_volume
from .packing import lattice_positions, random_positions
from .scenario import Fluid, Scenario, ScenarioError


@dataclass(frozen=True, eq=False)
class Scene:
    """Particles in a box of ``width`` × ``height`` (m), origin at the bottom-left
    inner corner, gravity along −y.

    Arrays: ``radius`` (m), ``mass`` (kg), ``positions`` and ``velocities``
    (N, 2) at t = 0. ``forces`` lists the body forces in the scene.
    Contact: ``stiffness`` k_N (N/m) and ``damping`` γ_N (kg/s), shared by
    particle–particle and particle–wall pairs.
    """

    width: float
    height: float
    thickness: float
    radius: np.ndarray
    mass: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    forces: list = field(default_factory=list)
    stiffness: float = 1e3
    damping: float = 0.0
    gravity: float = 9.81
    fluid: Fluid | None = None
    fluid_velocity: float = 0.0
    particle_density: float = 2000.0

    @property
    def n(self) -> int:
        return len(self.radius)

    @property
    def diameter(self) -> float:
        """The largest particle diameter, m: the length scale of the scene."""
        return float(2 * self.radius.max())

    @property
    def drag(self):
        """The scene's drag, or None without a fluid: the force that can be written as
        F = K (u − v), i.e. the one with ``coefficients(positions, velocities)``."""
        return next((f for f in self.forces if hasattr(f, "coefficients")), None)

    # --- contact time scales (engine-independent physics) ---
    def _m(self) -> float:
        return float(self.mass.min())

    def restitution_pair(self) -> float:
        """e between two of the lightest particles (m* = m/2)."""
        return contact.restitution(self.stiffness, self.damping, self._m() / 2)

    def restitution_wall(self) -> float:
        """e between the lightest particle and a wall (m* = m)."""
        return contact.restitution(self.stiffness, self.damping, self._m())

    def contact_duration(self) -> float:
        """The shortest contact duration t_c (s): a particle–particle pair."""
        return contact.contact_duration(self.stiffness, self.damping, self._m() / 2)

    def relaxation_time(self) -> float | None:
        """τ_p = m / K (s) of the fastest-relaxing particle (m / 6πμR under Stokes
        drag), or None without drag."""
        drag = self.drag
        if drag is None:
            return None
        # Every law is F = K (u_t − v); a bed law is taken at rest in the initial bed.
        k, _ = drag.coefficients(self.positions, np.zeros_like(self.positions))
        return float((self.mass / k).min())

    def terminal_velocity(self) -> float | None:
        """Stokes settling velocity (ρ_p − ρ_f) g d² / 18μ (m/s) of the largest particle."""
        if self.fluid is None:
            return None
        d = self.diameter
        return (self.particle_density - self.fluid.density) * self.gravity * d * d / (18 * self.fluid.viscosity)

    def bed_weight_pressure(self) -> float:
        """The packed bed's apparent weight over the cross-section, N·m·(1 − ρ_f/ρ_p)·g / (w·t), Pa."""
        rho_f = self.fluid.density if self.fluid else 0.0
        weight = float(self.mass.sum()) * (1 - rho_f / self.particle_density) * self.gravity
        return weight / (self.width * self.thickness)


def build_scene(scenario: Scenario, fluid: str | None = None, velocity: float | None = None, seed: int | None = None) -> Scene:
    """The scene for one run: ``fluid`` by name (``"none"`` for no fluid) and the
    upward fluid ``velocity`` in m/s (defaults from ``[flow]``)."""
    p, box = scenario.particles, scenario.box
    fl = scenario.fluid(fluid)
    v_f = scenario.default_velocity if velocity is None else float(velocity)
    seed = p.seed if seed is None else seed
    n, d = p.count, p.diameter
    radius = np.full(n, d / 2)
    volume = sphere_volume(np.full(n, d))
    mass = p.density * volume
    try:
        if p.packing == "lattice":
            positions = lattice_positions(n, box.width, box.height, d)
        elif p.packing == "explicit":
            positions = np.array(p.positions, dtype=float).reshape(n, 2)
        else:
            positions = random_positions(n, box.width, box.height, d, seed)
    except ValueError as err:
        raise ScenarioError(f"{scenario.source}: [particles] count: {err}") from None

    g = scenario.gravity
    forces: list = []
    if g > 0:
        forces.append(Gravity(mass, g))
    if fl is not None:
        if fl.density > 0 and g > 0:
            forces.append(Buoyancy(fl.density, volume, g))
        if scenario.drag == "stokes":
            forces.append(StokesDrag.for_particles(fl.viscosity, radius, (0.0, v_f)))
        else:
            # Bed laws need a voidage grid: 2 d cells resolve a bed a few rows deep,
            # and cloud-in-cell weights spread each particle over 4 d.
            cell = scenario.voidage_cell or min(2 * d, box.width)
            forces.append(BedDrag(scenario.drag, fl.density, fl.viscosity, 2 * radius, (0.0, v_f),
                                  (box.width, box.height), cell, scenario.voidage_model))

    c = scenario.contact
    if c.damping is not None:
        damping = c.damping
    else:
        damping = contact.damping_for_restitution(c.stiffness, c.restitution, float(mass.min()) / 2)
    return Scene(
        width=box.width,
        height=box.height,
        thickness=box.thickness,
        radius=radius,
        mass=mass,
        positions=positions,
        velocities=np.zeros_like(positions) if p.velocities is None else np.array(p.velocities, dtype=float),
        forces=forces,
        stiffness=c.stiffness,
        damping=damping,
        gravity=g,
        fluid=fl,
        fluid_velocity=v_f,
        particle_density=p.density,
    )


def packed_mean_height(n: int, width: float, diameter: float) -> float:
    """Mean centre height (m) of n discs on the densest lattice: the packed-bed reference."""
    pos = lattice_positions(n, width, n * diameter + diameter, diameter)
    return float(pos[:, 1].mean())
