"""Initial placement of discs in the box (positions in m, origin at the
bottom-left inner corner): a lattice or random placement of equal discs, and a
random placement of mixed sizes. Poured beds are in :mod:`pymunkbed.pouring`."""

from __future__ import annotations

import math

import numpy as np

# A hair of clearance so that no pair starts in contact (ξ = 0 at t = 0).
GAP = 1e-4
_EPS = 1e-9


def _lattice_sites(width: float, height: float, diameter: float, limit: int | None = None) -> np.ndarray:
    """Sites of the densest (hexagonal) lattice, bottom row first, left to right."""
    r = diameter / 2
    s = diameter * (1 + GAP)
    dy = s * math.sqrt(3) / 2
    sites = []
    j = 0
    while r + j * dy <= height - r + _EPS * diameter:
        offset = (s / 2) if j % 2 else 0.0
        n = int(math.floor((width - diameter - offset) / s + _EPS)) + 1
        if limit is not None:
            n = min(n, limit - len(sites))  # a row of a tiny-particle box can hold 1e8 sites
        y = r + j * dy
        sites.extend((r + offset + i * s, y) for i in range(max(n, 0)))
        if limit is not None and len(sites) >= limit:
            break
        j += 1
    return np.array(sites[:limit] if limit is not None else sites, dtype=float).reshape(-1, 2)


def lattice_capacity(width: float, height: float, diameter: float) -> int:
    """How many discs of ``diameter`` fit in the box on the densest lattice."""
    s = diameter * (1 + GAP)
    rows = int(math.floor((height - diameter) / (s * math.sqrt(3) / 2) + _EPS)) + 1
    per_even = int(math.floor((width - diameter) / s + _EPS)) + 1
    per_odd = max(int(math.floor((width - diameter - s / 2) / s + _EPS)) + 1, 0)
    return (rows + 1) // 2 * per_even + rows // 2 * per_odd if width >= diameter and height >= diameter else 0


def lattice_positions(count: int, width: float, height: float, diameter: float) -> np.ndarray:
    """``count`` sites of the hexagonal lattice, filled from the floor up."""
    sites = _lattice_sites(width, height, diameter, limit=count)
    if len(sites) < count:
        raise ValueError(f"only {len(sites)} particles fit on the lattice")
    return sites


def random_positions(
    count: int, width: float, height: float, diameter: float, seed: int, attempts: int = 20000
) -> np.ndarray:
    """Random sequential addition: seeded, non-overlapping, uniform in the box.
    Raises ValueError when the box jams before ``count`` discs are placed."""
    return random_positions_mixed(
        np.full(count, diameter / 2), width, height, seed, attempts, hint='use packing = "lattice"'
    )


def random_positions_mixed(
    radius: np.ndarray,
    width: float,
    height: float,
    seed: int,
    attempts: int = 20000,
    hint: str = 'use fewer, or packing = "poured"',
) -> np.ndarray:
    """Random sequential addition of discs of several sizes (``radius`` (N,), m),
    largest first, since small discs fill the gaps that large ones cannot; returned
    in the particles' own order. Raises ValueError when the box jams."""
    rng = np.random.default_rng(seed)
    radius = np.asarray(radius, dtype=float)
    order = np.argsort(-radius, kind="stable")
    placed = np.empty((len(radius), 2))
    n = 0
    for i in order:
        r = radius[i]
        for _ in range(attempts // 100 + 1):
            trial = rng.uniform((r, r), (width - r, height - r), size=(100, 2))
            if n:
                done = order[:n]
                d2 = ((trial[:, None, :] - placed[None, done, :]) ** 2).sum(-1)
                ok = np.flatnonzero((d2 >= ((r + radius[done]) * (1 + GAP)) ** 2).all(axis=1))
            else:
                ok = np.arange(1)
            if ok.size:
                placed[i] = trial[ok[0]]
                n += 1
                break
        else:
            raise ValueError(f"random packing jammed after {n} of {len(radius)} particles; {hint}")
    return placed
