"""Options shared by several commands, and the one-line bad-input error."""

from __future__ import annotations

import math
import sys
from contextlib import contextmanager

import click

from ..scenario import ENGINES, INTEGRATORS, ScenarioError, load_scenario


class BadInput(click.ClickException):
    """Printed as one line, ``Error: FILE: [section] key: …``, exit status 2."""

    exit_code = 2


@contextmanager
def bad_input():
    """Turn a ScenarioError into a one-line error with exit status 2."""
    try:
        yield
    except ScenarioError as err:
        raise BadInput(str(err)) from None


scenario_argument = click.argument("scenario", required=False, type=click.Path(dir_okay=False))
set_option = click.option(
    "--set", "assignments", multiple=True, metavar="SECTION.KEY=VALUE",
    help="Override a scenario key (repeatable); the value is TOML, or a bare word as a string.",
)
def finite(ctx, param, value):
    """A float option must be a finite number (click lets nan and inf through)."""
    if value is not None and not math.isfinite(value):
        raise click.BadParameter(f"must be a finite number, got {value!r}")
    return value


def positive(ctx, param, value):
    """A float option that must be finite and positive (a time, a time step)."""
    finite(ctx, param, value)
    if value is not None and not value > 0:
        raise click.BadParameter(f"must be positive, got {value!r}")
    return value


t_end_option = click.option("--t-end", type=float, callback=positive, help="End time, s (default: [run] t_end).")
dt_option = click.option("--dt", type=float, callback=positive,
                         help="Time step, s (default: the engine's, from the scenario).")
velocity_option = click.option("--velocity", type=float, callback=finite,
                               help="Upward fluid velocity, m/s (default: [flow] velocity).")
seed_option = click.option("--seed", type=click.IntRange(min=0),
                           help="Seed of the random packing (default: [particles] seed).")
engine_option = click.option("--engine", type=click.Choice(ENGINES), help="Engine (default: [run] engine).")
integrator_option = click.option(
    "--integrator", type=click.Choice(INTEGRATORS), help="spring-dashpot integrator (default: [spring_dashpot] integrator)."
)


def load(scenario: str | None, assignments: tuple[str, ...]):
    """The scenario (default: the embedded paper.toml) with ``--set`` applied."""
    with bad_input():
        return load_scenario(scenario, assignments)


def progress_bar(label: str, length: int = 1000):
    """A progress bar on a terminal, nothing otherwise. Returns ``(update, close)``;
    ``update(done, total)`` moves it to the fraction done/total."""
    if not sys.stderr.isatty():
        return (lambda done, total: None), (lambda: None)
    bar = click.progressbar(length=length, label=label, file=sys.stderr, show_eta=True)
    bar.__enter__()
    state = {"at": 0}

    def update(done, total):
        at = int(length * done / max(total, 1))
        bar.update(at - state["at"])
        state["at"] = at

    return update, (lambda: bar.__exit__(None, None, None))
