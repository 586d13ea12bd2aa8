"""The linear spring-dashpot contact law of pymunkbed.contact against its own physics.

A head-on collision of two bodies (or one body and a wall) under F = k ξ + γ ξ̇ is
integrated here with RK4, body by body, from the law alone. Its rebound speed ratio
and its duration are then those of a damped oscillator of the reduced mass
m* = m_i m_j / (m_i + m_j): e = exp(−ζπ/√(1−ζ²)), t_c = π/(ω₀√(1−ζ²)). At and past
critical damping (ζ ≥ 1) the overlap never returns to zero: e = 0, t_c = ∞.
Chipmunk multiplies two shapes' elasticities (and frictions), so the per-shape
values must multiply back to the pair's and the wall's.
"""

from __future__ import annotations

import math

import pytest

from pymunkbed import contact


def _collide(k: float, gamma: float, m_i: float, m_j: float | None, v0: float = 1.0, steps: int = 4000):
    """Integrate one collision: body i moving at +v0 into body j at rest (a fixed wall
    when ``m_j`` is None), force F = k ξ + γ ξ̇ while the overlap ξ > 0.

    Returns (rebound relative speed / approach speed, contact duration in s), the
    duration linearly interpolated at ξ = 0; (0, inf) if ξ has not returned to zero
    after twenty undamped periods."""
    m_small = m_i if m_j is None else min(m_i, m_j)
    dt = math.pi / math.sqrt(k / m_small) / steps

    def deriv(s):
        xi, vi, xj, vj = s
        overlap, rate = xi - xj, vi - vj
        f = k * overlap + gamma * rate  # repulsive, along −x on i
        ai = -f / m_i
        aj = 0.0 if m_j is None else f / m_j
        return (vi, ai, vj, aj)

    s = (0.0, v0, 0.0, 0.0)
    t = 0.0
    for _ in range(40 * steps):
        k1 = deriv(s)
        k2 = deriv(tuple(a + 0.5 * dt * b for a, b in zip(s, k1)))
        k3 = deriv(tuple(a + 0.5 * dt * b for a, b in zip(s, k2)))
        k4 = deriv(tuple(a + dt * b for a, b in zip(s, k3)))
        new = tuple(a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4))
        xi_old, xi_new = s[0] - s[2], new[0] - new[2]
        if xi_new <= 0.0 < xi_old:
            frac = xi_old / (xi_old - xi_new)
            t_c = t + frac * dt
            rel = (s[1] - s[3]) + frac * ((new[1] - new[3]) - (s[1] - s[3]))
            return -rel / v0, t_c
        s, t = new, t + dt
    return 0.0, math.inf


def test_effective_mass_is_the_reduced_mass_and_a_wall_is_infinite_mass():
    assert contact.effective_mass(2.0, 3.0) == pytest.approx(2.0 * 3.0 / 5.0)
    assert contact.effective_mass(3.0, 2.0) == pytest.approx(1.2)
    assert contact.effective_mass(1.0, 1.0) == pytest.approx(0.5)  # equal pair: m/2
    assert contact.effective_mass(0.7) == 0.7  # wall
    # The infinite-mass limit of the pair is the wall.
    assert contact.effective_mass(0.7, 1e12) == pytest.approx(contact.effective_mass(0.7), rel=1e-9)


@pytest.mark.parametrize("m_i, m_j", [(1.0, 1.0), (1.0, 3.0), (2.5, None)])
def test_an_integrated_collision_rebounds_with_the_reduced_mass_restitution(m_i, m_j):
    k, gamma = 1e4, 30.0
    m_eff = contact.effective_mass(m_i, m_j)
    e_sim, t_sim = _collide(k, gamma, m_i, m_j)
    assert e_sim == pytest.approx(contact.restitution(k, gamma, m_eff), rel=1e-5)
    assert t_sim == pytest.approx(contact.contact_duration(k, gamma, m_eff), rel=1e-5)


@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.45, 0.8])
def test_restitution_and_duration_follow_the_damped_oscillator(zeta):
    k, m = 2e3, 0.3
    omega0 = math.sqrt(k / m)
    gamma = 2 * zeta * math.sqrt(k * m)
    assert contact.damping_ratio(k, gamma, m) == pytest.approx(zeta, abs=1e-15)
    assert contact.restitution(k, gamma, m) == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)))
    assert contact.contact_duration(k, gamma, m) == pytest.approx(math.pi / (omega0 * math.sqrt(1 - zeta**2)))


def test_the_damped_contact_lasts_longer_than_the_undamped_one():
    """t_c = π/ω_d with ω_d = ω₀√(1−ζ²) < ω₀: damping lengthens the contact."""
    k, m = 1e4, 1.0
    t0 = contact.contact_duration(k, 0.0, m)
    assert t0 == pytest.approx(math.pi / 100.0)
    zeta = 0.6  # √(1−ζ²) = 0.8 exactly
    t = contact.contact_duration(k, 2 * zeta * math.sqrt(k * m), m)
    assert t == pytest.approx(t0 / 0.8)


def test_critical_damping_never_rebounds():
    """ζ = 1 exactly: the overlap decays as (1 + ω₀t) e^(−ω₀t) and never crosses zero."""
    k, m = 1e4, 1.0
    gamma = 2 * math.sqrt(k * m)  # 200: ζ = 1 exactly in floating point
    assert contact.damping_ratio(k, gamma, m) == 1.0
    assert contact.restitution(k, gamma, m) == 0.0
    assert contact.contact_duration(k, gamma, m) == math.inf
    e_sim, t_sim = _collide(k, gamma, m, None, steps=500)
    assert e_sim == 0.0 and t_sim == math.inf


@pytest.mark.parametrize("zeta", [1.2, 1.5, 1.99, 3.0])
def test_an_overdamped_contact_never_rebounds(zeta):
    k, m = 1e4, 1.0
    gamma = 2 * zeta * math.sqrt(k * m)
    assert contact.restitution(k, gamma, m) == 0.0
    assert contact.contact_duration(k, gamma, m) == math.inf


def test_restitution_falls_continuously_to_zero_at_critical_damping():
    k, m = 1e4, 1.0
    gammas = [2 * z * math.sqrt(k * m) for z in (0.9, 0.99, 0.9999)]
    es = [contact.restitution(k, g, m) for g in gammas]
    assert es == sorted(es, reverse=True) and 0 < es[-1] < 1e-50


@pytest.mark.parametrize("e", [0.05, 0.5, 0.9, 0.999])
def test_damping_for_restitution_inverts_restitution(e):
    k, m = 5e3, 0.02
    gamma = contact.damping_for_restitution(k, e, m)
    assert contact.restitution(k, gamma, m) == pytest.approx(e, rel=1e-12)
    e_sim, _ = _collide(k, gamma, m, None)
    assert e_sim == pytest.approx(e, rel=1e-5)


def test_scaled_damping_keeps_the_damping_ratio():
    """γ ∝ √m* keeps ζ = γ/(2√(k m*)) and so e for every m*."""
    k, m_ref, gamma = 1e4, 0.5, 20.0
    for m_eff in (0.05, 0.5, 2.0):
        g = contact.scaled_damping(gamma, m_ref, m_eff)
        assert contact.damping_ratio(k, g, m_eff) == pytest.approx(contact.damping_ratio(k, gamma, m_ref))


@pytest.mark.parametrize("e_pair, e_wall", [(0.9, 0.928), (1.0, 0.8), (1.0, 1.0), (0.25, 0.5)])
def test_chipmunk_elasticities_multiply_back_to_the_pair_and_wall_restitutions(e_pair, e_wall):
    e_particle, e_wall_shape = contact.chipmunk_elasticities(e_pair, e_wall)
    assert e_particle * e_particle == pytest.approx(e_pair)
    assert e_particle * e_wall_shape == pytest.approx(e_wall)


def test_chipmunk_elasticities_of_a_perfectly_inelastic_scene_are_all_zero():
    """e = 0 everywhere: no shape may be elastic (and the engine reports the shapes' values)."""
    assert contact.chipmunk_elasticities(0.0, 0.0) == (0.0, 0.0)


@pytest.mark.parametrize("mu, mu_wall", [(0.25, None), (0.25, 0.5), (0.5, 0.1), (1.0, 0.3)])
def test_chipmunk_frictions_multiply_back_to_the_pair_and_wall_frictions(mu, mu_wall):
    mu_particle, mu_wall_shape = contact.chipmunk_frictions(mu, mu_wall)
    assert mu_particle * mu_particle == pytest.approx(mu)
    assert mu_particle * mu_wall_shape == pytest.approx(mu if mu_wall is None else mu_wall)


def test_chipmunk_frictions_of_a_frictionless_scene_are_all_zero():
    assert contact.chipmunk_frictions(0.0) == (0.0, 0.0)
