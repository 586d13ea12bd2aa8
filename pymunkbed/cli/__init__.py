"""The ``pymunkbed`` command: a thin click layer over the Python API."""

from __future__ import annotations

import sys

import click

from .. import __version__, pouring
from ..results import NO_ROOM
from .animate import animate_command
from .bench import bench_command
from .check import check_command
from .options import say
from .run import run_command
from .sweep import sweep_command
from .tradeoff import tradeoff_command
from .validate import validate_command
from .view import view_command


class _OneLineErrors(click.Group):
    """click prints usage errors on three lines; bad input here gets one, and exit 2.
    Its help names every registered engine (the registry's, so a plugin shows too)."""

    def format_help_text(self, ctx, formatter):
        super().format_help_text(ctx, formatter)
        from .. import engines

        rows = [(name, _first_line(engines.get(name).__doc__)) for name in engines.available()]
        rows += [(name, f"not here: {why}") for name, why in engines.unavailable().items()]
        with formatter.section("Engines (--engine)"):
            formatter.write_dl(rows)

    def main(self, *args, **kwargs):
        kwargs.pop("standalone_mode", None)
        try:
            with pouring.telling(say):  # a pour takes minutes on a large bed: it says so as it goes
                rv = super().main(*args, standalone_mode=False, **kwargs)
        except getattr(click.exceptions, "NoArgsIsHelpError", ()) as err:
            click.echo(err.format_message())  # a bare `pymunkbed`: the help, as click prints it
            sys.exit(err.exit_code)
        except click.UsageError as err:
            where = err.ctx.command_path if err.ctx is not None else "pymunkbed"
            click.echo(f"Error: {where}: {err.format_message()}", err=True)
            sys.exit(err.exit_code)
        except click.ClickException as err:
            err.show()
            sys.exit(err.exit_code)
        except click.exceptions.Abort as err:  # Ctrl-C (click turns KeyboardInterrupt into Abort)
            why = str(err.__context__ or "") if isinstance(err.__context__, KeyboardInterrupt) else ""
            click.echo(f"Interrupted {why}" if why else "Interrupted.", err=True)  # "while …: how to go on"
            sys.exit(130)
        except KeyboardInterrupt as err:  # outside click's own handling: the same line
            click.echo(f"Interrupted {err}" if str(err) else "Interrupted.", err=True)
            sys.exit(130)
        except MemoryError as err:  # the estimate let it through (or --unsafe): a failure, said in one line
            click.echo(f"Error: out of memory ({err or 'MemoryError'}); summary.json, if written, says where", err=True)
            sys.exit(1)
        except OSError as err:  # an --out folder that cannot be made, a full disk: say which file
            where = err.filename or "an output file"
            click.echo(f"Error: {where}: cannot write ({err.strerror or err})", err=True)
            # A full disk is a failure of the run (1), not bad input (2) as an unwritable folder is.
            sys.exit(1 if err.errno in NO_ROOM else 2)
        if isinstance(rv, int):  # --help, --version: click's own exit code
            sys.exit(rv)
        return rv


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().split("\n\n")[0].replace("\n", " ")


@click.group(cls=_OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pymunkbed")
def main():
    """Fluidization of a 2D bed of particles, on interchangeable engines.

    Every command works with no SCENARIO: the embedded default is the paper's Table 1.
    """


main.add_command(run_command)
main.add_command(bench_command)
main.add_command(validate_command)
main.add_command(sweep_command)
main.add_command(animate_command)
main.add_command(check_command)
main.add_command(tradeoff_command)
main.add_command(view_command)
