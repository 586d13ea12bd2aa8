"""Contact forces (Eq. 3–5, N): the pair functions and the kernels made from them
with the one pair walk (:func:`.pairs.pair_walk`), for equal, frictionless
particles, the unequal-pair rule (γ per pair from its m*) and Cundall–Strack
friction with history; the contact models the integrators step; and the numpy
reference they are checked against."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ... import contact
from .cells import _build_cells, _cell_of, _cells_in_shares, _link
from .pairs import _pair_forces, pair_walk
from .walls import _wall_force, _wall_normal, _walls_into

TANGENTIAL = contact.TANGENTIAL_RATIO  # k_t/k_n and γ_t/γ_n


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
#
# Each kernel is written once, as an inlined body whose loops over particles or
# blocks of cells are ``prange``s, and compiled twice: serial, and parallel over
# numba's threads, where each thread also builds its own share of the cell list
# (:func:`_cells_in_shares`). The order in which any particle's forces are summed
# is fixed by the cells alone, never by the threads, so results do not depend on
# the thread count (bit for bit).


@njit(inline="always")
def _contact_forces_body(
    pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f, reordered
):
    """Contact forces into ``f`` on one core: the walls' force and each particle's
    cell, the cell list, then the pairs. ``reordered``: see :func:`_link`."""
    for i in range(pos.shape[0]):
        _wall_force(i, pos, vel, radius, k, gamma, width, height, f)
        cells[i] = _cell_of(i, pos, cell, nx, ny)
    _link(nx, head, nxt, cells, number, reordered)
    _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


@njit(inline="always")
def _contact_one_core(pos, vel, spin, f, torque, model):
    """A step's contact force on one core, whose rows keep the particles' order.
    ``model`` = (radius, k, γ, width, height, cell, nx, ny, head, nxt, cells, place,
    number, shares); equal, frictionless particles turn nothing (``spin`` and
    ``torque`` are not used)."""
    radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, _ = model
    _contact_forces_body(
        pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f, False
    )


@njit(inline="always")
def _contact_in_shares(pos, vel, spin, f, torque, model):
    """A step's contact force on several threads, whose rows are sorted by cell: the
    walls, cells and cell list in one parallel region (:func:`_cells_in_shares`), then
    the pairs' two passes. ``model`` as :func:`_contact_one_core`'s."""
    radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares = model
    _cells_in_shares(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, f, shares)
    _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


@njit(cache=True)
def contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f):
    """Contact forces into ``f`` (N, 2), N, from all pairs and the four walls; neighbours
    from a cell list of ``nx`` × ``ny`` cells of side ``cell`` ≥ 2 R_max (m). ``head``,
    ``nxt`` and ``cells`` are work arrays from :func:`cell_work`."""
    # Rows in any order: an engine on several threads asks for its forces between steps.
    _contact_forces_body(
        pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f, True
    )


def _overlap(i, j, pos, radius, pairs, count):
    """Pair (i, j) into ``pairs`` at row count[0] where the two overlap; 1 then, else 0."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    reach = radius[i] + radius[j]
    if dx * dx + dy * dy < reach * reach:
        if count[0] < pairs.shape[0]:
            pairs[count[0], 0] = i
            pairs[count[0], 1] = j
        count[0] += 1
        return 1
    return 0


_, _overlaps, _ = pair_walk(_overlap)


@njit(cache=True)
def overlapping_pairs(pos, radius, cell, nx, ny, head, nxt, cells, place, number, pairs):
    """The overlapping pairs the cell search visits, each once: the first ``len(pairs)``
    go into ``pairs`` (M, 2); returns how many there are."""
    rows = _build_cells(pos, cell, nx, ny, head, nxt, cells, place, number)
    return _overlaps(rows, nx, ny, head, nxt, pos, radius, pairs, np.zeros(1, np.int64))


# --- unequal pairs and friction ------------------------------------------------
# A second set of kernels, chosen at construction only where the scene needs it:
# particles of unequal mass (γ per pair from its m*) or friction (μ > 0: a
# tangential spring with history, and rotation). A scene of equal, frictionless
# particles runs the kernels above, untouched.
#
# History: each contact's tangential displacement δ (m, along t̂ = ẑ × n̂; a
# scalar in 2D) is kept by the lower-indexed particle of the pair, in one of its
# ``slots`` (partner index, δ); each particle keeps one δ per wall. A step builds
# the new table from the old one, so a contact that ends forgets its δ.
#
# error_model="numpy": Python's check for a zero divisor made a pair's m* cost
# five times its force (no divisor here can be zero: masses and k are positive).


def _rule_pair(i, j, pos, vel, radius, mass, k, gcoef, f):
    """The frictionless pair (i, j) under the unequal-pair rule, γ_ij = gcoef √m*_ij:
    its force into ``f``; 1 when the two overlap."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    r2 = dx * dx + dy * dy
    reach = radius[i] + radius[j]
    if r2 < reach * reach and r2 > 0.0:
        r = math.sqrt(r2)
        nx_ = dx / r
        ny_ = dy / r
        gamma = gcoef * math.sqrt(mass[i] * mass[j] / (mass[i] + mass[j]))
        fn = k * (reach - r) - gamma * ((vel[i, 0] - vel[j, 0]) * nx_ + (vel[i, 1] - vel[j, 1]) * ny_)
        f[i, 0] += fn * nx_
        f[i, 1] += fn * ny_
        f[j, 0] -= fn * nx_
        f[j, 1] -= fn * ny_
        return 1
    return 0


_, _rule_pairs, _ = pair_walk(_rule_pair)


def _friction_pair(
    i, j, pos, vel, spin, radius, mass, k, kt, gcoef, mu, dt, f, torque, slot_j, slot_d, new_j, new_d, overflow
):
    """The pair (i, j) with Cundall–Strack friction: its force into ``f`` and torques
    into ``torque``, its slip δ into the new history (``new_j``, ``new_d``) from the
    old (``slot_j``, ``slot_d``); 1 when the two overlap."""
    a, b = (i, j) if i < j else (j, i)  # δ belongs to the pair (lower, higher)
    dx = pos[a, 0] - pos[b, 0]
    dy = pos[a, 1] - pos[b, 1]
    r2 = dx * dx + dy * dy
    reach = radius[a] + radius[b]
    if r2 < reach * reach and r2 > 0.0:
        r = math.sqrt(r2)
        nx_ = dx / r
        ny_ = dy / r
        gamma = gcoef * math.sqrt(mass[a] * mass[b] / (mass[a] + mass[b]))
        rvx = vel[a, 0] - vel[b, 0]
        rvy = vel[a, 1] - vel[b, 1]
        fn = k * (reach - r) - gamma * (rvx * nx_ + rvy * ny_)
        # Slip of a's surface over b's along t̂ = (−n_y, n_x), rotation included.
        vt = -rvx * ny_ + rvy * nx_ - (spin[a] * radius[a] + spin[b] * radius[b])
        delta = 0.0
        for s in range(slot_j.shape[1]):
            if slot_j[a, s] == b:
                delta = slot_d[a, s]
                break
        delta += vt * dt
        gt = TANGENTIAL * gamma
        ft = -(kt * delta + gt * vt)
        cap = mu * max(fn, 0.0)
        if abs(ft) > cap:
            ft = cap if ft > 0.0 else -cap
            delta = -(ft + gt * vt) / kt
        stored = False
        for s in range(slot_j.shape[1]):
            if new_j[a, s] < 0:
                new_j[a, s] = b
                new_d[a, s] = delta
                stored = True
                break
        if not stored:
            overflow[0] += 1  # more contacts than slots: this one's history is lost
        fx = fn * nx_ - ft * ny_
        fy = fn * ny_ + ft * nx_
        f[a, 0] += fx
        f[a, 1] += fy
        f[b, 0] -= fx
        f[b, 1] -= fy
        torque[a] -= radius[a] * ft
        torque[b] -= radius[b] * ft
        return 1
    return 0


_, _friction_pairs, _ = pair_walk(_friction_pair)


@njit(cache=True, error_model="numpy")
def contact_forces_rule(
    pos, vel, radius, mass, k, gcoef, gwall, width, height, cell, nx, ny, head, nxt, cells, place, number, f
):
    """Frictionless contact forces into ``f`` (N, 2), N, under the unequal-pair rule:
    γ_ij = gcoef √m*_ij, and ``gwall`` (N,) kg/s against the walls. Returns the
    number of overlapping pairs."""
    f[:, :] = 0.0
    rows = _build_cells(pos, cell, nx, ny, head, nxt, cells, place, number)
    count = _rule_pairs(rows, nx, ny, head, nxt, pos, vel, radius, mass, k, gcoef, f)
    for i in range(pos.shape[0]):
        _walls_into(i, pos, vel, radius, k, gwall[i], width, height, f)
    return count


@njit(cache=True, error_model="numpy")
def contact_forces_friction(
    pos,
    vel,
    spin,
    radius,
    mass,
    k,
    gcoef,
    gwall,
    mu,
    dt,
    width,
    height,
    cell,
    nx,
    ny,
    head,
    nxt,
    cells,
    place,
    number,
    f,
    torque,
    slot_j,
    slot_d,
    new_j,
    new_d,
    wall_d,
    overflow,
):
    """:func:`contact_forces_rule` with Cundall–Strack friction: a tangential spring
    k_t = (2/7) k and dashpot γ_t = (2/7) γ on each contact's slip δ (m), capped at
    μ max(F_n, 0); when it slides, δ is cut back to the spring that gives the capped
    force (LAMMPS gran/hooke/history's rule). Torques (N·m) into ``torque`` (N,);
    this step's history replaces the old one (``slot_j``, ``slot_d``, ``wall_d``).
    Returns the number of overlapping pairs."""
    n = pos.shape[0]
    f[:, :] = 0.0
    torque[:] = 0.0
    new_j[:, :] = -1
    rows = _build_cells(pos, cell, nx, ny, head, nxt, cells, place, number)
    kt = TANGENTIAL * k
    count = _friction_pairs(
        rows,
        nx,
        ny,
        head,
        nxt,
        pos,
        vel,
        spin,
        radius,
        mass,
        k,
        kt,
        gcoef,
        mu,
        dt,
        f,
        torque,
        slot_j,
        slot_d,
        new_j,
        new_d,
        overflow,
    )
    slot_j[:, :] = new_j
    slot_d[:, :] = new_d
    for i in range(n):
        r = radius[i]
        g = gwall[i]
        for w in range(4):  # walls x = 0, x = W, y = 0, y = H; n̂ points into the box
            a, sign, xi, fn = _wall_normal(i, w, pos, vel, radius, k, g, width, height)
            if xi <= 0.0:
                wall_d[i, w] = 0.0
                continue
            # t̂ = ẑ × n̂: n̂ = ±x̂ gives t̂ = ±ŷ, n̂ = ±ŷ gives t̂ = ∓x̂.
            tx = 0.0 if a == 0 else -sign
            ty = sign if a == 0 else 0.0
            vt = vel[i, 0] * tx + vel[i, 1] * ty - spin[i] * r
            delta = wall_d[i, w] + vt * dt
            ft = -(kt * delta + TANGENTIAL * g * vt)
            cap = mu * max(fn, 0.0)
            if abs(ft) > cap:
                ft = cap if ft > 0.0 else -cap
                delta = -(ft + TANGENTIAL * g * vt) / kt
            wall_d[i, w] = delta
            f[i, a] += sign * fn
            f[i, 0] += ft * tx
            f[i, 1] += ft * ty
            torque[i] -= r * ft
    return count


@njit(cache=True, error_model="numpy")
def contact_forces_full(
    pos,
    vel,
    spin,
    radius,
    mass,
    k,
    gcoef,
    gwall,
    mu,
    dt,
    width,
    height,
    cell,
    nx,
    ny,
    head,
    nxt,
    cells,
    place,
    number,
    f,
    torque,
    slot_j,
    slot_d,
    new_j,
    new_d,
    wall_d,
    overflow,
):
    """The contact forces (N, 2) and torques (N,) of the unequal-pair rule, with
    friction where μ > 0 (see the two kernels). Returns the overlapping pairs."""
    if mu > 0.0:
        return contact_forces_friction(
            pos,
            vel,
            spin,
            radius,
            mass,
            k,
            gcoef,
            gwall,
            mu,
            dt,
            width,
            height,
            cell,
            nx,
            ny,
            head,
            nxt,
            cells,
            place,
            number,
            f,
            torque,
            slot_j,
            slot_d,
            new_j,
            new_d,
            wall_d,
            overflow,
        )
    return contact_forces_rule(
        pos, vel, radius, mass, k, gcoef, gwall, width, height, cell, nx, ny, head, nxt, cells, place, number, f
    )


@njit(inline="always")
def _contact_full(pos, vel, spin, f, torque, model):
    """A step's contact force and torque under the unequal-pair rule, with friction
    where μ > 0: :func:`contact_forces_full` with ``model`` = (radius, mass, k, gcoef,
    gwall, μ, dt, width, height, cell, nx, ny, head, nxt, cells, place, number,
    slot_j, slot_d, new_j, new_d, wall_d, overflow)."""
    (
        radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny, head, nxt, cells, place, number,
        slot_j, slot_d, new_j, new_d, wall_d, overflow,
    ) = model  # fmt: skip
    contact_forces_full(
        pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny, head, nxt, cells,
        place, number, f, torque, slot_j, slot_d, new_j, new_d, wall_d, overflow,
    )  # fmt: skip
