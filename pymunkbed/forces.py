"""Body forces on all particles at once, as numpy arrays (N, 2) in newtons.

Each force is a small frozen dataclass with ``force(velocity) -> (N, 2)``.
None of them knows which engine runs. A scene holds only the forces its
scenario needs: without a fluid there is no buoyancy and no drag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def sphere_volume(diameter: np.ndarray | float) -> np.ndarray | float:
    """V = π d³ / 6, m³: the paper's particles are spheres in a 2D scene."""
    return math.pi * np.asarray(diameter) ** 3 / 6


@dataclass(frozen=True, eq=False)
class Gravity:
    """F = m g, downward (−y). ``mass`` in kg (N,), ``g`` in m/s²."""

    mass: np.ndarray
    g: float

    def force(self, velocity: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.mass), 2))
        out[:, 1] = -self.mass * self.g
        return out


@dataclass(frozen=True, eq=False)
class Buoyancy:
    """F = −ρ_f V g ĝ, upward (paper Eq. 8). ``volume`` in m³ (N,)."""

    fluid_density: float
    volume: np.ndarray
    g: float

    def force(self, velocity: np.ndarray) -> np.ndarray:
        out = np.zeros((len(self.volume), 2))
        out[:, 1] = self.fluid_density * self.volume * self.g
        return out


@dataclass(frozen=True, eq=False)
class StokesDrag:
    """F = −6πμR (v − v_f) (paper Eq. 9), linear in the particle velocity.

    ``coefficient`` is 6πμR in kg/s (N,); ``fluid_velocity`` is the fluid's
    (vx, vy) in m/s.
    """

    coefficient: np.ndarray
    fluid_velocity: tuple[float, float]
    varies_with_state = False  # K and u are fixed: no re-linearisation

    @classmethod
    def for_particles(cls, viscosity: float, radius: np.ndarray, fluid_velocity: tuple[float, float]) -> StokesDrag:
        return cls(6 * math.pi * viscosity * np.asarray(radius, dtype=float), fluid_velocity)

    def force(self, velocity: np.ndarray) -> np.ndarray:
        return -self.coefficient[:, None] * (velocity - np.asarray(self.fluid_velocity))

    def coefficients(self, positions, velocities):
        """(K, u_t) with F = K (u_t − v): every drag law has this form."""
        return self.coefficient, np.broadcast_to(
            np.asarray(self.fluid_velocity, dtype=float), (len(self.coefficient), 2)
        )


def constant_force(forces: list, n: int) -> np.ndarray:
    """Sum of the forces that do not depend on velocity (gravity, buoyancy)."""
    total = np.zeros((n, 2))
    for f in forces:
        if not hasattr(f, "coefficients"):  # drag laws are the velocity-dependent ones
            total += f.force(None)
    return total


def exact_drag_velocity(velocity, constant, k, target, mass, dt):
    """Velocity after dt under a constant force plus a linear drag F = K (u_t − v),
    solved exactly:

        v ← v_∞ + (v − v_∞) e^(−dt/τ),  v_∞ = u_t + F_const / K,  τ = m / K.

    Stable for any dt/τ, where the explicit update needs dt < 2τ. ``k`` (kg/s) and
    ``mass`` (kg) are (N,); ``velocity``, ``constant`` (N) and ``target`` are (N, 2).
    """
    k = np.asarray(k)[:, None]
    v_inf = target + constant / k
    decay = np.exp(-dt * k / np.asarray(mass)[:, None])
    return v_inf + (velocity - v_inf) * decay
