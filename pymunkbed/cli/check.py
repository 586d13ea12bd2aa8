"""``pymunkbed check``: a scene's time scales and the limit that binds."""

from __future__ import annotations

import math
import sys

import click

from ..runner import choose_engine, stability_check
from ..scene import build_scene
from ..stability import binding, largest_safe_dt
from .options import (bad_input, dt_option, engine_flags, engine_option, load, own_options, scenario_argument,
                      set_option, velocity_option)
from .run import substeps_option


@click.command("check")
@scenario_argument
@click.option("--fluid", help="Fluid name from the scenario, or 'none' (default: [flow] fluid).")
@velocity_option
@engine_option
@engine_flags
@dt_option
@substeps_option
@set_option
def check_command(scenario, fluid, velocity, engine, engine_options, dt, substeps, assignments):
    """Print SCENARIO's time scales, one per line, and the limit that binds.

    Exit status 0 if `pymunkbed run` would accept the settings, 2 if it would refuse them.
    """
    sc = load(scenario, assignments)
    options = own_options(engine_options, engine or sc.engine)
    with bad_input():
        scene = build_scene(sc, fluid, velocity)
        choice = choose_engine(sc, scene, engine, dt, options=options)
        n, findings, refused = stability_check(sc, scene, choice, substeps)
    fl = scene.fluid
    step = choice.dt
    sub = f", {n} substeps of {step / n:.3g} s" if n > 1 else ""
    click.echo(f"{sc.source}: {choice.label}, {fl.name if fl else 'no fluid'} v_f={scene.fluid_velocity:g} m/s, "
               f"dt {step:.3g} s{sub}")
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
    click.echo("safe")
