"""``pymunkbed tradeoff``: wall time against error, per engine, integrator, dt and iterations;
with ``--fluid-model``, CPU time against the bed statistics, per fluid model, coupling interval and cell."""

from __future__ import annotations

import click

from .lines import job_cost_line
from .options import bad_input, finite, load, progress_bar, say, scenario_argument, set_option, shown


@click.command("tradeoff")
@scenario_argument
@click.option("--quick", is_flag=True, help="A small grid and short runs (seconds, not minutes).")
@click.option(
    "--tolerance",
    type=click.FloatRange(min=0, min_open=True),
    callback=finite,
    default=0.02,
    show_default=True,
    help="Relative error every observable must stay within for the recommended setting.",
)
@click.option(
    "--fluid-model",
    is_flag=True,
    help="Instead of the engines' grid: the imposed flow against the coupled fluid, its coupling interval "
    "and its cell size, on a small bubbling bed (SCENARIO default: bubbling); writes "
    "fluid_tradeoff.csv, .json, .md and .png.",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default="runs/tradeoff",
    show_default=True,
    help="Folder for tradeoff.csv, tradeoff.json, tradeoff.md and tradeoff.png.",
)
@set_option
def tradeoff_command(scenario, quick, tolerance, fluid_model, out, assignments):
    """Measure the wall time and the error of restitution, the Stokes rise, the bed height
    and u_mf for every engine × integrator × dt (× iterations for pymunk), and print the
    cheapest setting within the tolerance.
    """
    if fluid_model:
        return _fluid_model(scenario, quick, out, assignments)
    from ..tradeoff import table, tradeoff  # local import: numba compiles on first use

    sc = load(scenario, assignments)
    update, close = progress_bar("tradeoff", unit="settings")
    try:
        with bad_input():
            result = tradeoff(sc, quick=quick, tolerance=tolerance, out=out, progress=update, on_cost=_say_cost)
    finally:
        close()
    click.echo(table(result))
    click.echo(
        f"wrote {shown(out, 'tradeoff.csv', 'tradeoff.json', 'tradeoff.md', 'tradeoff.png')} "
        f"({result['total_wall_s']:.1f} s)"
    )


def _say_cost(cost: dict) -> None:
    say(job_cost_line(f"tradeoff: {cost['count']} settings", cost["seconds"]))


def _fluid_model(scenario, quick, out, assignments):
    """``--fluid-model``: :func:`pymunkbed.tradeoff.fluid.fluid_tradeoff`, its table and verdict."""
    from ..tradeoff.fluid import FILES, fluid_tradeoff, markdown

    sc = load(scenario or "bubbling", assignments)
    update, close = progress_bar("fluid tradeoff", unit="settings")
    try:
        with bad_input():
            result = fluid_tradeoff(sc, quick=quick, out=out, progress=update, on_cost=_say_cost)
    finally:
        close()
    click.echo(markdown(result), nl=False)
    click.echo(f"wrote {shown(out, *FILES)} ({result['total_wall_s']:.1f} s)")
