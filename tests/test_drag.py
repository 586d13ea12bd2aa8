"""Drag laws beyond Stokes, against their analytic limits."""

import math

import numpy as np
import pytest

from pymunkbed import build_scene, drag, load_scenario

MU, RHO, D = 1.0016e-3, 1000.0, 1e-4


def stokes(w):
    return 3 * math.pi * MU * D * w


def test_wen_yu_reference_values():
    # PHYSICS.md: 0.0600 m/s in water, 2.57 m/s in air for the paper's particle.
    assert drag.wen_yu_u_mf(0.01, 2000, 1000, 1.0016e-3) == pytest.approx(0.0600, abs=5e-4)
    assert drag.wen_yu_u_mf(0.01, 2000, 1.1644, 1.85e-5) == pytest.approx(2.57, abs=0.01)


@pytest.mark.parametrize("law", ["schiller-naumann", "gidaspow"])
def test_isolated_sphere_at_low_re_is_stokes(law):
    w = 1e-5  # Re = 1e-3
    slip = np.array([[0.0, w]])
    f = {
        "schiller-naumann": lambda: drag.schiller_naumann(slip, RHO, MU, D),
        "gidaspow": lambda: drag.gidaspow(slip, np.array([0.99999]), RHO, MU, D),
    }[law]()
    assert f[0, 1] / stokes(w) == pytest.approx(1.0, rel=0.01)  # a ratio: approx's abs=1e-12 N would be 10 %


def test_di_felice_isolated_sphere_at_low_re_is_dallavalle_not_stokes():
    # C_d Re = (0.63 √Re + 4.8)² → 4.8² = 23.04 as Re → 0: Di Felice's (Dallavalle's) drag
    # is 23.04/24 = 0.96 of Stokes's 24/Re there (not 23.2/24, as issue text had it).
    # At Re = 1e-6 the next term, 2·0.63·4.8 √Re = 0.006, is 0.03 % of it; plain Stokes
    # drag (ratio 1) is 4 % off and fails.
    w = 1e-8  # Re = ρ d w / μ ≈ 1e-6
    f = drag.di_felice(np.array([[0.0, w]]), np.array([1.0]), RHO, MU, D)
    assert f[0, 1] / stokes(w) == pytest.approx(4.8**2 / 24, rel=5e-3)


# --- the published laws, written out independently of pymunkbed.drag ---------------------
# Slip w is interstitial (the fluid between the particles relative to them); εw is the
# superficial slip. Forces are on one sphere of diameter D, drag only (no pressure share).
# They are compared as ratios: the forces are 1e-10 N, where approx's default abs=1e-12 would
# loosen a rel=1e-12 check to about 1 %.


def di_felice_published(w, eps):
    """Di Felice (1994), Int. J. Multiphase Flow 20:153, Eqs. (4), (10), (11): F = F₀ ε^(−β)
    with F₀ = C_d0 · ½ ρ (εw)² · πd²/4 the unhindered drag at the superficial slip εw,
    C_d0 = (0.63 + 4.8/√Re)² (Dallavalle), Re = ρ d ε w / μ, and
    β = 3.7 − 0.65 exp(−(1.5 − log₁₀Re)²/2)."""
    re = RHO * D * eps * w / MU
    cd0 = (0.63 + 4.8 / math.sqrt(re)) ** 2
    beta = 3.7 - 0.65 * math.exp(-((1.5 - math.log10(re)) ** 2) / 2)
    return cd0 * 0.5 * RHO * (eps * w) ** 2 * math.pi * D**2 / 4 * eps ** (-beta)


def wen_yu_published(w, eps):
    """Gidaspow's dilute branch, Wen & Yu (1966): β = ¾ C_d ε(1−ε) ρ w/d · ε^(−2.65) with
    C_d = 24/Re (1 + 0.15 Re^0.687), Re = ε ρ d w/μ; a sphere's share, β V_p w/(1−ε)."""
    re = RHO * D * eps * w / MU
    cd = 24 / re * (1 + 0.15 * re**0.687)
    beta = 0.75 * cd * eps * (1 - eps) * RHO * w / D * eps**-2.65
    return beta * (math.pi * D**3 / 6) * w / (1 - eps)


def slip_at(re, eps):
    """Interstitial slip w (m/s) with ρ d ε w / μ = re."""
    return re * MU / (RHO * D * eps)


# Re = 10^1.5 is where the exponential term is whole (β = 3.05); 1e-3 and 1e3 where it is not.
@pytest.mark.parametrize("re", [1e-3, 10**1.5, 1e3])
def test_di_felice_voidage_factor_at_a_dense_voidage_is_the_published_one(re):
    eps = 0.4
    w = slip_at(re, eps)
    f = drag.di_felice(np.array([[0.0, w]]), np.array([eps]), RHO, MU, D)[0, 1]
    assert f / di_felice_published(w, eps) == pytest.approx(1.0, rel=1e-12)
    # The voidage factor itself: over the unhindered drag at the same superficial slip
    # (same Re), F/F₀ = ε^(−β), β = 3.05 at Re = 10^1.5 and → 3.7 far from it.
    f0 = drag.di_felice(np.array([[0.0, eps * w]]), np.array([1.0]), RHO, MU, D)[0, 1]
    beta = 3.7 - 0.65 * math.exp(-((1.5 - math.log10(re)) ** 2) / 2)
    assert math.log(f / f0) / math.log(eps) == pytest.approx(-beta, abs=1e-9)
    if re == 10**1.5:
        assert beta == pytest.approx(3.05, abs=1e-12)


@pytest.mark.parametrize("re", [1e-3, 10**1.5, 1e3])
def test_di_felice_bed_coefficients_are_the_published_drag_over_voidage(re):
    # BedDrag: a particle at rest in a uniform bed of voidage ε sees the slip U/ε; its K u_t
    # is the published drag plus its share of the pressure gradient, F/ε (module notes).
    eps = 0.4
    w = slip_at(re, eps)
    bed = drag.BedDrag("di-felice", RHO, MU, np.array([D]), (0.0, eps * w), (1.0, 1.0), 1.0)
    bed.voidage = lambda positions: np.array([eps])  # a uniform bed of voidage ε
    k, target = bed.coefficients_reference(np.zeros((1, 2)), np.zeros((1, 2)))
    assert target[0, 1] == pytest.approx(w, rel=1e-12)
    assert k[0] * target[0, 1] / (di_felice_published(w, eps) / eps) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("law", ["di-felice", "gidaspow"])
@pytest.mark.parametrize("re", [1e-3, 10**1.5])
def test_coupled_fluid_beta_is_the_published_law(law, re):
    # The coupled fluid's β at a node is a sphere's drag F per its volume, per unit slip,
    # times the solids' fraction: β = F (1 − ε)/(V_p w) (Gidaspow's convention).
    from pymunkbed.fluid_grid import DarcyFluid, Inlet

    eps = 0.4 if law == "di-felice" else 0.9  # Gidaspow's Wen–Yu branch above ε = 0.8
    w = slip_at(re, eps)
    fluid = DarcyFluid(law, RHO, MU, np.array([D]), Inlet(velocity=0.0), (1.0, 1.0), 0.5)
    published = (di_felice_published if law == "di-felice" else wen_yu_published)(w, eps)
    beta = fluid.beta(np.array([eps]), np.array([w]))[0]
    assert beta / (published * (1 - eps) / (math.pi * D**3 / 6 * w)) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("re", [1e-3, 10.0, 500.0])
def test_gidaspow_dilute_bed_force_is_wen_yu(re):
    eps = 0.9
    w = slip_at(re, eps)
    f = drag.gidaspow(np.array([[0.0, w]]), np.array([eps]), RHO, MU, D)[0, 1]
    assert f / wen_yu_published(w, eps) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("re", [1e-3, 1.0, 100.0])
def test_schiller_naumann_force_is_the_published_one(re):
    w = re * MU / (RHO * D)
    cd = 24 / re * (1 + 0.15 * re**0.687)
    f = drag.schiller_naumann(np.array([[0.0, w]]), RHO, MU, D)[0, 1]
    assert f / (cd * 0.5 * RHO * w**2 * math.pi * D**2 / 4) == pytest.approx(1.0, rel=1e-12)


def test_wen_yu_u_mf_solves_wen_and_yus_ergun_balance():
    # Wen & Yu (1966): at minimum fluidization Ar = 1650 Re + 24.5 Re², i.e. with their
    # constants Re² + 2·33.7 Re = 0.0408 Ar exactly, Ar = d³ ρ_f (ρ_p − ρ_f) g / μ².
    for d, rho_p, rho_f, mu in (
        (0.01, 2000, 1000, 1.0016e-3),
        (0.01, 2000, 1.1644, 1.85e-5),
        (1.545e-3, 1150, 1.28, 1.70e-5),
    ):
        ar = d**3 * rho_f * (rho_p - rho_f) * 9.81 / mu**2
        re = drag.wen_yu_u_mf(d, rho_p, rho_f, mu) * rho_f * d / mu
        assert re**2 + 2 * 33.7 * re == pytest.approx(0.0408 * ar, rel=1e-9)


def test_newton_regime_drag_coefficient():
    assert drag.schiller_naumann_cd(np.array([5e3]))[0] == 0.44
    assert drag.schiller_naumann_cd(np.array([1.0]))[0] == pytest.approx(24 * 1.15)


def test_gidaspow_dense_bed_force_is_ergun():
    # Per unit bed volume there are (1−ε)/V_p particles; their drag plus their share of the
    # pressure gradient (drag/ε in all) must be Ergun's pressure gradient.
    eps, u = 0.4, 0.01  # superficial velocity U, so the slip is U/ε
    vp = math.pi * D**3 / 6
    bed = drag.BedDrag("gidaspow", RHO, MU, np.array([D]), (0.0, u), (1.0, 1.0), 1.0)
    bed.voidage = lambda positions: np.array([eps])  # a uniform bed of voidage ε
    k, target = bed.coefficients_reference(np.zeros((1, 2)), np.zeros((1, 2)))
    f = k[0] * target[0, 1]
    ergun = 150 * (1 - eps) ** 2 * MU * u / (eps**3 * D**2) + 1.75 * (1 - eps) * RHO * u**2 / (eps**3 * D)
    assert f * (1 - eps) / vp == pytest.approx(ergun, rel=1e-12)


def test_voidage_conversion_end_points():
    phi_hex = math.pi / (2 * math.sqrt(3))
    for model in drag.VOIDAGE_MODELS:
        assert drag.voidage_3d(np.array([0.0]), model)[0] == 1.0
    # Hoomans: densest discs → densest spheres (fcc, 1 − π/(3√2)).
    assert drag.voidage_3d(np.array([phi_hex]), "hoomans")[0] == pytest.approx(
        1 - math.pi / (3 * math.sqrt(2)), abs=2e-3
    )
    # Monolayer: a sphere fills 2/3 of its cylinder.
    assert drag.voidage_3d(np.array([phi_hex]), "monolayer")[0] == pytest.approx(1 - 2 * phi_hex / 3, rel=1e-12)


def test_node_area_fraction_conserves_area():
    sc = load_scenario(overrides=["particles.packing=random"])
    scene = build_scene(sc)
    frac, dx, dy = drag.node_area_fraction(scene.positions, scene.radius, 0.15, 0.4, 0.04)
    control = np.full(frac.shape, dx * dy)
    control[:, [0, -1]] /= 2
    control[[0, -1], :] /= 2
    assert (frac * control).sum() == pytest.approx((math.pi * scene.radius**2).sum(), rel=1e-12)


@pytest.mark.parametrize("cells", [3.0, 4.0, 4.3, 5.0])
def test_voidage_of_a_uniform_lattice_does_not_depend_on_cell_size(cells):
    # A lattice filling a box: particles more than a cell from every wall must see the
    # lattice's own area fraction, whatever the grid spacing (no aliasing with the rows).
    from pymunkbed.packing import lattice_capacity, lattice_positions

    w, h, d = 0.3, 0.2, 0.01
    pos = lattice_positions(lattice_capacity(w, h, d), w, h, d)
    # Locally the lattice is hexagonal at spacing d(1 + GAP); its slack sits by the right wall.
    from pymunkbed.packing import GAP

    phi = math.pi / (2 * math.sqrt(3)) / (1 + GAP) ** 2
    cell = cells * d
    eps = drag.particle_voidage(pos, np.full(len(pos), d / 2), w, h, cell)
    inner = ((pos > 1.5 * cell) & (pos < np.array([w, h]) - 1.5 * cell)).all(axis=1)
    assert np.abs(eps[inner] - (1 - 2 * phi / 3)).max() <= 0.03 * (1 - 2 * phi / 3)


@pytest.mark.parametrize("model", ["monolayer", "hoomans"])
@pytest.mark.parametrize("law", ["schiller-naumann", "di-felice", "gidaspow"])
def test_compiled_coefficients_equal_numpy_reference(law, model):
    sc = load_scenario(overrides=[f"flow.drag={law}", "particles.packing=random", f"flow.voidage_model={model}"])
    scene = build_scene(sc, "liquid", 0.05)
    vel = np.random.default_rng(3).normal(scale=0.05, size=scene.positions.shape)
    k, t = scene.drag.coefficients(scene.positions, vel)
    k_ref, t_ref = scene.drag.coefficients_reference(scene.positions, vel)
    assert np.allclose(k, k_ref, rtol=1e-12, atol=0) and np.allclose(t, t_ref, rtol=1e-12, atol=0)


def test_stokes_scene_keeps_the_paper_drag():
    assert type(build_scene(load_scenario(), "liquid", 1.0).drag).__name__ == "StokesDrag"
    assert type(build_scene(load_scenario(overrides=["flow.drag=gidaspow"]), "liquid", 1.0).drag).__name__ == "BedDrag"


@pytest.mark.parametrize("engine", ["pymunk", "spring-dashpot"])
def test_settling_sphere_reaches_schiller_naumann_terminal_velocity(engine):
    # One sphere released near the roof in still water, drag re-linearised as F = K(u_t − v):
    # it must settle at the u_t where Schiller–Naumann drag balances its apparent weight.
    from pymunkbed.runner import choose_engine
    from pymunkbed.simulation import Simulation

    sc = load_scenario(
        "drop",
        [
            "flow.drag=schiller-naumann",
            "fluids.water.density=1000",
            "fluids.water.viscosity=1.0016e-3",
            "particles.positions=[[0.075, 0.39]]",
        ],
    )
    scene = build_scene(sc, "water", 0.0)
    u_t = drag.terminal_velocity(0.01, 2000, 1000, 1.0016e-3, sc.gravity)
    choice = choose_engine(sc, scene, engine, dt=1e-3 if engine == "pymunk" else None)
    dt = choice.dt
    sim = Simulation(scene, choice.build(scene))
    assert sim.run(int(0.5 / dt)) is None  # about 4 relaxation times, still in mid-water
    assert sim.positions()[0, 1] > 0.05
    assert -sim.velocities()[0, 1] == pytest.approx(u_t, rel=5e-3)
