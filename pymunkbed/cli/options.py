"""Options shared by several commands, and the one-line bad-input error."""

from __future__ import annotations

import functools
import math
import sys
from contextlib import contextmanager

import click

from .. import engines
from ..scenario import STOPS, ScenarioError, load_scenario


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
class EngineName(click.ParamType):
    """An engine's name, checked against the registry when the command runs (so an
    engine registered after import, or through an entry point, is accepted)."""

    name = "engine"

    def get_metavar(self, param, *args, **kwargs) -> str:
        return "[" + "|".join(engines.available()) + "]"

    def convert(self, value, param, ctx):
        if value in engines.unavailable():  # registered, but its extra is not installed: say what to install
            self.fail(engines.unavailable()[value], param, ctx)
        if value not in engines.available():
            self.fail(f"{value!r} is not one of {', '.join(map(repr, engines.available()))}", param, ctx)
        return value


engine_option = click.option("--engine", type=EngineName(), help="Engine (default: [run] engine).")


until_option = click.option(
    "--until", type=click.Choice(STOPS),
    help="Stop at t_end (the paper's protocol), or once the bed is steady, t_end staying the upper bound "
         "(default: [run] stop).")


def _flag_type(kind):
    if isinstance(kind, tuple):
        return click.Choice(kind)
    if kind in ("posint", "nonnegint"):
        return click.IntRange(min=1 if kind == "posint" else 0)
    return float


def engine_flags(command):
    """The command-line flags that engines declare (``Option.flag``), e.g.
    ``--integrator``. The command gets them as one dict, ``engine_options`` (flags
    not given left out); :func:`own_options` checks them against the engine run."""
    flags: dict[str, tuple] = {}
    for name in engines.available():
        for opt in engines.get(name).options:
            if opt.flag:
                owners = flags.get(opt.flag, (opt, []))[1]
                flags[opt.flag] = (opt, owners + [name])
    params = {flag: flag.lstrip("-").replace("-", "_") for flag in flags}

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        given = {flag: kwargs.pop(params[flag]) for flag in flags}
        chosen = {flag: (flags[flag][0].key, value, flags[flag][1]) for flag, value in given.items()
                  if value is not None}
        return command(*args, engine_options=chosen, **kwargs)

    for flag, (opt, owners) in reversed(list(flags.items())):
        wrapper = click.option(flag, params[flag], type=_flag_type(opt.kind), help=opt.help.rstrip(".") + ".")(wrapper)
    return wrapper


def own_options(engine_options: dict, engine: str) -> dict:
    """The flags of :func:`engine_flags` as the options of ``engine``; a flag that
    belongs to another engine is bad input (one line, exit 2)."""
    out = {}
    for flag, (key, value, owners) in engine_options.items():
        if engine not in owners:
            raise BadInput(f"{flag}: not an option of engine {engine!r} (it is {', '.join(owners)}'s)")
        out[key] = value
    return out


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
