"""A GIF of one run: the engine is advanced between frames and the bed drawn
with :func:`pymunkbed.plotting.draw_bed` (matplotlib's Pillow writer). A scene
with a coupled fluid also shows its voidage behind the particles, frame by frame.

From Python::

    from pymunkbed import load_scenario
    from pymunkbed.animate import animate
    animate(load_scenario(), "liquid", 60.0, t_end=10, out="liquid60.gif")
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib.collections import EllipseCollection, QuadMesh
from matplotlib.image import AxesImage
from matplotlib.text import Text
from PIL import Image

from . import metrics
from .plotting import bed_figsize, bed_top, box_inset, draw_bed, move_bed, plt, show_up_to, view_top
from .preparation import MAX_STEPS, prepare
from .scenario import Scenario
from .simulation import Reporter


def draw_frame(sim, bed, title, step: float, redraw=None) -> None:
    """The figure at the simulation's state: the ``bed`` (:func:`draw_bed`'s artist),
    the fluid (``redraw``, where the fluid model draws itself), the ``title``."""
    pos, s = sim.positions(), sim.scene
    move_bed(bed, pos, s.radius, s.width, s.height)
    if redraw is not None:
        redraw(sim)
    name = s.fluid.name if s.fluid else "no fluid"
    title.set_text(
        f"{name}, v_f = {s.fluid_velocity:g} m/s\nt = {sim.done * step:6.2f} s, mean height {metrics.mean_height(pos):.3f} m"
    )


def _capture(ax, title) -> list:
    """What a frame changes in ``ax``, copied: the bed's discs or raster, the fluid's
    mesh, the title; :func:`_restore` puts it back, to draw the frame later."""
    kept = [(title, title.get_text())]
    for artist in [*ax.collections, *ax.images]:
        if isinstance(artist, (QuadMesh, AxesImage)):
            kept.append((artist, np.array(artist.get_array(), copy=True)))
        elif isinstance(artist, EllipseCollection):
            kept.append((artist, artist.get_offsets().astype(np.float32)))
    return kept


def _restore(kept) -> None:
    for artist, data in kept:
        if isinstance(artist, Text):
            artist.set_text(data)
        elif isinstance(artist, EllipseCollection):
            artist.set_offsets(data)
        else:
            artist.set_array(data)


class Frames(Reporter):
    """Keeps ``frames`` evenly spaced frames of the bed (:func:`draw_frame`, then
    :func:`_capture`), to be drawn once the run is over, when the part of the box
    the bed reached is known; ``redraw`` (the scene's fluid model's, where it draws
    itself) redraws the fluid each frame. ``tops`` is the bed's top at each frame (m)."""

    def __init__(self, ax, bed, title, step: float, steps: int, frames: int, progress=None, redraw=None):
        self.ax, self.bed, self.title, self.step = ax, bed, title, step
        self.steps, self.frames, self.progress, self.redraw = steps, frames, progress, redraw
        self.targets = [round(i * steps / (frames - 1)) for i in range(frames)]
        self.kept: list = []
        self.tops: list[float] = []

    def next_step(self, done: int, total: int) -> int:
        return min((t for t in self.targets if t > done), default=total)

    def keep(self, sim) -> None:
        draw_frame(sim, self.bed, self.title, self.step, self.redraw)
        self.kept.append(_capture(self.ax, self.title))
        self.tops.append(bed_top(sim.positions(), sim.scene.radius))

    def report(self, sim) -> None:
        # Every frame due by now (several when there are more frames than steps),
        # or one last frame where the run stopped early.
        due = sum(1 for t in self.targets[len(self.kept) :] if t <= sim.done) or (1 if sim.reason else 0)
        for _ in range(due):
            self.keep(sim)
            if self.progress:
                self.progress(len(self.kept), self.frames)

    def images(self) -> list:
        return self.kept


class KeptFrames(Frames):
    """The frames of a run that may stop before t_end (``--until steady``), which
    cannot be spread over a time not known in advance: a frame is kept every
    ``every`` steps, at most 2 × ``frames`` of them; when full, every other one is
    dropped and ``every`` doubled. However early the run stops, :meth:`images` has
    ``frames`` of them spread over the time it ran (all of them where it ran fewer
    steps)."""

    def __init__(self, ax, bed, title, step: float, frames: int, every: int, progress=None, redraw=None):
        super().__init__(ax, bed, title, step, 0, frames, progress, redraw)
        self.every, self.at = max(1, every), []

    def next_step(self, done: int, total: int) -> int:
        return min(total, (done // self.every + 1) * self.every)

    def report(self, sim) -> None:
        if self.at and self.at[-1] == sim.done:
            return
        self.keep(sim)
        self.at.append(sim.done)
        if len(self.kept) >= 2 * self.frames:
            # steps 0, 2c, 4c, …: the cadence doubled (the bed's top is kept over all of them)
            self.kept, self.at, self.every = self.kept[::2], self.at[::2], self.every * 2
        if self.progress:
            self.progress(min(len(self.kept), self.frames), self.frames)

    def finish(self, sim) -> None:
        self.report(sim)  # the state where it stopped

    def images(self) -> list:
        pick = np.unique(np.linspace(0, len(self.kept) - 1, min(self.frames, len(self.kept))).round().astype(int))
        return [self.kept[i] for i in pick]


def animate(
    scenario: Scenario,
    fluid: str | None = None,
    velocity: float | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    engine: str | None = None,
    frames: int = 80,
    fps: int = 12,
    dpi: int = 100,
    out: str | Path = "runs/animate.gif",
    progress: Callable[[int, int], None] | None = None,
    substeps: int | str | None = None,
    unsafe: bool = False,
    on_warning: Callable[[str], None] | None = None,
    until: str | None = None,
    max_steps: float = MAX_STEPS,
    **options,
) -> dict:
    """Write a GIF of ``frames`` evenly spaced states from t = 0 to ``t_end`` (s),
    ``dpi`` dots per inch of a 5-inch-tall frame, showing the part of the box the bed
    reached (the whole box beside it, to scale, where that is less than most of it).
    Returns ``{"path", "frames", "t_reached", "reason"}``; ``reason`` is why the
    engine stopped early (a particle non-finite or outside the box), else None.
    ``options`` are the engine's own, and ``until`` when to stop, as for
    :func:`pymunkbed.runner.run`; a run that stops steady ends the GIF there."""
    # The same input and stability checks as a run: an unstable scene is refused here too.
    prep = prepare(
        scenario,
        fluid,
        velocity,
        t_end=t_end,
        dt=dt,
        engine=engine,
        substeps=substeps,
        unsafe=unsafe,
        on_warning=on_warning,
        max_steps=max_steps,
        until=until,
        **options,
    )
    scene, step, steps = prep.scene, prep.dt, prep.steps
    frames = max(2, int(frames))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)

    model = scene.fluid_model
    fig, ax = plt.subplots(figsize=(2.4 + model.figure_width, 5.0))
    bed = draw_bed(
        ax,
        scene.positions,
        scene.radius,
        scene.width,
        scene.height,
        species=scene.species,
        names=scene.species_names if scene.species is not None else None,
    )
    # The fluid behind the particles, as in the snapshot (no arrows); redrawn at every frame.
    redraw = model.draw(fig, ax, scene.positions, np.zeros_like(scene.positions), arrows=False)
    title = ax.set_title("", fontsize=8)
    steady = prep.steady_stop()
    if steady is not None:  # it may stop early: frames kept as it goes, spread over the time it ran
        earliest = max(1, int(steady.window / step))  # no run stops steady before one window
        grab = KeptFrames(ax, bed, title, step, frames, earliest // (frames - 1), progress, redraw)
        sim = prep.simulation(operations=[steady], reporters=[grab])
    else:
        grab = Frames(ax, bed, title, step, steps, frames, progress, redraw)
        sim = prep.simulation(reporters=[grab])
    sim.run(steps)
    sim.finish()
    # Drawn now that the bed's reach is known: the part of the box it went, the box beside.
    top = view_top(max(grab.tops, default=scene.height), scene.height, 2 * float(np.max(scene.radius)), scene.width)
    if top is not None:
        show_up_to(ax, scene.height, top)
        box_inset(ax, scene.width, scene.height, top)
    size = bed_figsize(scene.width, scene.height, top, model.figure_width, tall=5.0)
    fig.set_size_inches(*size)
    left = (0.3 if top is None else 1.5) / size[0]  # room for the box beside a cropped bed
    fig.subplots_adjust(left=left, right=1 - (0.2 + model.figure_width) / size[0], bottom=0.03, top=0.9)
    fig.set_dpi(dpi)  # 5 in at 100 dpi: 500 px tall
    images = []
    for kept in grab.images():
        _restore(kept)
        fig.canvas.draw()
        images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()))
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    written = len(images)
    plt.close(fig)
    return {
        "path": str(out),
        "frames": written,
        "t_reached": sim.done * step,
        "reason": sim.reason,
        "steady": steady is not None and sim.stopped_by is steady,
    }
