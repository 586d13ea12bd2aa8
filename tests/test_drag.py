"""Drag laws beyond Stokes, against their analytic limits."""

import math

import numpy as np
import pytest

from pymunkbed import build_scene, load_scenario
from pymunkbed import drag

MU, RHO, D = 1.0016e-3, 1000.0, 1e-4


def stokes(w):
    return 3 * math.pi * MU * D * w


def test_wen_yu_reference_values():
    # PHYSICS.md: 0.0600 m/s in water, 2.57 m/s in air for the paper's particle.
    assert drag.wen_yu_u_mf(0.01, 2000, 1000, 1.0016e-3) == pytest.approx(0.0600, abs=5e-4)
    assert drag.wen_yu_u_mf(0.01, 2000, 1.1644, 1.85e-5) == pytest.approx(2.57, abs=0.01)


@pytest.mark.parametrize("law,tol", [("schiller-naumann", 0.01), ("gidaspow", 0.01), ("di-felice", 0.05)])
def test_isolated_sphere_at_low_re_is_stokes(law, tol):
    w = 1e-5  # Re = 1e-3
    slip = np.array([[0.0, w]])
    eps = np.array([1.0])
    f = {"schiller-naumann": lambda: drag.schiller_naumann(slip, RHO, MU, D),
         "gidaspow": lambda: drag.gidaspow(slip, np.array([0.99999]), RHO, MU, D),
         "di-felice": lambda: drag.di_felice(slip, eps, RHO, MU, D)}[law]()
    # Di Felice's C_d = (0.63 + 4.8/√Re)² tends to 23.04/Re, 4 % under Stokes's 24/Re.
    assert f[0, 1] == pytest.approx(stokes(w), rel=tol)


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
    assert drag.voidage_3d(np.array([phi_hex]), "hoomans")[0] == pytest.approx(1 - math.pi / (3 * math.sqrt(2)), abs=2e-3)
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

    sc = load_scenario("drop", ["flow.drag=schiller-naumann", "fluids.water.density=1000",
                                "fluids.water.viscosity=1.0016e-3", "particles.positions=[[0.075, 0.39]]"])
    scene = build_scene(sc, "water", 0.0)
    u_t = drag.terminal_velocity(0.01, 2000, 1000, 1.0016e-3, sc.gravity)
    choice = choose_engine(sc, scene, engine, dt=1e-3 if engine == "pymunk" else None)
    dt = choice.dt
    sim = Simulation(scene, choice.build(scene))
    assert sim.run(int(0.5 / dt)) is None  # about 4 relaxation times, still in mid-water
    assert sim.positions()[0, 1] > 0.05
    assert -sim.velocities()[0, 1] == pytest.approx(u_t, rel=5e-3)
