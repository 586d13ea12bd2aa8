"""Drag beyond Stokes: Reynolds-number and voidage-dependent drag laws.

All functions are pure numpy over arrays in SI units. The fluid moves upward
with superficial velocity U (m/s); in a bed of voidage ε it moves between the
particles at the interstitial velocity U/ε. The slip is w = U/ε − v.

Voidage. The scene is 2D, so the particles' *area* fraction φ₂ is measured on
a coarse grid and converted to a 3D voidage, by one of two relations
(``[flow] voidage_model``):

- ``"monolayer"`` (default): the bed is one layer of spheres of diameter d in
  a slab d thick. A sphere fills 2/3 of its circumscribed cylinder, so
  ε = 1 − (2/3) φ₂: the densest 2D packing (φ₂ = 0.9069) gives ε = 0.395,
  close to the ε_mf ≈ 0.4 of real beds of spheres.
- ``"hoomans"``: ε = 1 − (2/√(π√3)) φ₂^(3/2) (Hoomans, Kuipers, Briels &
  van Swaaij, Chem. Eng. Sci. 51, 99, 1996), which maps the densest 2D packing
  onto the densest 3D packing (ε = 0.26): a bed denser than real ones.

Pressure gradient. There is no fluid solver, so each particle in a bed also
carries its share of the dynamic pressure gradient. The fluid's momentum
balance, −ε∇p = n·F_drag, makes that share (1 − ε)/ε of the drag, so the
total fluid force on a particle is F_drag/ε, and the bed's total over the
cross-section is Ergun's (Gidaspow) pressure drop, not ε times it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

DRAG_LAWS = ("stokes", "schiller-naumann", "di-felice", "gidaspow")
HOOMANS = 2 / math.sqrt(math.pi * math.sqrt(3))
MIN_VOIDAGE = 0.26  # densest packing of spheres; keeps the laws finite


VOIDAGE_MODELS = ("monolayer", "hoomans")


def voidage_3d(area_fraction, model: str = "monolayer"):
    """3D voidage from a 2D area fraction (see the module notes)."""
    phi = np.clip(area_fraction, 0.0, math.pi / (2 * math.sqrt(3)))
    eps = 1 - HOOMANS * phi**1.5 if model == "hoomans" else 1 - 2 * phi / 3
    return np.clip(eps, MIN_VOIDAGE, 1.0)


def _grid(width, height, cell):
    nx = max(1, int(round(width / cell)))
    ny = max(1, int(round(height / cell)))
    return nx, ny, width / nx, height / ny


def node_area_fraction(positions, radius, width, height, cell):
    """Area fraction of the particles at the nodes of a grid of about ``cell`` m.

    Cloud-in-cell: each disc's area goes to the four nodes around its centre
    with bilinear weights, and each node divides by its own control area (a
    half cell on a wall, a quarter in a corner). This keeps the estimate free of
    the aliasing between cell size and lattice rows that binning by centre has.
    Returns (fraction (ny+1, nx+1), dx, dy).
    """
    nx, ny, dx, dy = _grid(width, height, cell)
    fx = np.clip(positions[:, 0] / dx, 0, nx)
    fy = np.clip(positions[:, 1] / dy, 0, ny)
    i0 = np.minimum(fx.astype(int), nx - 1)
    j0 = np.minimum(fy.astype(int), ny - 1)
    tx, ty = fx - i0, fy - j0
    area = math.pi * radius**2
    grid = np.zeros((ny + 1, nx + 1))
    for di, wx in ((0, 1 - tx), (1, tx)):
        for dj, wy in ((0, 1 - ty), (1, ty)):
            np.add.at(grid, (j0 + dj, i0 + di), area * wx * wy)
    control = np.full((ny + 1, nx + 1), dx * dy)
    control[:, [0, -1]] /= 2
    control[[0, -1], :] /= 2
    return grid / control, dx, dy


def particle_voidage(positions, radius, width, height, cell, model: str = "monolayer"):
    """The 3D voidage ε at each particle, interpolated bilinearly from the nodes."""
    frac, dx, dy = node_area_fraction(positions, radius, width, height, cell)
    ny, nx = frac.shape[0] - 1, frac.shape[1] - 1
    fx = np.clip(positions[:, 0] / dx, 0, nx)
    fy = np.clip(positions[:, 1] / dy, 0, ny)
    i0 = np.minimum(fx.astype(int), nx - 1)
    j0 = np.minimum(fy.astype(int), ny - 1)
    tx, ty = fx - i0, fy - j0
    phi = (
        (1 - tx) * (1 - ty) * frac[j0, i0]
        + tx * (1 - ty) * frac[j0, i0 + 1]
        + (1 - tx) * ty * frac[j0 + 1, i0]
        + tx * ty * frac[j0 + 1, i0 + 1]
    )
    return voidage_3d(phi, model)


def reynolds(density, viscosity, diameter, slip_speed, voidage=1.0):
    """Particle Reynolds number ε ρ_f d |w| / μ."""
    return voidage * density * diameter * slip_speed / viscosity


def schiller_naumann_cd(re):
    """C_d = 24/Re (1 + 0.15 Re^0.687) below Re = 1000, 0.44 above."""
    re = np.maximum(re, 1e-12)
    return np.where(re < 1000, 24 / re * (1 + 0.15 * re**0.687), 0.44)


def _force_from_cd(cd, density, diameter, slip):
    # F = C_d · (π d²/4) · ½ ρ_f |w| w
    speed = np.linalg.norm(slip, axis=1, keepdims=True)
    return (cd * math.pi * diameter**2 / 8 * density)[:, None] * speed * slip


def schiller_naumann(slip, density, viscosity, diameter):
    """Drag on an isolated sphere at finite Re (N, (n, 2)); slip w = u − v."""
    re = reynolds(density, viscosity, diameter, np.linalg.norm(slip, axis=1))
    return _force_from_cd(schiller_naumann_cd(re), density, diameter, slip)


def di_felice(slip, voidage, density, viscosity, diameter):
    """Di Felice (1994): F = C_d (π d²/8) ρ_f ε² |w| w ε^(−χ), slip w = U/ε − v,
    C_d = (0.63 + 4.8/√Re)², χ = 3.7 − 0.65 exp(−(1.5 − log₁₀Re)²/2)."""
    speed = np.linalg.norm(slip, axis=1)
    re = np.maximum(reynolds(density, viscosity, diameter, speed, voidage), 1e-12)
    cd = (0.63 + 4.8 / np.sqrt(re)) ** 2
    chi = 3.7 - 0.65 * np.exp(-((1.5 - np.log10(re)) ** 2) / 2)
    return _force_from_cd(cd * voidage**2 * voidage ** (-chi), density, diameter, slip)


def gidaspow_beta(slip_speed, voidage, density, viscosity, diameter):
    """Gidaspow (1994) momentum exchange β (kg/m³/s): Ergun below ε = 0.8, Wen–Yu above."""
    eps = np.asarray(voidage, dtype=float)
    solid = 1 - eps
    ergun = 150 * solid**2 * viscosity / (eps * diameter**2) + 1.75 * solid * density * slip_speed / diameter
    re = reynolds(density, viscosity, diameter, slip_speed, eps)
    wen_yu = 0.75 * schiller_naumann_cd(re) * eps * solid * density * slip_speed / diameter * eps**-2.65
    return np.where(eps < 0.8, ergun, wen_yu)


def gidaspow(slip, voidage, density, viscosity, diameter):
    """Force on one sphere of a bed: F = β V_p / (1 − ε) · w, slip w = U/ε − v."""
    speed = np.linalg.norm(slip, axis=1)
    beta = gidaspow_beta(speed, voidage, density, viscosity, diameter)
    vp = math.pi * diameter**3 / 6
    return (beta * vp / np.maximum(1 - voidage, 1e-12))[:, None] * slip


def archimedes_number(diameter, particle_density, fluid_density, viscosity, g=9.81):
    """Ar = d³ ρ_f (ρ_p − ρ_f) g / μ² (dimensionless); d in m, ρ in kg/m³, μ in Pa·s."""
    return diameter**3 * fluid_density * (particle_density - fluid_density) * g / viscosity**2


def wen_yu_u_mf(diameter, particle_density, fluid_density, viscosity, g=9.81):
    """Wen & Yu (1966): Re_mf = √(33.7² + 0.0408 Ar) − 33.7, u_mf = Re_mf μ / (ρ_f d), m/s."""
    ar = archimedes_number(diameter, particle_density, fluid_density, viscosity, g)
    re_mf = math.sqrt(33.7**2 + 0.0408 * ar) - 33.7
    return re_mf * viscosity / (fluid_density * diameter)


class BedDrag:
    """A drag law that depends on the local voidage and the particle Reynolds number.

    Written as F = K (u_t − v): per particle a coefficient K (kg/s) and a target
    velocity u_t (m/s), both taken from the current state. Engines integrate
    that linear form exactly over one step, as they do Stokes drag, so a stiff
    drag (small particles) stays stable.

    ``law`` is one of ``schiller-naumann`` (isolated sphere, u_t = U),
    ``di-felice`` or ``gidaspow`` (bed laws, u_t = U/ε). ``cell`` (m) is the
    voidage grid spacing; ``box`` is (width, height) in m.

    ``varies_with_state`` says that K and u_t must be re-linearised as the bed
    moves (:class:`pymunkbed.operations.DragRefresh`); Stokes drag's do not.
    """

    varies_with_state = True

    def __init__(self, law, density, viscosity, diameter, fluid_velocity, box, cell, voidage_model="monolayer"):
        if law not in DRAG_LAWS[1:]:
            raise ValueError(f"unknown drag law {law!r}")
        self.law, self.density, self.viscosity = law, float(density), float(viscosity)
        self.diameter = np.asarray(diameter, dtype=float)
        self.fluid_velocity = tuple(fluid_velocity)
        self.box, self.cell = box, float(cell)
        self.voidage_model = voidage_model

    def reordered(self, index) -> "BedDrag":
        """The same law for the particles taken in the order ``index``."""
        return BedDrag(
            self.law,
            self.density,
            self.viscosity,
            self.diameter[index],
            self.fluid_velocity,
            self.box,
            self.cell,
            self.voidage_model,
        )

    def grid_shape(self) -> tuple[int, int]:
        """(nx, ny): the voidage grid's cells across and up."""
        return max(1, int(round(self.box[0] / self.cell))), max(1, int(round(self.box[1] / self.cell)))

    def kernel_args(self) -> tuple:
        """The law as plain numbers for the compiled kernels (:func:`_bed_coefficients_into`):
        (law index, ρ_f, μ, U_x, U_y, nx, ny, voidage model index)."""
        nx, ny = self.grid_shape()
        return (
            DRAG_LAWS.index(self.law),
            self.density,
            self.viscosity,
            float(self.fluid_velocity[0]),
            float(self.fluid_velocity[1]),
            nx,
            ny,
            VOIDAGE_MODELS.index(self.voidage_model),
        )

    def voidage(self, positions):
        if self.law == "schiller-naumann":
            return np.ones(len(positions))
        return particle_voidage(positions, self.diameter / 2, self.box[0], self.box[1], self.cell, self.voidage_model)

    def grid_fields(self, positions, velocities=None):
        """The fluid on the voidage grid's nodes, for trajectories: ``(spacing, fields)``
        with spacing (dx, dy) in m from the origin (0, 0) and ``fields`` the voidage
        ε (ny+1, nx+1) and the interstitial fluid velocity U/ε (ny+1, nx+1, 3), m/s.
        None for ``schiller-naumann``, which sees no voidage. (No pressure field:
        an imposed flow solves for none; ``velocities`` are not needed either.)"""
        if self.law == "schiller-naumann":
            return None
        frac, dx, dy = node_area_fraction(positions, self.diameter / 2, self.box[0], self.box[1], self.cell)
        eps = voidage_3d(frac, self.voidage_model)
        u = np.zeros(eps.shape + (3,))
        u[..., 0], u[..., 1] = self.fluid_velocity[0] / eps, self.fluid_velocity[1] / eps
        return (dx, dy), {"voidage": eps, "fluid_velocity": u}

    def coefficients(self, positions, velocities):
        """(K (n,), u_t (n, 2)) such that F = K (u_t − v). Compiled; equal to
        :meth:`coefficients_reference` to rounding."""
        nx, ny = self.grid_shape()
        return _bed_coefficients(
            np.ascontiguousarray(positions, dtype=float),
            np.ascontiguousarray(velocities, dtype=float),
            self.diameter,
            DRAG_LAWS.index(self.law),
            self.density,
            self.viscosity,
            float(self.fluid_velocity[0]),
            float(self.fluid_velocity[1]),
            float(self.box[0]),
            float(self.box[1]),
            nx,
            ny,
            VOIDAGE_MODELS.index(self.voidage_model),
        )

    def coefficients_reference(self, positions, velocities):
        """The same as :meth:`coefficients`, in plain numpy."""
        eps = self.voidage(positions)
        target = np.asarray(self.fluid_velocity)[None, :] / eps[:, None]
        slip = target - velocities
        speed = np.linalg.norm(slip, axis=1)
        d = self.diameter
        if self.law == "gidaspow":
            beta = gidaspow_beta(speed, eps, self.density, self.viscosity, d)
            k = beta * (math.pi * d**3 / 6) / np.maximum(1 - eps, 1e-12)
        else:
            re = np.maximum(reynolds(self.density, self.viscosity, d, speed, eps), 1e-12)
            if self.law == "schiller-naumann":
                cd = schiller_naumann_cd(re)
            else:
                chi = 3.7 - 0.65 * np.exp(-((1.5 - np.log10(re)) ** 2) / 2)
                cd = (0.63 + 4.8 / np.sqrt(re)) ** 2 * eps ** (2 - chi)
            k = cd * math.pi * d**2 / 8 * self.density * speed
        k = k / eps  # drag plus the particle's share of the pressure gradient (eps = 1 when isolated)
        # At zero slip K → Stokes-like limit; keep it finite and positive.
        stokes = 3 * math.pi * self.viscosity * d
        return np.maximum(k, stokes * 1e-6), target


@njit(cache=True)
def _cd_schiller_naumann(re):
    if re < 1000.0:
        return 24.0 / re * (1.0 + 0.15 * re**0.687)
    return 0.44


@njit(cache=True)
def _bed_coefficients(pos, vel, d, law, rho, mu, ux, uy, width, height, nx, ny, model):
    n = pos.shape[0]
    k, target = np.empty(n), np.empty((n, 2))
    _bed_coefficients_into(
        pos,
        vel,
        d,
        law,
        rho,
        mu,
        ux,
        uy,
        width,
        height,
        nx,
        ny,
        model,
        np.zeros((ny + 1, nx + 1)),
        np.empty(n, np.int64),
        np.empty(n, np.int64),
        np.empty(n),
        np.empty(n),
        k,
        target,
        np.arange(n),
    )
    return k, target


@njit(cache=True)
def _bed_coefficients_into(
    pos, vel, d, law, rho, mu, ux, uy, width, height, nx, ny, model, grid, i0, j0, tx, ty, k, target, place
):
    # Cloud-in-cell, as node_area_fraction: deposit, normalise, interpolate back.
    # The work arrays are the caller's, so a step loop allocates nothing. The rows
    # are deposited in the particles' own order (particle q is row place[q]), so the
    # sums on the grid do not depend on the order an engine stores them in.
    n = pos.shape[0]
    dx, dy = width / nx, height / ny
    grid[:, :] = 0.0
    for q in range(n):
        i = place[q]
        fx = min(max(pos[i, 0] / dx, 0.0), float(nx))
        fy = min(max(pos[i, 1] / dy, 0.0), float(ny))
        i0[i] = min(int(fx), nx - 1)
        j0[i] = min(int(fy), ny - 1)
        tx[i] = fx - i0[i]
        ty[i] = fy - j0[i]
        disc = math.pi * 0.25 * d[i] * d[i]
        grid[j0[i], i0[i]] += disc * (1.0 - tx[i]) * (1.0 - ty[i])
        grid[j0[i], i0[i] + 1] += disc * tx[i] * (1.0 - ty[i])
        grid[j0[i] + 1, i0[i]] += disc * (1.0 - tx[i]) * ty[i]
        grid[j0[i] + 1, i0[i] + 1] += disc * tx[i] * ty[i]
    for j in range(ny + 1):
        for i in range(nx + 1):
            c = dx * dy
            if i == 0 or i == nx:
                c *= 0.5
            if j == 0 or j == ny:
                c *= 0.5
            grid[j, i] /= c
    phi_max = math.pi / (2.0 * math.sqrt(3.0))
    for i in range(n):
        if law == 1:  # schiller-naumann: an isolated sphere, no voidage
            eps = 1.0
        else:
            wx, wy, jj, ii = tx[i], ty[i], j0[i], i0[i]
            phi = (
                (1 - wx) * (1 - wy) * grid[jj, ii]
                + wx * (1 - wy) * grid[jj, ii + 1]
                + (1 - wx) * wy * grid[jj + 1, ii]
                + wx * wy * grid[jj + 1, ii + 1]
            )
            phi = min(max(phi, 0.0), phi_max)
            eps = 1.0 - HOOMANS * phi**1.5 if model == 1 else 1.0 - 2.0 * phi / 3.0
            eps = min(max(eps, MIN_VOIDAGE), 1.0)
        gx, gy = ux / eps, uy / eps
        target[i, 0], target[i, 1] = gx, gy
        speed = math.sqrt((gx - vel[i, 0]) ** 2 + (gy - vel[i, 1]) ** 2)
        re = max(eps * rho * d[i] * speed / mu, 1e-12)
        if law == 3:  # gidaspow
            solid = 1.0 - eps
            if eps < 0.8:
                beta = 150.0 * solid * solid * mu / (eps * d[i] ** 2) + 1.75 * solid * rho * speed / d[i]
            else:
                beta = 0.75 * _cd_schiller_naumann(re) * eps * solid * rho * speed / d[i] * eps**-2.65
            ki = beta * (math.pi * d[i] ** 3 / 6.0) / max(solid, 1e-12)
        else:
            if law == 1:
                cd = _cd_schiller_naumann(re)
            else:
                chi = 3.7 - 0.65 * math.exp(-((1.5 - math.log10(re)) ** 2) / 2.0)
                cd = (0.63 + 4.8 / math.sqrt(re)) ** 2 * eps ** (2.0 - chi)
            ki = cd * math.pi * d[i] ** 2 / 8.0 * rho * speed
        k[i] = max(ki / eps, 3.0 * math.pi * mu * d[i] * 1e-6)


def terminal_velocity(diameter, particle_density, fluid_density, viscosity, g=9.81):
    """Settling velocity (m/s) of an isolated sphere with Schiller–Naumann drag,
    by bisection between 0 and the Stokes value (drag only grows faster than Stokes)."""
    weight = (particle_density - fluid_density) * math.pi * diameter**3 / 6 * g
    lo, hi = 0.0, (particle_density - fluid_density) * g * diameter**2 / (18 * viscosity)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f = schiller_naumann(np.array([[0.0, mid]]), fluid_density, viscosity, diameter)[0, 1]
        lo, hi = (mid, hi) if f < weight else (lo, mid)
    return 0.5 * (lo + hi)


def richardson_zaki_exponent(re_t):
    """n of u/u_t = εⁿ, from the terminal Reynolds number (Rowe 1987)."""
    x = re_t**0.75
    return (4.7 + 0.41 * x) / (1 + 0.175 * x)


def richardson_zaki_voidage(u, u_t, n):
    """Bed voidage at superficial velocity u: ε = (u/u_t)^(1/n)."""
    return (u / u_t) ** (1 / n)


def bed_voidage(positions, radius, width, model="monolayer"):
    """Mean 3D voidage of a bed resting on the floor: the particles' area over the
    width times the bed height, taken as twice the mean centre height (a uniform bed)."""
    height = 2 * float(positions[:, 1].mean())
    phi = float((math.pi * radius**2).sum()) / (width * height)
    return float(voidage_3d(np.array([phi]), model)[0])
