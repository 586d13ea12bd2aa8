"""What a bed drag law (voidage grid + Re-dependent law) adds to a step.

    python benchmarks/bench_drag.py [--seconds 2] [--repeat 3]

The paper's 90-particle liquid bed, at rest, on both engines: Stokes drag
(the paper's, no voidage) against Gidaspow (cloud-in-cell voidage on a 2 d grid,
re-linearised every step on pymunk, every n ≤ 10 steps on spring-dashpot),
stepped through :class:`pymunkbed.simulation.Simulation`. Alternated in one
process; medians compared.
"""

from __future__ import annotations

import argparse
import statistics
import time

from pymunkbed import build_scene, load_scenario
from pymunkbed.runner import choose_engine
from pymunkbed.simulation import Simulation


def per_step(law: str, engine: str, seconds: float) -> float:
    sc = load_scenario(overrides=[f"flow.drag={law}"])
    # Below each law's u_mf, so the bed stays packed: 30 m/s (Stokes), 0.03 m/s (Gidaspow).
    scene = build_scene(sc, "liquid", 30.0 if law == "stokes" else 0.03)
    choice = choose_engine(sc, scene, engine)
    dt = choice.dt
    # Through the Simulation loop, as a run steps: its drag refresh is the engine's fused one.
    sim = Simulation(scene, choice.build(scene))
    sim.run(int(0.05 / dt))  # settle into contact, compile
    t0 = time.perf_counter()
    sim.run(100)
    steps = max(100, int(seconds / ((time.perf_counter() - t0) / 100)))
    t0 = time.perf_counter()
    sim.run(steps)
    return (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print("paper bed, 90 particles, liquid at rest; median of", args.repeat)
    for engine in ("pymunk", "spring-dashpot"):
        stokes, bed = [], []
        for _ in range(args.repeat):
            stokes.append(per_step("stokes", engine, args.seconds))
            bed.append(per_step("gidaspow", engine, args.seconds))
        s, b = statistics.median(stokes), statistics.median(bed)
        print(
            f"  {engine:15s} stokes {s * 1e6:7.2f} us/step   gidaspow {b * 1e6:7.2f} us/step   "
            f"added {100 * (b / s - 1):5.1f} %"
        )


if __name__ == "__main__":
    main()
