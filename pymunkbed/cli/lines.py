"""The lines the CLI prints about a run: its cost before it starts
(:func:`cost_line`, :func:`fluid_line`) and its result (:func:`one_line`)."""

from __future__ import annotations

import math

from .. import costs, engines, fluids, memory
from ..preparation import Prepared, expected, peak_memory

#: Where an estimate comes from, as the cost line says it (see :mod:`pymunkbed.costs`).
_BASIS = {
    "measured": "±{:.0%}, as this scene's earlier runs here",
    "interpolated": "±{:.0%}, from this scene's earlier runs here at other velocities",
    "timed": "timed as the bed starts; once it lifts, up to twice that",
}
_POINTS = {"measured": "as earlier runs here", "interpolated": "from earlier runs here", "timed": "timed as they start"}


def cost_line(prep: Prepared, per_step: float, timed: int) -> str:
    """The steps of a run and its estimated wall time (:func:`estimate`), in one line."""
    c = prep.choice
    sub = f" in {prep.substeps} substeps" if prep.substeps > 1 else ""
    steady = prep.inputs.get("until") == "steady"
    head = f"{prep.steps:,} steps of dt = {c.dt:.3g} s{sub} ({c.dt_source}) to t_end = {prep.t_end:g} s"
    head += " at most (it stops once the bed is steady)" if steady else ""
    if not timed or not math.isfinite(per_step):
        return head + "; no estimate (the scene stops at once)"
    cost, basis, plus = expected(prep, per_step)
    why = _BASIS[basis].format(plus)
    about = "at most about" if steady and basis != "measured" else "about"
    line = (
        f"{head}: {about} {duration(cost)} of wall time ({why}; "
        f"{per_step * 1e6:.3g} us a step over {timed:,} timed steps)"
    )
    need = peak_memory(prep.scenario, c.name, prep.inputs.get("dump") is not None)
    return line if need is None else f"{line}, peak memory about {memory.size(need)}"


def sweep_cost_line(cost: dict, refine: bool = False) -> str:
    """A sweep's cost before it starts (:func:`pymunkbed.sweep.estimate.sweep_cost`)."""
    n, w = cost["points"], cost["workers"]
    if not n:
        return "sweep: every point is finished here already; nothing to run" + (" but --refine" if refine else "")
    how = ", ".join(f"{k} {_POINTS[b]}" for b, k in sorted(cost["bases"].items()))
    plus = "up to twice that" if "timed" in cost["bases"] else f"±{cost['uncertainty']:.0%}"
    tail = ", then the --refine rounds" if refine else ""
    return (
        f"sweep: {n} point{'s' if n != 1 else ''} to run on {w} worker{'s' if w != 1 else ''}: "
        f"about {duration(cost['seconds'])} of wall time ({plus}; {how}){tail}"
    )


def job_cost_line(head: str, seconds: float | None, first: str = "the next is told this one's time") -> str:
    """A whole command's cost before it starts (a tradeoff's, a validation's): ``head``
    (its name and count), then the time it took here before, or that it has none
    yet (``first``: what to say beside that)."""
    if seconds is None:
        return f"{head}; no estimate yet: its first run on this machine ({first})"
    plus = costs.UNCERTAINTY["measured"]
    return f"{head}: about {duration(seconds)} of wall time (±{plus:.0%}, as it took here before)"


def duration(seconds: float) -> str:
    """``7.4 s``, ``12 min``, ``3.2 h``: a wall time as a cost line says it."""
    if seconds < 90:
        return f"{seconds:.2g} s"
    return f"{seconds / 60:.2g} min" if seconds < 5400 else f"{seconds / 3600:.3g} h"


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
