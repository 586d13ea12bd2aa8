"""Options shared by several commands, and the one-line bad-input error."""

from __future__ import annotations

import functools
import math
import os
import sys
import time
import warnings
from contextlib import contextmanager

import click

from .. import engines
from ..preparation import MAX_STEPS
from ..scenario import STOPS, ScenarioError, ScenarioWarning, load_scenario

#: Seconds between progress lines when stderr is not a terminal (a pipe, a log file).
PROGRESS_EVERY = 10.0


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


# A plain string: load_scenario resolves it (a file, else a bundled name) and says what is wrong.
scenario_argument = click.argument("scenario", required=False)
set_option = click.option(
    "--set",
    "assignments",
    multiple=True,
    metavar="SECTION.KEY=VALUE",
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
dt_option = click.option(
    "--dt", type=float, callback=positive, help="Time step, s (default: the engine's, from the scenario)."
)
velocity_option = click.option(
    "--velocity", type=float, callback=finite, help="Upward fluid velocity, m/s (default: [flow] velocity)."
)
seed_option = click.option(
    "--seed", type=click.IntRange(min=0), help="Seed of the random packing (default: [particles] seed)."
)


def _count(ctx, param, value):
    """A count given as 1e9 or 1000000000."""
    if value is None:
        return None
    try:
        n = float(value)
    except ValueError:
        n = math.nan
    if not (math.isfinite(n) and n >= 1):
        raise click.BadParameter(f"must be a number of at least 1, got {value!r}")
    return n


max_steps_option = click.option(
    "--max-steps",
    callback=_count,
    default=f"{MAX_STEPS:g}",
    show_default=True,
    metavar="N",
    help="Refuse a run of more engine steps than this (t_end / dt x substeps).",
)
dump_option = click.option(
    "--dump",
    type=float,
    callback=positive,
    metavar="EVERY",
    help="Write the trajectory every EVERY s of bed time: trajectory.extxyz (OVITO, ASE) and "
    "trajectory.xdmf with trajectory.h5 (ParaView); needs pip install 'pymunkbed[io]'.",
)
checkpoint_option = click.option(
    "--checkpoint-every",
    type=float,
    callback=positive,
    metavar="T",
    help="Write checkpoint.npz every T s of bed time (rounded up to whole "
    "sample intervals), from which --resume continues a killed run.",
)


def shown(folder, *names: str) -> str:
    """``folder/first, second, …`` as a user reads it (no leading "/" for --out '')."""
    return ", ".join([os.path.join(str(folder), names[0]), *names[1:]])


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
    "--until",
    type=click.Choice(STOPS),
    help="Stop at t_end (the paper's protocol), or once the bed is steady, t_end staying the upper bound "
    "(default: [run] stop).",
)


class NumberOrAuto(click.ParamType):
    """A number of at least 0, or the word ``auto``."""

    name = "number|auto"

    def convert(self, value, param, ctx):
        if value == "auto" or isinstance(value, float):
            return value
        try:
            number = float(value)
        except ValueError:
            self.fail(f"must be a number or 'auto', got {value!r}", param, ctx)
        if not math.isfinite(number) or number < 0:
            self.fail(f"must be a finite number of at least 0, or 'auto', got {value!r}", param, ctx)
        return number


def _flag_type(kind):
    if isinstance(kind, tuple):
        return click.Choice(kind)
    if kind in ("posint", "nonnegint"):
        return click.IntRange(min=1 if kind == "posint" else 0)
    if kind == "nonneg_or_auto":
        return NumberOrAuto()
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
        chosen = {
            flag: (flags[flag][0].key, value, flags[flag][1]) for flag, value in given.items() if value is not None
        }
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
    """The scenario (default: the embedded paper.toml) with ``--set`` applied; each
    value outside its physical range is a one-line warning on stderr."""
    with bad_input(), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScenarioWarning)
        sc = load_scenario(scenario, assignments)
    for w in caught:
        if issubclass(w.category, ScenarioWarning):
            click.echo(f"Warning: {w.message}", err=True)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return sc


#: The variables in which MPI launchers (Open MPI, MPICH and Intel MPI, MVAPICH, Slurm's srun) give a rank.
RANK_VARIABLES = ("OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK", "MV2_COMM_WORLD_RANK", "SLURM_PROCID")


def rank() -> int:
    """This process's MPI rank as its launcher gives it (0 outside MPI): under
    ``mpirun -n K`` every rank runs the command, and one of them speaks."""
    for name in RANK_VARIABLES:
        value = os.environ.get(name, "")
        if value.isdigit():
            return int(value)
    return 0


def say(text: str) -> None:
    """A line on stderr (a cost, a pour's progress), from rank 0 only."""
    if rank() == 0:
        click.echo(text, err=True)


def progress_bar(label: str, length: int = 1000, unit: str = "steps"):
    """A progress bar on a terminal; elsewhere (a pipe, a log file) a line every
    :data:`PROGRESS_EVERY` s with the percent done, the rate in ``unit``/s and the
    ETA; nothing on an MPI rank other than 0. Returns ``(update, close)``;
    ``update(done, total)`` reports done of total."""
    if rank() != 0:
        return (lambda done, total: None), (lambda: None)
    if not sys.stderr.isatty():
        return _progress_lines(label, unit), (lambda: None)
    bar = click.progressbar(length=length, label=label, file=sys.stderr, show_eta=True)
    bar.__enter__()
    state = {"at": 0}

    def update(done, total):
        at = int(length * min(done, total) / max(total, 1))  # never past the end
        bar.update(at - state["at"])
        state["at"] = at

    return update, (lambda: bar.__exit__(None, None, None))


def _progress_lines(label: str, unit: str):
    first: list = []  # (time, done) at the first report: the rate leaves out the start-up
    start = time.monotonic()
    last = [start]

    def update(done, total):
        now = time.monotonic()
        if not first:
            first.append((now, done))
        if now - last[0] < PROGRESS_EVERY or total <= 0:
            return
        last[0] = now
        done = min(done, total)  # an estimate of the total that fell short never shows past 100 %
        t0, d0 = first[0]
        if now - t0 < 1e-3 or done <= d0:  # the first report itself: the rate since the start
            t0, d0 = start, 0
        rate = (done - d0) / (now - t0) if now > t0 else 0.0
        if done >= total:
            eta = "done"
        else:
            eta = f"ETA {_duration((total - done) / rate)}" if rate > 0 else "ETA unknown"
        click.echo(
            f"{label}: {100 * done / total:.0f}% ({done:,.0f}/{total:,.0f} {unit}), {rate:.3g} {unit}/s, {eta}",
            err=True,
        )

    return update


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
