"""pymunk in a moving bed: where the time goes, and what Chipmunk's settings do.

    python benchmarks/bench_pymunk_active.py [--steps 1000] [--repeat 2]

The bed is ``pymunkbed bench``'s active one (1040 particles of d = 1.2 mm, Gidaspow
gas at 0.9 m/s, dt = 1e-4 s), against the same bed at rest (0.1 m/s). Each setting
is warmed up 0.15 s of bed time (the bed is fluidized by then), then timed; the
time inside Chipmunk's own ``space.step`` is measured apart from ours (the force
pass, the escape check, the batch copies). Settings are run alternately, so that
the ratios hold on a shared machine; the medians are printed.
"""

from __future__ import annotations

import argparse
import statistics
import time

from pymunkbed import build_scene
from pymunkbed.bench import ACTIVE_D, bed_scene
from pymunkbed.runner import choose_engine
from pymunkbed.simulation import Simulation

SETTINGS = {
    "default (bounding-box tree, 10 iterations)": ({}, None),
    "spatial hash, cell 1 d": ({"spatial_hash": 1.0}, None),
    "spatial hash, cell 2 d": ({"spatial_hash": 2.0}, None),
    "spatial hash 2 d, collision_persistence 1": ({"spatial_hash": 2.0}, ("collision_persistence", 1)),
    "spatial hash 2 d, collision_persistence 10": ({"spatial_hash": 2.0}, ("collision_persistence", 10)),
    "bounding-box tree, 3 iterations": ({"iterations": 3}, None),
    "spatial hash 2 d, 3 iterations": ({"spatial_hash": 2.0, "iterations": 3}, None),
}


def measure(velocity: float, options: dict, space_setting, steps: int) -> tuple[float, float, float]:
    """(ms per step, ms inside Chipmunk per step, mean height m) after 0.15 s of warm-up."""
    sc, _ = bed_scene(1040, "active")
    scene = build_scene(sc, "gas", velocity)
    choice = choose_engine(sc, scene, "pymunk", options=options)
    engine = choice.build(scene)
    if space_setting:
        setattr(engine.space, *space_setting)
    sim = Simulation(scene, engine)
    sim.run(int(round(0.15 / choice.dt)))
    inside, t0 = engine.library_seconds, time.perf_counter()
    sim.run(steps)
    wall = time.perf_counter() - t0
    return 1e3 * wall / steps, 1e3 * (engine.library_seconds - inside) / steps, float(sim.positions()[:, 1].mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    print(f"1040 particles, d = {ACTIVE_D * 1e3:g} mm, Gidaspow gas, dt = 1e-4 s; median of {args.repeat}")
    for velocity in (0.1, 0.9):
        runs = {name: [] for name in SETTINGS}
        for _ in range(args.repeat):
            for name, (options, space_setting) in SETTINGS.items():
                runs[name].append(measure(velocity, options, space_setting, args.steps))
        base = statistics.median(r[0] for r in runs[next(iter(SETTINGS))])
        print(f"v_f = {velocity:g} m/s ({'at rest' if velocity < 0.5 else 'fluidized'})")
        for name, rs in runs.items():
            wall = statistics.median(r[0] for r in rs)
            inside = statistics.median(r[1] for r in rs)
            height = statistics.median(r[2] for r in rs)
            print(
                f"  {name:45s} {wall:7.2f} ms/step ({wall / base:5.2f}x), inside Chipmunk {inside:6.2f} ms "
                f"({100 * inside / wall:4.1f} %), mean height {height * 1e3:.2f} mm",
                flush=True,
            )


if __name__ == "__main__":
    main()
