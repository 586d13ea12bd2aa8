"""The linear spring-dashpot contact and its restitution (paper Eq. 3–5).

For a pair of effective mass m* = m_i m_j / (m_i + m_j) (m* = m against a
wall), stiffness k (N/m) and damping γ (kg/s):

    ω₀ = √(k/m*),  ζ = γ / (2√(k m*)),  t_c = π / (ω₀ √(1 − ζ²)),
    e = exp(−ζπ / √(1 − ζ²)).

The dashpot force is not clipped: the contact ends when the overlap ξ returns
to zero, which is the case these formulas describe exactly.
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
