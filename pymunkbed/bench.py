"""Particle-steps per second of each engine, at growing bed sizes, on two beds.

- ``resting``: the paper's bed (liquid, Stokes drag, v_f = 30 m/s, so at rest on
  the floor);
- ``active``: a fluidized gas bed whose particles keep moving: 1040 particles of
  d = 1.2 mm and ρ_p = 1000 kg/m³ in a box 40 d wide and 0.12 m tall (and d
  thick), k_N = 200 N/m, the paper's gas under Gidaspow's drag at 0.9 m/s (about
  twice its Wen–Yu u_mf), [run] dt = 1e-4 s.

The box is widened in proportion to N, so each bed keeps its height and its shape. Each measurement first settles the bed and compiles any
kernels, then times the engine stepped through the :class:`Simulation` for
``seconds`` of wall time (in chunks that double until the time is reached). With
``sample`` it also takes a timeseries sample every ``sample`` steps, as a run does,
and reports the share of the time the samples took. Every record has the
process's peak resident memory so far (bench measures the sizes smallest first).
"""

from __future__ import annotations

import resource
import time
import warnings
from pathlib import Path

import numpy as np

from . import engines as registry
from .errors import ScenarioWarning
from .preparation import choose_engine
from .reporters import Timeseries
from .results import write_json
from .scenario import RANGES, load_scenario
from .scene import build_scene
from .simulation import Simulation

DEFAULT_NS = (90, 1_000, 10_000, 100_000)
BEDS = ("resting", "active")
ACTIVE_D, ACTIVE_N, ACTIVE_U = 1.2e-3, 1040, 0.9  # m, particles, m/s
ACTIVE = (
    "particles.density=1000.0",
    f"particles.diameter={ACTIVE_D}",
    f"box.thickness={ACTIVE_D}",
    "box.height=0.12",
    "contact.stiffness=200.0",
    "run.dt=1e-4",
    "flow.drag=gidaspow",
)


def bed_scenario(n: int, base=None):
    """The paper's scenario with N particles in a box widened by N/90."""
    base = base or load_scenario()
    width = base.box.width * max(1.0, n / base.particles.count)
    return base.with_overrides(f"particles.count={n}", f"box.width={width!r}")


def bed_scene(n: int, bed: str = "resting"):
    """(scenario, scene) of the ``bed`` ("resting" or "active") with N particles."""
    if bed not in BEDS:
        raise ValueError(f"unknown bed {bed!r}; known: {', '.join(BEDS)}")
    # The box is bench's own, widened with N: past the physical range of [box] width (a
    # ScenarioWarning that would blame the user's file) it is said in the record instead.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        if bed == "resting":
            sc = bed_scenario(n)
            return sc, build_scene(sc, "liquid", 30.0)
        width = 40 * ACTIVE_D * max(1.0, n / ACTIVE_N)
        sc = load_scenario(overrides=[*ACTIVE, f"particles.count={n}", f"box.width={width!r}"])
        return sc, build_scene(sc, "gas", ACTIVE_U)


def box_note(sc) -> str | None:
    """What bench did to the box, where it leaves [box] width's physical range."""
    bounds, width = RANGES["box"]["width"], sc.box.width
    if bounds.lo <= width <= bounds.hi:
        return None
    return (
        f"bench widened the box to {width:.6g} m for N = {sc.particles.count:,} (outside {bounds.lo:g}–{bounds.hi:g} m)"
    )


def measure(
    engine: str,
    n: int,
    seconds: float = 2.0,
    bed: str = "resting",
    options: dict | None = None,
    sample: int | None = None,
) -> dict:
    """Time one engine, with ``options`` of its own, on an N-particle ``bed`` for
    ``seconds`` of wall time; with a timeseries sample every ``sample`` steps."""
    sc, scene = bed_scene(n, bed)
    choice = choose_engine(sc, scene, engine, options=options)
    dt = choice.dt
    series = [Timeseries(scene, sample)] if sample else []
    sim = Simulation(scene, choice.build(scene), reporters=series)
    # Settle into contact (the lattice starts with a hair of clearance) and warm up.
    # Step counts come from the clock: shared(), so that under MPI every rank takes the same ones.
    t0 = time.perf_counter()
    sim.run(5)
    per_step = sim.engine.shared((time.perf_counter() - t0) / 5)
    # The active bed needs 0.1 s to get moving (at most 5 s of wall time here).
    settle, wall_cap = (0.02, 0.5) if bed == "resting" else (0.1, 5.0)
    sim.run(max(5, min(int(wall_cap / max(per_step, 1e-9)), int(settle / dt))))
    t0 = time.perf_counter()
    sim.run(2)
    per_step = sim.engine.shared((time.perf_counter() - t0) / 2)
    # Time inside the engine's own library step, where the engine measures it (Chipmunk's, LAMMPS's).
    inside0 = getattr(sim.engine, "library_seconds", None)
    engine0, steps, reason = sim.wall, 0, None
    chunk = max(1, int(0.05 * seconds / max(per_step, 1e-9)))
    t0 = time.perf_counter()
    while True:  # chunks that double, the last cut to land on `seconds` (rank 0's clock under MPI)
        if sample:  # whole sample intervals: every run() samples at its end, as a run's last step
            chunk = max(sample, round(chunk / sample) * sample)
        reason = sim.run(chunk)
        steps += chunk
        elapsed = sim.engine.shared(time.perf_counter() - t0)
        if reason or elapsed >= seconds:
            break
        chunk = max(1, min(2 * chunk, int((seconds - elapsed) * steps / elapsed) + 1))
    wall = time.perf_counter() - t0
    record = {
        "engine": engine,
        "bed": bed,
        "options": dict(options or {}),
        "n": n,
        "steps": steps,
        "dt": dt,
        "wall_time_s": wall,
        "particle_steps_per_s": n * steps / wall,
        "status": reason or "ok",
        "ranks": sim.engine.ranks,
    }
    if sample:
        record["sample_every"] = sample
        record["sampling_fraction"] = max(0.0, 1 - (sim.wall - engine0) / wall)  # outside the engine's steps
    record["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    note = box_note(sc)
    if note:
        record["note"] = note
    if inside0 is not None:
        inside = sim.engine.library_seconds - inside0
        record["library_step_s"] = inside
        record["outside_library_fraction"] = max(0.0, 1 - inside / wall)
    record["writes_output"] = sim.engine.writes_output
    return record


def scaling_exponent(records: list[dict], engine: str, n_min: int = 1000, bed: str = "resting") -> float | None:
    """Slope of log(time per step) against log N, for N ≥ n_min."""
    pts = [
        (r["n"], r["wall_time_s"] / r["steps"])
        for r in records
        if r["engine"] == engine and r["n"] >= n_min and r.get("bed", "resting") == bed and not r.get("options")
    ]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def bench(
    engines=None,
    ns=DEFAULT_NS,
    seconds: float = 2.0,
    out: str | Path | None = None,
    progress=None,
    beds=BEDS,
    options: dict | None = None,
    sample: int | None = None,
) -> dict:
    """Measure every engine (default: every one available) at every N (smallest
    first) on every bed; ``options`` (an engine's own, e.g. ``{"threads": 2}``) go to
    the engines that have them; ``sample``: a timeseries sample every that many
    steps. Writes ``bench.json`` into ``out``. Under MPI every rank measures;
    ``result["writer"]`` says whether this one wrote (and should print)."""
    engines = tuple(engines or registry.available())
    records, writer = [], True
    for engine in engines:
        own = registry.get(engine).declared(options or {})
        for bed in beds:
            for n in sorted(ns):  # the peak memory so far is then this size's
                records.append(measure(engine, n, seconds, bed, own, sample))
                writer = records[-1].pop("writes_output") and writer
                if progress and writer:
                    progress(records[-1])
    result = {
        "records": records,
        "scaling_exponent": {e: scaling_exponent(records, e) for e in engines},
        "scaling_exponent_active": {e: scaling_exponent(records, e, bed="active") for e in engines},
    }
    if out is not None and writer:
        Path(out).mkdir(parents=True, exist_ok=True)
        write_json(Path(out) / "bench.json", result)
    return {**result, "writer": writer}


def table(result: dict) -> str:
    lines = [
        f"{'engine':16s} {'bed':8s} {'options':16s} {'N':>8s} {'ranks':>5s} {'steps':>7s} {'dt (s)':>9s} "
        f"{'wall (s)':>9s} {'particle-steps/s':>17s} {'outside library':>16s} {'sampling':>9s} {'peak MB':>8s}"
    ]
    for r in result["records"]:
        frac = f"{100 * r['outside_library_fraction']:.1f} %" if "outside_library_fraction" in r else "-"
        sampling = f"{100 * r['sampling_fraction']:.1f} %" if "sampling_fraction" in r else "-"
        opts = ",".join(f"{k}={v}" for k, v in r.get("options", {}).items()) or "-"
        lines.append(
            f"{r['engine']:16s} {r.get('bed', 'resting'):8s} {opts:16s} {r['n']:8d} {r['ranks']:5d} "
            f"{r['steps']:7d} {r['dt']:9.2e} {r['wall_time_s']:9.2f} {r['particle_steps_per_s']:17.3e} "
            f"{frac:>16s} {sampling:>9s} {r.get('peak_rss_bytes', 0) / 1e6:8.0f}"
        )
    for key, bed in (("scaling_exponent", "resting"), ("scaling_exponent_active", "active")):
        for e, k in result.get(key, {}).items():
            if k is not None:
                lines.append(f"{e}, {bed} bed: cost per step grows as N^{k:.2f} (N ≥ 1000)")
    return "\n".join(lines)
