"""``pymunkbed bench``: particle-steps per second, by engine and bed size."""

from __future__ import annotations

import click

from ..bench import DEFAULT_NS, bench, table
from .options import EngineName, finite, shown


@click.command("bench")
@click.option("--engine", "engines", multiple=True, type=EngineName(),
              help="Engine (repeatable; default every one).")
@click.option("--n", "ns", multiple=True, type=click.IntRange(1, 1_000_000), help=f"Bed size (repeatable; default {', '.join(map(str, DEFAULT_NS))}).")
@click.option("--seconds", type=click.FloatRange(0.01, 600), callback=finite, default=2.0, show_default=True, help="Wall time per measurement.")
@click.option("--out", type=click.Path(file_okay=False), default="runs/bench", show_default=True, help="Folder for bench.json.")
def bench_command(engines, ns, seconds, out):
    """Measure particle-steps per second on the paper's bed, widened to N particles."""
    def progress(r):
        click.echo(f"  {r['engine']} N={r['n']}: {r['particle_steps_per_s']:.3e} particle-steps/s", err=True)

    result = bench(engines or None, ns or DEFAULT_NS, seconds, out, progress)
    click.echo(table(result))
    click.echo(f"wrote {shown(out, 'bench.json')}")
