"""``pymunkbed check``: a scene's time scales and the limit that binds."""

from __future__ import annotations

import math
import sys

import click

from ..preparation import estimate, prepare
from ..stability import binding, largest_safe_dt
from .lines import cost_line, fluid_lines
from .options import (
    bad_input,
    dt_option,
    engine_flags,
    engine_option,
    load,
    max_steps_option,
    own_options,
    scenario_argument,
    set_option,
    t_end_option,
    velocity_option,
)
from .run import substeps_option


@click.command("check")
@scenario_argument
@click.option("--fluid", help="Fluid name from the scenario, or 'none' (default: [flow] fluid).")
@velocity_option
@engine_option
@engine_flags
@dt_option
@t_end_option
@substeps_option
@max_steps_option
@set_option
def check_command(scenario, fluid, velocity, engine, engine_options, dt, t_end, substeps, max_steps, assignments):
    """Print SCENARIO's time scales, one per line, the limit that binds, and the
    run's steps with its wall time estimated from a short timing of the scene.

    Exit status 0 if `pymunkbed run` would accept the settings, 2 if it would refuse them.
    """
    sc = load(scenario, assignments)
    options = own_options(engine_options, engine or sc.engine)
    with bad_input():
        # unsafe=True: the refusal comes back to be printed below the time scales.
        prep = prepare(
            sc,
            fluid,
            velocity,
            t_end=t_end,
            dt=dt,
            engine=engine,
            substeps=substeps,
            unsafe=True,
            on_warning=lambda m: None,
            max_steps=max_steps,
            **options,
        )
    scene, choice, n, findings, refused = prep.scene, prep.choice, prep.substeps, prep.findings, prep.refused
    fl = scene.fluid
    step = choice.dt
    sub = f", {n} substeps of {step / n:.3g} s" if n > 1 else ""
    click.echo(
        f"{sc.source}: {choice.label}, {fl.name + f' v_f={scene.fluid_velocity:g} m/s' if fl else 'no fluid'}, "
        f"dt {step:.3g} s{sub}"
    )
    for f in findings:
        click.echo(f.line())
    f = binding(findings)
    safe = largest_safe_dt(findings)
    if f is not None and f.parameter == "stiffness":
        click.echo(f"binding limit: {f.label}; smallest safe stiffness {f.safe_stiffness:.3g} N/m")
    elif f is not None and math.isfinite(safe):
        click.echo(f"binding limit: {f.label}; largest safe dt {safe:.3g} s")
    else:
        click.echo("binding limit: none (no particle moves, no contact limit)")
    if refused:
        click.echo(f"Error: {refused}", err=True)
        sys.exit(2)
    with bad_input():
        per_step, timed = estimate(prep)
        click.echo(cost_line(prep, per_step, timed))
        for line in fluid_lines(prep, per_step):
            click.echo(line)
    click.echo("safe")
