"""The paper's own model (Eq. 1–12): linear spring-dashpot contacts, explicit forces.

Contact (Eq. 3–5), between particles and against the four walls (planes
x = 0, x = W, y = 0, y = H, with m* = m):

    ξ = max(0, R_i + R_j − r_ij),  F_i = (k ξ + γ dξ/dt) r̂_ij,  F_j = −F_i.

The dashpot is not clipped: a contact lasts while ξ > 0, so the force may pull
just before separation. That is the case in which e = exp(−ζπ/√(1−ζ²)) holds
exactly (see :mod:`pymunkbed.contact`).

Integrators (``integrator``):

- ``"euler"``: the paper's Eq. 12, explicit; x and v both advance with values
  at t, drag included as an explicit force.
- ``"semi-implicit-euler"``: v first, then x with the new v (Chipmunk's scheme).
- ``"velocity-verlet"``: kick–drift–kick; the drift solves gravity, buoyancy
  and drag exactly, so without drag it is plain velocity Verlet. Its positions
  then match semi-implicit Euler's (both are Störmer–Verlet); its velocities are
  the ones at the same time as the positions.

In the last two the linear Stokes drag is integrated exactly over each step
(:func:`pymunkbed.forces.exact_drag_velocity`), so τ_p ~ dt stays stable.

The whole step loop runs in one numba kernel; neighbours come from a cell list
rebuilt every step (O(N)). :func:`contact_forces_reference` is the plain numpy
version of the contact force, kept to check the kernel.

Fluid seam: the kernels take per particle a drag coefficient K (kg/s) and a
fluid velocity u (m/s), F = K (u − v), set by :meth:`SpringDashpotEngine.set_drag`.
A bed drag law is re-linearised inside the kernel every n steps (the fused
:class:`~pymunkbed.operations.DragRefresh`), n·dt ≤ τ_p/100 and n ≤ 10.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit

from .. import contact
from ..drag import _bed_coefficients_into
from ..forces import constant_force
from ..scenario import Bounds
from ..stability import Limits
from . import register
from .base import Engine, Option

INTEGRATOR_CODES = {"euler": 0, "semi-implicit-euler": 1, "velocity-verlet": 2}
INTEGRATORS = tuple(INTEGRATOR_CODES)
DEFAULT_INTEGRATOR = "semi-implicit-euler"


def step_matrix(omega: float, zeta: float, dt: float, integrator: str) -> np.ndarray:
    """The step (x, v) → A (x, v) of x'' + 2ζω x' + ω² x = 0 under one integrator:
    what :func:`pymunkbed.stability.discrete_restitution` reads a contact's e from."""
    h, w2, d = dt, omega * omega, 2 * zeta * omega
    if integrator == "euler":  # x and v both from time t (paper Eq. 12)
        return np.array([[1.0, h], [-w2 * h, 1 - d * h]])
    if integrator == "semi-implicit-euler":  # v first, then x with the new v
        return np.array([[1 - w2 * h * h, h * (1 - d * h)], [-w2 * h, 1 - d * h]])
    if integrator == "velocity-verlet":  # in (x, v_half): the dashpot sees the half-kicked v
        return np.array([[1.0, h], [-w2 * h, 1 - w2 * h * h - d * h]])
    raise ValueError(f"unknown integrator {integrator!r}")


# --- reference implementation (numpy, O(N²)) ----------------------------------


def contact_forces_reference(pos, vel, radius, mass, k, gamma, width, height):
    """Contact forces (N, 2) in N from all pairs and the four walls, by brute force.

    ``pos`` (m), ``vel`` (m/s) are (N, 2); ``radius`` (m), ``mass`` (kg) are
    (N,); ``k`` in N/m, ``gamma`` in kg/s; the box is [0, width] × [0, height] m.
    ``mass`` is unused (the force law needs no mass) but kept so the signature
    matches the physics of Eq. 3–5 and the kernel's.
    """
    pos, vel = np.asarray(pos, float), np.asarray(vel, float)
    n = len(radius)
    f = np.zeros((n, 2))
    i, j = np.triu_indices(n, 1)
    d = pos[i] - pos[j]  # r_ij = r_i − r_j
    r = np.sqrt((d * d).sum(axis=1))
    xi = radius[i] + radius[j] - r
    hit = xi > 0
    i, j, d, r, xi = i[hit], j[hit], d[hit], r[hit], xi[hit]
    nhat = d / r[:, None]
    xi_dot = -((vel[i] - vel[j]) * nhat).sum(axis=1)  # dξ/dt = −d r_ij/dt
    fij = (k * xi + gamma * xi_dot)[:, None] * nhat
    np.add.at(f, i, fij)
    np.add.at(f, j, -fij)
    # Walls: the normal points into the box; ξ̇ = −v·n̂.
    for axis, lo_hi in ((0, width), (1, height)):
        x, v = pos[:, axis], vel[:, axis]
        xi_lo = radius - x
        m = xi_lo > 0
        f[m, axis] += k * xi_lo[m] - gamma * v[m]
        xi_hi = x + radius - lo_hi
        m = xi_hi > 0
        f[m, axis] -= k * xi_hi[m] + gamma * v[m]
    return f


# --- numba kernels -----------------------------------------------------------


@njit(cache=True)
def _build_cells(pos, cell, nx, ny, head, nxt):
    """Linked-list cell list: head[c] is the first particle in cell c, nxt[i] the next."""
    head[:] = -1
    for i in range(pos.shape[0]):
        cx = min(max(int(pos[i, 0] / cell), 0), nx - 1)
        cy = min(max(int(pos[i, 1] / cell), 0), ny - 1)
        c = cy * nx + cx
        nxt[i] = head[c]
        head[c] = i


@njit(cache=True)
def _pair_force(i, j, pos, vel, radius, k, gamma, f):
    """Add the force of pair (i, j) to ``f``; True when the two overlap."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    r2 = dx * dx + dy * dy
    reach = radius[i] + radius[j]
    if r2 >= reach * reach or r2 == 0.0:
        return False
    r = math.sqrt(r2)
    nx_ = dx / r
    ny_ = dy / r
    xi_dot = -((vel[i, 0] - vel[j, 0]) * nx_ + (vel[i, 1] - vel[j, 1]) * ny_)
    fn = k * (reach - r) + gamma * xi_dot
    # Equal and opposite: momentum is conserved pair by pair (Eq. 1).
    f[i, 0] += fn * nx_
    f[i, 1] += fn * ny_
    f[j, 0] -= fn * nx_
    f[j, 1] -= fn * ny_
    return True


@njit(cache=True)
def contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, f, pairs):
    """Contact forces into ``f`` (N, 2), N; neighbours from a cell list of size ``cell`` ≥ 2 R_max (m).

    Returns the number of overlapping pairs; the first ``len(pairs)`` of them are
    written to ``pairs`` (M, 2) (pass an empty array when they are not wanted).
    """
    n = pos.shape[0]
    f[:, :] = 0.0
    _build_cells(pos, cell, nx, ny, head, nxt)
    count = 0
    cap = pairs.shape[0]
    for cy in range(ny):
        for cx in range(nx):
            i = head[cy * nx + cx]
            while i >= 0:
                # Same cell: the particles after i in its list, so each pair once;
                # then half of the 8 neighbouring cells (E, NW, N, NE).
                for o in range(5):
                    if o == 0:
                        j = nxt[i]
                    else:
                        ex = cx + (1, -1, 0, 1)[o - 1]
                        ey = cy + (0, 1, 1, 1)[o - 1]
                        if ex < 0 or ex >= nx or ey >= ny:
                            continue
                        j = head[ey * nx + ex]
                    while j >= 0:
                        if _pair_force(i, j, pos, vel, radius, k, gamma, f):
                            if count < cap:
                                pairs[count, 0] = i
                                pairs[count, 1] = j
                            count += 1
                        j = nxt[j]
                i = nxt[i]
    for i in range(n):
        r = radius[i]
        for a in range(2):
            top = width if a == 0 else height
            xi = r - pos[i, a]
            if xi > 0.0:
                f[i, a] += k * xi - gamma * vel[i, a]
            xi = pos[i, a] + r - top
            if xi > 0.0:
                f[i, a] -= k * xi + gamma * vel[i, a]
    return count


@njit(cache=True)
def _phi(h):
    """h + e^(−h) − 1, without cancellation for small h."""
    if h < 1e-4:
        return h * h * (0.5 - h / 6.0 + h * h / 24.0)
    return h + math.expm1(-h)


@njit(cache=True)
def _advance(pos, vel, fc, steps, dt, scheme, radius, mass, f0, drag, uf,
             k, gamma, width, height, cell, nx, ny, head, nxt):
    """Take ``steps`` steps in place. ``fc`` holds the contact force at the current
    state (needed by velocity Verlet; refreshed for all schemes). Particle i feels
    the drag drag[i] (uf[i] − v) (kg/s, m/s). Returns (−1, steps),
    or (index of the first particle found non-finite or outside the box, steps taken),
    the state kept as it was at that step."""
    n = pos.shape[0]
    no_pairs = np.empty((0, 2), dtype=np.int64)
    for taken in range(steps):
        if scheme == 0:  # explicit Euler (Eq. 12): everything from time t
            contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, fc, no_pairs)
            for i in range(n):
                inv_m = 1.0 / mass[i]
                ax = (fc[i, 0] + f0[i, 0] - drag[i] * (vel[i, 0] - uf[i, 0])) * inv_m
                ay = (fc[i, 1] + f0[i, 1] - drag[i] * (vel[i, 1] - uf[i, 1])) * inv_m
                pos[i, 0] += vel[i, 0] * dt
                pos[i, 1] += vel[i, 1] * dt
                vel[i, 0] += ax * dt
                vel[i, 1] += ay * dt
        elif scheme == 1:  # semi-implicit Euler, exact drag with the forces held over dt
            contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, fc, no_pairs)
            for i in range(n):
                for a in range(2):
                    vf = uf[i, a]
                    force = fc[i, a] + f0[i, a]
                    if drag[i] > 0.0:
                        # v ← v + (v_∞ − v)(1 − e^(−h)), v_∞ = v_f + F/c: no cancellation
                        h = drag[i] * dt / mass[i]
                        vel[i, a] += (vf - vel[i, a] + force / drag[i]) * -math.expm1(-h)
                    else:
                        vel[i, a] += force / mass[i] * dt
                    pos[i, a] += vel[i, a] * dt
        else:  # velocity Verlet: half kick (contact), exact drift (body forces + drag), half kick
            for i in range(n):
                for a in range(2):
                    vel[i, a] += 0.5 * dt * fc[i, a] / mass[i]
                    vf = uf[i, a]
                    if drag[i] > 0.0:
                        tau = mass[i] / drag[i]
                        h = dt / tau
                        dv = vf + f0[i, a] / drag[i] - vel[i, a]  # v_∞ − v
                        pos[i, a] += vel[i, a] * dt + dv * tau * _phi(h)
                        vel[i, a] += dv * -math.expm1(-h)
                    else:
                        acc = f0[i, a] / mass[i]
                        pos[i, a] += vel[i, a] * dt + 0.5 * acc * dt * dt
                        vel[i, a] += acc * dt
            # The dashpot sees the velocity before the second half kick: the usual explicit choice.
            contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, fc, no_pairs)
            for i in range(n):
                vel[i, 0] += 0.5 * dt * fc[i, 0] / mass[i]
                vel[i, 1] += 0.5 * dt * fc[i, 1] / mass[i]
        # Check every step; "not inside" also catches NaN.
        for i in range(n):
            x = pos[i, 0]
            y = pos[i, 1]
            if not (x >= 0.0 and x <= width and y >= 0.0 and y <= height):
                return i, taken + 1
    return -1, steps


@njit(cache=True)
def _advance_bed(pos, vel, fc, steps, dt, scheme, radius, mass, f_body, k, gamma, width, height,
                 cell, nx, ny, head, nxt, diameter, law, rho, mu, ux, uy, vnx, vny, model, refresh):
    """Steps under a bed drag law, re-linearised every ``refresh`` steps as
    F = K (u_t − v): K u_t joins the constant force, and the kernel's drag is −K v
    with v_f = 0. Between refreshes the linear drag is still integrated exactly."""
    n = pos.shape[0]
    f0 = np.empty_like(f_body)
    kd, target, still = np.empty(n), np.empty((n, 2)), np.zeros((n, 2))
    grid, i0, j0 = np.zeros((vny + 1, vnx + 1)), np.empty(n, np.int64), np.empty(n, np.int64)
    tx, ty = np.empty(n), np.empty(n)
    for step in range(steps):
        if step % refresh == 0:
            _bed_coefficients_into(pos, vel, diameter, law, rho, mu, ux, uy, width, height, vnx, vny, model,
                                   grid, i0, j0, tx, ty, kd, target)
            for i in range(n):
                f0[i, 0] = f_body[i, 0] + kd[i] * target[i, 0]
                f0[i, 1] = f_body[i, 1] + kd[i] * target[i, 1]
        bad, _ = _advance(pos, vel, fc, 1, dt, scheme, radius, mass, f0, kd, still,
                          k, gamma, width, height, cell, nx, ny, head, nxt)
        if bad >= 0:
            return bad, step + 1
    return -1, steps


# --- the engine ---------------------------------------------------------------


class SpringDashpotEngine(Engine):
    """The paper's spring-dashpot DEM with a choice of integrator.

    ``dt`` in s; ``integrator`` one of ``"euler"``, ``"semi-implicit-euler"``
    (default), ``"velocity-verlet"``. k (N/m) and γ (kg/s) come from the scene,
    for particle–particle and particle–wall contacts alike.
    """

    section = "spring_dashpot"
    options = (
        Option("dt", "dt_or_auto", "auto", "time step, s, or \"auto\": t_c / steps_per_contact", init=False),
        Option("integrator", INTEGRATORS, DEFAULT_INTEGRATOR,
               "spring-dashpot integrator (default: [spring_dashpot] integrator)", flag="--integrator"),
        Option("steps_per_contact", "pos", 50.0, "steps per pair contact duration t_c, for dt = \"auto\"",
               init=False, bounds=Bounds(10.0, 1e4)),
    )

    @classmethod
    def default_dt(cls, scene, options: dict, run_dt: float, t_end: float | None = None) -> tuple[float, str]:
        """``[spring_dashpot] dt``, or when it is "auto" t_c / steps_per_contact,
        brought down to the nearest step that lands on ``t_end``."""
        if options["dt"] != "auto":
            return float(options["dt"]), "[spring_dashpot] dt"
        t_c, n = scene.contact_duration(), options["steps_per_contact"]
        if not math.isfinite(t_c):  # over-damped: no rebound, so resolve the undamped half period
            t_c = math.pi / math.sqrt(scene.stiffness / (float(scene.mass.min()) / 2))
        step = t_c / n
        if t_end is not None and 0 < step < t_end:
            step = t_end / math.ceil(t_end / step)
        # Named by the keys that set it: a message about this dt is about them.
        return step, (f"[spring_dashpot] steps_per_contact (dt = \"auto\": t_c/{n:g}, "
                      f"t_c {t_c:.3g} s from [contact] stiffness)")

    @classmethod
    def stability_limits(cls, scene, options: dict) -> Limits:
        integrator = options["integrator"]
        if integrator not in INTEGRATOR_CODES:
            raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
        return Limits(
            engine=cls.name, integrator=integrator, wall_thickness=0.0, wall_reach=float(scene.radius.min()),
            wall_label="wall plane (centre lost past R)", resolves_contacts=True,
            contact_step=lambda omega, zeta, dt: step_matrix(omega, zeta, dt, integrator),
            explicit_drag=integrator == "euler")

    @classmethod
    def fidelity_settings(cls, scene, quick: bool) -> list[dict]:
        """Integrator × steps per pair contact (dt = t_c / n); the finest
        semi-implicit Euler setting is the converged reference."""
        per_contact = (10.0, 20.0, 50.0) if quick else (2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)
        t_c = scene.contact_duration()
        return [{"options": {"integrator": i}, "dt": t_c / n,
                 "reference": i == DEFAULT_INTEGRATOR and n == max(per_contact)}
                for i in INTEGRATORS for n in per_contact]

    @classmethod
    def label(cls, options: dict) -> str:
        return f"{cls.name} {options['integrator']}"

    @classmethod
    def summary_note(cls, summary: dict) -> str:
        # This engine resolves each contact in time: say how finely.
        return (f", t_c {summary['contact_duration']:.3g} s = {summary['steps_per_contact']:.3g} "
                "steps per contact")

    def __init__(self, scene, dt: float, integrator: str = DEFAULT_INTEGRATOR):
        if integrator not in INTEGRATOR_CODES:
            raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATOR_CODES)}")
        self.scene, self.dt, self.integrator = scene, float(dt), integrator
        n = scene.n
        self._pos = np.ascontiguousarray(scene.positions, dtype=float).copy()
        self._vel = np.ascontiguousarray(scene.velocities, dtype=float).copy()
        self._radius = np.ascontiguousarray(scene.radius, dtype=float)
        self._mass = np.ascontiguousarray(scene.mass, dtype=float)
        self._f0 = np.ascontiguousarray(constant_force(scene.forces, n))
        drag = scene.drag
        # A bed drag law (voidage- and Re-dependent) is re-linearised in the kernel as
        # F = K (u_t − v), K u_t joining the constant force; Stokes drag is linear once
        # and for all.
        varies = drag is not None and getattr(drag, "varies_with_state", False)
        self._f0_body = self._f0.copy()
        if drag is None or varies:
            self.set_drag(np.zeros(n), np.zeros((n, 2)))
        else:
            self.set_drag(*drag.coefficients(self._pos, self._vel))
        self._bed = drag if varies else None
        self._k, self._gamma = float(scene.stiffness), float(scene.damping)
        # Cells at least one contact reach (2 R_max) wide, so only neighbouring cells interact.
        reach = 2 * float(self._radius.max())
        self._nx = max(1, int(scene.width / reach))
        self._ny = max(1, int(scene.height / reach))
        self._cell = max(scene.width / self._nx, scene.height / self._ny)
        self._nx = max(1, int(math.ceil(scene.width / self._cell)))
        self._ny = max(1, int(math.ceil(scene.height / self._cell)))
        self._head = np.empty(self._nx * self._ny, dtype=np.int64)
        self._next = np.empty(n, dtype=np.int64)
        self._fc = np.zeros((n, 2))
        self._refresh_contact()

    def set_drag(self, coefficient, fluid_velocity) -> None:
        """Per particle K (N,) in kg/s and u (N, 2) in m/s: F = K (u − v) from now on,
        integrated exactly by the kernel (explicitly under ``"euler"``)."""
        n = self.scene.n
        self._bed = None
        self._drag = np.ascontiguousarray(np.broadcast_to(np.asarray(coefficient, dtype=float), (n,)))
        self._uf = np.ascontiguousarray(np.broadcast_to(np.asarray(fluid_velocity, dtype=float), (n, 2)))

    def fuse(self, operation) -> bool:
        """The scene's own bed-drag refresh runs inside the compiled kernel."""
        return getattr(operation, "drag", None) is self.scene.drag and self._bed is not None

    def _refresh_contact(self) -> None:
        contact_forces(self._pos, self._vel, self._radius, self._k, self._gamma, self.scene.width,
                       self.scene.height, self._cell, self._nx, self._ny, self._head, self._next, self._fc,
                       np.empty((0, 2), dtype=np.int64))

    def advance(self, steps: int) -> str | None:
        if self._bed is None:
            return self._advance(steps)
        b, s = self._bed, self.scene
        # Re-linearise the drag every n steps, n·dt ≤ τ_p/100 (at most 10): K and u_t
        # change on the particles' relaxation time, which is far longer than a contact
        # step, and a refresh every step would cost this engine +66 % a step.
        k_now, _ = b.coefficients(self._pos, self._vel)
        tau = float((self._mass / k_now).min())
        refresh = int(min(10, max(1, 0.01 * tau // self.dt)))
        self.drag_refresh = refresh
        law, rho, mu, ux, uy, nx, ny, model = b.kernel_args()
        bad, self.steps_taken = _advance_bed(self._pos, self._vel, self._fc, int(steps), self.dt, INTEGRATOR_CODES[self.integrator],
                           self._radius, self._mass, self._f0_body, self._k, self._gamma, s.width, s.height,
                           self._cell, self._nx, self._ny, self._head, self._next,
                           b.diameter, law, rho, mu, ux, uy, nx, ny, model, refresh)
        return self._reason(bad)

    def _advance(self, steps: int) -> str | None:
        s = self.scene
        bad, self.steps_taken = _advance(self._pos, self._vel, self._fc, int(steps), self.dt, INTEGRATOR_CODES[self.integrator],
                       self._radius, self._mass, self._f0, self._drag, self._uf,
                       self._k, self._gamma, s.width, s.height, self._cell, self._nx, self._ny,
                       self._head, self._next)
        return self._reason(bad)

    def _reason(self, bad: int) -> str | None:
        if bad < 0:
            return None
        p = self._pos[bad]
        if not np.isfinite(p).all():
            return f"non-finite position of particle {bad}"
        return f"particle {bad} left the box at ({p[0]:.4g}, {p[1]:.4g}) m"

    def positions(self) -> np.ndarray:
        return self._pos.copy()

    def velocities(self) -> np.ndarray:
        return self._vel.copy()

    def state(self) -> dict:
        """Positions (m), velocities (m/s), the contact force (N) velocity Verlet starts
        a step from, and the drag K (kg/s) and u (m/s): with them the next step is
        the one an uninterrupted run takes, bit for bit (the cell list is rebuilt
        every step anyway)."""
        return {"positions": self._pos.copy(), "velocities": self._vel.copy(), "contact_force": self._fc.copy(),
                "drag": self._drag.copy(), "fluid_velocity": self._uf.copy(), "bed": np.array(self._bed is not None)}

    def restore(self, state: dict) -> None:
        new = {}
        for name, now in (("positions", self._pos), ("velocities", self._vel), ("contact_force", self._fc),
                          ("drag", self._drag), ("fluid_velocity", self._uf)):
            value = np.ascontiguousarray(state[name], dtype=float).copy()
            if value.shape != now.shape:
                raise ValueError(f"checkpoint {name} has shape {value.shape}, this engine {now.shape}")
            new[name] = value
        self._pos, self._vel, self._fc = new["positions"], new["velocities"], new["contact_force"]
        self._drag, self._uf = new["drag"], new["fluid_velocity"]
        if not bool(state["bed"]):
            self._bed = None  # set_drag had taken over from the bed law

    def contact_forces(self) -> np.ndarray:
        """Contact forces (N, 2), N, at the current state."""
        self._refresh_contact()
        return self._fc.copy()

    def info(self) -> dict:
        s = self.scene
        t_c = s.contact_duration()
        m = float(s.mass.min())
        return {
            "integrator": self.integrator,
            "contact_duration": t_c,
            "contact_duration_wall": contact.contact_duration(s.stiffness, s.damping, m),
            "steps_per_contact": t_c / self.dt,
            "omega0_dt_wall": math.sqrt(s.stiffness / m) * self.dt,
            "dashpot_clipped": False,
            "drag": ("explicit" if self.integrator == "euler" else "exact")
                    + (f", {self._bed.law} re-linearised every {getattr(self, 'drag_refresh', 1)} steps"
                       if self._bed is not None else ""),
            "cell_size_m": self._cell,
            "cells": [self._nx, self._ny],
            "numba_version": numba.__version__,
        }


register("spring-dashpot", SpringDashpotEngine)
