"""The ``pymunkbed`` command: a thin click layer over the Python API."""

from __future__ import annotations

import click

from .. import __version__
from .bench import bench_command
from .run import run_command
from .validate import validate_command
from .sweep import sweep_command
from .animate import animate_command
from .check import check_command
from .tradeoff import tradeoff_command


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pymunkbed")
def main():
    """Fluidization of a 2D bed of particles (pymunk and a spring-dashpot DEM engine).

    Every command works with no SCENARIO: the embedded default is the paper's Table 1.
    """


main.add_command(run_command)
main.add_command(bench_command)
main.add_command(validate_command)
main.add_command(sweep_command)
main.add_command(animate_command)
main.add_command(check_command)
main.add_command(tradeoff_command)
