"""``pymunkbed run``: one scene, headless."""

from __future__ import annotations

import sys

import click

from ..runner import one_line, run
from .options import (bad_input, dt_option, engine_option, integrator_option, load, progress_bar,
                      scenario_argument, seed_option, set_option, t_end_option)


@click.command("run")
@scenario_argument
@click.option("--fluid", help="Fluid name from the scenario, or 'none' (default: [flow] fluid).")
@click.option("--velocity", type=float, help="Upward fluid velocity, m/s (default: [flow] velocity).")
@t_end_option
@dt_option
@seed_option
@engine_option
@integrator_option
@click.option("--out", type=click.Path(file_okay=False), default="runs/run", show_default=True,
              help="Folder for summary.json, timeseries.csv and snapshot.png.")
@set_option
def run_command(scenario, fluid, velocity, t_end, dt, seed, engine, integrator, out, assignments):
    """Run one scene: SCENARIO (a TOML file; default the paper's Table 1) at one fluid velocity."""
    sc = load(scenario, assignments)
    t = sc.t_end if t_end is None else t_end
    v = sc.default_velocity if velocity is None else velocity
    update, close = progress_bar(f"{fluid or sc.default_fluid} v_f={v:g} m/s")
    with bad_input():
        try:
            result = run(sc, fluid, velocity, t_end=t, dt=dt, seed=seed, engine=engine,
                         integrator=integrator, out=out, progress=update)
        finally:
            close()
    click.echo(one_line(result.summary))
    click.echo(f"wrote {out}/summary.json, timeseries.csv, snapshot.png")
    if not result.ok:
        sys.exit(1)

