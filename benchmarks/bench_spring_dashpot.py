"""Particle-steps per second of the spring-dashpot engine, one core.

    .venv/bin/python benchmarks/bench_spring_dashpot.py [--seconds 2]

N = 90 is the paper's bed; N = 10,000 widens the box in proportion
(box.width = 0.15 m × N/90) so the bed keeps its ~7 rows. Each case runs the
liquid bed at v_f = 0 (a packed bed: every particle in contact) and at
v_f = 60 m/s (lifting) with dt = t_c/50. The first call compiles (or loads the
numba cache); it is timed apart, then the steps are timed after a warm-up.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # the kernels are serial; make sure of one core

from pymunkbed import build_scene, load_scenario  # noqa: E402
from pymunkbed.engines.spring_dashpot import SpringDashpotEngine  # noqa: E402


def bench(n: int, velocity: float, integrator: str, seconds: float) -> tuple[float, float, int]:
    """(first-call time s, particle-steps/s, steps timed)."""
    width = 0.15 * n / 90
    sc = load_scenario(overrides=[f"particles.count={n}", f"box.width={width!r}"])
    scene = build_scene(sc, "liquid", velocity)
    dt = scene.contact_duration() / sc.engine_options("spring-dashpot")["steps_per_contact"]
    t0 = time.perf_counter()
    eng = SpringDashpotEngine(scene, dt, integrator)
    eng.advance(1)
    first = time.perf_counter() - t0
    # Warm up into a settled state, and size the timed run to about `seconds`.
    steps = 10
    while True:
        t0 = time.perf_counter()
        reason = eng.advance(steps)
        wall = time.perf_counter() - t0
        if reason:
            raise RuntimeError(reason)
        if wall > 0.2:
            break
        steps *= 4
    steps = max(1, int(steps * seconds / wall))
    t0 = time.perf_counter()
    reason = eng.advance(steps)
    wall = time.perf_counter() - t0
    if reason:
        raise RuntimeError(reason)
    return first, n * steps / wall, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="timed wall time per case, s")
    ap.add_argument("--integrators", default="semi-implicit-euler,velocity-verlet,euler")
    args = ap.parse_args()
    print(f"{'N':>6} {'v_f m/s':>8} {'integrator':<20} {'first call s':>12} {'steps':>9} {'particle-steps/s':>17}")
    for n in (90, 10_000):
        for velocity in (0.0, 60.0):
            for integrator in args.integrators.split(","):
                first, rate, steps = bench(n, velocity, integrator, args.seconds)
                print(f"{n:>6} {velocity:>8g} {integrator:<20} {first:>12.3f} {steps:>9} {rate:>17.3e}", flush=True)


if __name__ == "__main__":
    main()
