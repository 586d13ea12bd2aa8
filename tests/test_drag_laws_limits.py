"""pymunkbed.drag's laws at their limits and in their bookkeeping: the voidage's floor
and ceiling, the cloud-in-cell deposit at the walls (area conserved, nothing lost or
negative), each particle's drag depending on its own slip alone, the Schiller–Naumann
Newton regime, the Stokes terminal velocity, Archimedes and Wen–Yu with their g,
Richardson–Zaki, and the fluid fields on the grid (superficial flux U = ε u)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pymunkbed import drag

MU, RHO, D = 1.0e-3, 1000.0, 1e-4
G = 9.81
PHI_MAX = math.pi / (2 * math.sqrt(3))  # densest packing of discs


# --- voidage -----------------------------------------------------------------------------


def test_voidage_of_an_overfull_cell_is_that_of_the_densest_packing():
    """A cloud-in-cell estimate can exceed the densest packing locally: it counts as densest."""
    dense = 1 - 2 * PHI_MAX / 3
    for phi in (PHI_MAX, 1.2, 3.0):
        assert float(drag.voidage_3d(np.array([phi]))[0]) == pytest.approx(dense, rel=1e-12)


def test_voidage_is_never_below_the_floor_and_empty_space_is_one():
    # Hoomans maps the densest discs onto the densest spheres, 1 − π/(3√2) = 0.2595: the laws'
    # floor MIN_VOIDAGE = 0.26 holds it.
    e = float(drag.voidage_3d(np.array([PHI_MAX]), "hoomans")[0])
    assert e == pytest.approx(1 - math.pi / (3 * math.sqrt(2)), abs=1e-3)
    assert e >= drag.MIN_VOIDAGE
    for model in ("monolayer", "hoomans"):
        np.testing.assert_array_equal(drag.voidage_3d(np.array([0.0, -1e-17]), model), [1.0, 1.0])


def _lattice(rows, cols, d, hexagonal):
    s = math.sqrt(3) / 2 * d if hexagonal else d
    return np.array(
        [
            [d / 2 + c * d + (d / 2 if hexagonal and r % 2 else 0.0), d / 2 + r * s]
            for r in range(rows)
            for c in range(cols)
        ]
    )


@pytest.mark.parametrize("hexagonal, phi", [(False, math.pi / 4), (True, PHI_MAX)])
@pytest.mark.parametrize("model", ["monolayer", "hoomans"])
def test_bed_voidage_of_a_packed_lattice(hexagonal, phi, model):
    """Square rows of touching discs fill π/4 of their area, hexagonal rows π/(2√3)."""
    d, cols = 1e-3, 20
    pos = _lattice(30, cols, d, hexagonal)
    width = cols * d + (d / 2 if hexagonal else 0.0)
    radius = np.full(len(pos), d / 2)
    got = drag.bed_voidage(pos, radius, width, model)
    # The bed's height is twice its mean centre height: the rows' pitch times their count.
    height = 2 * pos[:, 1].mean()
    expected = float(drag.voidage_3d(np.array([len(pos) * math.pi * d * d / 4 / (width * height)]), model)[0])
    assert got == pytest.approx(expected, rel=1e-12)
    if not hexagonal:
        assert got == pytest.approx(float(drag.voidage_3d(np.array([phi]), model)[0]), rel=1e-12)
    assert drag.bed_voidage(pos, radius, width) == drag.bed_voidage(pos, radius, width, "monolayer")


# --- the cloud-in-cell deposit -----------------------------------------------------------


def _deposited(frac, dx, dy):
    control = np.full(frac.shape, dx * dy)
    control[:, [0, -1]] /= 2
    control[[0, -1], :] /= 2
    return float((frac * control).sum())


def test_a_grid_coarser_than_the_box_is_one_cell():
    pos = np.array([[0.3e-3, 0.2e-3], [0.7e-3, 0.8e-3]])
    r = np.full(2, 0.1e-3)
    frac, dx, dy = drag.node_area_fraction(pos, r, 1e-3, 1e-3, 5e-3)
    assert frac.shape == (2, 2) and dx == 1e-3 and dy == 1e-3
    assert _deposited(frac, dx, dy) == pytest.approx(2 * math.pi * 1e-8)
    law = drag.BedDrag("gidaspow", RHO, MU, np.full(2, 2e-4), (0.0, 0.01), (1e-3, 1e-3), 5e-3)
    assert law.grid_shape() == (1, 1)


def test_centres_on_or_past_the_walls_deposit_on_the_wall_nodes():
    """A centre on the right wall or the roof, or a little past a wall, puts all its area
    on the nodes of that wall: the area is conserved and no node goes negative."""
    w, h, cell, r = 4e-3, 3e-3, 1e-3, np.full(1, 0.2e-3)
    area = math.pi * 0.04e-6
    for inside, outside in [
        ((w, h), (w + 0.3e-3, h + 0.4e-3)),
        ((0.0, 0.0), (-0.3e-3, -0.2e-3)),
        ((w, 1.5e-3), (w + 0.5e-3, 1.5e-3)),
        ((2.5e-3, 0.0), (2.5e-3, -0.5e-3)),
    ]:
        on = drag.node_area_fraction(np.array([inside]), r, w, h, cell)[0]
        past, dx, dy = drag.node_area_fraction(np.array([outside]), r, w, h, cell)
        assert (past >= 0).all()
        assert _deposited(past, dx, dy) == pytest.approx(area)
        np.testing.assert_allclose(past, on, rtol=1e-12, atol=0)
        e_on = drag.particle_voidage(np.array([inside]), r, w, h, cell)
        e_past = drag.particle_voidage(np.array([outside]), r, w, h, cell)
        np.testing.assert_allclose(e_past, e_on, rtol=1e-12)
        assert 0 < e_on[0] < 1


def test_particle_voidage_at_the_far_corner_is_that_corners_node():
    w, h, cell = 4e-3, 3e-3, 1e-3
    r = np.full(1, 0.3e-3)
    frac, _, _ = drag.node_area_fraction(np.array([[w, h]]), r, w, h, cell)
    e = drag.particle_voidage(np.array([[w, h]]), r, w, h, cell)
    assert e[0] == pytest.approx(float(drag.voidage_3d(np.array([frac[-1, -1]]))[0]))
    # A quarter cell's control area holds the whole disc.
    assert frac[-1, -1] == pytest.approx(math.pi * 0.09e-6 / (cell * cell / 4))


def test_particle_voidage_defaults_to_the_monolayer():
    pos = _lattice(6, 6, 1e-3, True)
    r = np.full(len(pos), 0.5e-3)
    np.testing.assert_array_equal(
        drag.particle_voidage(pos, r, 6.5e-3, 8e-3, 2e-3),
        drag.particle_voidage(pos, r, 6.5e-3, 8e-3, 2e-3, "monolayer"),
    )


# --- the laws, particle by particle ------------------------------------------------------

SLIPS = np.array([[0.0, 1e-3], [0.02, -0.01], [0.3, 0.4]])


@pytest.mark.parametrize("law", ["schiller-naumann", "di-felice", "gidaspow"])
def test_each_particles_drag_depends_on_its_own_slip_alone(law):
    eps = np.array([0.5, 0.7, 0.9])
    call = {
        "schiller-naumann": lambda s, e: drag.schiller_naumann(s, RHO, MU, D),
        "di-felice": lambda s, e: drag.di_felice(s, e, RHO, MU, D),
        "gidaspow": lambda s, e: drag.gidaspow(s, e, RHO, MU, D),
    }[law]
    together = call(SLIPS, eps)
    assert together.shape == (3, 2)
    for i in range(3):
        alone = call(SLIPS[i : i + 1], eps[i : i + 1])
        np.testing.assert_allclose(together[i], alone[0], rtol=1e-12)
        # Along the slip, and growing with it.
        cross = together[i, 0] * SLIPS[i, 1] - together[i, 1] * SLIPS[i, 0]
        assert cross == pytest.approx(0.0, abs=1e-12 * np.abs(together[i]).max())
        assert together[i] @ SLIPS[i] > 0


def test_gidaspow_beta_is_computed_in_double_precision():
    eps32 = np.array([0.45, 0.79, 0.85], dtype=np.float32)
    speed = np.array([0.01, 0.02, 0.05])
    got = drag.gidaspow_beta(speed, eps32, RHO, MU, D)
    ref = drag.gidaspow_beta(speed, eps32.astype(np.float64), RHO, MU, D)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, ref, rtol=1e-14)


def test_gidaspow_is_ergun_up_to_but_not_at_a_voidage_of_point_eight():
    """Gidaspow switches to Wen–Yu at ε = 0.8 (Ergun for ε < 0.8)."""
    w = 0.01
    beta = float(drag.gidaspow_beta(np.array([w]), np.array([0.8]), RHO, MU, D)[0])
    re = 0.8 * RHO * D * w / MU
    cd = 24 / re * (1 + 0.15 * re**0.687)
    wen_yu = 0.75 * cd * 0.8 * 0.2 * RHO * w / D * 0.8**-2.65
    assert beta == pytest.approx(wen_yu, rel=1e-12)


def test_schiller_naumann_newton_regime_starts_at_re_1000_as_in_the_compiled_law():
    for re in (1000.0, 1000.5, 5e4):
        assert float(drag.schiller_naumann_cd(np.array([re]))[0]) == 0.44
        assert drag._cd_schiller_naumann(re) == 0.44
    re = 999.0
    assert float(drag.schiller_naumann_cd(np.array([re]))[0]) == pytest.approx(24 / re * (1 + 0.15 * re**0.687))


# --- settling and minimum fluidization -------------------------------------------------


def test_terminal_velocity_in_the_stokes_regime_is_stokes():
    """Re_t ≈ 5e-4: v_t = (ρ_p − ρ_f) g d² / 18μ to the Schiller–Naumann correction 0.15 Re^0.687."""
    d, rho_p = 2e-5, 2500.0
    v_s = (rho_p - RHO) * G * d * d / (18 * MU)
    v = drag.terminal_velocity(d, rho_p, RHO, MU)
    re = RHO * d * v / MU
    assert v == pytest.approx(v_s / (1 + 0.15 * re**0.687), rel=1e-6)


@pytest.mark.parametrize("d", [1e-4, 5e-4, 3e-3])  # Re_t ≈ 0.5, 30, 500
def test_terminal_velocity_balances_weight_and_drag(d):
    rho_p = 2500.0
    v = drag.terminal_velocity(d, rho_p, RHO, MU)
    weight = (rho_p - RHO) * math.pi * d**3 / 6 * G  # at the default g = 9.81 m/s²
    re = RHO * d * v / MU
    cd = 24 / re * (1 + 0.15 * re**0.687) if re < 1000 else 0.44
    assert cd * math.pi * d * d / 8 * RHO * v * v == pytest.approx(weight, rel=1e-9)
    # Faster drag than Stokes's: slower than the Stokes velocity.
    assert v < (rho_p - RHO) * G * d * d / (18 * MU)


def test_archimedes_number_and_wen_yu_use_the_given_gravity():
    d, rho_p, rho_f, mu = 5e-4, 2500.0, 1.2, 1.8e-5
    assert drag.archimedes_number(d, rho_p, rho_f, mu) == pytest.approx(d**3 * rho_f * (rho_p - rho_f) * G / mu**2)
    for g in (G, 1.62):
        ar = d**3 * rho_f * (rho_p - rho_f) * g / mu**2
        re_mf = math.sqrt(33.7**2 + 0.0408 * ar) - 33.7
        assert drag.wen_yu_u_mf(d, rho_p, rho_f, mu, g) == pytest.approx(re_mf * mu / (rho_f * d), rel=1e-12)


def test_richardson_zaki_exponent_runs_from_4_7_to_2_34():
    assert drag.richardson_zaki_exponent(0.0) == pytest.approx(4.7)
    assert drag.richardson_zaki_exponent(1e12) == pytest.approx(0.41 / 0.175, rel=1e-3)
    assert drag.richardson_zaki_exponent(1.0) == pytest.approx(5.11 / 1.175)
    # In the intermediate regime Rowe's fit follows Richardson and Zaki's own n = 4.4 Re_t^(−0.1).
    for re_t in (10.0, 50.0):
        assert drag.richardson_zaki_exponent(re_t) == pytest.approx(4.4 * re_t**-0.1, rel=0.03)
    ns = [drag.richardson_zaki_exponent(r) for r in (0.1, 1.0, 10.0, 100.0, 1000.0)]
    assert ns == sorted(ns, reverse=True)


def test_richardson_zaki_voidage_inverts_u_over_u_t_equals_eps_to_the_n():
    n, u_t = 4.35, 0.2
    for eps in (0.45, 0.7, 1.0):
        assert drag.richardson_zaki_voidage(u_t * eps**n, u_t, n) == pytest.approx(eps, rel=1e-12)


# --- BedDrag bookkeeping ----------------------------------------------------------------


def _bed(law="gidaspow", model=None, n=40, seed=1):
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, 8e-3, n), rng.uniform(0, 6e-3, n)])
    d = rng.uniform(0.8e-3, 1.2e-3, n)
    kw = {} if model is None else {"voidage_model": model}
    return drag.BedDrag(law, RHO, MU, d, (0.0, 0.01), (8e-3, 12e-3), 2e-3, **kw), pos


def test_an_unknown_law_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown drag law 'ergun'"):
        drag.BedDrag("ergun", RHO, MU, np.full(1, D), (0.0, 0.01), (1e-3, 1e-3), 1e-3)


def test_the_default_voidage_model_is_the_monolayer():
    law, pos = _bed()
    mono, _ = _bed(model="monolayer")
    v = np.zeros_like(pos)
    for a, b in zip(law.coefficients(pos, v), mono.coefficients(pos, v)):
        np.testing.assert_array_equal(a, b)


def test_a_reordered_law_is_the_same_law_particle_by_particle():
    law, pos = _bed(model="hoomans")
    index = np.random.default_rng(2).permutation(len(pos))
    v = np.zeros_like(pos)
    k, u = law.coefficients(pos, v)
    k2, u2 = law.reordered(index).coefficients(pos[index], v[index])
    np.testing.assert_allclose(k2, k[index], rtol=1e-12)
    np.testing.assert_allclose(u2, u[index], rtol=1e-12)


@pytest.mark.parametrize("law_name", ["schiller-naumann", "di-felice", "gidaspow"])
def test_bed_coefficients_are_double_precision_from_single_precision_input(law_name):
    law, pos = _bed(law_name)
    law32 = drag.BedDrag(law_name, RHO, MU, law.diameter.astype(np.float32), (0.0, 0.01), law.box, law.cell)
    v = np.full_like(pos, 1e-3)
    ref = drag.BedDrag(law_name, RHO, MU, law32.diameter.astype(np.float64), (0.0, 0.01), law.box, law.cell)
    assert law32.diameter.dtype == np.float64
    np.testing.assert_allclose(
        law32.coefficients_reference(pos, v)[0], ref.coefficients_reference(pos, v)[0], rtol=1e-13
    )


def test_di_felice_at_a_vanishing_slip_in_a_dilute_bed_is_below_stokes():
    """At Re → 0 Di Felice is 23.04/24 of Stokes (before the ε and pressure shares): the
    positivity floor under K (a millionth of Stokes) must not lift it to Stokes."""
    d = np.full(1, D)
    law = drag.BedDrag("di-felice", RHO, MU, d, (0.0, 1e-9), (1.0, 1.0), 0.5)  # one particle: ε = 1
    k, _ = law.coefficients_reference(np.array([[0.5, 0.5]]), np.zeros((1, 2)))
    assert k[0] / (3 * math.pi * MU * D) == pytest.approx(23.04 / 24, rel=1e-3)


def test_grid_fields_carry_the_superficial_flux_through_every_node():
    """u = U/ε on every node, so ε u = U: the imposed flow is the same through every row."""
    law, pos = _bed()
    (dx, dy), fields = law.grid_fields(pos)
    nx, ny = law.grid_shape()
    assert (dx, dy) == pytest.approx((8e-3 / nx, 12e-3 / ny))
    eps, u = fields["voidage"], fields["fluid_velocity"]
    assert eps.shape == (ny + 1, nx + 1) and u.shape == (ny + 1, nx + 1, 3)
    frac, _, _ = drag.node_area_fraction(pos, law.diameter / 2, 8e-3, 12e-3, 2e-3)
    np.testing.assert_allclose(eps, drag.voidage_3d(frac))
    assert eps.min() < 1.0
    np.testing.assert_allclose(eps * u[..., 1], 0.01, rtol=1e-12)
    np.testing.assert_array_equal(u[..., 0], 0.0)
    np.testing.assert_array_equal(u[..., 2], 0.0)
    hoomans, _ = _bed(model="hoomans")
    np.testing.assert_allclose(hoomans.grid_fields(pos)[1]["voidage"], drag.voidage_3d(frac, "hoomans"))
    sideways = drag.BedDrag("gidaspow", RHO, MU, law.diameter, (0.004, 0.01), law.box, law.cell)
    u_side = sideways.grid_fields(pos)[1]["fluid_velocity"]
    np.testing.assert_allclose(eps * u_side[..., 0], 0.004, rtol=1e-12)
    assert (
        drag.BedDrag("schiller-naumann", RHO, MU, law.diameter, (0.0, 0.01), law.box, law.cell).grid_fields(pos) is None
    )
