"""``pymunkbed bench``: particle-steps per second, by engine, bed and bed size."""

from __future__ import annotations

import click

from .. import engines as registry
from ..bench import BEDS, DEFAULT_NS, bench, table
from .options import EngineName, engine_flags, finite, say, shown


@click.command("bench")
@click.option("--engine", "engines", multiple=True, type=EngineName(), help="Engine (repeatable; default every one).")
@click.option(
    "--n",
    "ns",
    multiple=True,
    type=click.IntRange(1, 1_000_000),
    help=f"Bed size (repeatable; default {', '.join(map(str, DEFAULT_NS))}).",
)
@click.option(
    "--bed",
    "beds",
    multiple=True,
    type=click.Choice(BEDS),
    help="resting (the paper's liquid bed at rest) or active (fluidized gas, Gidaspow); repeatable, default both.",
)
@engine_flags
@click.option(
    "--seconds",
    type=click.FloatRange(0.01, 600),
    callback=finite,
    default=2.0,
    show_default=True,
    help="Wall time per measurement.",
)
@click.option(
    "--sample",
    type=click.IntRange(1),
    metavar="STEPS",
    help="Take a timeseries sample every STEPS steps, as a run does, and report the share of the time it took.",
)
@click.option(
    "--out", type=click.Path(file_okay=False), default="runs/bench", show_default=True, help="Folder for bench.json."
)
def bench_command(engines, ns, beds, engine_options, seconds, sample, out):
    """Measure particle-steps per second on the paper's bed, widened to N particles.

    An engine's own flags (e.g. --threads, --spatial-hash) go to the engines that have them."""

    def progress(r):
        note = f" ({r['note']})" if r.get("note") else ""
        if "sampling_fraction" in r:
            note = f", sampling {100 * r['sampling_fraction']:.1f} % of the time{note}"
        say(
            f"  {r['engine']} {r['bed']} N={r['n']:,}: {r['particle_steps_per_s']:.3e} particle-steps/s, "
            f"peak memory {r['peak_rss_bytes'] / 1e6:,.0f} MB{note}"
        )

    options = {key: value for key, value, _ in engine_options.values()}
    count = len(engines or registry.available()) * len(beds or BEDS) * len(ns or DEFAULT_NS)
    say(
        f"bench: {count} measurement{'s' if count != 1 else ''} of {seconds:g} s each, so at least "
        f"{count * seconds:g} s, plus building and warming each bed (seconds at 100,000 particles)"
    )
    result = bench(engines or None, ns or DEFAULT_NS, seconds, out, progress, beds or BEDS, options, sample)
    if result["writer"]:  # under MPI, one rank speaks for all
        click.echo(table(result))
        click.echo(f"wrote {shown(out, 'bench.json')}")
