"""Where a 2-thread spring-dashpot step goes: each parallel region, timed on each thread.

    python benchmarks/trace_threads.py [--n 10000] [--velocity 0] [--steps 2000]

The engine's step on 2 threads (semi-implicit Euler, the bench bed of
``bench_spring_dashpot.py``: v_f = 0 packed, 60 m/s lifting), with a monotonic clock
read (``clock_gettime`` through cffi) where each region starts and ends. The first
region, the walls, cells and link of each thread's share, is the engine's own
:func:`_cells_in_shares`, timed as a whole (with the crossed rows' serial link). The
even and the odd pair pass and the update run over explicit halves, numba's static
split of the engine's loops, so that each thread's part can be timed too. Prints,
per region, the median over the steps of its wall time, and for those three each
thread's busy time, each thread's start after the region began, and the first
thread's wait for the region's end.

(An earlier copy of the first region, written out here to time each thread's share,
hung in the lifting bed after about 2500 steps, while the engine ran 20,300 steps of
the same bed; calling the engine's own function, it does not.)
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import cffi
import numba
import numpy as np
from numba import njit, prange

sys.path.insert(0, str(Path(__file__).parent))
from bench_spring_dashpot import engines  # noqa: E402

from pymunkbed.engines import spring_dashpot as sd  # noqa: E402

ffi = cffi.FFI()
ffi.cdef("int clock_gettime(int clk_id, long *tp);")
_clock = ffi.dlopen(None).clock_gettime


@njit(inline="always")
def _now(buf):
    _clock(np.int32(1), ffi.from_buffer(buf))  # CLOCK_MONOTONIC, ns
    return buf[0] * 1000000000 + buf[1]


@njit(inline="always")
def _update(pos, vel, fc, f0, drag, uf, kick, dt, width, height):
    out = 0
    for i in range(pos.shape[0]):
        for a in range(2):
            force = fc[i, a] + f0[i, a]
            vel[i, a] += (uf[i, a] - vel[i, a] + force / drag[i]) * kick[i]
            pos[i, a] += vel[i, a] * dt
        out += sd._outside(i, pos, width, height)
    return out


@njit(parallel=True)
def _traced_steps(
    pos,
    vel,
    fc,
    dt,
    radius,
    f0,
    drag,
    uf,
    kick,
    k,
    gamma,
    width,
    height,
    cell,
    nx,
    ny,
    head,
    nxt,
    cells,
    number,
    shares,
    halves,
    rows,
    T,
    M,
    bufs,
):
    """T[step, region, thread, start/end] (regions 1-3) and M[step, mark] in ns.
    Returns the steps traced: it stops, as the engine does, once a particle is outside
    the box."""
    for r in range(T.shape[0]):
        out = 0
        M[r, 0] = _now(bufs[2])
        sd._cells_in_shares(
            pos, vel, radius, k, gamma, width, height, cell, nx, ny, head, nxt, cells, number, fc, shares
        )
        M[r, 2] = _now(bufs[2])
        for parity in range(2):  # regions 1 and 2: the even and the odd pass
            for t in prange(2):
                T[r, 1 + parity, t, 0] = _now(bufs[t])
                for block2 in range(halves[parity, t], halves[parity, t + 1]):
                    block = 2 * block2 + parity
                    for cx in range(2 * block, min(2 * block + 2, nx)):
                        sd._column_pairs(cx, head[-1], pos, vel, radius, k, gamma, nx, ny, head, nxt, fc)
                T[r, 1 + parity, t, 1] = _now(bufs[t])
            M[r, 3 + parity] = _now(bufs[2])
        for t in prange(2):  # region 3: the update
            T[r, 3, t, 0] = _now(bufs[t])
            a, b = rows[t], rows[t + 1]
            out += _update(pos[a:b], vel[a:b], fc[a:b], f0[a:b], drag[a:b], uf[a:b], kick[a:b], dt, width, height)
            T[r, 3, t, 1] = _now(bufs[t])
        M[r, 5] = _now(bufs[2])
        if out > 0:
            return r + 1
    return T.shape[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--velocity", type=float, default=0.0, help="v_f, m/s: 0 packed, 60 lifting")
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    if numba.config.NUMBA_NUM_THREADS < 2:
        raise SystemExit("needs 2 cores")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        e = engines(args.n, args.velocity, "semi-implicit-euler", [2])[0][2]
    e.advance(600)  # sorted by cell, its shares set
    s, n = e.scene, args.n
    numba.set_num_threads(2)
    numba.set_parallel_chunksize(0)
    blocks = (e._nx + 1) // 2
    halves = np.array([(0, (b + 1) // 2, b) for b in ((blocks + 1) // 2, blocks // 2)], np.int64)
    rows = np.array([0, n // 2, n], np.int64)  # numba's static split of a prange over the rows
    T, M, bufs = (
        np.zeros((args.steps, 4, 2, 2), np.int64),
        np.zeros((args.steps, 6), np.int64),
        np.zeros((3, 2), np.int64),
    )

    def call():
        return _traced_steps(
            e._pos,
            e._vel,
            e._fc,
            e.dt,
            e._radius,
            e._f0,
            e._drag,
            e._uf,
            e._kick,
            e._k,
            e._gamma,
            s.width,
            s.height,
            e._cell,
            e._nx,
            e._ny,
            e._cells[0],
            e._cells[1],
            e._cells[2],
            e._cells[4],
            e._shares,
            halves,
            rows,
            T,
            M,
            bufs,
        )

    call()  # compile
    steps = call()
    T, M = T[:steps], M[:steps]
    us = lambda a: np.median(a) / 1e3  # noqa: E731
    print(
        f"N = {n}, v_f = {args.velocity:g} m/s, 2 threads, {steps} steps: {us(np.diff(M[:, 0])):.1f} us a step (median)"
    )
    print(f"{'walls, cells, link':20} wall {us(M[:, 2] - M[:, 0]):5.1f} us (with the crossed rows)")
    names = ("", "even pass", "odd pass", "update")
    for k, (m0, m1) in ((1, (2, 3)), (2, (3, 4)), (3, (4, 5))):
        busy = T[:, k, :, 1] - T[:, k, :, 0]
        lag = T[:, k, :, 0] - M[:, m0, None]
        wait = M[:, m1, None] - T[:, k, :, 1]
        print(
            f"{names[k]:20} wall {us(M[:, m1] - M[:, m0]):5.1f} | busy {us(busy[:, 0]):5.1f} {us(busy[:, 1]):5.1f}"
            f" | start after {us(lag[:, 0]):4.1f} {us(lag[:, 1]):4.1f} | end to return {us(wait[:, 0]):4.1f}"
            f" {us(wait[:, 1]):4.1f} us"
        )


if __name__ == "__main__":
    main()
