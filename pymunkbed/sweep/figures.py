"""Figures of a sweep, drawn from its results only (sweep.json data and the
final positions saved per point). matplotlib, Agg.

- ``bed_height.png``: mean and maximum bed height against velocity (the paper's Figs. 4, 6)
- ``snapshots.png``: the final bed at every grid velocity (the paper's Figs. 3, 5)
- ``pressure_drop.png``: ΔP against velocity with the bed-weight plateau, the fixed-bed
  fit and the pressure-drop u_mf where they meet
- ``fluids.png``: several fluids' bed-height curves on one axis, titled with
  :func:`~pymunkbed.sweep.text.comparison_text`
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from ..plotting import SPECIES_COLORS, bed_top, box_inset, draw_bed, legend_beside, plt, view_top
from ..results import replacing
from ..scene import build_scene
from .text import comparison_text

_COLORS = {"liquid": "#1f5fa8", "gas": "#c23b22"}


def write_figures(results: dict, out: str | Path) -> list[Path]:
    """Every figure for ``results`` (fluid → :class:`~pymunkbed.sweep.SweepResult`);
    returns the paths written."""
    paths = []
    for res in results.values():
        paths.append(bed_height_figure(res, res.folder / "bed_height.png"))
        paths.append(snapshots_figure(res, res.folder / "snapshots.png"))
        paths.append(pressure_drop_figure(res, res.folder / "pressure_drop.png"))
    if len(results) > 1:
        paths.append(fluids_figure(results, Path(out) / "fluids.png"))
    return paths


def _xy(points, key):
    pts = [p for p in points if p[key] is not None and math.isfinite(p[key])]
    return np.array([p["fluid_velocity"] for p in pts]), np.array([p[key] for p in pts])


def _save(fig, path) -> Path:
    """The figure at ``path``, whole (its legends beside the axes included): drawn
    beside it and renamed into place, so that a reader, or another sweep drawing the
    same figure, never meets half a PNG."""
    fig.tight_layout()
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return Path(path)


def _velocity_axis(ax, v) -> None:
    """Label the velocity axis; log scales when the grid spans two decades or more
    (sub-m/s laboratory grids), where a linear axis hides the low velocities."""
    ax.set_xlabel("fluid velocity v_f (m/s)")
    pos = v[v > 0] if len(v) else v
    if len(pos) >= 2 and pos.max() / pos.min() >= 100:
        ax.set_xscale("log")


def _vline(ax, x, lo, hi, label, marker, drawn: list, **kw):
    """A vertical reference line if x lies in [lo, hi], with ``marker`` on the axes'
    top edge, raised a step above any drawn at nearly the same x (the ``drawn``
    ones' axes fractions), so that lines that coincide at this scale are still told
    apart; otherwise its label, for a note."""
    if x is None or not math.isfinite(x):
        return None
    if not lo <= x <= hi:
        return label
    ax.axvline(x, **kw)
    at = _fraction(ax, x, lo, hi)
    level = sum(1 for a in drawn if at is not None and a is not None and abs(a - at) < 0.03)
    drawn.append(at)
    style = dict(marker=marker, color=kw.get("color"), ms=6, mec="k", mew=0.4)
    ax.plot([x], [1.0 + 0.05 * level], ls="none", clip_on=False, transform=ax.get_xaxis_transform(), **style)
    ax.plot([], [], label=label, **kw, **{k: v for k, v in style.items() if k != "color"})  # the legend's entry
    return None


def _fraction(ax, x, lo, hi) -> float | None:
    """Where ``x`` is across the velocity axis (0 to 1), on its scale."""
    if ax.get_xscale() == "log":
        if x <= 0 or lo <= 0 or hi <= lo:
            return None
        return math.log(x / lo) / math.log(hi / lo)
    return (x - lo) / (hi - lo) if hi > lo else 0.0


def _window(points) -> str:
    """What each point's numbers are averaged over, for a legend: the last fifth of the
    run, or, where runs stopped once steady, the steady window."""
    if any(p.get("stopped") == "steady" for p in points):
        return "steady window" if all(p.get("stopped") == "steady" for p in points) else "steady window or last fifth"
    return "last fifth"


def bed_height_figure(res, path) -> Path:
    r = res.report
    sc = res.scenario
    fig, ax = plt.subplots(figsize=(9.6, 4.2))
    v, mean = _xy(res.points, "mean_height")
    _, top = _xy(res.points, "max_height")
    window = _window(res.points)
    ax.plot(v, mean, "o-", color="#1f5fa8", ms=4, label=f"average bed height (mean centre, {window})")
    ax.plot(v, top, "s--", color="#c9742c", ms=4, label=f"maximum bed height (highest centre, {window})")
    for i, (name, sp) in enumerate((r.get("species") or {}).items()):
        pts = [p for p in res.points if (p.get("species") or {}).get(name)]
        if pts:
            color = SPECIES_COLORS[i % len(SPECIES_COLORS)][0]
            ax.plot(
                [p["fluid_velocity"] for p in pts],
                [p["species"][name]["mean_height"] for p in pts],
                "^:",
                color=color,
                ms=3,
                label=f"species {name}: average",
            )
            if sp["u_mf"] is not None:
                ax.axvline(sp["u_mf"], color=color, lw=1, ls="-.", label=f"{name}: u_mf = {sp['u_mf']:.4g} m/s")
    ax.axhline(r["packed_mean_height"], color="0.5", lw=0.8, ls=":", label="packed bed (mean centre)")
    ax.axhline(r["fluidized_mean_height"], color="0.3", lw=0.8, ls="-.", label="fluidized threshold")
    if sc is not None:
        ax.axhline(sc.box.height, color="k", lw=0.8, label="box roof")
    lo, hi = (float(v.min()), float(v.max())) if len(v) else (0.0, 1.0)
    _velocity_axis(ax, v)  # the scale first: the reference markers are placed on it
    if ax.get_xscale() == "log":
        lo = float(v[v > 0].min())
    notes, drawn = [], []
    paper = r["paper"] or {}
    for x, label, marker, kw in (
        (
            r["u_mf"],
            f"u_mf = {r['u_mf']:.4g} m/s (this sweep)" if r["u_mf"] is not None else "",
            "v",
            dict(color="g", lw=1.6),
        ),
        (
            r["stokes_terminal_velocity"],
            f"Stokes v_t = {r['stokes_terminal_velocity']:.4g} m/s",
            "D",
            dict(color="m", lw=1, ls="--"),
        ),
        (
            paper.get("simulation"),
            f"paper, simulated: {paper.get('simulation')} m/s",
            "s",
            dict(color="0.4", lw=1, ls=(0, (1, 2))),
        ),
        (r["wen_yu_u_mf"], f"Wen–Yu u_mf = {r['wen_yu_u_mf']:.3g} m/s", "^", dict(color="c", lw=1, ls="--")),
        (
            paper.get("experiment"),
            f"paper, experiment: {paper.get('experiment')} m/s",
            "o",
            dict(color="y", lw=1, ls="--"),
        ),
    ):
        note = _vline(ax, x, lo, hi, label, marker, drawn, **kw)
        if note:
            notes.append(note + " (off the axis)")
    if r["u_mf"] is None:
        notes.insert(0, f"u_mf: none — not fluidized in {lo:g}–{hi:g} m/s")
    if notes:
        ax.text(  # beside the axes, under the legend: off the data
            1.02,
            0.0,
            "\n".join(notes),
            transform=ax.transAxes,
            va="bottom",
            fontsize=7,
            bbox=dict(boxstyle="round", fc="w", ec="0.7"),
        )
    s = r["settings"]
    ax.set_title(
        f"{res.fluid}: bed height vs fluid velocity\n({s['engine']}, t_end = {s['t_end']:g} s, dt = {s['dt']:g} s)",
        fontsize=9,
        pad=6 + 5 * max(1, len(drawn)),  # above the reference markers
    )
    ax.set_ylabel("height (m)")
    legend_beside(ax)
    return _save(fig, path)


def snapshots_figure(res, path) -> Path:
    sc = res.scenario
    pts = res.grid or res.points
    n = len(pts)
    beds = [np.load(p["positions_file"]) for p in pts]
    # Every panel shows the same part of the box, to one scale: the part the highest bed reached.
    d = sc.particles.diameter
    top = view_top(max(bed_top(b, p["radius"]) for b, p in zip(beds, pts)), sc.box.height, d, sc.box.width)
    shown = sc.box.height if top is None else top
    # A panel at most 3.2 in tall and 2.4 in wide, the rows at most 22 in wide: over 480 px at 110 dpi.
    panel = min(2.4, max(1.05, 3.2 * sc.box.width / shown))
    row = panel * shown / sc.box.width + 1.2
    rows = math.ceil(n / max(1, int(22 / panel)))
    cols = math.ceil(n / rows)  # the rows filled evenly
    margin = 0.3 if top is None else 1.3  # the box beside the first panel of a row
    fig, axes = plt.subplots(rows, cols, figsize=(panel * cols + margin, row * rows + 0.5), squeeze=False)
    fig.subplots_adjust(left=margin / (panel * cols + margin))
    for ax in axes.flat:
        ax.axis("off")
    # Mixed beds: the sizes and species are the scene's (drawn with the scenario's seed), not one radius.
    scene = build_scene(sc, res.fluid, 0.0) if sc is not None and (sc.particles.mixed or not _one_size(sc)) else None
    for k, (ax, p) in enumerate(zip(axes.flat, pts)):
        ax.axis("on")
        ax.set_frame_on(False)
        pos = beds[k]
        radius = np.full(len(pos), p["radius"]) if scene is None else scene.radius
        tag = "" if p["fluidized"] is None else (" F" if p["fluidized"] else "")
        if p.get("stopped") == "steady" and p.get("t_reached") is not None:
            tag += f"\nt = {p['t_reached']:.3g} s"  # stopped once steady: when this bed was drawn
        draw_bed(
            ax,
            pos,
            radius,
            sc.box.width,
            sc.box.height,
            f"{p['fluid_velocity']:g} m/s{tag}",
            None if scene is None else scene.species,
            scene.species_names if scene is not None and k == 0 else None,
            top=top,
        )
        if top is not None and k % cols == 0:
            box_inset(ax, sc.box.width, sc.box.height, top, size=0.6)
    s = res.report["settings"]
    if any(p.get("stopped") == "steady" for p in pts):  # on two lines: a sweep of three panels is narrow
        title = f"{res.fluid}: the bed where each run stopped, steady\n(its t above it; t_end {s['t_end']:g} s; F = fluidized)"
    else:
        title = f"{res.fluid}: final bed at t = {s['t_end']:g} s (F = fluidized)"
    fig.suptitle(title, fontsize=9)
    return _save(fig, path)


def _one_size(sc) -> bool:
    return (
        sc is None
        or all(s.sized for s in sc.particles.species)
        and len({s.nominal_diameter for s in sc.particles.species}) == 1
    )


def pressure_drop_figure(res, path) -> Path:
    r = res.report
    sc = res.scenario
    stokes = sc is None or getattr(sc, "drag", "stokes") == "stokes"
    fig, ax = plt.subplots(figsize=(9.6, 4.2))
    v, dp = _xy(res.points, "pressure_drop")
    label = f"ΔP = vertical drag / (w·t), {_window(res.points)}"
    ax.plot(v, dp, "o-", color=_COLORS.get(res.fluid, "k"), ms=4, label=label)
    ax.axhline(
        r["bed_weight_pressure"],
        color="k",
        lw=1,
        ls="--",
        label=f"bed weight N·m·(1−ρ_f/ρ_p)·g/(w·t) = {r['bed_weight_pressure']:.3g} Pa",
    )
    if stokes and sc is not None and len(v):
        fl = sc.fluid(res.fluid)
        p = sc.particles
        if _one_size(sc):
            c = p.count * 6 * math.pi * fl.viscosity * p.diameter / 2
        else:  # Σ 6πμR over the drawn sizes
            c = 6 * math.pi * fl.viscosity * float(build_scene(sc, res.fluid, 0.0).radius.sum())
        xs = np.linspace(min(0.0, v.min()), v.max(), 50)
        ax.plot(
            xs,
            c * xs / (sc.box.width * sc.box.thickness),
            color="0.6",
            lw=0.8,
            ls=":",
            label="N·6πμR·v_f/(w·t): every particle at rest",
        )
    fit = r.get("pressure_fit") or {}
    u_p = r.get("u_mf_pressure")
    if fit.get("a") is not None and len(v):
        a, b = fit["a"], fit["b"]
        top = max(v.max(), u_p or 0.0)
        xs = np.linspace(0.0, u_p if u_p is not None else top, 80)
        ax.plot(
            xs,
            a * xs + b * xs**2,
            color="tab:orange",
            lw=1.4,
            label=f"fixed-bed fit ΔP = aU + bU² (a = {a:.3g}, b = {b:.3g}; {fit['rising_points']} points)",
        )
    measured = r.get("pressure_plateau_measured")
    if measured is not None:
        ax.axhline(
            measured,
            color="tab:orange",
            lw=1.2,
            ls="-.",
            label=f"plateau, measured: {measured:.3g} Pa ({fit.get('plateau_points')} points)",
        )
    if u_p is not None:
        ax.axvline(u_p, color="tab:orange", lw=1.4, ls="--", label=f"u_mf from ΔP = {u_p:.4g} m/s")
    if r["u_mf"] is not None:
        ax.axvline(r["u_mf"], color="g", lw=1.4, label=f"u_mf from bed height = {r['u_mf']:.4g} m/s")
    note = (
        "Stokes drag without voidage: a resting bed's ΔP grows with v_f, even when held at the roof"
        if stokes
        else f"{sc.drag} drag: fixed-bed rise, then the bed-weight plateau"
    )
    ax.set_title(f"{res.fluid}: pressure drop vs fluid velocity\n({note})", fontsize=8.5)
    _velocity_axis(ax, v)
    ax.set_ylabel("pressure drop ΔP (Pa)")
    pos = dp[dp > 0]
    if ax.get_xscale() == "log" and len(pos) >= 2 and pos.max() / pos.min() >= 100:
        # Entrained beds pinned at the roof dwarf the plateau: show both on log axes.
        ax.set_yscale("log")
        ax.set_xlim(v[v > 0].min() / 1.5, v.max() * 1.5)
    legend_beside(ax)
    return _save(fig, path)


def fluids_figure(results: dict, path) -> Path:
    fig, ax = plt.subplots(figsize=(9.6, 4.2))
    for name, res in results.items():
        color = _COLORS.get(name)
        v, mean = _xy(res.points, "mean_height")
        _, top = _xy(res.points, "max_height")
        ax.plot(v, mean, "o-", color=color, ms=4, label=f"{name}: average")
        ax.plot(v, top, "s--", color=color, ms=3, alpha=0.6, label=f"{name}: maximum")
        if res.u_mf is not None:
            ax.axvline(res.u_mf, color=color, lw=1, ls=":", label=f"{name}: u_mf = {res.u_mf:.4g} m/s")
    text = comparison_text(results)
    ax.set_title("bed height vs fluid velocity\n" + textwrap.fill(text, 95), fontsize=7.5)
    _velocity_axis(ax, v)
    ax.set_ylabel("height (m)")
    legend_beside(ax)
    return _save(fig, path)
