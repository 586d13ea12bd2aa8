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


def draw_bed(ax, positions, radius, width, height, title=None, species=None, names=None, top=None):
    """Particles as discs in the box, to scale (axes in m); coloured by ``species``
    (N,) when given, with a legend of ``names``. From :data:`RASTER_FROM`
    particles, the solids' area fraction on a raster instead (see
    :func:`draw_area_fraction`). ``top`` (m, see :func:`view_top`) shows the box
    only up to there. Returns the bed's artist, for :func:`move_bed`."""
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
        ax.legend(handles=handles, fontsize=5, loc="best", frameon=False)  # where the discs leave room
    ax.plot([0, 0, width, width, 0], [height, 0, 0, height, height], color="k", lw=1)
    ax.set_xlim(-0.05 * width, 1.05 * width)
    show_up_to(ax, height, top)
    ax.set_frame_on(False)  # the box is drawn; a cropped view's top edge would read as its roof
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=8)
    return bed


#: A bed whose top is above this fraction of the box is drawn in the whole box.
WHOLE_BOX_FROM = 0.7


def bed_top(positions, radius) -> float:
    """The highest particle's top (m), over the finite positions; 0 for none."""
    y = np.asarray(positions)[:, 1] + np.asarray(radius)
    y = y[np.isfinite(y)]
    return float(y.max()) if y.size else 0.0


def view_top(top: float, height: float, diameter: float, width: float = 0.0) -> float | None:
    """How much of the box (m from the floor) a figure of a bed reaching ``top`` (m)
    shows: a quarter more than the bed, and at least four diameters more, so that the
    bed fills the frame, and at least half the box's ``width`` (m), so that a shallow
    bed in a wide box is not a strip; None (the whole box) where that is most of the
    box anyway."""
    shown = max(1.25 * top, top + 4 * diameter, 0.5 * width)
    return None if shown >= WHOLE_BOX_FROM * height else shown


def show_up_to(ax, height, top) -> None:
    """``ax`` shows a box ``height`` (m) tall from its floor up to ``top`` (m; None: all of it)."""
    shown = height if top is None else top
    ax.set_ylim(-0.02 * shown, shown + 0.02 * height)


def box_inset(ax, width, height, top, size=0.35, gap=0.1):
    """The whole box left of ``ax`` (its right side may hold a colorbar), to scale,
    with the part ``ax`` shows (up to ``top``, m) shaded: a cropped bed's frame of
    reference; ``size`` and ``gap`` (from ``ax``'s left edge) in fractions of ``ax``."""
    inset = ax.inset_axes([-gap - size, 0.0, size, size])
    inset.plot([0, 0, width, width, 0], [height, 0, 0, height, height], color="k", lw=0.8)
    inset.fill_between([0, width], 0, top, color="#c9742c", alpha=0.35, lw=0)
    inset.set_xlim(-0.05 * width, 1.05 * width)
    inset.set_ylim(-0.02 * height, 1.02 * height)
    inset.set_aspect("equal", anchor="SE")
    inset.axis("off")
    inset.set_title(f"the box,\n{height:.3g} m", fontsize=6)
    return inset


def legend_beside(ax, **kw):
    """The legend right of the axes, off the data (save with ``bbox_inches="tight"``)."""
    kw.setdefault("fontsize", 7)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)


#: Where :func:`label_points` tries a label, in points from its marker: right, left, above, below.
_LABEL_OFFSETS = (
    (6, 3, "left"),
    (6, -11, "left"),
    (-6, 3, "right"),
    (-6, -11, "right"),
    (0, 8, "center"),
    (0, -16, "center"),
)


def label_points(ax, xs, ys, labels, fontsize=8) -> None:
    """Each point's label beside it, at the first place inside the axes that overlaps
    no label put before it nor another point's marker (else where it overlaps fewest):
    greedy, so that a cluster of settings stays readable. Call once the axes' limits and the
    figure's layout are final."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    centres = ax.transData.transform(np.column_stack([xs, ys]))
    pad = 5.0 * fig.dpi / 72  # a marker's half-width, px
    markers = [(cx - pad, cy - pad, cx + pad, cy + pad) for cx, cy in centres]
    placed: list[tuple] = []
    frame = ax.get_window_extent(renderer)

    def hits(box, own) -> int:
        x0, y0, x1, y1 = box
        others = placed + [m for i, m in enumerate(markers) if i != own]
        outside = x0 < frame.x0 or x1 > frame.x1 or y0 < frame.y0 or y1 > frame.y1
        return sum(x0 < b[2] and b[0] < x1 and y0 < b[3] and b[1] < y1 for b in others) + 10 * outside

    for i, (x, y, label) in enumerate(zip(xs, ys, labels)):
        best = None
        for dx, dy, ha in _LABEL_OFFSETS:
            text = ax.annotate(label, (x, y), xytext=(dx, dy), textcoords="offset points", ha=ha, fontsize=fontsize)
            e = text.get_window_extent(renderer)
            box = (e.x0, e.y0, e.x1, e.y1)
            n = hits(box, i)
            if best is None or n < best[0]:
                if best is not None:
                    best[1].remove()
                best = (n, text, box)
            else:
                text.remove()
            if n == 0:
                break
        placed.append(best[2])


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
    top = view_top(bed_top(positions, sc.radius), sc.height, 2 * float(np.max(sc.radius)), sc.width)
    fig, ax = plt.subplots(figsize=bed_figsize(sc.width, sc.height, top, model.figure_width))
    draw_bed(
        ax,
        positions,
        sc.radius,
        sc.width,
        sc.height,
        f"{s['fluid']}, v_f = {s['fluid_velocity']:g} m/s\nt = {s['t_reached']:g} s ({s['engine']})",
        sc.species,
        sc.species_names,
        top=top,
    )
    model.draw(fig, ax, positions, velocities, sim)
    if top is not None:
        box_inset(ax, sc.width, sc.height, top)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def bed_figsize(width, height, top, extra=0.0, tall=5.2) -> tuple[float, float]:
    """(width, height) in inches of a figure of one bed: ``tall`` inches high (at
    110 dpi, over 480 px even once trimmed), as wide as the shown part of the box
    (up to ``top``, m; None: all of it) needs at that scale, plus ``extra``
    (a fluid model's colorbar) and the box beside it where cropped."""
    shown = height if top is None else top
    bed = min(8.0, max(1.2, (tall - 1.0) * width / shown))
    return (bed + 0.9 + extra + (0.0 if top is None else 1.2), tall)
