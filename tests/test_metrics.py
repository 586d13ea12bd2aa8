"""The per-sample observables of pymunkbed.metrics against brute force, and the
contact search's memory growing with N, not N²."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from pymunkbed import metrics


def brute_pairs(pos, radius, skin):
    i, j = np.triu_indices(len(radius), 1)
    gap = np.linalg.norm(pos[i] - pos[j], axis=1) - radius[i] - radius[j]
    keep = gap < skin
    return set(zip(i[keep].tolist(), j[keep].tolist()))


@pytest.mark.parametrize("skin", [0.0, 0.002])
def test_contact_pairs_are_the_brute_force_pairs(skin):
    rng = np.random.default_rng(7)
    n = 400
    radius = rng.uniform(0.002, 0.006, n)
    pos = rng.uniform(0, 0.15, (n, 2))
    a, b = metrics.contact_pairs(pos, radius, skin)
    assert np.all(a < b)
    found = set(zip(a.tolist(), b.tolist()))
    assert len(found) == len(a)  # each pair once
    assert found == brute_pairs(pos, radius, skin) and len(found) > 50


def test_max_overlap_is_the_deepest_pair_or_wall():
    radius = np.array([0.01, 0.01, 0.02, 0.01])
    # Pairs 0–1 overlap by 3 mm, 2 sits 1 mm into the floor, 3 is alone.
    pos = np.array([[0.05, 0.05], [0.067, 0.05], [0.2, 0.019], [0.3, 0.2]])
    assert metrics.max_overlap(pos, radius, 0.5, 0.5) == pytest.approx(0.003, rel=1e-9)
    pos[2, 1] = 0.015  # now 5 mm into the floor
    assert metrics.max_overlap(pos, radius, 0.5, 0.5) == pytest.approx(0.005, rel=1e-9)
    assert metrics.max_overlap(pos[3:], radius[3:], 0.5, 0.5) == 0.0


def test_the_contact_search_holds_neighbours_not_a_strip_of_the_box():
    """A tall column 10 discs wide, 20,000 discs: a sweep along x held every pair
    within one reach in x, N² d/W ≈ 8e7 of them (over 2 GB of indices); the tree's
    search holds about 3 pairs a disc."""
    d, per_row, rows = 0.01, 10, 2000
    x, y = np.meshgrid((np.arange(per_row) + 0.5) * d, (np.arange(rows) + 0.5) * d)
    pos = np.column_stack([x.ravel(), y.ravel()])
    radius = np.full(len(pos), 0.5 * d * 1.001)  # each touches its 4 lattice neighbours
    tracemalloc.start()
    try:
        a, _ = metrics.contact_pairs(pos, radius)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert len(a) == rows * (per_row - 1) + per_row * (rows - 1)
    assert peak < 60e6  # bytes: the positions are 0.3 MB, the pairs under 1 MB
