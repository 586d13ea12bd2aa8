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
rebuilt every step (O(N)). Each pair is computed once; the pairs go in two passes
over blocks of cell columns, so the force loop runs on every core (``threads``)
and its result does not depend on how many. :func:`contact_forces_reference` is the plain numpy version of the
contact force, kept to check the kernel.

Fluid seam: the kernels take per particle a drag coefficient K (kg/s) and a
fluid velocity u (m/s), F = K (u − v), set by :meth:`SpringDashpotEngine.set_drag`.
A bed drag law is re-linearised inside the kernel every n steps (the fused
:class:`~pymunkbed.operations.DragRefresh`), n·dt ≤ τ_p/100 and n ≤ 10.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from .. import contact
from ..drag import BedDrag, _bed_coefficients_into
from ..errors import Bounds
from ..forces import constant_force
from ..operations import DragRefresh
from . import register
from .base import CHECKPOINT, EXPLICIT_EULER, FRICTION, FUSED_DRAG, SPECIES, THREADS, Engine, Limits, Option, contact_dt

INTEGRATOR_CODES = {"euler": 0, "semi-implicit-euler": 1, "velocity-verlet": 2}
TANGENTIAL = contact.TANGENTIAL_RATIO  # k_t/k_n and γ_t/γ_n
INTEGRATORS = tuple(INTEGRATOR_CODES)
DEFAULT_INTEGRATOR = "semi-implicit-euler"
#: With threads = 0, beds from this many particles use every core. A smaller bed's step
#: is so short that waking threads costs more than they give, and on a busy machine a
#: woken thread can wait a scheduler tick: at 10,000 particles 2 threads then ran 20–70
#: times slower than 1, at 100,000 they still ran 1.5 times faster.
PARALLEL_FROM = 20_000
# Steps between re-sorts of the particle arrays by cell, on more than one thread
# (:meth:`SpringDashpotEngine._sort_by_cell`): a sort costs 5-7 steps, 1-1.4 % of these.
SORT_EVERY = 500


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
#
# Each kernel is written once, as an inlined body whose loops over particles or
# blocks of cells are ``prange``s, and compiled twice: serial, and parallel over
# numba's threads, where each thread also builds its own share of the cell list
# (:func:`_cells_in_shares`). The order in which any particle's forces are summed
# is fixed by the cells alone, never by the threads, so results do not depend on
# the thread count (bit for bit).


def cell_work(nx: int, ny: int, n: int) -> tuple[np.ndarray, ...]:
    """Work arrays of the cell list of ``nx`` × ``ny`` cells and ``n`` particles:
    ``head`` (nx·ny + 1), ``nxt`` (n), each row's cell (n), ``place`` (n) and
    ``number`` (n): the rows of the particle arrays may hold the particles in another
    order than their own, and place[q] is the row that holds particle q, number[i] the
    particle that row i holds (at first both are the identity). head's last slot
    counts the rows of cells the last build filled (at first all of them), so a build
    clears only those."""
    head = np.full(nx * ny + 1, -1, np.int64)
    head[-1] = ny
    return (head, np.empty(n, np.int64), np.empty(n, np.int64), np.arange(n, dtype=np.int64),
            np.arange(n, dtype=np.int64))


@njit(inline="always")
def _column_of(i, pos, cell, nx):
    """Particle i's column of cells; one outside the box is clamped into the nearest."""
    return min(max(int(pos[i, 0] / cell), 0), nx - 1)


@njit(inline="always")
def _row_of(i, pos, cell, ny):
    """Particle i's row of cells from the floor; one outside the box is clamped into the
    nearest."""
    return min(max(int(pos[i, 1] / cell), 0), ny - 1)


@njit(inline="always")
def _cell_of(i, pos, cell, nx, ny):
    """Particle i's cell, row by row from the floor."""
    return _row_of(i, pos, cell, ny) * nx + _column_of(i, pos, cell, nx)


@njit(inline="always")
def _insert(i, c, head, nxt, number, reordered):
    """Put row i into cell c's list, which runs from its highest particle number
    (``number``) down. ``reordered``: the rows may come in any order; otherwise they
    come in the particles' order, and i goes first without a test."""
    first = head[c]
    # One test, not two: "first < 0 or ..." cost a mispredicted branch a particle;
    # number[-1], read when the cell is empty, is ignored.
    if reordered and (first >= 0) & (number[first] > number[i]):  # moved since the sort
        j = first  # i goes after the higher numbers
        while nxt[j] >= 0 and number[nxt[j]] > number[i]:
            j = nxt[j]
        nxt[i] = nxt[j]
        nxt[j] = i
    else:  # i goes first
        nxt[i] = first
        head[c] = i


@njit(inline="always")
def _link(nx, head, nxt, cells, number, reordered):
    """Linked-list cell list from each row's cell, on one core: head[c] is the first row
    in cell c, nxt[i] the next. Returns the rows of cells up to the highest one holding
    a particle: above them every cell is empty, and the pair loop need not walk them (a
    bed fills the bottom of a tall box). Each cell's list runs from its highest particle
    number down (:func:`_insert`), so the lists, and with them the order of every
    particle's sums, depend neither on the threads nor on the order the rows hold the
    particles in. ``reordered``: the rows may hold the particles in another order than
    their own; a serial kernel's rows are in the particles' order, and need no test."""
    head[:head[-1] * nx] = -1  # only the rows the last build filled hold particles
    top = -1
    for i in range(cells.shape[0]):
        c = cells[i]
        _insert(i, c, head, nxt, number, reordered)
        if c > top:
            top = c
    rows = top // nx + 1
    head[-1] = rows
    return rows


def share_work(n: int, threads: int, nx: int) -> tuple[np.ndarray, np.ndarray]:
    """Work arrays of :func:`_cells_in_shares` for n rows, ``nx`` columns of cells and
    that many threads: ``bounds`` (4, threads + 1), whose first two rows are each
    share's first row and first column (the last entries n and nx; here even splits,
    which :meth:`SpringDashpotEngine._sort_by_cell` fits to the rows), and then each
    share's count of rows that left its columns and its highest cell; and ``crossed``
    (n), those rows."""
    bounds = np.zeros((4, threads + 1), np.int64)
    bounds[0] = [n * t // threads for t in range(threads + 1)]
    bounds[1] = [nx * t // threads for t in range(threads + 1)]
    return bounds, np.empty(n, np.int64)


@njit(inline="always")
def _walls_and_cells(first, pos, vel, radius, k, gamma, width, height, cell, nx, ny, f, cells, lo, hi, crossed,
                     head, nxt, number):
    """One share of :func:`_cells_in_shares`, on slices of the per-row arrays that start
    at its first row, ``first``: each row's wall force and cell, and its place in the
    cell list if its column is lo … hi − 1, else its row into ``crossed``. Returns (the
    highest cell, how many rows crossed)."""
    top, m = -1, 0
    for i in range(pos.shape[0]):  # from 0, so numba knows i ≥ 0: over a share's own
        # range of rows each index was tested for a negative one, and the loop took 30 % longer
        _wall_force(i, pos, vel, radius, k, gamma, width, height, f)
        cx = _column_of(i, pos, cell, nx)  # _cell_of, its column kept for the test below
        c = _row_of(i, pos, cell, ny) * nx + cx
        cells[i] = c
        top = max(top, c)
        if lo <= cx < hi:
            # Unsigned, for the same reason: the region took 41.6 against 44.7 µs on one core
            # with the link in a loop of its own (10,000 particles).
            _insert(np.uint64(first + i), np.uint64(c), head, nxt, number, True)
        else:
            crossed[m] = first + i
            m += 1
    return top, m


@njit(inline="always")
def _cells_in_shares(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, f, shares):
    """Each row's wall force into ``f``, its cell, and the cell list of :func:`_link`,
    in one parallel region. Each thread takes one share: a stretch of the rows, and
    the columns of cells those rows lay in at the last sort (rows sorted by cell make
    the two the same). It clears its columns' cells and links its rows that are still
    in them; the few that crossed into another share's columns are linked after the
    region, on one core. Each core so writes the lists of its own rows and cells: with
    the whole link on one core, the other's halves of the cells, lists and heads
    crossed between the cores every step, and the link cost twice its own time
    (18.9 µs of a 128.5 µs step at 10,000 particles on 2 threads). Whoever inserts a
    row, every list comes out in order by number."""
    bounds, crossed = shares
    filled = head[-1]  # the rows of cells the last build filled
    for t in prange(bounds.shape[1] - 1):
        lo, hi = bounds[1, t], bounds[1, t + 1]
        for cy in range(filled):
            head[cy * nx + lo:cy * nx + hi] = -1
        a, b = bounds[0, t], bounds[0, t + 1]
        bounds[3, t], bounds[2, t] = _walls_and_cells(a, pos[a:b], vel[a:b], radius[a:b], k, gamma, width, height, cell,
                                                      nx, ny, f[a:b], cells[a:b], lo, hi, crossed[a:b], head, nxt,
                                                      number)
    top = -1
    for t in range(bounds.shape[1] - 1):
        a = bounds[0, t]
        for q in range(a, a + bounds[2, t]):
            _insert(crossed[q], cells[crossed[q]], head, nxt, number, True)
        top = max(top, bounds[3, t])
    head[-1] = top // nx + 1


@njit(inline="always")
def _build_cells(pos, cell, nx, ny, head, nxt, cells, place, number):
    """The cell list of :func:`_link`, on one core; returns its rows."""
    for i in range(pos.shape[0]):
        cells[i] = _cell_of(i, pos, cell, nx, ny)
    return _link(nx, head, nxt, cells, number, False)


@njit(inline="always")
def _wall_force(i, pos, vel, radius, k, gamma, width, height, f):
    """f[i] = the walls' force on particle i, which its contact sum starts from. The
    normal points into the box; ξ̇ = −v·n̂."""
    r = radius[i]
    for a in range(2):
        top = width if a == 0 else height
        w = 0.0
        xi = r - pos[i, a]
        if xi > 0.0:
            w += k * xi - gamma * vel[i, a]
        xi = pos[i, a] + r - top
        if xi > 0.0:
            w -= k * xi + gamma * vel[i, a]
        f[i, a] = w


@njit(inline="always")
def _outside(i, pos, width, height):
    """1 if particle i is outside the box or non-finite ("not inside" catches NaN)."""
    x = pos[i, 0]
    y = pos[i, 1]
    return 0 if (x >= 0.0 and x <= width and y >= 0.0 and y <= height) else 1


@njit(inline="always")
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


@njit(inline="always")
def _partners(i, j, pos, vel, radius, k, gamma, nxt, f):
    """Particle i's pairs with j and the particles after j in j's cell list."""
    while j >= 0:
        _pair_force(i, j, pos, vel, radius, k, gamma, f)
        j = nxt[j]


@njit(inline="always")
def _column_pairs(cx, rows, pos, vel, radius, k, gamma, nx, ny, head, nxt, f):
    """The pairs whose first particle lies in column ``cx`` of cells, bottom to top
    over its first ``rows`` cells (the rest are empty): each with the particles after
    it in its own cell, then in the E, NW, N and NE cells, so every pair once.
    Writes reach columns cx − 1 … cx + 1. The five cells are written out, not
    looped over with their offsets in tuples: the same pairs in the same order, and
    a step on one core took 20-27 % less time (10,000 particles, packed and
    lifting)."""
    east = cx + 1 < nx
    west = cx > 0
    for cy in range(rows):
        c = cy * nx + cx
        up = cy + 1 < ny
        i = head[c]
        while i >= 0:
            _partners(i, nxt[i], pos, vel, radius, k, gamma, nxt, f)
            if east:
                _partners(i, head[c + 1], pos, vel, radius, k, gamma, nxt, f)
            if up:
                if west:
                    _partners(i, head[c + nx - 1], pos, vel, radius, k, gamma, nxt, f)
                _partners(i, head[c + nx], pos, vel, radius, k, gamma, nxt, f)
                if east:
                    _partners(i, head[c + nx + 1], pos, vel, radius, k, gamma, nxt, f)
            i = nxt[i]


@njit(inline="always")
def _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f):
    """Add every pair's force into ``f``, from the cell list :func:`_link` built. The
    columns of cells go in blocks of two, and the blocks in two passes, even then
    odd: a block writes only its own columns and the next one on each side, so the
    blocks of one pass touch no particle in common and run in parallel, while every
    particle's sum keeps one order."""
    rows = head[-1]
    blocks = (nx + 1) // 2
    for parity in range(2):
        for b in prange((blocks + 1 - parity) // 2):
            block = 2 * b + parity
            for cx in range(2 * block, min(2 * block + 2, nx)):
                _column_pairs(cx, rows, pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


@njit(inline="always")
def _contact_forces_body(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f,
                         reordered):
    """Contact forces into ``f`` on one core: the walls' force and each particle's
    cell, the cell list, then the pairs. ``reordered``: see :func:`_link`."""
    for i in range(pos.shape[0]):
        _wall_force(i, pos, vel, radius, k, gamma, width, height, f)
        cells[i] = _cell_of(i, pos, cell, nx, ny)
    _link(nx, head, nxt, cells, number, reordered)
    _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


@njit(inline="always")
def _contact_one_core(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f,
                      shares):
    """A step's contact force on one core, whose rows keep the particles' order."""
    _contact_forces_body(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f,
                         False)


@njit(inline="always")
def _contact_in_shares(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f,
                       shares):
    """A step's contact force on several threads, whose rows are sorted by cell: the
    walls, cells and cell list in one parallel region (:func:`_cells_in_shares`), then
    the pairs' two passes."""
    _cells_in_shares(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, f, shares)
    _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


@njit(cache=True)
def contact_forces(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f):
    """Contact forces into ``f`` (N, 2), N, from all pairs and the four walls; neighbours
    from a cell list of ``nx`` × ``ny`` cells of side ``cell`` ≥ 2 R_max (m). ``head``,
    ``nxt`` and ``cells`` are work arrays from :func:`cell_work`."""
    # Rows in any order: an engine on several threads asks for its forces between steps.
    _contact_forces_body(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, f,
                         True)


@njit(cache=True)
def overlapping_pairs(pos, radius, cell, nx, ny, head, nxt, cells, place, number, pairs):
    """The overlapping pairs the cell search visits, each once: the first ``len(pairs)``
    go into ``pairs`` (M, 2); returns how many there are."""
    rows = _build_cells(pos, cell, nx, ny, head, nxt, cells, place, number)
    count = 0
    for cy in range(rows):  # the rows above are empty
        for cx in range(nx):
            i = head[cy * nx + cx]
            while i >= 0:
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
                        dx = pos[i, 0] - pos[j, 0]
                        dy = pos[i, 1] - pos[j, 1]
                        reach = radius[i] + radius[j]
                        if dx * dx + dy * dy < reach * reach:
                            if count < pairs.shape[0]:
                                pairs[count, 0] = i
                                pairs[count, 1] = j
                            count += 1
                        j = nxt[j]
                i = nxt[i]
    return count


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


@njit(inline="always")
def _first_outside(pos, width, height):
    """The first particle that is outside the box or non-finite, or −1."""
    for i in range(pos.shape[0]):
        if _outside(i, pos, width, height):
            return i
    return -1


def _steppers(contact):
    """(step, advance, advance under a bed law): the step loops around one contact-force
    function, :func:`_contact_one_core` or :func:`_contact_in_shares`. Each kernel gets
    its own copy, so that it compiles only its own path: with both paths in every
    kernel, behind a flag, numba took 19 s to compile each kernel; so, 12 s the serial
    one and 15 s the parallel one."""

    @njit(inline="always")
    def step_body(pos, vel, fc, dt, scheme, radius, mass, f0, drag, uf, kick, drift,
                  k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares):
        """One step in place. ``fc`` holds the contact force at the current state (velocity
        Verlet needs it; it is refreshed under every scheme). Particle i feels the drag
        drag[i] (uf[i] − v) (kg/s, m/s). Returns how many particles are outside the box
        or non-finite after it.

        The contact force is written once, below, for all three schemes: with a copy per
        scheme and per path (six inlined pair loops) numba took 32 s to compile the serial
        kernel, with one 10 s. The walls and cells take a loop of their own, not a place in
        the loop that moves the particles: fused, a step ran 7-15 % slower on one core and
        4-14 % slower on two."""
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
                outside += _outside(i, pos, width, height)
        # The contact force: under the first-order schemes at time t, under velocity Verlet
        # after the drift (the dashpot sees the velocity before the second half kick: the
        # usual explicit choice).
        contact(pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, fc, shares)
        if scheme == 0:  # explicit Euler (Eq. 12): everything from time t
            for i in prange(n):
                _euler_move(i, pos, vel, fc, f0, drag, uf, mass, dt)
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
                outside += _outside(i, pos, width, height)
        else:  # velocity Verlet's second half kick
            for i in prange(n):
                vel[i, 0] += 0.5 * dt * fc[i, 0] / mass[i]
                vel[i, 1] += 0.5 * dt * fc[i, 1] / mass[i]
        return outside

    @njit(inline="always")
    def advance_body(pos, vel, fc, steps, dt, scheme, radius, mass, f0, drag, uf, kick, drift,
                     k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares):
        """Take ``steps`` steps in place. Returns (−1, steps), or (the first row found
        non-finite or outside the box, steps taken), the state kept as it was then."""
        for taken in range(steps):
            if step_body(pos, vel, fc, dt, scheme, radius, mass, f0, drag, uf, kick, drift, k, gamma,
                         width, height, cell, nx, ny, head, nxt, cells, place, number, shares):
                return _first_outside(pos, width, height), taken + 1
        return -1, steps

    @njit(inline="always")
    def advance_bed_body(pos, vel, fc, steps, dt, scheme, radius, mass, f_body, k, gamma, width, height,
                         cell, nx, ny, head, nxt, cells, place, number, shares, diameter, bed, refresh):
        """Steps under a bed drag law, re-linearised every ``refresh`` steps as
        F = K (u_t − v): K u_t joins the constant force, and the kernel's drag is −K v
        with v_f = 0. Between refreshes the linear drag is still integrated exactly.
        ``bed`` is the law's numbers, (law, ρ_f, μ, U_x, U_y, nx, ny, model), in one
        tuple: CPython passes a call of more than 30 arguments as ``f(*args)``, which
        numba cannot inline."""
        law, rho, mu, ux, uy, vnx, vny, model = bed
        f0, kd, target, still, grid, i0, j0, tx, ty = _bed_work(f_body, vnx, vny)
        kick, drift = np.empty(kd.shape[0]), np.empty(kd.shape[0])
        for step in range(steps):
            if step % refresh == 0:
                _bed_refresh(pos, vel, f_body, diameter, law, rho, mu, ux, uy, width, height, vnx, vny, model,
                             grid, i0, j0, tx, ty, kd, target, f0, place)
                _drag_factors(kd, mass, dt, kick, drift)
            if step_body(pos, vel, fc, dt, scheme, radius, mass, f0, kd, still, kick, drift,
                         k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares):
                return _first_outside(pos, width, height), step + 1
        return -1, steps

    return step_body, advance_body, advance_bed_body


_step_body, _advance_body, _advance_bed_body = _steppers(_contact_one_core)
_, _advance_threaded, _advance_bed_threaded = _steppers(_contact_in_shares)


@njit(cache=True)
def _advance(pos, vel, fc, steps, dt, scheme, radius, mass, f0, drag, uf, kick, drift,
             k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares):
    return _advance_body(pos, vel, fc, steps, dt, scheme, radius, mass, f0, drag, uf, kick, drift,
                         k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares)


@njit(cache=True, parallel=True)
def _advance_parallel(pos, vel, fc, steps, dt, scheme, radius, mass, f0, drag, uf, kick, drift,
                      k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares):
    return _advance_threaded(pos, vel, fc, steps, dt, scheme, radius, mass, f0, drag, uf, kick, drift,
                             k, gamma, width, height, cell, nx, ny, head, nxt, cells, place, number, shares)


@njit(cache=True)
def _advance_bed(pos, vel, fc, steps, dt, scheme, radius, mass, f_body, k, gamma, width, height,
                 cell, nx, ny, head, nxt, cells, place, number, shares, diameter, law, rho, mu, ux, uy, vnx, vny, model,
                 refresh):
    return _advance_bed_body(pos, vel, fc, steps, dt, scheme, radius, mass, f_body, k, gamma, width, height,
                             cell, nx, ny, head, nxt, cells, place, number, shares, diameter,
                             (law, rho, mu, ux, uy, vnx, vny, model), refresh)


@njit(cache=True, parallel=True)
def _advance_bed_parallel(pos, vel, fc, steps, dt, scheme, radius, mass, f_body, k, gamma, width, height,
                          cell, nx, ny, head, nxt, cells, place, number, shares, diameter, law, rho, mu, ux, uy, vnx, vny,
                          model, refresh):
    return _advance_bed_threaded(pos, vel, fc, steps, dt, scheme, radius, mass, f_body, k, gamma, width, height,
                                 cell, nx, ny, head, nxt, cells, place, number, shares, diameter,
                                 (law, rho, mu, ux, uy, vnx, vny, model), refresh)


@njit(cache=True)
def _bed_work(f_body, vnx, vny):
    """Work arrays of a bed-drag kernel, allocated once per call."""
    n = f_body.shape[0]
    return (np.empty_like(f_body), np.empty(n), np.empty((n, 2)), np.zeros((n, 2)), np.zeros((vny + 1, vnx + 1)),
            np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n), np.empty(n))


@njit(cache=True)
def _bed_refresh(pos, vel, f_body, diameter, law, rho, mu, ux, uy, width, height, vnx, vny, model,
                 grid, i0, j0, tx, ty, kd, target, f0, place):
    """Re-linearise the bed law as F = K (u_t − v): K into ``kd``, and K u_t added to the body forces into ``f0``."""
    _bed_coefficients_into(pos, vel, diameter, law, rho, mu, ux, uy, width, height, vnx, vny, model,
                           grid, i0, j0, tx, ty, kd, target, place)
    for i in range(pos.shape[0]):
        f0[i, 0] = f_body[i, 0] + kd[i] * target[i, 0]
        f0[i, 1] = f_body[i, 1] + kd[i] * target[i, 1]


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
# Each kernel writes its pair force out in the cell loop: calling a function per
# pair with the history arrays cost seven times the force.


@njit(cache=True, error_model="numpy")
def contact_forces_rule(pos, vel, radius, mass, k, gcoef, gwall, width, height, cell, nx, ny, head, nxt, cells, place,
                        number, f):
    """Frictionless contact forces into ``f`` (N, 2), N, under the unequal-pair rule:
    γ_ij = gcoef √m*_ij, and ``gwall`` (N,) kg/s against the walls. Returns the
    number of overlapping pairs. The pair force is written out in the loop, as in
    :func:`contact_forces_friction`: a call per pair costs more than the force."""
    f[:, :] = 0.0
    rows = _build_cells(pos, cell, nx, ny, head, nxt, cells, place, number)
    count = 0
    for cy in range(rows):  # the rows above are empty
        for cx in range(nx):
            i = head[cy * nx + cx]
            while i >= 0:
                for o in range(5):  # as contact_forces: the same cell, then E, NW, N, NE
                    if o == 0:
                        j = nxt[i]
                    else:
                        ex = cx + (1, -1, 0, 1)[o - 1]
                        ey = cy + (0, 1, 1, 1)[o - 1]
                        if ex < 0 or ex >= nx or ey >= ny:
                            continue
                        j = head[ey * nx + ex]
                    while j >= 0:
                        dx = pos[i, 0] - pos[j, 0]
                        dy = pos[i, 1] - pos[j, 1]
                        r2 = dx * dx + dy * dy
                        reach = radius[i] + radius[j]
                        if r2 < reach * reach and r2 > 0.0:
                            count += 1
                            r = math.sqrt(r2)
                            nx_ = dx / r
                            ny_ = dy / r
                            gamma = gcoef * math.sqrt(mass[i] * mass[j] / (mass[i] + mass[j]))
                            fn = k * (reach - r) - gamma * ((vel[i, 0] - vel[j, 0]) * nx_ + (vel[i, 1] - vel[j, 1]) * ny_)
                            f[i, 0] += fn * nx_
                            f[i, 1] += fn * ny_
                            f[j, 0] -= fn * nx_
                            f[j, 1] -= fn * ny_
                        j = nxt[j]
                i = nxt[i]
    for i in range(pos.shape[0]):
        r = radius[i]
        for a in range(2):
            top = width if a == 0 else height
            xi = r - pos[i, a]
            if xi > 0.0:
                f[i, a] += k * xi - gwall[i] * vel[i, a]
            xi = pos[i, a] + r - top
            if xi > 0.0:
                f[i, a] -= k * xi + gwall[i] * vel[i, a]
    return count


@njit(cache=True, error_model="numpy")
def contact_forces_friction(pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny,
                            head, nxt, cells, place, number, f, torque, slot_j, slot_d, new_j, new_d, wall_d, overflow):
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
    count = 0
    kt = TANGENTIAL * k
    slots = slot_j.shape[1]
    for cy in range(rows):  # the rows above are empty
        for cx in range(nx):
            i = head[cy * nx + cx]
            while i >= 0:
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
                        a, b = (i, j) if i < j else (j, i)  # δ belongs to the pair (lower, higher)
                        dx = pos[a, 0] - pos[b, 0]
                        dy = pos[a, 1] - pos[b, 1]
                        r2 = dx * dx + dy * dy
                        reach = radius[a] + radius[b]
                        if r2 < reach * reach and r2 > 0.0:
                            count += 1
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
                            for s in range(slots):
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
                            for s in range(slots):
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
                        j = nxt[j]
                i = nxt[i]
    slot_j[:, :] = new_j
    slot_d[:, :] = new_d
    for i in range(n):
        r = radius[i]
        g = gwall[i]
        for w in range(4):  # walls x = 0, x = W, y = 0, y = H; n̂ points into the box
            a = w // 2
            sign = 1.0 if w % 2 == 0 else -1.0
            xi = r - pos[i, a] if w % 2 == 0 else pos[i, a] + r - (width if a == 0 else height)
            if xi <= 0.0:
                wall_d[i, w] = 0.0
                continue
            fn = k * xi - g * sign * vel[i, a]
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
def contact_forces_full(pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny,
                        head, nxt, cells, place, number, f, torque, slot_j, slot_d, new_j, new_d, wall_d, overflow):
    """The contact forces (N, 2) and torques (N,) of the unequal-pair rule, with
    friction where μ > 0 (see the two kernels). Returns the overlapping pairs."""
    if mu > 0.0:
        return contact_forces_friction(pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell,
                                       nx, ny, head, nxt, cells, place, number, f, torque, slot_j, slot_d, new_j, new_d,
                                       wall_d, overflow)
    return contact_forces_rule(pos, vel, radius, mass, k, gcoef, gwall, width, height, cell, nx, ny, head, nxt, cells,
                               place, number, f)


@njit(cache=True, error_model="numpy")
def _advance_full(pos, vel, spin, fc, tq, steps, dt, scheme, radius, mass, inertia, f0, drag, uf,
                  k, gcoef, gwall, mu, width, height, cell, nx, ny, head, nxt, cells, place, number,
                  slot_j, slot_d, new_j, new_d, wall_d, overflow):
    """:func:`_advance` for unequal pairs and friction: the same three integrators,
    with the spin ω (rad/s, (N,)) integrated as the velocities are when μ > 0
    (torque ``tq`` (N,) N·m, moment of inertia ``inertia`` (N,) kg·m²)."""
    n = pos.shape[0]
    turn = mu > 0.0
    for taken in range(steps):
        if scheme == 0:  # explicit Euler (Eq. 12): everything from time t
            contact_forces_full(pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny,
                                head, nxt, cells, place, number, fc, tq, slot_j, slot_d, new_j, new_d, wall_d, overflow)
            for i in range(n):
                _euler_move(i, pos, vel, fc, f0, drag, uf, mass, dt)
                if turn:
                    spin[i] += tq[i] / inertia[i] * dt
        elif scheme == 1:  # semi-implicit Euler, exact drag with the forces held over dt
            contact_forces_full(pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny,
                                head, nxt, cells, place, number, fc, tq, slot_j, slot_d, new_j, new_d, wall_d, overflow)
            for i in range(n):
                for a in range(2):
                    force = fc[i, a] + f0[i, a]
                    if drag[i] > 0.0:
                        h = drag[i] * dt / mass[i]
                        vel[i, a] += (uf[i, a] - vel[i, a] + force / drag[i]) * -math.expm1(-h)
                    else:
                        vel[i, a] += force / mass[i] * dt
                    pos[i, a] += vel[i, a] * dt
                if turn:
                    spin[i] += tq[i] / inertia[i] * dt
        else:  # velocity Verlet: half kick (contact), exact drift (body forces + drag), half kick
            for i in range(n):
                for a in range(2):
                    vel[i, a] += 0.5 * dt * fc[i, a] / mass[i]
                    if drag[i] > 0.0:
                        tau = mass[i] / drag[i]
                        h = dt / tau
                        dv = uf[i, a] + f0[i, a] / drag[i] - vel[i, a]
                        pos[i, a] += vel[i, a] * dt + dv * tau * _phi(h)
                        vel[i, a] += dv * -math.expm1(-h)
                    else:
                        acc = f0[i, a] / mass[i]
                        pos[i, a] += vel[i, a] * dt + 0.5 * acc * dt * dt
                        vel[i, a] += acc * dt
                if turn:
                    spin[i] += 0.5 * dt * tq[i] / inertia[i]
            contact_forces_full(pos, vel, spin, radius, mass, k, gcoef, gwall, mu, dt, width, height, cell, nx, ny,
                                head, nxt, cells, place, number, fc, tq, slot_j, slot_d, new_j, new_d, wall_d, overflow)
            for i in range(n):
                vel[i, 0] += 0.5 * dt * fc[i, 0] / mass[i]
                vel[i, 1] += 0.5 * dt * fc[i, 1] / mass[i]
                if turn:
                    spin[i] += 0.5 * dt * tq[i] / inertia[i]
        bad = _first_outside(pos, width, height)
        if bad >= 0:
            return bad, taken + 1
    return -1, steps


@njit(cache=True, error_model="numpy")
def _advance_bed_full(pos, vel, spin, fc, tq, steps, dt, scheme, radius, mass, inertia, f_body, k, gcoef, gwall, mu,
                      width, height, cell, nx, ny, head, nxt, cells, place, number, slot_j, slot_d, new_j, new_d, wall_d,
                      overflow, diameter, law, rho, mu_f, ux, uy, vnx, vny, model, refresh):
    """:func:`_advance_bed` on :func:`_advance_full`."""
    f0, kd, target, still, grid, i0, j0, tx, ty = _bed_work(f_body, vnx, vny)
    for step in range(steps):
        if step % refresh == 0:
            _bed_refresh(pos, vel, f_body, diameter, law, rho, mu_f, ux, uy, width, height, vnx, vny, model,
                         grid, i0, j0, tx, ty, kd, target, f0, place)
        bad, _ = _advance_full(pos, vel, spin, fc, tq, 1, dt, scheme, radius, mass, inertia, f0, kd, still,
                               k, gcoef, gwall, mu, width, height, cell, nx, ny, head, nxt, cells, place, number,
                               slot_j, slot_d, new_j, new_d, wall_d, overflow)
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
    capabilities = frozenset({CHECKPOINT, SPECIES, FRICTION, THREADS, FUSED_DRAG, EXPLICIT_EULER})
    options = (
        Option("dt", "dt_or_auto", "auto", "time step, s, or \"auto\": t_c / steps_per_contact", init=False),
        Option("integrator", INTEGRATORS, DEFAULT_INTEGRATOR,
               "spring-dashpot integrator (default: [spring_dashpot] integrator)", flag="--integrator"),
        Option("steps_per_contact", "pos", 50.0, "steps per pair contact duration t_c, for dt = \"auto\"",
               init=False, bounds=Bounds(10.0, 1e4)),
        Option("threads", "nonnegint", 0, "threads of the force loop (0: every core from "
               f"{PARALLEL_FROM} particles, else 1); results do not depend on it", flag="--threads",
               added_later=True),
    )

    @classmethod
    def integrator_options(cls, integrator: str) -> dict | None:
        return {"integrator": integrator} if integrator in INTEGRATORS else None

    @classmethod
    def default_dt(cls, scene, options: dict, run_dt: float, t_end: float | None = None) -> tuple[float, str]:
        """``[spring_dashpot] dt``, or when it is "auto" t_c / steps_per_contact,
        brought down to the nearest step that lands on ``t_end``."""
        return contact_dt(cls.section, scene, options, t_end)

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

    def __init__(self, scene, dt: float, integrator: str = DEFAULT_INTEGRATOR, threads: int = 0):
        if integrator not in INTEGRATOR_CODES:
            raise ValueError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATOR_CODES)}")
        self.scene, self.dt, self.integrator = scene, float(dt), integrator
        n = scene.n
        cores = numba.config.NUMBA_NUM_THREADS
        self.threads = min(int(threads), cores) if threads else (cores if n >= PARALLEL_FROM else 1)
        self._kick, self._drift = np.zeros(n), np.zeros(n)
        self._particle = np.arange(n)  # set_drag's, until the cell list's own (below)
        self._pos = np.ascontiguousarray(scene.positions, dtype=float).copy()
        self._vel = np.ascontiguousarray(scene.velocities, dtype=float).copy()
        self._radius = np.ascontiguousarray(scene.radius, dtype=float)
        self._mass = np.ascontiguousarray(scene.mass, dtype=float)
        self._f0 = np.ascontiguousarray(constant_force(scene.forces, n))
        drag = scene.drag
        # A bed drag law (voidage- and Re-dependent) is re-linearised in the kernel as
        # F = K (u_t − v), K u_t joining the constant force; Stokes drag is linear once
        # and for all.
        varies = isinstance(drag, BedDrag)  # a bed law: its kernel runs here; any other drag is set from outside
        self._f0_body = self._f0.copy()
        if drag is None or varies:
            self.set_drag(np.zeros(n), np.zeros((n, 2)))
        else:
            self.set_drag(*drag.coefficients(self._pos, self._vel))
        self._bed = drag if varies else None
        self._diameter = np.ascontiguousarray(drag.diameter, dtype=float) if varies else None
        self._k, self._gamma = float(scene.stiffness), float(scene.damping)
        # Cells at least one contact reach (2 R_max) wide, so only neighbouring cells interact.
        reach = 2 * float(self._radius.max())
        self._nx = max(1, int(scene.width / reach))
        self._ny = max(1, int(scene.height / reach))
        self._cell = max(scene.width / self._nx, scene.height / self._ny)
        self._nx = max(1, int(math.ceil(scene.width / self._cell)))
        self._ny = max(1, int(math.ceil(scene.height / self._cell)))
        self._cells = cell_work(self._nx, self._ny, n)  # head, nxt, cells, place, number
        self._particle = self._cells[4]  # which particle each row of the arrays holds
        self._fc = np.zeros((n, 2))
        # Unequal masses or friction: the second set of kernels; otherwise today's.
        self._full = None if scene.equal_masses and scene.friction == 0 else _Full(scene)
        if self._full is not None:
            self.threads = 1  # the unequal-pair and friction kernels run on one core
        self._sorts = self.threads > 1  # the parallel kernels keep their rows sorted by cell
        self._shares = share_work(n, self.threads, self._nx)  # and link the cells in one share a thread
        self._sorted, self._since_sort = False, SORT_EVERY
        self._refresh_contact()

    def set_drag(self, coefficient, fluid_velocity) -> None:
        """Per particle K (N,) in kg/s and u (N, 2) in m/s: F = K (u − v) from now on,
        integrated exactly by the kernel (explicitly under ``"euler"``)."""
        n = self.scene.n
        self._bed = None
        rows = self._particle  # given in the particles' order, kept in the rows'
        self._drag = np.ascontiguousarray(np.broadcast_to(np.asarray(coefficient, dtype=float), (n,))[rows])
        self._uf = np.ascontiguousarray(np.broadcast_to(np.asarray(fluid_velocity, dtype=float), (n, 2))[rows])
        _drag_factors(self._drag, self._mass, self.dt, self._kick, self._drift)

    def fuse(self, operation) -> bool:
        """The scene's own bed-drag refresh runs inside the compiled kernel."""
        return isinstance(operation, DragRefresh) and operation.drag is self.scene.drag and self._bed is not None

    def _refresh_contact(self) -> None:
        if self._full is not None:
            u = self._full  # on copies of the history: looking at the forces moves no contact on
            contact_forces_full(self._pos, self._vel, u.spin, self._radius, self._mass, self._k, u.gcoef, u.gwall,
                                u.mu, self.dt, self.scene.width, self.scene.height, self._cell, self._nx, self._ny,
                                *self._cells, self._fc, u.torque, u.slot_j.copy(), u.slot_d.copy(),
                                u.new_j, u.new_d, u.wall_d.copy(), u.overflow.copy())
            return
        contact_forces(self._pos, self._vel, self._radius, self._k, self._gamma, self.scene.width,
                       self.scene.height, self._cell, self._nx, self._ny, *self._cells, self._fc)

    def _kernel(self, serial, parallel):
        """The serial kernel, or the parallel one on this engine's threads."""
        if self.threads <= 1:
            return serial
        numba.set_num_threads(self.threads)
        # Each thread takes one equal, contiguous share of every loop (numba's static
        # schedule): the same particles and the same columns of cells every step, so they
        # stay in its cache, and no time goes on handing out chunks (at 64 particles a
        # chunk, a loop over 10,000 spent 20 us on it, as long as its work).
        numba.set_parallel_chunksize(0)
        return parallel

    def advance(self, steps: int) -> str | None:
        if self._bed is None:
            return self._advance(steps)
        b, s = self._bed, self.scene
        # Re-linearise the drag every n steps, n·dt ≤ τ_p/100 (at most 10): K and u_t
        # change on the particles' relaxation time, which is far longer than a contact
        # step, and a refresh every step would cost this engine +66 % a step.
        k_now, _ = b.coefficients(self.positions(), self.velocities())
        tau = float((self.scene.mass / k_now).min())
        refresh = int(min(10, max(1, 0.01 * tau // self.dt)))
        self.drag_refresh = refresh
        law, rho, mu, ux, uy, nx, ny, model = b.kernel_args()
        if self._full is not None:
            u = self._full
            bad, self.steps_taken = _advance_bed_full(
                self._pos, self._vel, u.spin, self._fc, u.torque, int(steps), self.dt,
                INTEGRATOR_CODES[self.integrator], self._radius, self._mass, u.inertia, self._f0_body, self._k,
                u.gcoef, u.gwall, u.mu, s.width, s.height, self._cell, self._nx, self._ny, *self._cells,
                u.slot_j, u.slot_d, u.new_j, u.new_d, u.wall_d, u.overflow,
                self._diameter, law, rho, mu, ux, uy, nx, ny, model, refresh)
            return self._reason(bad)
        kernel = self._kernel(_advance_bed, _advance_bed_parallel)
        # Chunks of whole refresh periods: the re-linearisations fall on the same steps.
        return self._in_chunks(lambda steps: kernel(
            self._pos, self._vel, self._fc, steps, self.dt, INTEGRATOR_CODES[self.integrator], self._radius,
            self._mass, self._f0_body, self._k, self._gamma, s.width, s.height, self._cell, self._nx, self._ny,
            *self._cells, self._shares, self._diameter, law, rho, mu, ux, uy, nx, ny, model, refresh), int(steps),
            refresh)

    def _advance(self, steps: int) -> str | None:
        s = self.scene
        if self._full is not None:
            u = self._full
            bad, self.steps_taken = _advance_full(
                self._pos, self._vel, u.spin, self._fc, u.torque, int(steps), self.dt,
                INTEGRATOR_CODES[self.integrator], self._radius, self._mass, u.inertia, self._f0, self._drag, self._uf,
                self._k, u.gcoef, u.gwall, u.mu, s.width, s.height, self._cell, self._nx, self._ny,
                *self._cells, u.slot_j, u.slot_d, u.new_j, u.new_d, u.wall_d, u.overflow)
            return self._reason(bad)
        kernel = self._kernel(_advance, _advance_parallel)
        return self._in_chunks(lambda steps: kernel(
            self._pos, self._vel, self._fc, steps, self.dt, INTEGRATOR_CODES[self.integrator], self._radius,
            self._mass, self._f0, self._drag, self._uf, self._kick, self._drift, self._k, self._gamma,
            s.width, s.height, self._cell, self._nx, self._ny, *self._cells, self._shares), int(steps), 1)

    def _in_chunks(self, kernel, steps: int, period: int) -> str | None:
        """Take ``steps`` steps with ``kernel(steps)`` → (bad, taken). On more than one
        thread, in chunks of whole ``period``s, the arrays re-sorted by cell every
        :data:`SORT_EVERY` steps."""
        if not self._sorts:
            bad, self.steps_taken = kernel(steps)
            return self._reason(bad)
        chunk = max(period, SORT_EVERY // period * period)
        done, bad = 0, -1
        while done < steps and bad < 0:
            if self._since_sort >= SORT_EVERY or not self._sorted:
                self._sort_by_cell()
            bad, taken = kernel(min(chunk, steps - done))
            done += taken
            self._since_sort += taken
        self.steps_taken = done
        return self._reason(bad)

    def _sort_by_cell(self) -> None:
        """Store the particles column of cells by column, each from the floor up. A
        thread's share of the pair passes (a range of columns) is then one stretch of
        the arrays, and its share of the update loop too. In the particles' own order a
        lattice fills the box row by row, so each thread's particles lay in one stretch
        per row, between the other thread's: two threads summing pair forces into one
        array so interleaved took 1.4 times as long as into their own copies, while
        sorted they take no longer (``benchmarks/bench_pair_threads.py --sorted``). Only
        the storage moves: each cell's list keeps the particles' order (:func:`_link`),
        so the results stay the same, bit for bit."""
        col = np.clip(self._pos[:, 0] // self._cell, 0, self._nx - 1)
        row = np.clip(self._pos[:, 1] // self._cell, 0, self._ny - 1)
        # Within a cell by particle number, so that the link's lists start in order.
        order = np.argsort((col * self._ny + row) * self.scene.n + self._particle, kind="stable")
        self._reorder(order)
        # Each thread's share: about as many rows, cut where a column of cells begins.
        col, n, bounds = col[order], self.scene.n, self._shares[0]
        shares = bounds.shape[1] - 1
        bounds[1] = [0, *col[[n * t // shares for t in range(1, shares)]], self._nx]
        bounds[0] = np.searchsorted(col, bounds[1])
        bounds[0, -1] = n
        self._sorted, self._since_sort = True, 0

    def _unsort(self) -> None:
        """Rows back in the particles' own order; the next advance sorts them again."""
        if self._sorted:
            self._reorder(self._cells[3].copy())
            self._sorted = False

    def _reorder(self, order: np.ndarray) -> None:
        """Row r of every per-particle array becomes its row order[r]."""
        for name in ("_pos", "_vel", "_fc", "_radius", "_mass", "_f0", "_f0_body", "_drag", "_uf", "_kick",
                     "_drift", "_diameter"):
            rows = getattr(self, name)
            if rows is not None:
                setattr(self, name, np.ascontiguousarray(rows[order]))
        self._particle[:] = self._particle[order]
        self._cells[3][self._particle] = np.arange(self.scene.n)

    def _by_particle(self, rows: np.ndarray) -> np.ndarray:
        """A per-particle array in the particles' own order (a copy)."""
        return rows[self._cells[3]]

    def _reason(self, bad: int) -> str | None:
        """Why the kernel stopped (``bad`` ≥ 0), naming the first particle, in the
        particles' own order, that is outside the box or not finite."""
        if bad < 0:
            return None
        p = self.positions()  # the kernel's ``bad`` is a row; scan again in the particles' order
        bad = int(_first_outside(p, self.scene.width, self.scene.height))
        p = p[bad]
        if not np.isfinite(p).all():
            return f"non-finite position of particle {bad}"
        return f"particle {bad} left the box at ({p[0]:.4g}, {p[1]:.4g}) m"

    def positions(self) -> np.ndarray:
        return self._by_particle(self._pos)

    def velocities(self) -> np.ndarray:
        return self._by_particle(self._vel)

    def angular_velocities(self) -> np.ndarray:
        """Spin ω (N,), rad/s, counter-clockwise: zero unless the scene has friction."""
        return np.zeros(self.scene.n) if self._full is None else self._full.spin.copy()
    def state(self) -> dict:
        """Positions (m), velocities (m/s), the contact force (N) velocity Verlet starts
        a step from, and the drag K (kg/s) and u (m/s): with them the next step is
        the one an uninterrupted run takes, bit for bit (the cell list is rebuilt
        every step anyway). With unequal pairs or friction, the second set of
        kernels' state too (:meth:`_Full.state`): spin, torque and contact history."""
        out = {"positions": self.positions(), "velocities": self.velocities(),
               "contact_force": self._by_particle(self._fc), "drag": self._by_particle(self._drag),
               "fluid_velocity": self._by_particle(self._uf), "bed": np.array(self._bed is not None)}
        if self._full is not None:
            out.update(self._full.state(*self._cells[3:5]))
        return out

    def restore(self, state: dict) -> None:
        self._unsort()
        new = {}
        for name, now in (("positions", self._pos), ("velocities", self._vel), ("contact_force", self._fc),
                          ("drag", self._drag), ("fluid_velocity", self._uf)):
            value = np.ascontiguousarray(state[name], dtype=float).copy()
            if value.shape != now.shape:
                raise ValueError(f"checkpoint {name} has shape {value.shape}, this engine {now.shape}")
            new[name] = value
        # Checked before anything is taken: a state that does not fit leaves the engine as it was.
        full = None if self._full is None else self._full.checked(state)
        self._pos, self._vel, self._fc = new["positions"], new["velocities"], new["contact_force"]
        self._drag, self._uf = new["drag"], new["fluid_velocity"]
        # The exact drag's factors follow K: set_drag may have changed it since the start.
        _drag_factors(self._drag, self._mass, self.dt, self._kick, self._drift)
        if not bool(state["bed"]):
            self._bed = None  # set_drag had taken over from the bed law
        if full is not None:
            self._full.restore(full, *self._cells[3:5])

    def contact_forces(self) -> np.ndarray:
        """Contact forces (N, 2), N, at the current state."""
        self._refresh_contact()
        return self._by_particle(self._fc)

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
            "threads": self.threads,
            "numba_version": numba.__version__,
            # Only scenes that need the second set of kernels say so: a paper scene's summary is as it was.
            **({} if self._full is None else self._full.info()),
        }


class _Full:
    """The state the unequal-pair and friction kernels carry: spin and torque,
    moments of inertia, the damping rule's coefficients and the contact history."""

    def __init__(self, scene):
        n = scene.n
        m_ref = float(scene.mass.min()) / 2
        self.mu = float(scene.friction)
        self.gcoef = float(scene.damping) / math.sqrt(m_ref)  # γ_ij = gcoef √m*_ij (kg/s)
        self.gwall = np.ascontiguousarray(scene.wall_damping(), dtype=float)
        self.inertia = np.ascontiguousarray(scene.moment_of_inertia, dtype=float)
        self.spin = np.zeros(n)
        self.torque = np.zeros(n)
        # Slots per particle: the most discs of the smallest radius that touch one of the largest.
        r_min, r_max = float(scene.radius.min()), float(scene.radius.max())
        slots = int(math.pi / math.asin(r_min / (r_max + r_min))) + 2 if self.mu > 0 else 0
        self.slot_j = np.full((n, slots), -1, dtype=np.int64)
        self.slot_d = np.zeros((n, slots))
        self.new_j = np.full((n, slots), -1, dtype=np.int64)
        self.new_d = np.zeros((n, slots))
        self.wall_d = np.zeros((n if self.mu > 0 else 0, 4))
        self.overflow = np.zeros(1, dtype=np.int64)

    #: What :meth:`state` keeps: the spin ω (rad/s); the torque (N·m), whose last value
    #: velocity Verlet's first half kick of ω uses; each contact's slip δ (m) and the
    #: particle it is against (−1: an empty slot); the walls' δ; and the count of
    #: contacts whose history found no slot (``info``'s ``history_overflows``).
    STATE = ("spin", "torque", "history_partner", "history_slip", "wall_slip", "history_overflows")

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return self.spin, self.torque, self.slot_j, self.slot_d, self.wall_d, self.overflow

    def state(self, place: np.ndarray, number: np.ndarray) -> dict:
        """:data:`STATE`, copies in the particles' own order: row ``place[q]`` holds
        particle q, and row r particle ``number[r]`` (the engine's cell-list arrays)."""
        out = {}
        for name, now in zip(self.STATE, self._arrays()):
            out[name] = now[place] if now.ndim and len(now) == len(place) else now.copy()
        partner = out["history_partner"]  # rows, as the kernel keeps them: particles
        out["history_partner"] = np.where(partner >= 0, number[np.maximum(partner, 0)], -1)
        # An empty slot's δ is left over from the kernel's scratch copy and never read: 0.
        out["history_slip"] = np.where(partner >= 0, out["history_slip"], 0.0)
        return out

    def checked(self, state: dict) -> dict:
        """``state``'s :data:`STATE`, as arrays of this engine's shapes and types;
        ValueError when one is missing or of another shape. Without friction nothing
        turns and there is no history: a state without them (an older checkpoint's) is
        complete."""
        out = {}
        for name, now in zip(self.STATE, self._arrays()):
            if name not in state and self.mu == 0:
                out[name] = now.copy()
                continue
            if name not in state:
                raise ValueError(f"checkpoint has no {name} (the spin and contact history of friction "
                                 "and unequal pairs)")
            value = np.asarray(state[name])
            if value.shape != now.shape:
                raise ValueError(f"checkpoint {name} has shape {value.shape}, this engine {now.shape}")
            out[name] = value.astype(now.dtype)
        return out

    def restore(self, state: dict, place: np.ndarray, number: np.ndarray) -> None:
        """Take back :meth:`checked`'s arrays, particle q's into row ``place[q]``."""
        partner = state["history_partner"]
        state = {**state, "history_partner": np.where(partner >= 0, place[np.maximum(partner, 0)], -1)}
        for name, now in zip(self.STATE, self._arrays()):
            value = state[name]
            now[...] = value[number] if now.ndim and len(now) == len(number) else value

    def info(self) -> dict:
        return {"damping_rule": "e fixed per pair kind, gamma from each pair's m*", "friction": self.mu,
                "rotation": self.mu > 0, "history_slots": self.slot_j.shape[1],
                "history_overflows": int(self.overflow[0])}


register("spring-dashpot", SpringDashpotEngine)
