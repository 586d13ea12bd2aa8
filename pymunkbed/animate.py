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
from matplotlib.animation import PillowWriter
from PIL import Image

from . import metrics
from .plotting import draw_bed, move_bed, plt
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


class Frames(Reporter):
    """Grabs ``frames`` evenly spaced frames of the bed into a GIF writer; ``redraw``
    (the scene's fluid model's, where it draws itself) redraws the fluid each frame."""

    def __init__(self, writer, bed, title, step: float, steps: int, frames: int, progress=None, redraw=None):
        self.writer, self.bed, self.title, self.step = writer, bed, title, step
        self.steps, self.frames, self.progress, self.redraw = steps, frames, progress, redraw
        self.targets = [round(i * steps / (frames - 1)) for i in range(frames)]
        self.written = 0

    def next_step(self, done: int, total: int) -> int:
        return min((t for t in self.targets if t > done), default=total)

    def report(self, sim) -> None:
        # Every frame due by now (several when there are more frames than steps),
        # or one last frame where the run stopped early.
        due = sum(1 for t in self.targets[self.written :] if t <= sim.done) or (1 if sim.reason else 0)
        for _ in range(due):
            draw_frame(sim, self.bed, self.title, self.step, self.redraw)
            self.writer.grab_frame()
            self.written += 1
            if self.progress:
                self.progress(self.written, self.frames)


class KeptFrames(Reporter):
    """The frames of a run that may stop before t_end (``--until steady``), which
    cannot be spread over a time not known in advance: the figure is drawn (by
    ``draw(sim)``) every ``every`` steps and kept in memory, at most 2 × ``frames``
    of them; when full, every other one is dropped and ``every`` doubled. However
    early the run stops, :meth:`images` has ``frames`` of them spread over the time it
    ran (all of them where it ran fewer steps)."""

    def __init__(self, fig, draw, frames: int, every: int, progress=None):
        self.fig, self.draw, self.frames, self.every, self.progress = fig, draw, frames, max(1, every), progress
        self.kept: list[tuple[int, np.ndarray]] = []  # (step, RGB image)

    def next_step(self, done: int, total: int) -> int:
        return min(total, (done // self.every + 1) * self.every)

    def report(self, sim) -> None:
        if self.kept and self.kept[-1][0] == sim.done:
            return
        self.draw(sim)
        self.fig.canvas.draw()
        self.kept.append((sim.done, np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()))
        if len(self.kept) >= 2 * self.frames:
            self.kept = self.kept[::2]  # steps 0, 2c, 4c, …: the cadence doubled
            self.every *= 2
        if self.progress:
            self.progress(min(len(self.kept), self.frames), self.frames)

    def finish(self, sim) -> None:
        self.report(sim)  # the state where it stopped

    def images(self) -> list[np.ndarray]:
        pick = np.unique(np.linspace(0, len(self.kept) - 1, min(self.frames, len(self.kept))).round().astype(int))
        return [self.kept[i][1] for i in pick]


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
    dpi: int = 60,
    out: str | Path = "runs/animate.gif",
    progress: Callable[[int, int], None] | None = None,
    substeps: int | str | None = None,
    unsafe: bool = False,
    on_warning: Callable[[str], None] | None = None,
    until: str | None = None,
    max_steps: float = MAX_STEPS,
    **options,
) -> dict:
    """Write a GIF of ``frames`` evenly spaced states from t = 0 to ``t_end`` (s).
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
    if steady is not None:  # it may stop early: frames kept as it goes, the GIF written at the end
        fig.set_dpi(dpi)
        draw = lambda sim: draw_frame(sim, bed, title, step, redraw)  # noqa: E731
        earliest = max(1, int(steady.window / step))  # no run stops steady before one window
        grab = KeptFrames(fig, draw, frames, earliest // (frames - 1), progress)
        sim = prep.simulation(operations=[steady], reporters=[grab])
        sim.run(steps)
        sim.finish()
        images = [Image.fromarray(a) for a in grab.images()]
        images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        written = len(images)
    else:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(out), dpi):
            grab = Frames(writer, bed, title, step, steps, frames, progress, redraw)
            sim = prep.simulation(reporters=[grab])
            sim.run(steps)
            sim.finish()
        written = grab.written
    plt.close(fig)
    return {
        "path": str(out),
        "frames": written,
        "t_reached": sim.done * step,
        "reason": sim.reason,
        "steady": steady is not None and sim.stopped_by is steady,
    }
