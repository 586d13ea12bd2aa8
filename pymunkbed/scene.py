"""A scene: particles, walls and the forces one scenario needs, as arrays.

The scene is what every engine is handed. It holds no engine objects: only
numpy arrays (SI units) and small force components.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import contact, fluids, placement
from .forces import Buoyancy, Gravity, sphere_volume
from .packing import lattice_positions
from .scenario import Fluid, Scenario, ScenarioError
from .species import draw_all


@dataclass(frozen=True, eq=False)
class Scene:
    """Particles in a box of ``width`` × ``height`` (m), origin at the bottom-left
    inner corner, gravity along −y.

    Arrays: ``radius`` (m), ``mass`` (kg), ``positions`` and ``velocities``
    (N, 2) at t = 0, and ``species`` (N,), each particle's index into
    ``species_names``. ``forces`` lists the body forces in the scene.

    Contact: ``stiffness`` k_N (N/m); ``damping`` γ_N (kg/s) is that of a pair of
    two of the lightest particles. With equal masses every pair has it, walls
    included (today's and the paper's contact). With unequal masses the rule is
    that of :mod:`pymunkbed.contact`: e is fixed for each pair kind and γ follows
    each pair's m* (:meth:`pair_damping`). ``friction`` is the Coulomb μ; with
    μ > 0 the particles rotate, as spheres (I = 2/5 m R²).

    ``fluid_model``: the :class:`~pymunkbed.fluids.FluidModel` the scene was built
    with (``[flow] coupling``); a scene built by hand gets the default, which
    imposes the flow through the drag among its ``forces``.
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
    species: np.ndarray | None = None
    species_names: tuple[str, ...] = ("particles",)
    friction: float = 0.0
    fluid_model: Any = None

    def __post_init__(self):
        if self.fluid_model is None:
            object.__setattr__(self, "fluid_model", fluids.default_model())

    @property
    def n(self) -> int:
        return len(self.radius)

    @property
    def species_index(self) -> np.ndarray:
        """Each particle's species (N,), 0 for every particle of a one-species bed."""
        return np.zeros(self.n, dtype=int) if self.species is None else self.species

    @property
    def equal_masses(self) -> bool:
        """True when every particle has the same mass: one γ_N serves every contact."""
        return bool(np.all(self.mass == self.mass[0])) if self.n else True

    @property
    def density(self) -> np.ndarray:
        """Each particle's density (N,), kg/m³."""
        return self.mass / sphere_volume(2 * self.radius)

    @property
    def moment_of_inertia(self) -> np.ndarray:
        """Each particle's moment of inertia (N,), kg·m²: a sphere's (2/5) m R²."""
        return 0.4 * self.mass * self.radius**2

    def pair_damping(self, m_eff) -> np.ndarray | float:
        """γ (kg/s) of a particle–particle contact of effective mass ``m_eff`` (kg):
        γ_N √(m*/m*_lightest), so that ζ, and so e, is the same for every pair."""
        return contact.scaled_damping(self.damping, float(self.mass.min()) / 2, m_eff)

    def wall_damping(self) -> np.ndarray:
        """γ (kg/s) of each particle's contact with a wall: that of a pair of two
        particles like it, so every particle meets a wall with the same e."""
        return contact.scaled_damping(self.damping, float(self.mass.min()) / 2, self.mass / 2)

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
        """Stokes settling velocity (ρ_p − ρ_f) g d² / 18μ (m/s) of the largest particle;
        for a bed of several species, the largest species' v_t: above it the whole bed lifts."""
        if self.fluid is None:
            return None
        if self.species is not None:
            return max(self.species_terminal_velocities().values())
        d = self.diameter
        return (self.particle_density - self.fluid.density) * self.gravity * d * d / (18 * self.fluid.viscosity)

    def species_terminal_velocities(self) -> dict[str, float] | None:
        """Each species' Stokes v_t (m/s) at its mean diameter and density; None without a fluid."""
        if self.fluid is None:
            return None
        out = {}
        for i, name in enumerate(self.species_names):
            mine = self.species_index == i
            d, rho = float(2 * self.radius[mine].mean()), float(self.density[mine].mean())
            out[name] = (rho - self.fluid.density) * self.gravity * d * d / (18 * self.fluid.viscosity)
        return out

    def bed_weight_pressure(self) -> float:
        """The packed bed's apparent weight over the cross-section, Σ m (1 − ρ_f/ρ_p) g / (w·t), Pa."""
        rho_f = self.fluid.density if self.fluid else 0.0
        if self.species is None or np.all(self.density == self.particle_density):
            weight = float(self.mass.sum()) * (1 - rho_f / self.particle_density) * self.gravity
        else:
            weight = float((self.mass * (1 - rho_f / self.density)).sum()) * self.gravity
        return weight / (self.width * self.thickness)


def build_scene(
    scenario: Scenario, fluid: str | None = None, velocity: float | None = None, seed: int | None = None
) -> Scene:
    """The scene for one run: ``fluid`` by name (``"none"`` for no fluid) and the
    upward fluid ``velocity`` in m/s (defaults from ``[flow]``). ``seed`` (default
    ``[particles] seed``) places the particles; their sizes are always drawn with
    the scenario's own seed."""
    p, box = scenario.particles, scenario.box
    fl = scenario.fluid(fluid)
    v_f = scenario.default_velocity if velocity is None else float(velocity)
    seed = p.seed if seed is None else seed
    diameter, index = draw_all(p.species, p.seed, box.width, box.height)
    radius = diameter / 2
    volume = sphere_volume(diameter)
    densities = np.array([s.density for s in p.species])
    mass = (densities[index] if p.mixed else p.density) * volume
    where = "[particles] count" if not p.mixed else f"[species.{p.species[-1].name}] count"
    try:
        positions = placement.place(p.packing, scenario, radius, mass, index, seed)
    except ScenarioError:
        raise
    except ValueError as err:
        raise ScenarioError(f"{scenario.source}: {where}: {err}") from None

    g = scenario.gravity
    forces: list = []
    if g > 0:
        forces.append(Gravity(mass, g))
    if fl is not None and fl.density > 0 and g > 0:
        forces.append(Buoyancy(fl.density, volume, g))
    model = fluids.get(scenario.coupling).build(scenario, fl, radius, volume, v_f, velocity is not None)
    forces += model.forces

    c = scenario.contact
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
        damping=contact_damping(scenario, mass),
        gravity=g,
        fluid=fl,
        fluid_velocity=model.fluid_velocity,
        particle_density=p.density,
        species=index if p.mixed else None,
        species_names=tuple(s.name for s in p.species),
        friction=c.friction,
        fluid_model=model,
    )


def contact_damping(scenario: Scenario, mass: np.ndarray) -> float:
    """γ_N (kg/s) of a pair of two of the lightest particles: ``[contact] damping``,
    or the γ that gives that pair ``[contact] restitution``."""
    c = scenario.contact
    if c.damping is None:
        return contact.damping_for_restitution(c.stiffness, c.restitution, float(mass.min()) / 2)
    if np.any(mass != mass[0]):
        # One γ for every pair would give each pair kind its own e; the rule is e fixed.
        raise ScenarioError(
            f"{scenario.source}: [contact] damping: particles of unequal mass need "
            "restitution instead (e is fixed for every pair, and γ follows each pair's m*)"
        )
    return c.damping


def packed_mean_height(n: int, width: float, diameter: float) -> float:
    """Mean centre height (m) of n discs on the densest lattice: the packed-bed reference."""
    pos = lattice_positions(n, width, n * diameter + diameter, diameter)
    return float(pos[:, 1].mean())


def packed_bed_mean_height(radius: np.ndarray, width: float) -> float:
    """Mean centre height (m) of the packed bed of discs of ``radius`` (N,): the
    densest lattice's for equal discs (:func:`packed_mean_height`), else half the
    height of a layer that holds the discs' area at the lattice's area fraction
    π/(2√3), an estimate for mixed sizes."""
    radius = np.asarray(radius, dtype=float)
    if np.all(radius == radius[0]):
        return packed_mean_height(len(radius), width, float(2 * radius[0]))
    return float((np.pi * radius**2).sum()) / (np.pi / (2 * np.sqrt(3)) * width) / 2
