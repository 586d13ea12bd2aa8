"""Particle-steps per second of each engine, at growing bed sizes.

The scene is the paper's bed (liquid, v_f = 30 m/s, so at rest on the floor)
with the box widened in proportion to N, so the bed keeps its height
(about seven rows) and its shape. Each measurement first settles the bed and
compiles any kernels, then times ``advance`` alone.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from . import engines as registry
from .results import write_json
from .runner import choose_engine
from .scenario import load_scenario
from .scene import build_scene
from .simulation import Simulation

DEFAULT_NS = (90, 1_000, 10_000, 100_000)


def bed_scenario(n: int, base=None):
    """The paper's scenario with N particles in a box widened by N/90."""
    base = base or load_scenario()
    width = base.box.width * max(1.0, n / base.particles.count)
    return base.with_overrides(f"particles.count={n}", f"box.width={width!r}")


def measure(engine: str, n: int, seconds: float = 2.0, velocity: float = 30.0) -> dict:
    """Time one engine on an N-particle bed for about ``seconds`` of wall time."""
    sc = bed_scenario(n)
    scene = build_scene(sc, "liquid", velocity)
    choice = choose_engine(sc, scene, engine)
    dt = choice.dt
    sim = Simulation(scene, choice.build(scene))
    # Settle into contact (the lattice starts with a hair of clearance) and warm up.
    # Step counts come from the clock: shared(), so that under MPI every rank takes the same ones.
    t0 = time.perf_counter()
    sim.run(5)
    per_step = sim.engine.shared((time.perf_counter() - t0) / 5)
    sim.run(max(5, min(int(0.5 / max(per_step, 1e-9)), int(0.02 / dt))))
    t0 = time.perf_counter()
    sim.run(2)
    per_step = sim.engine.shared((time.perf_counter() - t0) / 2)
    steps = max(3, int(seconds / max(per_step, 1e-9)))
    # Time inside the engine's own library step, where the engine measures it (Chipmunk's, LAMMPS's).
    inside0 = getattr(sim.engine, "library_seconds", None)
    t0 = time.perf_counter()
    reason = sim.run(steps)
    wall = time.perf_counter() - t0
    record = {
        "engine": engine, "n": n, "steps": steps, "dt": dt, "wall_time_s": wall,
        "particle_steps_per_s": n * steps / wall, "status": reason or "ok", "ranks": sim.engine.ranks,
    }
    if inside0 is not None:
        inside = sim.engine.library_seconds - inside0
        record["library_step_s"] = inside
        record["outside_library_fraction"] = max(0.0, 1 - inside / wall)
    record["writes_output"] = sim.engine.writes_output
    return record


def scaling_exponent(records: list[dict], engine: str, n_min: int = 1000) -> float | None:
    """Slope of log(time per step) against log N, for N ≥ n_min."""
    pts = [(r["n"], r["wall_time_s"] / r["steps"]) for r in records if r["engine"] == engine and r["n"] >= n_min]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def bench(engines=None, ns=DEFAULT_NS, seconds: float = 2.0, out: str | Path | None = None, progress=None) -> dict:
    """Measure every engine (default: every one available) at every N; write
    ``bench.json`` into ``out``. Under MPI every rank measures; ``result["writer"]``
    says whether this one wrote (and should print)."""
    engines = tuple(engines or registry.available())
    records, writer = [], True
    for engine in engines:
        for n in ns:
            records.append(measure(engine, n, seconds))
            writer = records[-1].pop("writes_output") and writer
            if progress and writer:
                progress(records[-1])
    result = {
        "records": records,
        "scaling_exponent": {e: scaling_exponent(records, e) for e in engines},
    }
    if out is not None and writer:
        Path(out).mkdir(parents=True, exist_ok=True)
        write_json(Path(out) / "bench.json", result)
    return {**result, "writer": writer}


def table(result: dict) -> str:
    lines = [f"{'engine':16s} {'N':>8s} {'ranks':>5s} {'steps':>7s} {'dt (s)':>9s} {'wall (s)':>9s} "
             f"{'particle-steps/s':>17s} {'outside library':>16s}"]
    for r in result["records"]:
        frac = f"{100 * r['outside_library_fraction']:.1f} %" if "outside_library_fraction" in r else "-"
        lines.append(f"{r['engine']:16s} {r['n']:8d} {r['ranks']:5d} {r['steps']:7d} {r['dt']:9.2e} "
                     f"{r['wall_time_s']:9.2f} {r['particle_steps_per_s']:17.3e} {frac:>16s}")
    for e, k in result["scaling_exponent"].items():
        if k is not None:
            lines.append(f"{e}: cost per step grows as N^{k:.2f} (N ≥ 1000)")
    return "\n".join(lines)
