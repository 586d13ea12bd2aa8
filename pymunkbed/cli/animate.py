"""``pymunkbed animate``: a GIF of one run, to look at a scene."""

from __future__ import annotations

import sys

import click

from ..animate import animate
from .options import (
    BadInput,
    bad_input,
    dt_option,
    engine_option,
    load,
    max_steps_option,
    progress_bar,
    scenario_argument,
    set_option,
    t_end_option,
    until_option,
    velocity_option,
)
from .run import substeps_option, unsafe_option


@click.command("animate")
@scenario_argument
@click.option("--fluid", help="Fluid name from the scenario, or 'none' (default: [flow] fluid).")
@velocity_option
@t_end_option
@until_option
@dt_option
@engine_option
@click.option("--frames", type=click.IntRange(2, 500), default=80, show_default=True, help="Frames in the GIF.")
@click.option(
    "--out",
    type=click.Path(dir_okay=False),
    default="runs/animate.gif",
    show_default=True,
    help="The GIF file to write.",
)
@substeps_option
@unsafe_option
@max_steps_option
@set_option
def animate_command(
    scenario, fluid, velocity, t_end, until, dt, engine, frames, out, substeps, unsafe, max_steps, assignments
):
    """Write a GIF of one run of SCENARIO (default the paper's Table 1) at one fluid velocity."""
    sc = load(scenario, assignments)
    if t_end is not None and not t_end > 0:
        raise BadInput(f"--t-end: must be positive, got {t_end!r}")
    if not str(out).lower().endswith(".gif"):
        raise BadInput(f"--out: must name a .gif file, got {out!r}")
    update, close = progress_bar("animate", unit="frames")
    with bad_input():
        try:
            info = animate(
                sc,
                fluid,
                velocity,
                t_end=t_end,
                dt=dt,
                engine=engine,
                frames=frames,
                out=out,
                progress=update,
                substeps=substeps,
                unsafe=unsafe,
                until=until,
                max_steps=max_steps,
                on_warning=lambda m: click.echo(f"warning: {m}", err=True),
            )
        finally:
            close()
    head = f"FAILED: stopped early: {info['reason']} | " if info["reason"] else ""
    steady = " (stopped: the bed is steady)" if info.get("steady") else ""
    click.echo(f"{head}wrote {out}: {info['frames']} frames, t = 0–{info['t_reached']:g} s{steady}")
    if info["reason"]:
        sys.exit(1)
