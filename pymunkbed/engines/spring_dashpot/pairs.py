"""The walk over the pairs of neighbouring particles, written once: :func:`pair_walk`
wraps it around a pair function. The force loop of equal, frictionless particles
and the overlap search are such walks. The unequal-pair rule's and friction's
kernels are not: around their pair functions (the history arrays among the
arguments) the walk stepped a bed 4-10 times slower (see :mod:`.contacts`).

Each particle i meets the particles after it in its own cell's list, then those
in the E, NW, N and NE cells, so every pair once. In the force loop of equal,
frictionless particles the five cells are written out, not looped over with their
offsets in tuples: the same pairs in the same order, and a step on one core took
20-27 % less time (10,000 particles, packed and lifting). The walk by rows loops
over the five, its pair function inlined once.
"""

from __future__ import annotations

import math

from numba import njit, prange

# The walk, around ``pair`` and its own arguments ARGS. It is made from this text
# for each pair function, so that those arguments reach the pair as plain
# arguments: passed through in a tuple (a closure cannot take *args), a packed
# bed of 10,000 on one core stepped 30-55 % slower.
_WALK = '''
@njit(inline="always")
def passing(i, j, nxt, ARGS):
    """partners, where no count is wanted: the force loop's walk does not add up a
    return value, which cost it a third of its speed."""
    while j >= 0:
        pair(i, j, ARGS)
        j = nxt[j]


@njit(inline="always")
def column(cx, rows, nx, ny, head, nxt, ARGS):
    """The pairs whose first particle lies in column cx, bottom to top over its first
    rows cells (the rest are empty); writes reach columns cx - 1 ... cx + 1."""
    east = cx + 1 < nx
    west = cx > 0
    for cy in range(rows):
        c = cy * nx + cx
        up = cy + 1 < ny
        i = head[c]
        while i >= 0:
            passing(i, nxt[i], nxt, ARGS)
            if east:
                passing(i, head[c + 1], nxt, ARGS)
            if up:
                if west:
                    passing(i, head[c + nx - 1], nxt, ARGS)
                passing(i, head[c + nx], nxt, ARGS)
                if east:
                    passing(i, head[c + nx + 1], nxt, ARGS)
            i = nxt[i]


@njit(inline="always")
def columns(nx, ny, head, nxt, ARGS):
    rows = head[-1]
    blocks = (nx + 1) // 2
    for parity in range(2):
        for b in prange((blocks + 1 - parity) // 2):
            block = 2 * b + parity
            for cx in range(2 * block, min(2 * block + 2, nx)):
                column(cx, rows, nx, ny, head, nxt, ARGS)


@njit(inline="always")
def by_rows(rows, nx, ny, head, nxt, ARGS):
    found = 0
    for cy in range(rows):
        up = cy + 1 < ny
        for cx in range(nx):
            c = cy * nx + cx
            east = cx + 1 < nx
            west = cx > 0
            i = head[c]
            while i >= 0:
                # One call of the pair function in a loop over the five cells, not five: a
                # friction kernel's pair is long, and five inlined copies of it took numba 27 s
                # to compile against 12 s.
                for o in range(5):
                    if o == 0:
                        j = nxt[i]
                    elif o == 1:
                        j = head[c + 1] if east else -1
                    elif o == 2:
                        j = head[c + nx - 1] if up and west else -1
                    elif o == 3:
                        j = head[c + nx] if up else -1
                    else:
                        j = head[c + nx + 1] if up and east else -1
                    while j >= 0:
                        found += pair(i, j, ARGS)
                        j = nxt[j]
                i = nxt[i]
    return found
'''


def pair_walk(pair, args: str):
    """``(columns, rows, column)``: the walk around ``pair(i, j, *args)``, which adds
    the pair's force and returns 1 where the two overlap (else 0); ``args`` names the
    pair function's arguments after i and j ("pos, vel, radius, k, gamma, f"), which
    every walk takes after its own. ``columns(nx, ny, head, nxt, *args)`` goes through
    the columns of cells in blocks of two, the blocks in two passes (``prange``: the
    blocks of a pass touch no particle in common, so they run in parallel, while
    every particle's sum keeps one order). ``rows(rows, nx, ny, head, nxt, *args)``
    goes through the cells row by row from the floor, on one core, and returns how
    many pairs overlap. ``column`` is one column of ``columns``, for the benchmarks
    that time the passes. All are inlined into their kernels."""
    scope = {"njit": njit, "prange": prange, "pair": pair}
    exec(compile(_WALK.replace("ARGS", args), f"<pair walk of {pair.__name__}>", "exec"), scope)
    return scope["columns"], scope["by_rows"], scope["column"]


@njit(inline="always")
def _pair_force(i, j, pos, vel, radius, k, gamma, f):
    """The pair (i, j) of equal, frictionless particles: its force into ``f``; 1 when
    the two overlap."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    r2 = dx * dx + dy * dy
    reach = radius[i] + radius[j]
    if r2 >= reach * reach or r2 == 0.0:
        return 0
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
    return 1


_pair_forces_walk, _, _column_pairs_walk = pair_walk(_pair_force, "pos, vel, radius, k, gamma, f")


@njit(inline="always")
def _pair_forces(pos, vel, radius, k, gamma, nx, ny, head, nxt, f):
    """Add every pair's force into ``f``, from the cell list :func:`_link` built, column
    blocks in two passes (see :func:`pair_walk`)."""
    _pair_forces_walk(nx, ny, head, nxt, pos, vel, radius, k, gamma, f)


@njit(inline="always")
def _column_pairs(cx, rows, pos, vel, radius, k, gamma, nx, ny, head, nxt, f):
    """Column ``cx`` alone (the benchmarks time the passes with it)."""
    _column_pairs_walk(cx, rows, nx, ny, head, nxt, pos, vel, radius, k, gamma, f)
