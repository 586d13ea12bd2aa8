"""The integrators (explicit Euler, semi-implicit Euler, velocity Verlet) and the step
loops around a contact-force function; the discrete step matrix of the contact
oscillator under each, for the stability check. SI units."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .bed_drag import _bed_refresh, _bed_work
from .contacts import _contact_full, _contact_in_shares, _contact_one_core
from .walls import _first_outside, _outside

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


@njit(cache=True)
def _phi(h):
    """h + e^(−h) − 1, without cancellation for small h."""
    if h < 1e-4:
        return h * h * (0.5 - h / 6.0 + h * h / 24.0)
    return h + math.expm1(-h)


@njit(cache=True)
def _drag_factors(drag, mass, dt, kick, drift):
    """Per particle, for the exact drag over one step: ``kick`` = 1 − e^(−h) and
    ``drift`` = τ (h + e^(−h) − 1), h = dt/τ, τ = m/K (0 without drag). They change only
    when K does, so they are computed here and not in every step."""
    for i in range(drag.shape[0]):
        if drag[i] > 0.0:
            h = drag[i] * dt / mass[i]
            kick[i] = -math.expm1(-h)
            drift[i] = mass[i] / drag[i] * _phi(h)
        else:
            kick[i] = 0.0
            drift[i] = 0.0


@njit(inline="always")
def _euler_move(i, pos, vel, fc, f0, drag, uf, mass, dt):
    """Explicit Euler (Eq. 12) for particle i: position and velocity from time t, under
    the contact force ``fc``, the body forces ``f0`` and the drag drag[i] (uf[i] − v)."""
    inv_m = 1.0 / mass[i]
    ax = (fc[i, 0] + f0[i, 0] - drag[i] * (vel[i, 0] - uf[i, 0])) * inv_m
    ay = (fc[i, 1] + f0[i, 1] - drag[i] * (vel[i, 1] - uf[i, 1])) * inv_m
    pos[i, 0] += vel[i, 0] * dt
    pos[i, 1] += vel[i, 1] * dt
    vel[i, 0] += ax * dt
    vel[i, 1] += ay * dt


def _steppers(contact, rotates):
    """(step, advance, advance under a bed law): the step loops around one contact-force
    function, ``contact(pos, vel, spin, fc, tq, model)`` with its own arguments in the
    tuple ``model``: :func:`_contact_one_core`, :func:`_contact_in_shares` or
    :func:`_contact_full`. ``rotates``: the contact model may turn the particles (then
    the spin ω, rad/s, is integrated as the velocities are, where ``turn``). Each
    kernel gets its own copy, so that it compiles only its own path: with both paths
    in every kernel, behind a flag, numba took 19 s to compile each kernel; so, 12 s
    the serial one and 15 s the parallel one.

    The arguments come in tuples: ``state`` = (pos, vel, spin, fc, tq), what a step
    changes; ``motion`` = (dt, scheme, mass, inertia, f0, drag, uf, kick, drift,
    width, height, turn); ``bed`` = (diameter, law, ρ_f, μ, U_x, U_y, nx, ny, model,
    place). CPython passes a call of more than 30 arguments as ``f(*args)``, which
    numba cannot inline."""

    @njit(inline="always")
    def step_body(state, motion, model):
        """One step in place. ``fc`` holds the contact force at the current state (velocity
        Verlet needs it; it is refreshed under every scheme). Particle i feels the drag
        drag[i] (uf[i] − v) (kg/s, m/s), and the torque tq[i] (N·m) turns it, moment of
        inertia inertia[i] (kg·m²). Returns how many particles are outside the box or
        non-finite after it.

        The contact force is written once, below, for all three schemes: with a copy per
        scheme and per path (six inlined pair loops) numba took 32 s to compile the serial
        kernel, with one 10 s. The walls and cells take a loop of their own, not a place in
        the loop that moves the particles: fused, a step ran 7-15 % slower on one core and
        4-14 % slower on two."""
        pos, vel, spin, fc, tq = state
        dt, scheme, mass, inertia, f0, drag, uf, kick, drift, width, height, turn = motion
        spins = rotates and turn
        n = pos.shape[0]
        outside = 0
        if scheme == 2:  # velocity Verlet: half kick (contact), exact drift (body forces + drag)
            for i in prange(n):
                for a in range(2):
                    vel[i, a] += 0.5 * dt * fc[i, a] / mass[i]
                    if drag[i] > 0.0:
                        dv = uf[i, a] + f0[i, a] / drag[i] - vel[i, a]  # v_∞ − v
                        pos[i, a] += vel[i, a] * dt + dv * drift[i]
                        vel[i, a] += dv * kick[i]
                    else:
                        acc = f0[i, a] / mass[i]
                        pos[i, a] += vel[i, a] * dt + 0.5 * acc * dt * dt
                        vel[i, a] += acc * dt
                if spins:
                    spin[i] += 0.5 * dt * tq[i] / inertia[i]
                outside += _outside(i, pos, width, height)
        # The contact force: under the first-order schemes at time t, under velocity Verlet
        # after the drift (the dashpot sees the velocity before the second half kick: the
        # usual explicit choice).
        contact(pos, vel, spin, fc, tq, model)
        if scheme == 0:  # explicit Euler (Eq. 12): everything from time t
            for i in prange(n):
                _euler_move(i, pos, vel, fc, f0, drag, uf, mass, dt)
                if spins:
                    spin[i] += tq[i] / inertia[i] * dt
                outside += _outside(i, pos, width, height)
        elif scheme == 1:  # semi-implicit Euler, exact drag with the forces held over dt
            for i in prange(n):
                for a in range(2):
                    force = fc[i, a] + f0[i, a]
                    if drag[i] > 0.0:
                        # v ← v + (v_∞ − v)(1 − e^(−h)), v_∞ = v_f + F/c: no cancellation
                        vel[i, a] += (uf[i, a] - vel[i, a] + force / drag[i]) * kick[i]
                    else:
                        vel[i, a] += force / mass[i] * dt
                    pos[i, a] += vel[i, a] * dt
                if spins:
                    spin[i] += tq[i] / inertia[i] * dt
                outside += _outside(i, pos, width, height)
        else:  # velocity Verlet's second half kick
            for i in prange(n):
                vel[i, 0] += 0.5 * dt * fc[i, 0] / mass[i]
                vel[i, 1] += 0.5 * dt * fc[i, 1] / mass[i]
                if spins:
                    spin[i] += 0.5 * dt * tq[i] / inertia[i]
        return outside

    @njit(inline="always")
    def advance_body(state, steps, motion, model):
        """Take ``steps`` steps in place. Returns (−1, steps), or (the first row found
        non-finite or outside the box, steps taken), the state kept as it was then."""
        for taken in range(steps):
            if step_body(state, motion, model):
                return _first_outside(state[0], motion[9], motion[10]), taken + 1
        return -1, steps

    @njit(inline="always")
    def advance_bed_body(state, steps, motion, model, bed, refresh):
        """Steps under a bed drag law, re-linearised every ``refresh`` steps as
        F = K (u_t − v): K u_t joins the constant force (``motion``'s f0 is the body
        force alone), and the kernel's drag is −K v with v_f = 0. Between refreshes
        the linear drag is still integrated exactly."""
        pos, vel = state[0], state[1]
        dt, scheme, mass, inertia, f_body, _, _, _, _, width, height, turn = motion
        diameter, law, rho, mu, ux, uy, vnx, vny, law_model, place = bed
        f0, kd, target, still, grid, i0, j0, tx, ty = _bed_work(f_body, vnx, vny)
        kick, drift = np.empty(kd.shape[0]), np.empty(kd.shape[0])
        linear = (dt, scheme, mass, inertia, f0, kd, still, kick, drift, width, height, turn)
        for step in range(steps):
            if step % refresh == 0:
                _bed_refresh(
                    pos, vel, f_body, diameter, law, rho, mu, ux, uy, width, height, vnx, vny, law_model,
                    grid, i0, j0, tx, ty, kd, target, f0, place,
                )  # fmt: skip
                _drag_factors(kd, mass, dt, kick, drift)
            if step_body(state, linear, model):
                return _first_outside(pos, width, height), step + 1
        return -1, steps

    return step_body, advance_body, advance_bed_body


_, _advance_body, _advance_bed_body = _steppers(_contact_one_core, False)
_, _advance_threaded, _advance_bed_threaded = _steppers(_contact_in_shares, False)
_, _advance_full_body, _advance_bed_full_body = _steppers(_contact_full, True)


# The kernels: each of the three step loops on one core and on the engine's threads.
# Equal, frictionless particles: ``model`` = (radius, k, γ, width, height, cell, nx, ny,
# head, nxt, cells, place, number, shares); unequal pairs and friction (one core, and
# error_model="numpy", see :mod:`.contacts`): :func:`_contact_full`'s ``model``.


@njit(cache=True)
def _advance(state, steps, motion, model):
    return _advance_body(state, steps, motion, model)


@njit(cache=True, parallel=True)
def _advance_parallel(state, steps, motion, model):
    return _advance_threaded(state, steps, motion, model)


@njit(cache=True)
def _advance_bed(state, steps, motion, model, bed, refresh):
    return _advance_bed_body(state, steps, motion, model, bed, refresh)


@njit(cache=True, parallel=True)
def _advance_bed_parallel(state, steps, motion, model, bed, refresh):
    return _advance_bed_threaded(state, steps, motion, model, bed, refresh)


@njit(cache=True, error_model="numpy")
def _advance_full(state, steps, motion, model):
    return _advance_full_body(state, steps, motion, model)


@njit(cache=True, error_model="numpy")
def _advance_bed_full(state, steps, motion, model, bed, refresh):
    return _advance_bed_full_body(state, steps, motion, model, bed, refresh)
