"""The coupled (Darcy) fluid of pymunkbed.fluid_grid against exact cases.

- The inlet: ∫U dx over the floor, uniform or a centred jet, and its width average.
- The grid: control areas (half cells on walls, quarters in corners) tile the box. The
  slab is Σd³/Σd², and each bottom node takes U over its half cells.
- The cloud-in-cell deposit conserves each particle's area, volume and momentum, and
  its position (the first moment).
- β is the bed law's: Gidaspow's, and Di Felice's, whose F = βV_p w/(1−ε) is
  `drag.di_felice`. ε is capped at EPS_CAP and the slip floored, so that β stays
  finite.
- An empty box: the fluid moves at U everywhere, p falls linearly, and
  ΔP = U H β(ε_cap, U) (the cap's own, tiny, pressure drop). The converged slip
  satisfies β(|w|)|w| = ε|∇p| at every node, and the lagged solve from it is a fixed
  point. A bed carried at U feels no drag. The freeboard carries εu = U.
- ∇p on the nodes telescopes to the wall pressures. ΔP is the floor's width average.
- The bed surface is interpolated where the width-averaged ε crosses the midpoint
  between the densest packing's and 1. Bubbles are dilute regions below it, at least
  2 d across.
- The coupling: n·dt ≤ τ_p/20, its state and restore, and the cost it reports.
"""

from __future__ import annotations

import math

import beds
import numpy as np
import pytest

from pymunkbed.drag import di_felice, gidaspow_beta, voidage_3d
from pymunkbed.fluid_grid import BUBBLE_DIAMETERS, BUBBLE_VOIDAGE, COUPLING_FRACTION, EPS_CAP, DarcyFluid, Inlet

try:  # the coupling beside the fluid, which holds the lagged slip …
    from pymunkbed.fluid_grid import FluidCoupling
except ImportError:  # … or in the fluid model's module, holding the slip itself (a refactoring under way)
    from pymunkbed.fluids.darcy import DarcyCoupling as FluidCoupling


def lagged(coupling):
    """The slip a coupling left for the next one's β (the coupling's, or its fluid's)."""
    return coupling.slip if hasattr(coupling, "slip") else coupling.fluid.slip


def fields_at(fluid, pos, vel, slip):
    """``fluid.state_fields`` with β from ``slip`` (an argument, or the fluid's own attribute)."""
    try:
        return fluid.state_fields(pos, vel, slip)
    except TypeError:
        fluid.slip = slip
        return fluid.state_fields(pos, vel)


AIR = (1.28, 1.7e-5)  # kg/m³, Pa·s
D = 1e-3  # m


def empty(u=0.2, box=(0.02, 0.05), cell=4e-3, law="gidaspow", **kw):
    return DarcyFluid(law, *AIR, np.full(1, D), Inlet("uniform", u), box, cell, **kw)


def none():
    return np.zeros((0, 2))


def hex_bed(columns: int, rows: int, d: float = D) -> np.ndarray:
    return beds.hex_bed(columns, rows, d)


def bed(u=0.3, law="gidaspow", rows=40, **kw):
    """A packed bed 8 d wide and 40 rows high, under a freeboard twice its height."""
    pos = hex_bed(8, rows)
    height = rows * math.sqrt(3) / 2 * D + D
    fluid = DarcyFluid(
        law, *AIR, np.full(len(pos), D), Inlet("uniform", u), (8 * D * (1 + 1e-9), 3 * height), 6 * D, **kw
    )
    return fluid, pos


# --- the inlet --------------------------------------------------------------------------------


def test_a_uniform_inlet_carries_u_over_each_interval():
    inlet = Inlet("uniform", 0.7)
    lo, hi = np.array([0.0, 0.01, 0.025]), np.array([0.01, 0.025, 0.03])
    assert inlet.flux(lo, hi, 0.03) == pytest.approx(0.7 * (hi - lo), rel=1e-14)
    assert inlet.mean_velocity(0.03) == pytest.approx(0.7, rel=1e-14)
    assert "0.7" in inlet.describe()


def test_a_jet_carries_its_velocity_over_its_width_only():
    inlet = Inlet("jet", jet_width=0.01, jet_velocity=4.0, background_velocity=0.5)
    w = 0.05  # the jet spans [0.02, 0.03]
    lo, hi = np.array([0.0, 0.015, 0.022, 0.029, 0.03]), np.array([0.015, 0.022, 0.029, 0.03, 0.05])
    expected = [0.5 * 0.015, 0.5 * 0.005 + 4.0 * 0.002, 4.0 * 0.007, 4.0 * 0.001, 0.5 * 0.02]
    assert inlet.flux(lo, hi, w) == pytest.approx(expected, rel=1e-12)
    assert inlet.mean_velocity(w) == pytest.approx((4.0 * 0.01 + 0.5 * 0.04) / w, rel=1e-12)
    text = inlet.describe()
    assert "4" in text and "0.01" in text and "0.5" in text


# --- the grid ---------------------------------------------------------------------------------


def test_the_control_areas_tile_the_box_and_the_inlet_feeds_the_floor():
    fl = empty(u=0.2, box=(0.02, 0.05), cell=4e-3)
    assert (fl.nx, fl.ny) == (5, 12) and fl.shape == (13, 6)
    assert (fl.dx, fl.dy) == (pytest.approx(0.004), pytest.approx(0.05 / 12))
    assert fl.x == pytest.approx(np.arange(6) * 0.004) and fl.y[-1] == pytest.approx(0.05)
    assert fl.control.sum() == pytest.approx(0.02 * 0.05, rel=1e-12)
    a = fl.dx * fl.dy
    assert fl.control[3, 2] == pytest.approx(a) and fl.control[0, 2] == pytest.approx(a / 2)
    assert fl.control[3, 0] == pytest.approx(a / 2) and fl.control[-1, -1] == pytest.approx(a / 4)
    assert fl.node_volume == pytest.approx(fl.control * D)
    assert fl.inlet_nodes == pytest.approx(0.2 * fl.lx, rel=1e-12)
    assert fl.inlet_nodes.sum() == pytest.approx(0.2 * 0.02, rel=1e-12)
    assert fl.fluid_velocity == (0.0, pytest.approx(0.2))


def test_a_wide_low_box_takes_the_inlet_over_its_whole_width():
    fl = empty(u=0.2, box=(0.05, 0.012), cell=4e-3)
    assert fl.inlet_nodes == pytest.approx(0.2 * fl.lx, rel=1e-12)
    assert fl.inlet_nodes.sum() == pytest.approx(0.2 * 0.05, rel=1e-12)


def test_mixed_sizes_flow_through_the_monolayers_slab():
    d = np.array([1e-3, 2e-3, 2e-3])
    fl = DarcyFluid("di-felice", *AIR, d, Inlet("uniform", 0.1), (0.02, 0.04), 8e-3)
    assert fl.slab == pytest.approx((1 + 8 + 8) / (1 + 4 + 4) * 1e-3, rel=1e-12)
    assert fl.d_grid == fl.slab
    assert fl.volume == pytest.approx(math.pi * d**3 / 6) and fl.area == pytest.approx(math.pi * d**2 / 4)
    info = fl.describe()
    assert info["cells"] == [fl.nx, fl.ny] and info["cell_m"] == [fl.dx, fl.dy]
    assert info["cell_diameters"] == pytest.approx(4.0) and info["slab_m"] == fl.slab
    assert info["mean_inlet_velocity"] == pytest.approx(0.1) and info["law"] == "di-felice"
    assert info["model"] == "darcy" and info["iterations_per_coupling"] == 1 and "0.1" in info["inlet"]


def test_a_coupled_fluid_needs_a_bed_law_and_at_least_one_solve():
    with pytest.raises(ValueError, match="stokes"):
        empty(law="stokes")
    assert empty(iterations=0).iterations == 1
    assert empty(iterations=3).iterations == 3
    assert empty().every is None and empty(every=7).every == 7


# --- the deposit ------------------------------------------------------------------------------


def test_the_deposit_conserves_area_volume_momentum_and_position():
    rng = np.random.default_rng(3)
    d = rng.uniform(0.8e-3, 1.5e-3, 40)
    fl = DarcyFluid("gidaspow", *AIR, d, Inlet("uniform", 0.1), (0.02, 0.05), 4e-3)
    pos = rng.uniform([0, 0], [0.02, 0.05], (40, 2))
    pos[:3] = [[0.0, 0.0], [0.02, 0.05], [0.02, 0.0]]  # on the corners
    vel = rng.normal(0, 0.3, (40, 2))
    dep = fl.deposit(pos, vel)
    area, vol = math.pi * d**2 / 4, math.pi * d**3 / 6
    assert (dep.phi * fl.control).sum() == pytest.approx(area.sum(), rel=1e-12)
    assert dep.solid.sum() == pytest.approx(vol.sum(), rel=1e-12)
    assert dep.momentum.reshape(-1, 2).sum(axis=0) == pytest.approx(vol @ vel, rel=1e-12)
    # Each particle's weights sum to one and put its centre of volume where it is.
    total = sum(w for _, _, w in dep.corners())
    assert total == pytest.approx(np.ones(40), rel=1e-12)
    cx = sum(w * fl.x[i] for _, i, w in dep.corners())
    cy = sum(w * fl.y[j] for j, _, w in dep.corners())
    assert cx == pytest.approx(pos[:, 0], abs=1e-15) and cy == pytest.approx(pos[:, 1], abs=1e-15)
    assert np.all(dep.phi >= 0) and np.all(dep.solid >= 0)


def test_centres_past_a_wall_deposit_on_that_walls_nodes():
    """A centre pushed past the floor, a side wall or the roof counts on the wall's
    nodes, whole: no node gets a negative share and nothing wraps round."""
    fl = empty(box=(0.02, 0.05), cell=4e-3)
    pos = np.array([[-1e-4, -2e-4], [0.0201, 0.0102], [0.0103, 0.0504]])
    dep = fl.deposit(pos, np.ones_like(pos))
    v = math.pi * D**3 / 6
    assert np.all(dep.solid >= 0) and dep.solid.sum() == pytest.approx(3 * v, rel=1e-12)
    assert dep.solid[0, 0] == pytest.approx(v)  # the corner
    assert dep.solid[:, -1].sum() == pytest.approx(v) and dep.solid[-1].sum() == pytest.approx(v)
    assert dep.solid[-1, -1] == 0.0 and dep.solid[0, -1] == 0.0


def test_a_particle_on_a_node_deposits_there_alone():
    fl = empty(box=(0.02, 0.05), cell=4e-3)
    pos = np.array([[2 * fl.dx, 3 * fl.dy]])
    dep = fl.deposit(pos, np.array([[0.0, 1.0]]))
    v = math.pi * D**3 / 6
    assert dep.solid[3, 2] == pytest.approx(v) and dep.solid.sum() == pytest.approx(v)
    assert dep.momentum[3, 2] == pytest.approx([0.0, v])
    assert dep.phi[3, 2] == pytest.approx(math.pi * D**2 / 4 / fl.control[3, 2])


def test_a_lone_particle_on_a_node_is_coupled_to_that_node_alone():
    """Its weight on the neighbouring nodes, which hold no solids, is zero: K is its
    node's V_p κ, finite, and u that node's fluid velocity."""
    fl = empty(u=0.2, box=(0.02, 0.05), cell=4e-3)
    pos = np.array([[2 * fl.dx, 3 * fl.dy]])
    dep = fl.deposit(pos, np.zeros_like(pos))
    f = fl.solve(dep)
    k, u = fl.exchange(dep, f)
    kappa = f.beta[3, 2] * fl.node_volume[3, 2] / (f.eps[3, 2] * dep.solid[3, 2])
    assert k == pytest.approx([math.pi * D**3 / 6 * kappa], rel=1e-12)
    assert u == pytest.approx(f.u[3, 2][None, :], rel=1e-12)


# --- β ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("eps", [0.4, 0.6, 0.85, 0.95])
def test_beta_is_the_bed_laws(eps):
    w = np.array([1e-3, 0.05, 0.5, 3.0])
    e = np.full_like(w, eps)
    g = empty(law="gidaspow")
    assert g.beta(e, w) == pytest.approx(gidaspow_beta(w, e, *AIR, D), rel=1e-12)
    f = empty(law="di-felice")
    vp = math.pi * D**3 / 6
    force = f.beta(e, w) * vp / (1 - eps) * w  # along the slip
    slip = np.stack([np.zeros_like(w), w], axis=1)
    assert force == pytest.approx(di_felice(slip, e, *AIR, D)[:, 1], rel=1e-10)


@pytest.mark.parametrize("law", ["gidaspow", "di-felice"])
def test_beta_is_capped_at_eps_cap_and_floored_at_a_nanometre_per_second(law):
    fl = empty(law=law)
    one = fl.beta(np.array([1.0, EPS_CAP]), np.array([0.1, 0.1]))
    assert one[0] == one[1] and 0 < one[0] < math.inf
    still = fl.beta(np.array([0.5, 0.5]), np.array([0.0, 1e-9]))
    assert still[0] == still[1] and 0 < still[0] < math.inf


# --- the pressure solve -------------------------------------------------------------------------


@pytest.mark.parametrize("law", ["gidaspow", "di-felice"])
def test_an_empty_box_has_the_caps_linear_pressure_drop_and_the_fluid_at_u(law):
    u, h = 0.2, 0.05
    fl = empty(u=u, box=(0.02, h), law=law)
    f = fl.solve(fl.deposit(none(), none()))
    dp = h * u * float(fl.beta(np.array(EPS_CAP), np.array(u)))
    assert fl.pressure_drop(f) == pytest.approx(dp, rel=1e-9)
    assert f.p == pytest.approx(np.broadcast_to(dp * (1 - fl.y / h)[:, None], f.p.shape), rel=1e-9, abs=1e-12 * dp)
    assert f.grad[..., 1] == pytest.approx(np.full(fl.shape, -dp / h), rel=1e-9)
    assert np.abs(f.grad[..., 0]).max() <= 1e-9 * dp / h
    assert f.u[..., 1] == pytest.approx(np.full(fl.shape, u), rel=1e-9)
    assert np.abs(f.u[..., 0]).max() <= 1e-9 * u
    assert f.slip[..., 1] == pytest.approx(np.full(fl.shape, u), rel=1e-9)
    assert f.eps == pytest.approx(np.ones(fl.shape)) and np.all(f.vs == 0)
    assert f.inlet_flux == pytest.approx(u * 0.02) and f.outlet_flux == pytest.approx(u * 0.02, rel=1e-10)
    assert f.solves >= 2  # converged: iterated until β stops moving, then solved once more
    total = fl.pressure_force(f)
    assert total == pytest.approx([0.0, dp * 0.02 * D], rel=1e-9, abs=1e-12 * dp * 0.02 * D)


def test_no_inlet_no_pressure_and_no_slip():
    fl = empty(u=0.0)
    f = fl.solve(fl.deposit(none(), none()))
    assert np.all(f.p == 0) and fl.pressure_drop(f) == 0.0
    # The flow stopped after a coupling that left a slip: without a gradient the slip is zero.
    was = np.full(fl.shape + (2,), 0.3)
    g = fl.solve(fl.deposit(none(), none()), was, 1)
    assert np.all(g.grad == 0) and np.all(g.slip == 0)


def test_a_box_one_cell_high_still_has_the_caps_pressure_drop():
    u, h = 0.2, 0.004
    fl = empty(u=u, box=(0.02, h), cell=4e-3)
    assert fl.ny == 1
    f = fl.solve(fl.deposit(none(), none()))
    assert fl.pressure_drop(f) == pytest.approx(h * u * float(fl.beta(np.array(EPS_CAP), np.array(u))), rel=1e-9)
    assert f.outlet_flux == pytest.approx(u * 0.02, rel=1e-10)


@pytest.mark.parametrize("fluid_props, u", [(AIR, 0.3), ((1000.0, 1e-3), 1e-3)])
def test_newton_finds_the_slip_of_a_lagged_gradient(fluid_props, u):
    """One lagged solve from a slip 20 % off: three Newton steps on β(|w|)|w| = ε|∇p|
    already balance the new gradient to 10⁻⁷ (gas at 0.3 m/s, water at 1 mm/s)."""
    pos = hex_bed(8, 40)
    box = (8 * D * (1 + 1e-9), 3 * (40 * math.sqrt(3) / 2 * D + D))
    fl = DarcyFluid("gidaspow", *fluid_props, np.full(len(pos), D), Inlet("uniform", u), box, 6 * D)
    dep = fl.deposit(pos, np.zeros_like(pos))
    f = fl.solve(dep)
    g = fl.solve(dep, 1.2 * f.slip, 1)
    grad = np.hypot(g.grad[..., 0], g.grad[..., 1])
    w = np.hypot(g.slip[..., 0], g.slip[..., 1])
    assert fl.beta(g.eps, w) * w == pytest.approx(g.eps * grad, rel=1e-7)


@pytest.mark.parametrize("law", ["gidaspow", "di-felice"])
def test_the_converged_slip_balances_the_pressure_gradient_and_is_a_fixed_point(law):
    fluid, pos = bed(law=law)
    dep = fluid.deposit(pos, np.zeros_like(pos))
    f = fluid.solve(dep)
    g = np.hypot(f.grad[..., 0], f.grad[..., 1])
    w = np.hypot(f.slip[..., 0], f.slip[..., 1])
    assert fluid.beta(f.eps, w) * w == pytest.approx(f.eps * g, rel=1e-6)
    # The slip is along −∇p.
    assert (f.slip * f.grad).sum(axis=-1) == pytest.approx(-w * g, rel=1e-9)
    # β is the one at the converged slip, and p solves with it: one lagged solve from there changes nothing.
    assert f.beta == pytest.approx(fluid.beta(f.eps, w), rel=1e-6)
    again = fluid.solve(dep, f.slip, 1)
    assert again.solves == 1
    assert again.p == pytest.approx(f.p, rel=1e-7, abs=1e-9 * f.p.max())
    # Darcy: u − v_s = −(ε/β)∇p at every node.
    assert f.u == pytest.approx(f.vs - (f.eps / f.beta)[..., None] * f.grad, rel=1e-12, abs=1e-15)
    # The freeboard (no solids) carries the whole flux, ε u = U, at rest across it.
    top = f.eps[-4:]
    assert (top * f.u[-4:, :, 1]) == pytest.approx(np.full(top.shape, 0.3), rel=1e-6)
    # One iteration from the imposed U/ε is not yet converged, and counts one solve: its β
    # is the law's at the interstitial U/ε.
    first = fluid.solve(dep, None, 1)
    assert first.solves == 1 and abs(fluid.pressure_drop(first) / fluid.pressure_drop(f) - 1) > 1e-4
    assert first.beta == pytest.approx(fluid.beta(first.eps, 0.3 / first.eps), rel=1e-12)
    # Converged from a converged slip: β moves less than the tolerance at once, and the
    # pressure is solved once more with it: two solves.
    assert fluid.solve(dep, f.slip).solves == 2


def test_the_voidage_is_the_scenes_model():
    fluid, pos = bed(voidage_model="hoomans")
    dep = fluid.deposit(pos, np.zeros_like(pos))
    f = fluid.solve(dep, None, 1)
    assert f.eps == pytest.approx(voidage_3d(dep.phi, "hoomans"), rel=1e-12)
    assert f.eps != pytest.approx(voidage_3d(dep.phi), rel=1e-3)


@pytest.mark.parametrize("law", ["gidaspow", "di-felice"])
def test_a_fluid_scaled_in_density_and_viscosity_together_flows_the_same(law):
    """Dynamic similarity: ρ_f and μ times c keep every Reynolds number, so β, p and K
    scale by c and the fluid's velocities stay as they are (here c = 10⁻⁹)."""
    pos = hex_bed(8, 40)
    box = (8 * D * (1 + 1e-9), 3 * (40 * math.sqrt(3) / 2 * D + D))
    vel = np.random.default_rng(2).normal(0, 0.05, pos.shape)
    out = []
    for c in (1.0, 1e-9):
        fl = DarcyFluid(law, AIR[0] * c, AIR[1] * c, np.full(len(pos), D), Inlet("uniform", 0.3), box, 6 * D)
        dep = fl.deposit(pos, vel)
        f = fl.solve(dep)
        out.append((fl.pressure_drop(f), *fl.exchange(dep, f), f.u))
    (dp, k, u, uf), (dp_c, k_c, u_c, uf_c) = out
    assert dp_c == pytest.approx(1e-9 * dp, rel=1e-6)
    assert k_c == pytest.approx(1e-9 * k, rel=1e-6)
    assert np.max(k_c) < 1  # κ far below 1 kg/m³/s…
    assert u_c == pytest.approx(u, rel=1e-6, abs=1e-9)  # … and still the same targets
    assert uf_c == pytest.approx(uf, rel=1e-6, abs=1e-9)


def test_a_bed_carried_with_the_fluid_feels_no_drag():
    """Solids moving up at U with the fluid: no slip, so (almost) no pressure drop, and
    the mixture's flux is still conserved."""
    fluid, pos = bed(u=0.3)
    at_rest = fluid.solve(fluid.deposit(pos, np.zeros_like(pos)))
    carried = fluid.solve(fluid.deposit(pos, np.tile([0.0, 0.3], (len(pos), 1))))
    assert fluid.pressure_drop(carried) < 1e-3 * fluid.pressure_drop(at_rest)
    # Nothing drives the fluid sideways.
    assert np.abs(carried.grad[..., 0]).max() <= 1e-12 * np.abs(at_rest.grad[..., 1]).max()
    assert carried.outlet_flux == pytest.approx(carried.inlet_flux, rel=1e-10)
    inner = carried.eps < 0.6
    assert carried.vs[inner, 1] == pytest.approx(np.full(inner.sum(), 0.3), rel=1e-9)
    # Solids rising faster than the fluid are held back: the pressure pushes down, ΔP < 0.
    fast = fluid.solve(fluid.deposit(pos, np.tile([0.0, 0.6], (len(pos), 1))))
    assert fluid.pressure_drop(fast) < 0


def test_the_gradient_telescopes_to_the_wall_pressures():
    fl = empty(box=(0.02, 0.05), cell=4e-3)
    rng = np.random.default_rng(0)
    p = rng.normal(0, 1, fl.shape)
    g = fl._gradient(p)
    # Σ ∂p/∂x · control over a row is ly (p at the right wall − p at the left).
    assert (g[..., 0] * fl.control).sum(axis=1) == pytest.approx(fl.ly * (p[:, -1] - p[:, 0]), rel=1e-10)
    assert (g[..., 1] * fl.control).sum(axis=0) == pytest.approx(fl.lx * (p[-1] - p[0]), rel=1e-10)
    # A linear field's gradient is exact inside.
    lin = 3.0 * fl.x[None, :] - 7.0 * fl.y[:, None]
    g = fl._gradient(lin)
    assert g[1:-1, 1:-1, 0] == pytest.approx(np.full((fl.ny - 1, fl.nx - 1), 3.0))
    assert g[1:-1, 1:-1, 1] == pytest.approx(np.full((fl.ny - 1, fl.nx - 1), -7.0))


def test_the_pressure_drop_is_the_floors_width_average():
    fl = empty(box=(0.02, 0.05), cell=4e-3)
    from pymunkbed.fluid_grid import Fields

    p = np.zeros(fl.shape)
    p[0] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    f = Fields(
        np.ones(fl.shape), p, np.zeros(fl.shape + (2,)), np.ones(fl.shape), *(np.zeros(fl.shape + (2,)),) * 3, 0.0, 0.0
    )
    lx = fl.lx
    assert fl.pressure_drop(f) == pytest.approx((p[0] * lx).sum() / 0.02)
    assert fl.pressure_drop(f) == pytest.approx((0.5 * 1 + 2 + 3 + 4 + 5 + 0.5 * 6) / 5)


# --- the exchange -------------------------------------------------------------------------------


def test_a_still_bed_in_still_fluid_has_drag_but_no_target_velocity():
    fluid, pos = bed(u=0.0)
    k, u = fluid.coefficients(pos, np.zeros_like(pos))
    assert np.all(k > 0) and np.all(np.isfinite(k))
    assert np.abs(u).max() <= 1e-12


def test_each_particle_feels_the_bed_law_in_a_uniform_bed():
    """With S = (1 − ε) V at a node, K_i = β V_p/((1 − ε) ε) exactly for a particle on a
    node whose neighbours have the same ε and β."""
    fluid, pos = bed(u=0.3)
    dep = fluid.deposit(pos, np.zeros_like(pos))
    f = fluid.solve(dep)
    k, u = fluid.exchange(dep, f)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(dep.solid > 0, f.beta * fluid.node_volume / (f.eps * dep.solid), 0.0)
    expected = fluid.volume * sum(w * kappa[j, i] for j, i, w in dep.corners())
    assert k == pytest.approx(expected, rel=1e-12)
    ku = sum((w * kappa[j, i])[:, None] * f.u[j, i] for j, i, w in dep.corners())
    assert u == pytest.approx(ku / (expected / fluid.volume)[:, None], rel=1e-12)
    # Against the law's own scale: β V_p/((1 − ε) ε) at the median node of the bed's interior.
    inner = f.eps < 0.5
    ratio = np.median(kappa[inner] / (f.beta[inner] / ((1 - f.eps[inner]) * f.eps[inner])))
    assert ratio == pytest.approx(1.0, rel=0.05)


# --- the bed surface and bubbles -----------------------------------------------------------


def test_the_bed_surface_is_where_the_voidage_crosses_the_midpoint():
    fl = empty(box=(0.02, 0.05), cell=4e-3)
    packed = float(voidage_3d(np.array([math.pi / (2 * math.sqrt(3))]))[0])
    level = 0.5 * (packed + 1)  # 0.698 for the monolayer model
    eps = np.ones(fl.shape)
    eps[:5] = 0.4
    eps[5] = 0.6
    # Row 5 (0.6) is the highest at or below the level: the surface lies between rows 5 and 6.
    assert 0.6 <= level
    expected = fl.y[5] + (level - 0.6) / (1.0 - 0.6) * fl.dy
    assert fl.bed_surface(eps) == pytest.approx(expected, rel=1e-12)
    assert fl.bed_surface(np.ones(fl.shape)) == 0.0  # no dense row
    assert fl.bed_surface(np.full(fl.shape, 0.4)) == pytest.approx(0.05)  # dense to the roof
    # The profile is the width average (half cells on the walls): a row dense on its left
    # half only is 0.4 over lx[:3] and 1 over lx[3:].
    eps[5] = 1.0
    eps[5, :3] = 0.4
    avg = float((eps[5] * fl.lx).sum() / 0.02)
    assert avg == pytest.approx((0.4 * (0.5 + 2) + 1.0 * (2 + 0.5)) / 5)
    want = (
        fl.y[5] + (level - avg) / (1.0 - avg) * fl.dy if avg <= level else fl.y[4] + (level - 0.4) / (avg - 0.4) * fl.dy
    )
    assert fl.bed_surface(eps) == pytest.approx(want, rel=1e-12)


def test_the_bed_surface_follows_the_scenes_voidage_model():
    fl = empty(voidage_model="hoomans")
    packed = float(voidage_3d(np.array([math.pi / (2 * math.sqrt(3))]), "hoomans")[0])
    level = 0.5 * (packed + 1)
    assert packed != pytest.approx(float(voidage_3d(np.array([math.pi / (2 * math.sqrt(3))]))[0]), rel=1e-3)
    eps = np.ones(fl.shape)
    eps[:5] = packed
    assert fl.bed_surface(eps) == pytest.approx(fl.y[4] + (level - packed) / (1.0 - packed) * fl.dy, rel=1e-12)


def test_bubbles_are_dilute_regions_below_the_surface_at_least_two_diameters_across():
    fl = DarcyFluid("gidaspow", *AIR, np.full(1, 4e-3), Inlet("uniform", 0.1), (0.1, 0.2), 4e-3)
    eps = np.full(fl.shape, 0.4)
    eps[30:] = 1.0  # freeboard from y = 0.12
    surface = fl.bed_surface(eps)
    assert fl.bubbles(eps, surface)[:2] == (0, 0.0)
    big = math.pi / 4 * (BUBBLE_DIAMETERS * 4e-3) ** 2  # 50 mm²: a disc of 2 d
    eps[5:8, 5:9] = 0.95  # 3 × 4 nodes: 192 mm²
    eps[15, 15] = BUBBLE_VOIDAGE + 0.01  # one node: 16 mm², under 2 d
    eps[24:27, 2:6] = BUBBLE_VOIDAGE  # 3 × 4 nodes, but not above the threshold
    eps[20:22, 20:24] = 0.9  # 2 × 4 nodes: 128 mm²
    eps[10, 15:18] = 0.9  # 3 nodes in a row: 48 mm², just under 2 d
    eps[15:17, 20:22] = 0.9  # 2 × 2 nodes: 64 mm², just over
    count, fraction, labels = fl.bubbles(eps, surface)
    assert count == 3
    area = fl.control[5:8, 5:9].sum() + fl.control[20:22, 20:24].sum() + fl.control[15:17, 20:22].sum()
    assert area > 2 * big
    assert fraction == pytest.approx(area / (0.1 * surface), rel=1e-12)
    assert labels[10, 16] == 0 and labels[25, 3] == 0
    assert labels[15, 15] == 0 and labels[6, 6] > 0 and labels[21, 21] > 0 and labels[6, 6] != labels[21, 21]
    # A dilute region above the surface is freeboard, not a bubble.
    assert fl.bubbles(eps, fl.y[4])[:2] == (0, 0.0)
    # Strictly below: a bubble whose lowest row is the surface's is above it.
    assert fl.bubbles(eps, fl.y[5])[:2] == (0, 0.0)
    assert fl.bubbles(eps, 0.0)[:2] == (0, 0.0)


def test_observe_reports_the_solves_pressure_drop_surface_and_bubbles():
    fluid, pos = bed(u=0.3)
    vel = np.zeros_like(pos)
    obs = fluid.observe(pos, vel)
    _, f = fluid.state_fields(pos, vel)
    surface = fluid.bed_surface(f.eps)
    assert obs == {
        "pressure_drop_grid": fluid.pressure_drop(f),
        "bed_surface": surface,
        "bubble_count": 0,
        "bubble_fraction": 0.0,
    }
    height = 40 * math.sqrt(3) / 2 * D + D
    assert surface == pytest.approx(height, abs=6 * D)
    (dx, dy), fields = fluid.grid_fields(pos)
    assert (dx, dy) == (fluid.dx, fluid.dy)
    assert fields["voidage"] is f.eps and fields["pressure"] is f.p
    assert fields["fluid_velocity"].shape == fluid.shape + (3,)
    assert np.array_equal(fields["fluid_velocity"][..., :2], f.u) and np.all(fields["fluid_velocity"][..., 2] == 0)
    moving = np.tile([0.0, 0.1], (len(pos), 1))
    _, g = fluid.state_fields(pos, moving)
    _, fields = fluid.grid_fields(pos, moving)
    assert np.array_equal(fields["fluid_velocity"][..., :2], g.u) and not np.array_equal(g.u, f.u)


# --- the coupling ---------------------------------------------------------------------------


class _Scene:
    def __init__(self, tau):
        self.tau = tau

    def relaxation_time(self):
        return self.tau


@pytest.mark.parametrize(
    "tau, dt, n",
    [
        (0.0201, 1e-4, 10),
        (0.0219, 1e-4, 10),
        (0.0221, 1e-4, 11),
        (2e-3, 1e-3, 1),
        (1.0, 1e-4, 500),
        (None, 1e-4, 1),
        (math.inf, 1e-4, 1),
    ],
)
def test_the_coupling_interval_is_the_most_steps_within_a_twentieth_of_tau(tau, dt, n):
    fl = empty()
    assert fl.default_every(_Scene(tau), dt) == n
    if tau is not None and math.isfinite(tau) and n > 1:
        assert n * dt <= tau / COUPLING_FRACTION * (1 + 1e-12) and (n + 1) * dt > tau / COUPLING_FRACTION
    if hasattr(fl, "coupling"):  # the fluid makes its coupling operation (before the fluid models)
        c = fl.coupling(_Scene(tau), dt)
        assert isinstance(c, FluidCoupling) and c.fluid is fl and c.every == n
        assert empty(every=7).coupling(_Scene(tau), dt).every == 7


class _Engine:
    def __init__(self, pos):
        self.pos = pos
        self.drag = None

    def positions(self):
        return self.pos

    def velocities(self):
        return np.zeros_like(self.pos)

    def set_drag(self, k, u):
        self.drag = (k, u)


class _Sim:
    def __init__(self, pos):
        self.engine = _Engine(pos)


def test_a_coupling_converges_first_then_solves_lagged_and_counts_its_work():
    fluid, pos = bed(u=0.3, iterations=3)
    c = FluidCoupling(fluid, 0)
    assert c.every == 1 and c.last is None  # at least every step; no fields before the first
    first_state = c.state()
    assert "slip" not in first_state and int(first_state["couplings"]) == 0
    sim = _Sim(pos)
    c.apply(sim)
    assert c.couplings == 1 and c.solves == c.last.solves > 2
    k, u = sim.engine.drag
    k0, u0 = fluid.exchange(fluid.deposit(pos, np.zeros_like(pos)), c.last)
    assert k == pytest.approx(k0) and u == pytest.approx(u0)
    assert lagged(c) is c.last.slip
    assert c.last.solves > fluid.iterations  # the first coupling converged
    first = c.solves
    c.seconds = 100.0  # as if restored: the work adds up
    sim.engine.pos = pos * [1.0, 1.2]  # the bed has expanded since
    c.apply(sim)
    assert c.couplings == 2 and c.solves == first + 3  # then the fluid's three solves per coupling
    assert 100.0 < c.seconds < 200.0
    state = c.state()
    assert np.array_equal(state["slip"], lagged(c)) and state["slip"] is not lagged(c)
    assert (int(state["couplings"]), int(state["solves"])) == (2, c.solves)
    # Restored into a fresh coupling, the work so far and the lagged slip come back.
    fresh_fluid, _ = bed(u=0.3, iterations=3)
    other = FluidCoupling(fresh_fluid, 1)
    other.restore(state)
    assert (other.couplings, other.solves, other.seconds) == (2, c.solves, pytest.approx(c.seconds))
    assert np.array_equal(lagged(other), lagged(c))
    # A state without a slip leaves the slip as it is, and one without counts leaves the counts.
    keep = FluidCoupling(fresh_fluid, 1)
    before = lagged(keep)
    keep.restore({"couplings": np.array(5), "solves": np.array(9), "seconds": np.array(1.5)})
    assert (keep.couplings, keep.solves, keep.seconds) == (5, 9, 1.5)
    assert lagged(keep) is before
    keep.restore({})
    assert (keep.couplings, keep.solves) == (5, 9)
    keep.restore({"slip": [[[0, 1]] * fresh_fluid.shape[1]] * fresh_fluid.shape[0]})  # m/s, from a checkpoint
    assert lagged(keep).dtype == np.float64 and lagged(keep).shape == fresh_fluid.shape + (2,)


def test_the_couplings_cost_is_its_share_of_the_run():
    c = FluidCoupling(empty(), 4)
    c.couplings, c.solves, c.seconds = 10, 12, 2.0
    info = c.info(6.0)
    assert info == {
        "every_steps": 4,
        "couplings": 10,
        "solves": 12,
        "seconds": 2.0,
        "seconds_per_coupling": 0.2,
        "fraction_of_run": 0.25,
    }
    c.couplings, c.seconds = 1, 0.1
    short = c.info(0.3)
    assert short["seconds_per_coupling"] == 0.1 and short["fraction_of_run"] == pytest.approx(0.25)
    idle = FluidCoupling(empty(), 1).info(0.0)
    assert idle["seconds_per_coupling"] == 0.0 and idle["fraction_of_run"] == 0.0


def test_the_first_state_solved_is_kept_for_tau_p_and_the_summary():
    fluid, pos = bed(u=0.3)
    vel = np.zeros_like(pos)
    dep, f = fields_at(fluid, pos, vel, None)
    assert f.solves > 2 and f.p == pytest.approx(fluid.solve(dep).p, rel=1e-12)  # converged
    assert fields_at(fluid, pos, vel, None)[1] is f  # memoised
    later = f.slip * 1.5  # a later coupling's lagged slip
    moved = pos + 1e-5
    _, g = fields_at(fluid, moved, vel, later)
    assert g is not f and g.solves == 1  # lagged, one solve
    assert fields_at(fluid, moved, vel, later)[1] is g
    assert fields_at(fluid, pos, vel, later)[1] is f  # the start is still the converged one
    # The slip moved on: the memo of the other state is stale.
    assert fields_at(fluid, moved, vel, f.slip * 2.0)[1] is not g
    # A lagged state solved first is not the start: with another slip it is solved again.
    other, _ = bed(u=0.3)
    _, h = fields_at(other, moved, vel, later)
    assert fields_at(other, moved, vel, f.slip * 2.0)[1] is not h
