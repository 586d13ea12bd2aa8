"""Particle-steps per second of the spring-dashpot engine, by thread count.

    .venv/bin/python benchmarks/bench_spring_dashpot.py [--seconds 2] [--threads 1,2] [--n 90,10000]

N = 90 is the paper's bed; larger N widen the box in proportion
(box.width = 0.15 m × N/90) so the bed keeps its ~7 rows. Each case runs the
liquid bed at v_f = 0 (a packed bed: every particle in contact) and at
v_f = 60 m/s (lifting) with dt = t_c/50. The first call compiles (or loads the
numba cache); it is timed apart, then the steps are timed after a warm-up.
The rate is particle-steps per second of wall time, and, for one thread, also
per second of this process's CPU time, which other jobs on a shared machine
disturb far less.
"""

from __future__ import annotations

import argparse
import time

from pymunkbed import build_scene, load_scenario
from pymunkbed.engines.spring_dashpot import SpringDashpotEngine


def bench(n: int, velocity: float, integrator: str, seconds: float, threads: int = 1) -> tuple[float, float, float, int]:
    """(first-call time s, particle-steps per wall s, per CPU s, steps timed)."""
    width = 0.15 * n / 90
    sc = load_scenario(overrides=[f"particles.count={n}", f"box.width={width!r}"])
    scene = build_scene(sc, "liquid", velocity)
    dt = scene.contact_duration() / sc.engine_options("spring-dashpot")["steps_per_contact"]
    t0 = time.perf_counter()
    eng = SpringDashpotEngine(scene, dt, integrator, threads)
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
    t0, c0 = time.perf_counter(), time.process_time()
    reason = eng.advance(steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    if reason:
        raise RuntimeError(reason)
    return first, n * steps / wall, n * steps / cpu, steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="timed wall time per case, s")
    ap.add_argument("--integrators", default="semi-implicit-euler,velocity-verlet,euler")
    ap.add_argument("--threads", default="1", help="comma-separated thread counts")
    ap.add_argument("--n", default="90,10000", help="comma-separated bed sizes")
    args = ap.parse_args()
    print(f"{'N':>7} {'v_f m/s':>8} {'integrator':<20} {'threads':>7} {'first call s':>12} {'steps':>9} "
          f"{'per wall s':>11} {'per CPU s':>11}")
    for n in (int(x) for x in args.n.split(",")):
        for velocity in (0.0, 60.0):
            for integrator in args.integrators.split(","):
                for threads in (int(x) for x in args.threads.split(",")):
                    first, rate, cpu_rate, steps = bench(n, velocity, integrator, args.seconds, threads)
                    per_cpu = f"{cpu_rate:11.3e}" if threads == 1 else f"{'-':>11}"
                    print(f"{n:>7} {velocity:>8g} {integrator:<20} {threads:>7} {first:>12.3f} {steps:>9} "
                          f"{rate:11.3e} {per_cpu}", flush=True)


if __name__ == "__main__":
    main()
