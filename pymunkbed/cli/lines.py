"""The lines the CLI prints about a run: its cost before it starts
(:func:`cost_line`, :func:`fluid_line`) and its result (:func:`one_line`)."""

from __future__ import annotations

import math

from .. import engines, fluids, memory
from ..preparation import Prepared, peak_memory


def cost_line(prep: Prepared, per_step: float, timed: int) -> str:
    """The steps of a run and its estimated wall time (:func:`estimate`), in one line."""
    c = prep.choice
    sub = f" in {prep.substeps} substeps" if prep.substeps > 1 else ""
    head = f"{prep.steps:,} steps of dt = {c.dt:.3g} s{sub} ({c.dt_source}) to t_end = {prep.t_end:g} s"
    if not timed or not math.isfinite(per_step):
        return head + "; no estimate (the scene stops at once)"
    wall = per_step * prep.steps
    shown = f"{wall:.2g} s" if wall < 90 else (f"{wall / 60:.2g} min" if wall < 5400 else f"{wall / 3600:.3g} h")
    line = f"{head}: about {shown} of wall time ({per_step * 1e6:.3g} us a step over {timed:,} timed steps)"
    need = peak_memory(prep.scenario, c.name)
    return line if need is None else f"{line}, peak memory about {memory.size(need)}"


def fluid_lines(prep: Prepared, per_step: float) -> list[str]:
    """The scene's fluid model's lines (a coupled fluid's grid and the cost of a
    coupling, against the engine's steps between couplings)."""
    return prep.scene.fluid_model.check_lines(prep, per_step)


def _flow(fluid: str | None, velocity: float) -> str:
    """``liquid v_f=60 m/s``, or ``no fluid`` (a velocity without a fluid moves nothing)."""
    return "no fluid" if fluid in (None, "none") else f"{fluid} v_f={velocity:g} m/s"


def one_line(summary: dict) -> str:
    """The line ``pymunkbed run`` prints at the end."""
    s = summary
    head = {"ok": "", "interrupted": "INTERRUPTED: "}.get(s["status"], "FAILED: ")
    head = head + s["reason"] + " | " if s["status"] != "ok" else ""
    return (
        f"{head}{s['engine']} {_flow(s['fluid'], s['fluid_velocity'])}: "
        f"mean height {s['mean_height']:.4g} m, max {s['max_height']:.4g} m, "
        f"{s['n_in_box']}/{s['n_particles']} in box, max overlap {100 * s['max_overlap']:.2f}% d, "
        f"{s['steps']} steps in {s['wall_time_s']:.2f} s"
        + (f" (resumed from t = {s['resumed_from']['t']:.6g} s)" if "resumed_from" in s else "")
        + (f", steady from t = {s['averaged_over'][0]:.3g} s" if s.get("stopped") == "steady" else "")
        + (", not steady by t_end" if s.get("steady") is False and s["status"] == "ok" else "")
        + "".join(fluids.get(name).note(s) for name in fluids.available())  # its block's model speaks
        + engines.get(s["engine"]).summary_note(s)
    )
