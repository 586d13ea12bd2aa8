"""Figures, drawn from results only (no engine objects). matplotlib, Agg."""

from __future__ import annotations

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402


#: Face and edge colours of species 0, 1, …: the first is the one-species bed's.
SPECIES_COLORS = (("#c9742c", "#5a2e0c"), ("#3b7dd8", "#163a6b"), ("#4caf50", "#1b5e20"), ("#9c27b0", "#4a148c"),
                  ("#9e9e9e", "#424242"))


def species_colors(species) -> tuple:
    """(face colours, edge colours) per particle, from each one's species index (N,)."""
    pick = np.asarray(species) % len(SPECIES_COLORS)
    return [SPECIES_COLORS[i][0] for i in pick], [SPECIES_COLORS[i][1] for i in pick]


def draw_bed(ax, positions, radius, width, height, title=None, species=None, names=None):
    """Particles as discs in the box, to scale (axes in m); coloured by ``species``
    (N,) when given, with a legend of ``names``."""
    face, edge = ("#c9742c", "#5a2e0c") if species is None else species_colors(species)
    ax.add_collection(
        EllipseCollection(
            2 * radius, 2 * radius, 0, units="xy", offsets=positions, offset_transform=ax.transData,
            facecolors=face, edgecolors=edge, linewidths=0.3,
        )
    )
    if species is not None and names:
        from matplotlib.patches import Patch

        handles = [Patch(facecolor=SPECIES_COLORS[i % len(SPECIES_COLORS)][0], label=name) for i, name in enumerate(names)]
        ax.legend(handles=handles, fontsize=5, loc="upper right", frameon=False)
    ax.plot([0, 0, width, width, 0], [height, 0, 0, height, height], color="k", lw=1)
    ax.set_xlim(-0.05 * width, 1.05 * width)
    ax.set_ylim(-0.02 * height, 1.02 * height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)


def snapshot_figure(summary: dict, scene, positions, path) -> None:
    """The final bed (``positions`` in m, a run's ``summary`` for the title), like
    one panel of the paper's Fig. 3."""
    s, sc = summary, scene
    fig, ax = plt.subplots(figsize=(2.4, 5.2))
    draw_bed(ax, positions, sc.radius, sc.width, sc.height,
             f"{s['fluid']}, v_f = {s['fluid_velocity']:g} m/s\nt = {s['t_reached']:g} s ({s['engine']})",
             sc.species, sc.species_names)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
