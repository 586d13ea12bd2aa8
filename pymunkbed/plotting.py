"""Figures, drawn from results only (no engine objects). matplotlib, Agg."""

from __future__ import annotations

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
from matplotlib.image import AxesImage  # noqa: E402

#: Face and edge colours of species 0, 1, …: the first is the one-species bed's.
SPECIES_COLORS = (
    ("#c9742c", "#5a2e0c"),
    ("#3b7dd8", "#163a6b"),
    ("#4caf50", "#1b5e20"),
    ("#9c27b0", "#4a148c"),
    ("#9e9e9e", "#424242"),
)


def species_colors(species) -> tuple:
    """(face colours, edge colours) per particle, from each one's species index (N,)."""
    pick = np.asarray(species) % len(SPECIES_COLORS)
    return [SPECIES_COLORS[i][0] for i in pick], [SPECIES_COLORS[i][1] for i in pick]


#: From this many particles a bed is drawn as its area fraction on a raster, not as
#: discs: a million discs as patches took matplotlib minutes and gigabytes, and at
#: a figure's resolution a disc of a wide bed is under a pixel anyway.
RASTER_FROM = 50_000


def draw_bed(ax, positions, radius, width, height, title=None, species=None, names=None):
    """Particles as discs in the box, to scale (axes in m); coloured by ``species``
    (N,) when given, with a legend of ``names``. From :data:`RASTER_FROM`
    particles, the solids' area fraction on a raster instead (see
    :func:`draw_area_fraction`). Returns the bed's artist, for :func:`move_bed`."""
    if len(radius) >= RASTER_FROM:
        bed = draw_area_fraction(ax, positions, radius, width, height)
        names = None  # one density, not a colour per species
    else:
        face, edge = ("#c9742c", "#5a2e0c") if species is None else species_colors(species)
        bed = ax.add_collection(
            EllipseCollection(
                2 * radius,
                2 * radius,
                0,
                units="xy",
                offsets=positions,
                offset_transform=ax.transData,
                facecolors=face,
                edgecolors=edge,
                linewidths=0.3,
            )
        )
    if species is not None and names:
        from matplotlib.patches import Patch

        handles = [
            Patch(facecolor=SPECIES_COLORS[i % len(SPECIES_COLORS)][0], label=name) for i, name in enumerate(names)
        ]
        ax.legend(handles=handles, fontsize=5, loc="upper right", frameon=False)
    ax.plot([0, 0, width, width, 0], [height, 0, 0, height, height], color="k", lw=1)
    ax.set_xlim(-0.05 * width, 1.05 * width)
    ax.set_ylim(-0.02 * height, 1.02 * height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)
    return bed


def area_fraction(positions, radius, width, height, pixels: int = 400) -> np.ndarray:
    """The solids' area fraction (rows from the floor up), in square pixels about
    ``pixels`` across the box's longer side: each disc's area put into the pixel of
    its centre, over the pixel's area, at most 1. Memory and time O(N + pixels²);
    particles outside the box or not finite are left out."""
    side = max(width, height) / pixels
    nx, ny = max(1, round(width / side)), max(1, round(height / side))
    ok = np.isfinite(positions).all(axis=1)
    frac, _, _ = np.histogram2d(
        positions[ok, 1],
        positions[ok, 0],
        bins=(ny, nx),
        range=((0.0, height), (0.0, width)),
        weights=np.pi * radius[ok] ** 2,
    )
    return np.minimum(frac / ((width / nx) * (height / ny)), 1.0)


def move_bed(bed, positions, radius, width, height) -> None:
    """Move the ``bed`` :func:`draw_bed` drew to ``positions`` (m): its discs, or its
    area-fraction raster."""
    if isinstance(bed, AxesImage):
        bed.set_data(area_fraction(positions, radius, width, height))
    else:
        bed.set_offsets(positions)


def draw_area_fraction(ax, positions, radius, width, height):
    """The solids' area fraction (:func:`area_fraction`) as an image of the box."""
    return ax.imshow(
        area_fraction(positions, radius, width, height),
        origin="lower",
        extent=(0.0, width, 0.0, height),
        cmap="Oranges",
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )


#: The voidage colour scale: from about a dense bed's ε to empty fluid.
VOIDAGE_RANGE = (0.35, 1.0)
VOIDAGE_CMAP = "bone"  # grey-blue: dark where dense, white where empty
VOIDAGE_LABEL = "voidage ε"


def draw_voidage(ax, x, y, eps):
    """The voidage ``eps`` on the nodes (ny+1, nx+1) at ``x`` (nx+1,) and ``y``
    (ny+1,) in m, behind the particles; returns the mesh (``set_array`` updates it)."""
    # Gouraud: interpolated between the nodes, as the deposit is, and exactly over the box.
    return ax.pcolormesh(
        x, y, eps, shading="gouraud", cmap=VOIDAGE_CMAP, vmin=VOIDAGE_RANGE[0], vmax=VOIDAGE_RANGE[1], zorder=0.5
    )


def voidage_colorbar(fig, mesh, ax):
    """A small colorbar for ``mesh`` beside ``ax``."""
    bar = fig.colorbar(mesh, ax=ax, shrink=0.35, aspect=15, pad=0.04)
    bar.set_label(VOIDAGE_LABEL, fontsize=7)
    bar.ax.tick_params(labelsize=6)
    return bar


def draw_fluid(fig, ax, fluid, f, every: int = 2) -> None:
    """A coupled fluid's fields ``f`` (its :class:`~pymunkbed.fluid_grid.Fields` at a
    state): the voidage behind the particles, with a colorbar, and the interstitial
    fluid velocity as arrows on every ``every``-th node over them."""
    voidage_colorbar(fig, draw_voidage(ax, fluid.x, fluid.y, f.eps), ax)
    sub = (slice(None, None, every), slice(None, None, every))
    ux, uy = f.u[sub][..., 0], f.u[sub][..., 1]
    speed = np.hypot(ux, uy)
    speed = speed[np.isfinite(speed)]
    # Scaled to the 90th percentile, not the fastest: a few fast nodes at the splashing
    # surface would shrink every other arrow to a dot.
    typical = float(np.percentile(speed, 90)) if speed.size else 0.0
    if not typical > 0:
        return
    spacing = every * min(fluid.dx, fluid.dy)  # a typical arrow spans about one spacing
    q = ax.quiver(
        fluid.x[::every],
        fluid.y[::every],
        ux,
        uy,
        angles="xy",
        scale_units="xy",
        scale=typical / spacing,
        color="#0b3d91",
        width=0.005,
        zorder=3,
    )
    key = float(f"{typical:.1g}")
    ax.quiverkey(q, 1.25, 0.1, key, f"u_f\n{key:g} m/s", labelpos="S", fontproperties={"size": 6})


def snapshot_figure(summary: dict, scene, positions, path, velocities=None, sim=None) -> None:
    """The final bed (``positions`` in m, a run's ``summary`` for the title), like
    one panel of the paper's Fig. 3, with the scene's fluid model drawn behind it
    where it draws itself (a coupled fluid's voidage and velocity; ``velocities`` in
    m/s, none: the particles taken at rest; ``sim``: the run, whose state the fluid
    is drawn in)."""
    s, sc = summary, scene
    model = sc.fluid_model
    fig, ax = plt.subplots(figsize=(2.4 + model.figure_width, 5.2))
    draw_bed(
        ax,
        positions,
        sc.radius,
        sc.width,
        sc.height,
        f"{s['fluid']}, v_f = {s['fluid_velocity']:g} m/s\nt = {s['t_reached']:g} s ({s['engine']})",
        sc.species,
        sc.species_names,
    )
    model.draw(fig, ax, positions, velocities, sim)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
