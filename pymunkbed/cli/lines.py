"""The lines the CLI prints about a run: its cost before it starts
(:func:`cost_line`, :func:`fluid_line`) and its result (:func:`one_line`)."""

from __future__ import annotations

import math
import time

from .. import engines
from ..preparation import Prepared


def cost_line(prep: Prepared, per_step: float, timed: int) -> str:
    """The steps of a run and its estimated wall time (:func:`estimate`), in one line."""
    c = prep.choice
    sub = f" in {prep.substeps} substeps" if prep.substeps > 1 else ""
    head = (f"{prep.steps:,} steps of dt = {c.dt:.3g} s{sub} ({c.dt_source}) to t_end = {prep.t_end:g} s")
    if not timed or not math.isfinite(per_step):
        return head + "; no estimate (the scene stops at once)"
    wall = per_step * prep.steps
    shown = f"{wall:.2g} s" if wall < 90 else (f"{wall / 60:.2g} min" if wall < 5400 else f"{wall / 3600:.3g} h")
    return f"{head}: about {shown} of wall time ({per_step * 1e6:.3g} us a step over {timed:,} timed steps)"


def fluid_line(prep: Prepared, per_step: float) -> str | None:
    """The coupled fluid's grid, its coupling interval and the cost of a coupling (a
    deposit, a pressure solve and the exchange, timed at the initial bed), against the
    engine's steps between couplings; None for a scene without one."""
    fluid = prep.scene.coupled_fluid
    if fluid is None:
        return None
    op = fluid.coupling(prep.scene, prep.dt / prep.substeps)
    tau = prep.scene.relaxation_time()
    pos, vel = prep.scene.positions, prep.scene.velocities
    dep = fluid.deposit(pos, vel)
    slip = fluid.solve(dep).slip
    t0, count = time.perf_counter(), 0
    while count < 3 or time.perf_counter() - t0 < 0.05:
        dep = fluid.deposit(pos, vel)
        fluid.exchange(dep, fluid.solve(dep, slip, fluid.iterations))
        count += 1
    cost = (time.perf_counter() - t0) / count
    g = fluid.describe()
    share = ""
    if math.isfinite(per_step) and per_step > 0:
        steps = op.every / prep.substeps
        share = f", {100 * cost / (cost + steps * per_step):.2g}% of the run"
    return (f"fluid grid: {g['cells'][0]} x {g['cells'][1]} cells of {1e3 * g['cell_m'][0]:.3g} x "
            f"{1e3 * g['cell_m'][1]:.3g} mm ({g['cell_diameters']:.3g} d), {g['law']} beta, inlet {g['inlet']}; "
            f"coupled every {op.every} engine steps (n dt = {op.every * prep.dt / prep.substeps:.3g} s, "
            f"tau_p/20 = {tau / 20:.3g} s), {fluid.iterations} pressure solve(s) a coupling: "
            f"{1e3 * cost:.3g} ms a coupling{share}")


def _fluid_note(summary: dict) -> str:
    """A coupled fluid's part of the run's line: its grid, its couplings' cost, ΔP_grid, bubbles."""
    g = summary.get("fluid_grid")
    if not g:
        return ""
    return (f", fluid grid {g['cells'][0]}x{g['cells'][1]} coupled every {g['every_steps']} steps "
            f"({g['seconds']:.3g} s), dP_grid {g['pressure_drop_grid']:.4g} Pa, "
            f"bubble count {g['bubble_count']:.2g}")


def one_line(summary: dict) -> str:
    """The line ``pymunkbed run`` prints at the end."""
    s = summary
    head = {"ok": "", "interrupted": "INTERRUPTED: "}.get(s["status"], "FAILED: ")
    head = head + s["reason"] + " | " if s["status"] != "ok" else ""
    return (
        f"{head}{s['engine']} {s['fluid']} v_f={s['fluid_velocity']:g} m/s: "
        f"mean height {s['mean_height']:.4g} m, max {s['max_height']:.4g} m, "
        f"{s['n_in_box']}/{s['n_particles']} in box, max overlap {100 * s['max_overlap']:.2f}% d, "
        f"{s['steps']} steps in {s['wall_time_s']:.2f} s"
        + (f" (resumed from t = {s['resumed_from']['t']:.6g} s)" if "resumed_from" in s else "")
        + (f", steady from t = {s['averaged_over'][0]:.3g} s" if s.get("stopped") == "steady" else "")
        + (", not steady by t_end" if s.get("steady") is False and s["status"] == "ok" else "")
        + _fluid_note(s)
        + engines.get(s["engine"]).summary_note(s)
    )
