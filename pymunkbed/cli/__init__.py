"""The ``pymunkbed`` command: a thin click layer over the Python API."""

from __future__ import annotations

import click

from .. import __version__
from .run import run_command


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pymunkbed")
def main():
    """Fluidization of a 2D bed of particles (pymunk and a spring-dashpot DEM engine).

    Every command works with no SCENARIO: the embedded default is the paper's Table 1.
    """


main.add_command(run_command)
