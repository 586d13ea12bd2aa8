"""How a bed is drawn: discs to scale for small beds, the solids' area fraction on
a raster for large ones, whose pixels add up to the discs' area."""

from __future__ import annotations

import numpy as np
import pytest

from pymunkbed import plotting
from pymunkbed.plotting import plt


@pytest.mark.parametrize("n", [200, plotting.RASTER_FROM])
def test_a_large_bed_is_drawn_as_its_area_fraction(n):
    rng = np.random.default_rng(0)
    width, height = 2.0, 1.0
    radius = np.full(n, 0.0003)  # m: no pixel fills up (the image is clipped at 1)
    pos = np.column_stack([rng.uniform(0, width, n), rng.uniform(0, 0.5, n)])
    fig, ax = plt.subplots()
    try:
        plotting.draw_bed(ax, pos, radius, width, height)
        if n < plotting.RASTER_FROM:
            assert len(ax.collections) == 1 and not ax.images
            return
        (image,) = ax.images
        frac = image.get_array()
        pixel = (width / frac.shape[1]) * (height / frac.shape[0])
        assert frac.sum() * pixel == pytest.approx(n * np.pi * 0.0003**2, rel=1e-9)
        assert frac[frac.shape[0] * 3 // 4 :].max() == 0.0  # nothing above y = 0.5 m
        assert not ax.collections
    finally:
        plt.close(fig)
