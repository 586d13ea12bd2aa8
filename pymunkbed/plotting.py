"""Figures, drawn from results only (no engine objects). matplotlib, Agg."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402


def draw_bed(ax, positions, radius, width, height, title=None):
    """Particles as discs in the box, to scale (axes in m)."""
    ax.add_collection(
        EllipseCollection(
            2 * radius, 2 * radius, 0, units="xy", offsets=positions, offset_transform=ax.transData,
            facecolors="#c9742c", edgecolors="#5a2e0c", linewidths=0.3,
        )
    )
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
             f"{s['fluid']}, v_f = {s['fluid_velocity']:g} m/s\nt = {s['t_reached']:g} s ({s['engine']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
