"""The cell list of the spring-dashpot engine: each particle's cell, the linked lists
of particles by cell (each from its highest particle number down, so that every
particle's sums keep one order whatever the threads), built on one core or in
shares, one per thread. Lengths in m."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .walls import _wall_force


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
    return (
        head,
        np.empty(n, np.int64),
        np.empty(n, np.int64),
        np.arange(n, dtype=np.int64),
        np.arange(n, dtype=np.int64),
    )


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
    head[: head[-1] * nx] = -1  # only the rows the last build filled hold particles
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
def _walls_and_cells(
    first, pos, vel, radius, k, gamma, width, height, cell, nx, ny, f, cells, lo, hi, crossed, head, nxt, number
):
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
            head[cy * nx + lo : cy * nx + hi] = -1
        a, b = bounds[0, t], bounds[0, t + 1]
        bounds[3, t], bounds[2, t] = _walls_and_cells(
            a,
            pos[a:b],
            vel[a:b],
            radius[a:b],
            k,
            gamma,
            width,
            height,
            cell,
            nx,
            ny,
            f[a:b],
            cells[a:b],
            lo,
            hi,
            crossed[a:b],
            head,
            nxt,
            number,
        )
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
