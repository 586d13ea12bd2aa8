"""Body forces of pymunkbed.forces against their physics: weight, Archimedes' buoyancy,
Stokes drag F = −6πμR (v − u_f), and the exact integration of a linear drag
m dv/dt = F_c + K (u − v): v(t) = v∞ + (v₀ − v∞) e^(−t/τ), v∞ = u + F_c/K, τ = m/K.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pymunkbed import forces

G = 9.81


def test_sphere_volume_is_pi_d_cubed_over_six():
    assert forces.sphere_volume(2.0) == pytest.approx(4 / 3 * math.pi)  # radius 1
    d = np.array([1e-3, 2e-3])
    np.testing.assert_allclose(forces.sphere_volume(d), math.pi * d**3 / 6)
    # Doubling the diameter multiplies the volume by eight.
    assert forces.sphere_volume(4e-3) / forces.sphere_volume(2e-3) == pytest.approx(8.0)


def test_gravity_is_the_weight_downward():
    m = np.array([1.0, 2.0, 0.5])
    f = forces.Gravity(m, G).force(None)
    assert f.shape == (3, 2)
    np.testing.assert_array_equal(f[:, 0], 0.0)
    np.testing.assert_allclose(f[:, 1], -m * G)


def test_buoyancy_is_the_displaced_fluids_weight_upward():
    d = np.array([1e-3, 3e-3])
    v = forces.sphere_volume(d)
    f = forces.Buoyancy(1000.0, v, G).force(None)
    assert f.shape == (2, 2)
    np.testing.assert_array_equal(f[:, 0], 0.0)
    np.testing.assert_allclose(f[:, 1], 1000.0 * v * G)


def test_a_neutrally_buoyant_sphere_feels_no_net_body_force():
    d = np.array([1e-3, 2e-3])
    rho = 1200.0
    v = forces.sphere_volume(d)
    net = forces.constant_force([forces.Gravity(rho * v, G), forces.Buoyancy(rho, v, G)], 2)
    np.testing.assert_allclose(net, 0.0, atol=1e-20)


def test_stokes_drag_is_six_pi_mu_r_times_the_slip():
    mu, r, u = 1.8e-5, np.array([5e-4, 1e-3]), (0.1, 0.3)
    drag = forces.StokesDrag.for_particles(mu, r, u)
    np.testing.assert_allclose(drag.coefficient, 6 * math.pi * mu * r)
    v = np.array([[0.0, 0.0], [0.5, -0.2]])
    expected = -(6 * math.pi * mu * r)[:, None] * (v - np.array(u))
    np.testing.assert_allclose(drag.force(v), expected)
    # No slip, no drag; the drag opposes the slip.
    np.testing.assert_allclose(drag.force(np.array([u, u])), 0.0, atol=1e-30)
    assert drag.force(np.array([[0.0, 1.0], [0.0, 1.0]]))[:, 1].max() < 0


def test_stokes_drag_in_linear_form_gives_the_same_force():
    """coefficients() is (K, u) with F = K (u − v): the same force as force(v)."""
    mu, r, u = 1e-3, np.array([1e-4, 2e-4, 3e-4]), (0.0, 0.02)
    drag = forces.StokesDrag.for_particles(mu, r, u)
    v = np.array([[0.01, 0.0], [0.0, -0.03], [0.2, 0.1]])
    k, target = drag.coefficients(None, v)
    assert target.shape == (3, 2)
    np.testing.assert_allclose(target, np.broadcast_to(u, (3, 2)))
    np.testing.assert_allclose(k[:, None] * (target - v), drag.force(v))
    assert drag.varies_with_state is False


def test_constant_force_sums_weight_and_buoyancy_and_leaves_out_drag():
    d = np.array([1e-3, 2e-3])
    v = forces.sphere_volume(d)
    m = 2500.0 * v
    drag = forces.StokesDrag.for_particles(1e-3, d / 2, (0.0, 0.5))
    total = forces.constant_force([forces.Gravity(m, G), drag, forces.Buoyancy(1000.0, v, G)], 2)
    np.testing.assert_allclose(total[:, 1], -(2500.0 - 1000.0) * v * G)
    np.testing.assert_array_equal(total[:, 0], 0.0)
    np.testing.assert_array_equal(forces.constant_force([], 3), np.zeros((3, 2)))


def _exact(v0, fc, k, u, m, t):
    v_inf = u + fc / k
    return v_inf + (v0 - v_inf) * math.exp(-t * k / m)


def test_exact_drag_velocity_is_the_analytic_solution():
    v = np.array([[0.3, -0.1], [0.0, 2.0]])
    fc = np.array([[0.0, -0.02], [0.01, -0.05]])
    k = np.array([0.04, 0.1])
    u = np.array([[0.0, 0.5], [0.1, 0.0]])
    m = np.array([0.002, 0.05])
    dt = 0.013
    out = forces.exact_drag_velocity(v, fc, k, u, m, dt)
    for i in range(2):
        for c in range(2):
            assert out[i, c] == pytest.approx(_exact(v[i, c], fc[i, c], k[i], u[i, c], m[i], dt), rel=1e-12)


def test_exact_drag_velocity_composes_and_reaches_the_terminal_velocity():
    """Two steps of dt are one of 2 dt (the solution is a semigroup); after many τ the
    particle settles at Stokes's v_t = (ρ_p − ρ_f) g d² / (18 μ) relative to the fluid."""
    d, rho_p, rho_f, mu, u = 1e-4, 2500.0, 1000.0, 1e-3, 0.001
    vol = forces.sphere_volume(np.array([d]))
    m = rho_p * vol
    drag = forces.StokesDrag.for_particles(mu, np.array([d / 2]), (0.0, u))
    k, target = drag.coefficients(None, None)
    fc = forces.constant_force([forces.Gravity(m, G), forces.Buoyancy(rho_f, vol, G)], 1)
    v0 = np.array([[0.01, 0.02]])
    tau = float(m[0] / k[0])
    one = forces.exact_drag_velocity(v0, fc, k, target, m, 2 * tau)
    two = forces.exact_drag_velocity(forces.exact_drag_velocity(v0, fc, k, target, m, tau), fc, k, target, m, tau)
    np.testing.assert_allclose(one, two, rtol=1e-12)
    settled = forces.exact_drag_velocity(v0, fc, k, target, m, 60 * tau)
    v_t = (rho_p - rho_f) * G * d**2 / (18 * mu)
    np.testing.assert_allclose(settled, [[0.0, u - v_t]], rtol=1e-9, atol=1e-20)


def test_exact_drag_velocity_agrees_with_euler_for_a_tiny_step():
    """For dt ≪ τ the exact update is m dv = (F_c + K (u − v)) dt to first order."""
    v = np.array([[0.2, -0.3]])
    fc, k, u, m = np.array([[0.001, -0.004]]), np.array([0.01]), np.array([[0.05, 0.1]]), np.array([0.02])
    dt = 1e-7  # τ = 2 s
    out = forces.exact_drag_velocity(v, fc, k, u, m, dt)
    euler = v + (fc + k[:, None] * (u - v)) / m[:, None] * dt
    np.testing.assert_allclose(out - v, euler - v, rtol=1e-6)


def test_stokes_coefficients_are_double_precision_whatever_the_inputs():
    """K = 6πμR to double precision even from single-precision radii, and the fluid
    velocity target is a float array even when given as integers (m/s)."""
    r32 = np.array([1.234567e-4, 3.3e-4], dtype=np.float32)
    drag = forces.StokesDrag.for_particles(1.0e-3, r32, (0, 2))
    assert drag.coefficient.dtype == np.float64
    np.testing.assert_allclose(drag.coefficient, 6 * math.pi * 1.0e-3 * r32.astype(np.float64), rtol=1e-15)
    k, target = drag.coefficients(None, None)
    assert target.dtype == np.float64
    np.testing.assert_array_equal(target, [[0.0, 2.0], [0.0, 2.0]])
