"""Where spring-dashpot's pair passes lose time on 2 threads.

    .venv/bin/python benchmarks/bench_pair_threads.py [--n 10000] [--velocity 0] [--rounds 12] [--sorted]

The pair passes alone (no update, no link), repeated on one fixed bed: the
benchmark bed of ``bench_spring_dashpot.py`` (the paper's bed widened to N,
after it settles). Four ways to run the same pairs, alternated in one process:

- ``one core``: every block, serially;
- ``own copies, one region``: each thread its half of the blocks, on its own
  copy of every array, in one parallel region for all repeats: what an even
  split could reach;
- ``shared, one region``: the same halves on the engine's shared arrays (at
  the seam the two threads race: timing only);
- ``shared, even then odd``: the engine's scheme, one region per pass.

The differences are the cost of sharing the arrays between the cores and of
the second region. The bed's particles are stored as the lattice was built, row
by row, or with ``--sorted`` column by column, as the engine stores them on more
than one thread. Times are µs per repeat (both passes): best and median.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np
from bench_spring_dashpot import engines
from numba import njit, prange

from pymunkbed.engines.spring_dashpot import cell_work, contact_forces
from pymunkbed.engines.spring_dashpot.pairs import _column_pairs


@njit(inline="always")
def _share(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, part, parts):
    """Both passes over share ``part`` of ``parts`` of each pass's blocks."""
    rows = head[-1]
    blocks = (nx + 1) // 2
    for parity in range(2):
        count = (blocks + 1 - parity) // 2
        for b in range(count * part // parts, count * (part + 1) // parts):
            block = 2 * b + parity
            for cx in range(2 * block, min(2 * block + 2, nx)):
                _column_pairs(cx, rows, pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


@njit
def one_core(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, repeats):
    for _ in range(repeats):
        _share(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, 0, 1)


@njit(parallel=True)
def own_copies(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, repeats):
    for t in prange(2):
        for _ in range(repeats):
            _share(pos[t], vel[t], radius[t], k, gamma, nx, ny, head[t], nxt[t], f[t], t, 2)


@njit(parallel=True)
def shared_one_region(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, repeats):
    for t in prange(2):
        for _ in range(repeats):
            _share(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, t, 2)


@njit(parallel=True)
def shared_even_then_odd(pos, vel, radius, k, gamma, nx, ny, head, nxt, f, repeats):
    rows = head[-1]
    blocks = (nx + 1) // 2
    for _ in range(repeats):
        for parity in range(2):
            for b in prange((blocks + 1 - parity) // 2):  # the engine's split: static, one share a thread
                block = 2 * b + parity
                for cx in range(2 * block, min(2 * block + 2, nx)):
                    _column_pairs(cx, rows, pos, vel, radius, k, gamma, nx, ny, head, nxt, f)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--velocity", type=float, default=0.0, help="v_f, m/s: 0 packed, 60 lifting")
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--sorted", action="store_true", help="store the particles column of cells by column")
    args = ap.parse_args()
    if numba.config.NUMBA_NUM_THREADS < 2:
        raise SystemExit("needs 2 cores")
    eng = engines(args.n, args.velocity, "semi-implicit-euler", [1])[0][1]
    pos, vel, radius = eng.positions(), eng.velocities(), eng._radius
    if args.sorted:
        order = np.lexsort((pos[:, 1] // eng._cell, pos[:, 0] // eng._cell))
        pos, vel, radius = pos[order], vel[order], radius[order]
    work = cell_work(eng._nx, eng._ny, len(pos))
    f = np.zeros_like(pos)
    s = eng.scene
    contact_forces(pos, vel, radius, eng._k, eng._gamma, s.width, s.height, eng._cell, eng._nx, eng._ny, *work, f)
    head, nxt = work[:2]
    shared = (pos, vel, radius, eng._k, eng._gamma, eng._nx, eng._ny, head, nxt, f)
    two = lambda a: np.stack([a, a.copy()])  # noqa: E731
    copies = (two(pos), two(vel), two(radius), eng._k, eng._gamma, eng._nx, eng._ny, two(head), two(nxt), two(f))
    numba.set_num_threads(2)
    numba.set_parallel_chunksize(0)
    repeats = max(10, 3_000_000 // args.n)
    cases = {
        "one core": (one_core, shared),
        "own copies, one region": (own_copies, copies),
        "shared, one region": (shared_one_region, shared),
        "shared, even then odd": (shared_even_then_odd, shared),
    }
    for kernel, a in cases.values():
        kernel(*a, 2)  # compile
    times = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, (kernel, a) in cases.items():
            t0 = time.perf_counter()
            kernel(*a, repeats)
            times[name].append((time.perf_counter() - t0) / repeats * 1e6)
    print(
        f"N = {args.n}, v_f = {args.velocity:g} m/s, {'sorted by column' if args.sorted else 'row by row'}: "
        "both pair passes, us per repeat"
    )
    for name, t in times.items():
        print(f"  {name:24s} best {min(t):8.1f}   median {statistics.median(t):8.1f}")


if __name__ == "__main__":
    main()
