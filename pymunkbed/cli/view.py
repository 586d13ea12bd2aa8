"""``pymunkbed view``: the scene live in a browser, rebuilt as its file is saved."""

from __future__ import annotations

import time
import webbrowser

import click

from .options import bad_input, engine_option, scenario_argument, set_option, velocity_option


@click.command("view")
@scenario_argument
@click.option("--fluid", help="Fluid name from the scenario, or 'none' (default: [flow] fluid).")
@velocity_option
@engine_option
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default=True, help="Port (0: a free one).")
@click.option("--open", "open_browser", is_flag=True, help="Open the page in the default browser.")
@click.option("--fps", type=click.FloatRange(1, 60), default=25, show_default=True, help="Frames sent per second.")
@set_option
def view_command(scenario, fluid, velocity, engine, port, open_browser, fps, assignments):
    """Show SCENARIO (default the paper's Table 1) running, live, in a browser.

    It serves a page on 127.0.0.1 only. The scenario file is watched: saved, the
    scene restarts within about a second; a file it refuses shows its error in the
    page while the last good scene runs on. Ctrl-C stops it.
    """
    from ..view import LiveRun, serve, shutdown

    with bad_input():
        live = LiveRun(scenario, fluid=fluid, velocity=velocity, engine=engine, overrides=assignments, fps=fps)
    try:
        server, _ = serve(live, port)
    except OSError as err:
        live.stop()
        raise click.ClickException(f"--port {port}: cannot listen on 127.0.0.1 ({err.strerror})") from None
    try:  # from here on Ctrl-C stops the server, whenever it comes
        for line in live.warnings:
            click.echo(f"Warning: {line}", err=True)
        click.echo(f"pymunkbed view of {live.path}: {server.url} (Ctrl-C stops it)", err=True)
        if open_browser:
            webbrowser.open(server.url)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        shutdown(server)
    click.echo("view stopped", err=True)
