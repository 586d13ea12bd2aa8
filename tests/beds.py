"""Beds the tests build by hand (SI units)."""

import math

import numpy as np


def hex_bed(columns: int, rows: int, d: float) -> np.ndarray:
    """A densest-packed bed of discs of diameter ``d`` (m), rows alternately of
    ``columns`` and ``columns`` − 1 discs, centred, so that its two walls see the
    same bed: the centres (N, 2), m, from the floor up."""
    s = math.sqrt(3) / 2 * d
    out = []
    for r in range(rows):
        k, x0 = (columns, d / 2) if r % 2 == 0 else (columns - 1, d)
        out += [[x0 + i * d, d / 2 + r * s] for i in range(k)]
    return np.array(out)
