"""The walk over the pairs of touching particles, cell by cell, each pair once: the
particle's own cell, then the E, NW, N and NE cells, columns in blocks of two in
two passes so that the blocks of a pass run in parallel."""

from __future__ import annotations

import math

from numba import njit, prange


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
