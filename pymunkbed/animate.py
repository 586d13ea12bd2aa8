"""A GIF of one run: the engine is advanced between frames and the bed drawn
with :func:`pymunkbed.plotting.draw_bed` (matplotlib's Pillow writer).

From Python::

    from pymunkbed import load_scenario
    from pymunkbed.animate import animate
    animate(load_scenario(), "liquid", 60.0, t_end=10, out="liquid60.gif")
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from matplotlib.animation import PillowWriter

from . import metrics
from .engines import make_engine
from .plotting import draw_bed, plt
from .runner import engine_options, prepare
from .scenario import Scenario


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
) -> dict:
    """Write a GIF of ``frames`` evenly spaced states from t = 0 to ``t_end`` (s).
    Returns ``{"path", "frames", "t_reached", "reason"}``; ``reason`` is why the
    engine stopped early (a particle non-finite or outside the box), else None."""
    engine = engine or scenario.engine
    # The same input and stability checks as a run: an unstable scene is refused here too.
    prep = prepare(scenario, fluid, velocity, t_end=t_end, dt=dt, engine=engine, substeps=substeps,
                   unsafe=unsafe, on_warning=on_warning)
    scene, t_end, n_sub = prep.scene, prep.t_end, prep.substeps
    step = prep.dt
    frames = max(2, int(frames))
    steps = int(round(t_end / step))
    sim = make_engine(engine, scene, step / n_sub, **engine_options(scenario, engine))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)

    name = scene.fluid.name if scene.fluid else "no fluid"
    fig, ax = plt.subplots(figsize=(2.4, 5.0))
    draw_bed(ax, sim.positions(), scene.radius, scene.width, scene.height)
    discs = ax.collections[-1]
    title = ax.set_title("", fontsize=8)
    done, reason, written = 0, None, 0
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(out), dpi):
        for i in range(frames):
            target = round(i * steps / (frames - 1))
            if target > done and not reason:
                reason = sim.advance((target - done) * n_sub)
                done = done + (sim.steps_taken // n_sub if reason else target - done)
            pos = sim.positions()
            discs.set_offsets(pos)
            h = metrics.mean_height(pos)
            title.set_text(f"{name}, v_f = {scene.fluid_velocity:g} m/s\nt = {done * step:6.2f} s, "
                           f"mean height {h:.3f} m")
            writer.grab_frame()
            written += 1
            if progress:
                progress(i + 1, frames)
            if reason:
                break
    plt.close(fig)
    return {"path": str(out), "frames": written, "t_reached": done * step, "reason": reason}
