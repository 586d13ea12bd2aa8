"""``pymunkbed run``: one scene, headless."""

from __future__ import annotations

import sys

import click

from ..runner import one_line, run
from .options import (bad_input, dt_option, engine_flags, engine_option, load, own_options, progress_bar,
                      scenario_argument, seed_option, set_option, t_end_option, until_option, velocity_option)


def _substeps(ctx, param, value):
    if value is None or value == "auto":
        return value
    try:
        n = int(value)
    except ValueError:
        n = 0
    if n < 1:
        raise click.BadParameter(f"must be a positive integer or 'auto', got {value!r}")
    return n


substeps_option = click.option(
    "--substeps", callback=_substeps, metavar="N|auto",
    help="Split each step into N engine steps of dt/N; 'auto' picks the smallest N that passes the stability check.",
)
unsafe_option = click.option(
    "--unsafe", is_flag=True,
    help="Run even when the stability check refuses (e.g. the paper's explicit Euler at dt = 1e-3 s), with a warning.",
)


@click.command("run")
@scenario_argument
@click.option("--fluid", help="Fluid name from the scenario, or 'none' (default: [flow] fluid).")
@velocity_option
@t_end_option
@until_option
@dt_option
@seed_option
@engine_option
@engine_flags
@substeps_option
@unsafe_option
@click.option("--out", type=click.Path(file_okay=False), default="runs/run", show_default=True,
              help="Folder for summary.json, timeseries.csv and snapshot.png.")
@set_option
def run_command(scenario, fluid, velocity, t_end, until, dt, seed, engine, engine_options, substeps, unsafe, out,
                assignments):
    """Run one scene: SCENARIO (a TOML file; default the paper's Table 1) at one fluid velocity.

    Settings that would be unstable or tunnel are refused (exit status 2) unless
    --substeps or --unsafe is given; `pymunkbed check` shows the limits."""
    sc = load(scenario, assignments)
    options = own_options(engine_options, engine or sc.engine)
    t = sc.t_end if t_end is None else t_end
    v = sc.default_velocity if velocity is None else velocity
    update, close = progress_bar(f"{fluid or sc.default_fluid} v_f={v:g} m/s")
    with bad_input():
        try:
            result = run(sc, fluid, velocity, t_end=t, dt=dt, seed=seed, engine=engine, out=out,
                         progress=update, substeps=substeps, unsafe=unsafe, until=until,
                         on_warning=lambda m: click.echo(f"Warning: {m}", err=True), **options)
        finally:
            close()
    if result.writer:  # under MPI, one rank speaks for all
        click.echo(one_line(result.summary))
        click.echo(f"wrote {out}/summary.json, timeseries.csv, snapshot.png")
    if not result.ok:
        sys.exit(1)

