"""The linear spring-dashpot contact and its restitution (paper Eq. 3–5).

For a pair of effective mass m* = m_i m_j / (m_i + m_j) (m* = m against a
wall), stiffness k (N/m) and damping γ (kg/s):

    ω₀ = √(k/m*),  ζ = γ / (2√(k m*)),  t_c = π / (ω₀ √(1 − ζ²)),
    e = exp(−ζπ / √(1 − ζ²)).

The dashpot force is not clipped: the contact ends when the overlap ξ returns
to zero, which is the case these formulas describe exactly.

**Unequal pairs.** The same (k, γ) gives each m* its own e. pymunkbed's rule, as
LAMMPS's ``damping coeff_restitution``: e is fixed for every particle–particle
pair (the scenario's ``restitution``), and each pair's γ is derived from its own
m*, γ_ij = 2ζ√(k m*_ij) = γ_N √(m*_ij / m*_ref) (:func:`scaled_damping`). A
particle meets a wall with the γ of a pair of two particles like it,
γ_N √(m_i/2 / m*_ref), so every particle–wall contact has one e too,
e_wall = exp(−ζ'π/√(1−ζ'²)) with ζ' = ζ/√2: 0.928 for e = 0.9, as for the paper's
equal particles. With equal masses this is the paper's one γ_N for every contact.
A scenario that gives ``damping`` (one γ) is refused for unequal masses.

**Friction** (μ > 0): a Cundall–Strack tangential spring k_t = (2/7) k_n with
contact history and a dashpot γ_t = (2/7) γ_n, capped at μ F_n. For spheres
(I = 2/5 m R²) the tangential effective mass is (2/7) m*, so the tangential
oscillation has the normal one's frequency and damping ratio: the same e.
"""

from __future__ import annotations

import math


def effective_mass(m_i: float, m_j: float | None = None) -> float:
    """m* in kg; ``m_j=None`` means a wall (infinite mass), so m* = m_i."""
    return m_i if m_j is None else m_i * m_j / (m_i + m_j)


def damping_ratio(stiffness: float, damping: float, m_eff: float) -> float:
    """ζ = γ / (2√(k m*)), dimensionless."""
    return damping / (2 * math.sqrt(stiffness * m_eff))


def restitution(stiffness: float, damping: float, m_eff: float) -> float:
    """Normal coefficient of restitution e of a pair; 0 when overdamped."""
    zeta = damping_ratio(stiffness, damping, m_eff)
    if zeta >= 1:
        return 0.0
    return math.exp(-zeta * math.pi / math.sqrt(1 - zeta * zeta))


def damping_for_restitution(stiffness: float, e: float, m_eff: float) -> float:
    """γ (kg/s) that gives restitution ``e`` to a pair of effective mass m*."""
    log_e = math.log(e)
    zeta = -log_e / math.sqrt(math.pi**2 + log_e**2)
    return 2 * zeta * math.sqrt(stiffness * m_eff)


def scaled_damping(damping, m_ref: float, m_eff):
    """γ (kg/s) of a contact of effective mass ``m_eff`` (kg) with the damping ratio
    that ``damping`` (kg/s) gives a contact of effective mass ``m_ref`` (kg)."""
    return damping * (m_eff / m_ref) ** 0.5


#: Tangential stiffness and damping over the normal ones (Cundall–Strack, spheres).
TANGENTIAL_RATIO = 2.0 / 7.0


def chipmunk_frictions(mu: float, mu_wall: float | None = None) -> tuple[float, float]:
    """Per-shape frictions for Chipmunk, which multiplies the two shapes' values:
    particle·particle = μ and particle·wall = ``mu_wall`` (default μ)."""
    mu_wall = mu if mu_wall is None else mu_wall
    mu_particle = math.sqrt(mu)
    if mu_particle == 0:
        return 0.0, 0.0
    return mu_particle, mu_wall / mu_particle


def contact_duration(stiffness: float, damping: float, m_eff: float) -> float:
    """t_c in s; infinite when the contact is critically or over-damped."""
    omega0 = math.sqrt(stiffness / m_eff)
    zeta = damping_ratio(stiffness, damping, m_eff)
    if zeta >= 1:
        return math.inf
    return math.pi / (omega0 * math.sqrt(1 - zeta * zeta))


def chipmunk_elasticities(e_pair: float, e_wall: float) -> tuple[float, float]:
    """Per-shape elasticities for Chipmunk, which multiplies the two shapes'
    values: particle·particle = e_pair and particle·wall = e_wall."""
    e_particle = math.sqrt(e_pair)
    if e_particle == 0:
        return 0.0, 0.0
    return e_particle, e_wall / e_particle
