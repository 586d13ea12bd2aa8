"""``pymunkbed run``: one scene, headless."""

from __future__ import annotations

import os
import sys

import click
from click.core import ParameterSource

from .. import trajectory
from ..outputs import check_run_folder
from ..preparation import estimate, prepare
from ..runner import resume, run_files, run_prepared
from .lines import cost_line, one_line
from .options import (
    BadInput,
    bad_input,
    checkpoint_option,
    dt_option,
    dump_option,
    engine_flags,
    engine_option,
    load,
    max_steps_option,
    own_options,
    progress_bar,
    say,
    scenario_argument,
    seed_option,
    set_option,
    shown,
    t_end_option,
    until_option,
    velocity_option,
)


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
    "--substeps",
    callback=_substeps,
    metavar="N|auto",
    help="Split each step into N engine steps of dt/N; 'auto' picks the smallest N that passes the stability check.",
)
unsafe_option = click.option(
    "--unsafe",
    is_flag=True,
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
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default="runs/run",
    show_default=True,
    help="Folder for summary.json, timeseries.csv and snapshot.png.",
)
@click.option(
    "--overwrite",
    is_flag=True,
    help="Replace the results of an earlier run in OUT (without it such a folder is refused).",
)
@dump_option
@checkpoint_option
@click.option(
    "--resume",
    "resume_dir",
    type=click.Path(file_okay=False),
    metavar="DIR",
    help="Continue the run in DIR from its last checkpoint; its settings come from the checkpoint.",
)
@max_steps_option
@set_option
def run_command(
    scenario,
    fluid,
    velocity,
    t_end,
    until,
    dt,
    seed,
    engine,
    engine_options,
    substeps,
    unsafe,
    out,
    overwrite,
    dump,
    checkpoint_every,
    resume_dir,
    max_steps,
    assignments,
):
    """Run one scene: SCENARIO (a TOML file; default the paper's Table 1) at one fluid velocity.

    Settings that would be unstable or tunnel are refused (exit status 2) unless
    --substeps or --unsafe is given; `pymunkbed check` shows the limits. Before it
    starts, the run states its steps and an estimated wall time."""
    warn = lambda m: click.echo(f"Warning: {m}", err=True)  # noqa: E731
    if resume_dir is not None:
        ctx = click.get_current_context()
        given = [
            p.opts[0] if p.opts else p.name
            for p in ctx.command.params
            if p.name not in ("resume_dir",) and ctx.get_parameter_source(p.name) == ParameterSource.COMMANDLINE
        ]
        if given or engine_options:
            raise BadInput(
                f"--resume: the run's settings come from its checkpoint; drop {', '.join(given + list(engine_options))}"
            )
        update, close = progress_bar(f"resume {resume_dir}")
        with bad_input():
            try:
                result = resume(resume_dir, progress=update, on_warning=warn)
            finally:
                close()
        return _report(result, resume_dir)
    sc = load(scenario, assignments)
    if not overwrite:
        with bad_input():
            check_run_folder(out)
    options = own_options(engine_options, engine or sc.engine)
    with bad_input():
        prep = prepare(
            sc,
            fluid,
            velocity,
            t_end=t_end,
            dt=dt,
            seed=seed,
            engine=engine,
            substeps=substeps,
            unsafe=unsafe,
            on_warning=warn,
            max_steps=max_steps,
            until=until,
            dump=dump,
            **options,
        )
        if dump is not None:
            trajectory.require()
    os.makedirs(out or ".", exist_ok=True)  # an unwritable --out fails now, before the estimate
    with bad_input():
        say(cost_line(prep, *estimate(prep)))
    fl = prep.scene.fluid
    update, close = progress_bar(f"{fl.name} v_f={prep.scene.fluid_velocity:g} m/s" if fl else "no fluid")
    with bad_input():
        try:
            result = run_prepared(prep, out=out, progress=update, dump=dump, checkpoint_every=checkpoint_every)
        except KeyboardInterrupt:  # while the run finished its files: the summary, if there, says which
            there = os.path.exists(os.path.join(out, "summary.json"))
            click.echo(
                "Interrupted." + (f" {shown(out, 'summary.json')} says what was written." if there else ""), err=True
            )
            sys.exit(130)
        finally:
            close()
    _report(result, out)


def _report(result, out) -> None:
    """The run's line, what it wrote, and its exit status (1 failed, 130 interrupted)."""
    if not result.writer:  # under MPI, one rank speaks for all
        sys.exit(0 if result.ok else 1)
    click.echo(one_line(result.summary))
    first, *rest = run_files()
    names = [first, "timeseries.csv", *(n for n in rest if os.path.exists(os.path.join(out, n)))]
    click.echo(f"wrote {shown(out, *names)}")
    if result.summary["status"] == "interrupted":
        sys.exit(130)
    if not result.ok:
        sys.exit(1)
