"""``pymunkbed sweep``: a velocity sweep per fluid, u_mf and its figures."""

from __future__ import annotations

import sys

import click

from ..sweep import SchedulerError, comparison_text, parse_velocities, sweep, table
from .lines import sweep_cost_line
from .options import (
    BadInput,
    bad_input,
    checkpoint_option,
    dt_option,
    dump_option,
    engine_option,
    load,
    max_steps_option,
    progress_bar,
    say,
    scenario_argument,
    set_option,
    shown,
    t_end_option,
    until_option,
)
from .run import substeps_option, unsafe_option


def _velocities(ctx, param, value):
    if value is None:
        return None
    try:
        return parse_velocities(value)
    except ValueError as err:
        raise BadInput(f"--velocities {value!r}: {err} (use a list 0,10,20 or a range 0:100:10)") from None


@click.command("sweep")
@scenario_argument
@click.option("--fluid", "fluids", multiple=True, help="Fluid to sweep (repeatable; default: every fluid).")
@click.option(
    "--velocities",
    callback=_velocities,
    metavar="LIST|START:END:STEP",
    help="Fluid velocities, m/s: 0,10,20 or 0:100:10, ends included (default: [flow] velocities).",
)
@t_end_option
@until_option
@dt_option
@engine_option
@substeps_option
@unsafe_option
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    help="Worker processes (default: every core); with --scheduler, the points per --refine round "
    "(default: the cluster's threads).",
)
@click.option(
    "--scheduler",
    metavar="ADDRESS",
    help="Run the points on this Dask distributed scheduler (e.g. tcp://host:8786) instead of local "
    "processes; needs pip install 'pymunkbed[dask]'.",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default="runs/sweep",
    show_default=True,
    help="Folder for the results, one subfolder per fluid; finished points there are reused.",
)
@click.option("--refine", is_flag=True, help="Bisect the u_mf bracket until it is narrower than 0.1 %.")
@click.option("--force", is_flag=True, help="Recompute points even when finished ones exist.")
@click.option(
    "--overwrite",
    is_flag=True,
    help="Replace the sweep.csv, sweep.json and figures of another sweep in OUT (without it such a folder "
    "is refused; the same sweep run again resumes).",
)
@dump_option
@checkpoint_option
@max_steps_option
@set_option
def sweep_command(
    scenario,
    fluids,
    velocities,
    t_end,
    until,
    dt,
    engine,
    substeps,
    unsafe,
    workers,
    scheduler,
    out,
    refine,
    force,
    overwrite,
    dump,
    checkpoint_every,
    max_steps,
    assignments,
):
    """Sweep the fluid velocity and find the minimum fluidization velocity u_mf.

    Each velocity is one run (in its own worker process, or on a Dask cluster with
    --scheduler) of SCENARIO (a TOML file; default the paper's Table 1). u_mf is
    found from the bed height and, as a laboratory does, from the pressure drop.
    Writes OUT/FLUID/sweep.csv, sweep.json, bed_height.png, snapshots.png and
    pressure_drop.png, and OUT/fluids.png for several fluids. With --dump each
    point's folder gets its trajectory; with --checkpoint-every the same command,
    run again after a kill, resumes each unfinished point from its last checkpoint.
    """
    sc = load(scenario, assignments)
    if t_end is not None and not t_end > 0:
        raise BadInput(f"--t-end: must be positive, got {t_end!r}")
    if dt is not None and not dt > 0:
        raise BadInput(f"--dt: must be positive, got {dt!r}")
    update, close = progress_bar("sweep")
    with bad_input():
        try:
            results = sweep(
                sc,
                list(fluids) or None,
                velocities,
                t_end=t_end,
                dt=dt,
                engine=engine,
                substeps=substeps,
                unsafe=unsafe,
                workers=workers,
                scheduler=scheduler,
                out=out,
                refine=refine,
                force=force,
                overwrite=overwrite,
                on_cost=lambda cost: say(sweep_cost_line(cost, refine)),
                progress=update,
                until=until,
                on_warning=lambda m: click.echo(f"Warning: {m}", err=True),
                dump=dump,
                checkpoint_every=checkpoint_every,
                max_steps=max_steps,
            )
        except SchedulerError as err:
            raise BadInput(f"--scheduler {scheduler}: {err}") from None
        except KeyboardInterrupt as err:
            if "pouring" in str(err):
                raise
            inside = "" if checkpoint_every else " (with --checkpoint-every, a point resumes from inside)"
            raise KeyboardInterrupt(
                f"while sweeping: the finished points are in {out}, and the same command resumes from them{inside}"
            ) from None
        finally:
            close()
    for res in results.values():
        click.echo(table(res))
        click.echo(f"wrote {shown(res.folder, 'sweep.csv', 'sweep.json', *res.report['figures']['files'])}")
        if res.trajectories():  # --dump: each point's, in its own folder
            click.echo(f"wrote {shown(res.folder, *(str(p.relative_to(res.folder)) for p in res.trajectories()))}")
    if len(results) > 1:
        text = comparison_text(results)
        if text:
            click.echo(text)
        click.echo(f"wrote {shown(out, 'fluids.png')}")
    failed = [(name, f) for name, res in results.items() for f in res.report["failed_points"]]
    for name, f in failed:
        click.echo(f"FAILED point: {name} v_f={f['fluid_velocity']:g} m/s: {f['reason']}", err=True)
    if failed:
        sys.exit(1)
