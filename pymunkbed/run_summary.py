"""What ``summary.json`` holds: a run's settings, its status, and the means of its
observables over the averaging window, in SI units (:func:`build_summary`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import __version__, checkpoint, contact, metrics, stability
from .operations import SteadyState
from .preparation import Prepared
from .scene import Scene
from .simulation import Simulation


def stopped_by(sim: Simulation, steady: SteadyState | None) -> str:
    if sim.reason:
        return "interrupted" if sim.reason == "interrupted" else "failed"
    return "steady" if steady is not None and sim.stopped_by is steady else "t_end"


def build_summary(
    prep: Prepared,
    sim: Simulation,
    ts: dict,
    resumed: dict | None,
    out_dir: Path | None,
    snapshot: bool = False,
    steady: SteadyState | None = None,
) -> dict:
    """What ``summary.json`` holds: the run's settings, its status and the averages
    of the last fifth of the run, or of the steady window where it stopped steady
    (SI). A value that is not finite is written as null, and ``nulls`` says why."""
    scenario, scene, choice, findings, refused = prep.scenario, prep.scene, prep.choice, prep.findings, prep.refused
    seed, unsafe = prep.inputs.get("seed"), prep.inputs.get("unsafe", False)
    pos = sim.positions()
    engine_dt = sim.engine.dt
    fl = scene.fluid
    late = ts["t"] >= 0.8 * sim.t - 1e-12
    stopped = stopped_by(sim, steady)
    means = {k: float(np.mean(ts[k][late])) for k in ("mean_height", "max_height", "pressure_drop")}
    if stopped == "steady":
        means = {k: steady.means[k] for k in means}
    status, reason = ("ok", None) if not sim.reason else ("failed", sim.reason)
    if sim.reason == "interrupted":
        status = "interrupted"
        reason = f"interrupted at step {sim.done} of {prep.steps} (t = {sim.t:.6g} s)"
        reason += "; snapshot.png not drawn" if snapshot else ""
        if out_dir is not None and (out_dir / checkpoint.CHECKPOINT).exists():
            reason += f"; checkpoint.npz is there: pymunkbed run --resume {out_dir}"
    out = {
        "status": status,
        "reason": reason,
        "scenario": scenario.source,
        "digest": scenario.digest(),
        "engine": choice.name,
        "fluid": fl.name if fl else "none",
        "fluid_velocity": scene.fluid_velocity,
        "dt": choice.dt,
        "substeps": prep.substeps,
        "engine_dt": engine_dt,
        "t_end": prep.t_end,
        "t_reached": sim.t,
        "stopped": stopped,
        "until": "steady" if steady is not None else "t_end",
        "steady": None if steady is None else stopped == "steady",
        "averaged_over": (
            [steady.since, sim.t] if stopped == "steady" else [float(ts["t"][late][0]) if late.any() else sim.t, sim.t]
        ),
        "steps": sim.done,
        "seed": scenario.particles.seed if seed is None else seed,
        "n_particles": scene.n,
        "n_in_box": int(metrics.in_box(pos, scene.width, scene.height).sum()),
        "mean_height": means["mean_height"],
        "max_height": means["max_height"],
        "pressure_drop": means["pressure_drop"],
        "max_overlap": float(np.nanmax(ts["max_overlap"])),
        "wall_time_s": sim.wall,
        "stiffness": scene.stiffness,
        "damping": scene.damping,
        "restitution_pair": scene.restitution_pair(),
        "restitution_wall": scene.restitution_wall(),
        "contact_duration": scene.contact_duration(),
        "steps_per_contact": scene.contact_duration() / engine_dt,
        "relaxation_time": scene.relaxation_time(),
        "stokes_terminal_velocity": scene.terminal_velocity(),
        "bed_weight_pressure": scene.bed_weight_pressure(),
        "engine_info": sim.engine.info(),
        "stability": {
            "ok": refused is None,
            "unsafe": bool(refused) and unsafe,
            "refusal": refused,
            "largest_safe_dt": _finite(stability.largest_safe_dt(findings)),
            "binding": (lambda f: f.name if f else None)(stability.binding(findings)),
            "findings": [f.as_dict() for f in findings],
        },
        "pymunkbed_version": __version__,
        # A bed of several species, or with friction, says so; a paper scene's summary is as it was.
        **_species_summary(scene, ts, late, sim),
        **(
            {"friction": scene.friction, "max_spin": float(np.abs(sim.engine.angular_velocities()).max())}
            if scene.friction > 0
            else {}
        ),
        # The fluid model's block (a coupled fluid's grid and cost): over the same window.
        **scene.fluid_model.summary(sim, ts, late if stopped != "steady" else ts["t"] >= steady.since - 1e-12),
    }
    if resumed is not None:
        out["resumed_from"] = resumed
    nulls = _nulls(out, scene)
    if nulls:
        out["nulls"] = nulls
    return out


def _nulls(summary: dict, scene: Scene) -> dict:
    """Why each value that JSON will hold as null (not finite) is so, by its path."""
    zeta = contact.damping_ratio(scene.stiffness, scene.damping, float(scene.mass.min()) / 2)
    over = (
        f"the pair contact is over-damped (damping ratio {zeta:.3g} >= 1): it never rebounds, "
        "so its duration is infinite"
    )
    why = {"contact_duration": over, "steps_per_contact": over, "contact_duration_wall": over}
    out = {}

    def walk(value, path, leaf):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{path}.{k}" if path else k, k)
        elif isinstance(value, float) and not math.isfinite(value):
            out[path] = why.get(leaf, f"not finite ({value}): no value to record")

    walk({k: v for k, v in summary.items() if k != "stability"}, "", "")
    return out


def _species_summary(scene: Scene, ts: dict, late: np.ndarray, sim: Simulation) -> dict:
    """Per species: count, mean diameter (m), density (kg/m³), Stokes v_t (m/s), and the
    mean and max centre heights (m) over the averaging window, with the count in the
    box at the end; and the segregation index over the same window."""
    if scene.species is None:
        return {}
    pos = sim.positions()
    v_t = scene.species_terminal_velocities() or {}
    inside = metrics.species_heights(pos, scene.species, len(scene.species_names), scene.width, scene.height)
    out = {}
    for i, name in enumerate(scene.species_names):
        mine = scene.species == i
        out[name] = {
            "count": int(mine.sum()),
            "diameter": float(2 * scene.radius[mine].mean()),
            "density": float(scene.density[mine].mean()),
            "stokes_terminal_velocity": v_t.get(name),
            "mean_height": float(np.mean(ts[f"mean_height_{name}"][late])),
            "max_height": float(np.mean(ts[f"max_height_{name}"][late])),
            "n_in_box": inside[i][2],
        }
    return {"species": out, "segregation_index": float(np.mean(ts["segregation_index"][late]))}


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None
