"""Observables of a particle state, as pure numpy functions (SI units).

Heights are particle-centre heights above the floor (y = 0), in m.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def in_box(positions: np.ndarray, width: float, height: float) -> np.ndarray:
    """Mask of particles whose centre lies inside the box (NaN counts as outside)."""
    x, y = positions[:, 0], positions[:, 1]
    return (x >= 0) & (x <= width) & (y >= 0) & (y <= height)


def mean_height(positions: np.ndarray) -> float:
    """Mean centre height, m: the bed's centroid."""
    return float(positions[:, 1].mean())


def max_height(positions: np.ndarray) -> float:
    """Highest centre, m."""
    return float(positions[:, 1].max())


def kinetic_energy(mass: np.ndarray, velocities: np.ndarray) -> float:
    """Translational kinetic energy Σ ½ m v², J."""
    return float(0.5 * (mass * (velocities**2).sum(axis=1)).sum())


def contact_pairs(positions: np.ndarray, radius: np.ndarray, skin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) whose gap is below ``skin`` (m), from a k-d tree of the
    centres (scipy's): O(N log N) time and O(N + pairs) memory. (A sweep along x,
    as this was, held every pair within one reach in x: N² d/W of them, 373 GiB for
    2e7 discs in a 60 m box.)"""
    if len(radius) < 2:
        return np.empty(0, int), np.empty(0, int)
    reach = 2 * float(radius.max()) + skin
    # Neither balanced nor compact: the same pairs, the tree built in a quarter of the time.
    tree = cKDTree(positions, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(reach, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(positions[a] - positions[b], axis=1) - radius[a] - radius[b]
    keep = gap < skin
    a, b = a[keep], b[keep]
    return np.minimum(a, b), np.maximum(a, b)


def max_overlap(positions: np.ndarray, radius: np.ndarray, width: float, height: float, pairs=None) -> float:
    """Largest overlap ξ (m) of any particle–particle or particle–wall pair. ``pairs``
    (a, b): the overlapping pairs where known (an engine's own search), else found
    by :func:`contact_pairs`."""
    x, y = positions[:, 0], positions[:, 1]
    walls = np.concatenate([radius - x, x + radius - width, radius - y, y + radius - height])
    worst = max(0.0, float(np.nanmax(walls))) if len(walls) else 0.0
    a, b = contact_pairs(positions, radius) if pairs is None else pairs
    if len(a):
        xi = radius[a] + radius[b] - np.linalg.norm(positions[a] - positions[b], axis=1)
        worst = max(worst, float(xi.max()))
    return worst


def vertical_drag(drag, velocities: np.ndarray, positions: np.ndarray | None = None) -> float:
    """Total vertical drag on the particles, N (upward positive). Bed drag laws
    depend on the local voidage, so they need the ``positions`` too."""
    if drag is None:
        return 0.0
    k, target = drag.coefficients(positions, velocities)  # every drag law: F = K (u_t − v)
    return float((k * (target[:, 1] - velocities[:, 1])).sum())


def pressure_drop(
    drag, velocities: np.ndarray, width: float, thickness: float, positions: np.ndarray | None = None
) -> float:
    """ΔP = total vertical drag / (w·t), Pa: what a manometer across the bed reads."""
    return vertical_drag(drag, velocities, positions) / (width * thickness)


def species_heights(
    positions: np.ndarray, species: np.ndarray, count: int, width: float, height: float
) -> list[tuple[float, float, int]]:
    """Per species 0 … count−1: (mean centre height m, highest centre m, number in the box)."""
    inside = in_box(positions, width, height)
    out = []
    for s in range(count):
        mine = species == s
        y = positions[mine, 1]
        y = y[np.isfinite(y)]
        out.append(
            (
                float(y.mean()) if len(y) else float("nan"),
                float(y.max()) if len(y) else float("nan"),
                int(inside[mine].sum()),
            )
        )
    return out


def segregation_index(positions: np.ndarray, species: np.ndarray) -> float:
    """(h̄_A − h̄_B) / h̄: the mean centre height of the first species (A) less that of
    the last (B), over the whole bed's. 0 for a mixed bed; positive when A rides
    above B (for the scenario mixture.toml, small above large)."""
    y = positions[:, 1]
    return float((y[species == species.min()].mean() - y[species == species.max()].mean()) / y.mean())
