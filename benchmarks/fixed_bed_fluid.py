"""The coupled fluid through a fixed bed: the grid's ΔP against Ergun at the bed's voidage,
in a column one cell wide (no flow round the bed) and in the bubbling box, whose lattice
leaves gaps at the walls that the grid's wall nodes turn into channels.

    python benchmarks/fixed_bed_fluid.py
"""

from __future__ import annotations

import math

import numpy as np

from pymunkbed import load_scenario
from pymunkbed.fluid_grid import DarcyFluid, Inlet
from pymunkbed.scene import build_scene


def ergun(eps, u, length, rho, mu, d):
    """Ergun's ΔP (Pa) over ``length`` m of a fixed bed at superficial ``u`` m/s."""
    return length * (150 * (1 - eps) ** 2 * mu * u / (eps**3 * d**2) + 1.75 * (1 - eps) * rho * u**2 / (eps**3 * d))


def main() -> None:
    scene = build_scene(load_scenario("bubbling"))
    fl, pos = scene.drag, scene.positions
    d = 2 * float(scene.radius[0])
    for u in (0.1, 0.3, 0.9):
        f = DarcyFluid("gidaspow", fl.density, fl.viscosity, 2 * scene.radius, Inlet("uniform", u), fl.box, fl.cell)
        dp = f.pressure_drop(f.solve(f.deposit(pos, np.zeros_like(pos))))
        rows = np.unique(np.round(pos[:, 1], 12))
        height = len(rows) * (rows[1] - rows[0]) + d * (1 - math.sqrt(3) / 2)
        eps = 1 - 2 / 3 * len(pos) * math.pi * d * d / 4 / (fl.box[0] * height)
        ref = ergun(eps, u, height, fl.density, fl.viscosity, d)
        print(
            f"bubbling box, packed lattice, U = {u:g} m/s: dP_grid {dp:.4g} Pa, Ergun at eps = {eps:.4f} "
            f"{ref:.4g} Pa: {dp / ref:.3f}"
        )


if __name__ == "__main__":
    main()
