"""Particle-steps per second of the spring-dashpot engine, by thread count.

    .venv/bin/python benchmarks/bench_spring_dashpot.py [--rounds 20] [--threads 1,2] [--n 90,10000]
        [--set contact.friction=0.5] [--velocities 0,60]

N = 90 is the paper's bed; larger N widen the box in proportion
(box.width = 0.15 m × N/90) so the bed keeps its ~7 rows. Each case runs the
liquid bed at v_f = 0 (a packed bed: every particle in contact) and at
v_f = 60 m/s (lifting) with dt = t_c/50. The first call compiles (or loads the
numba cache); it is timed apart. Then one engine per thread count runs short
bursts (about 0.1 s each) in turn, ``--rounds`` times, so that every thread
count sees the same moments of a shared, noisy machine. The rate is
particle-steps per second of wall time: the best burst, and the median one;
the speed-up is the ratio of the best bursts to the first thread count's.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from pymunkbed import build_scene, load_scenario
from pymunkbed.engines.spring_dashpot import SpringDashpotEngine


def engines(n: int, velocity: float, integrator: str, threads: list[int], sets=()) -> tuple[dict, float]:
    """One warmed-up engine per thread count on the same bed, and the first call's time (s).
    ``sets``: more ``--set`` overrides of the scenario (friction, for example)."""
    width = 0.15 * n / 90
    with warnings.catch_warnings():  # a 100,000-particle box is wider than the physical range
        warnings.simplefilter("ignore")
        sc = load_scenario(overrides=[f"particles.count={n}", f"box.width={width!r}", *sets])
    scene = build_scene(sc, "liquid", velocity)
    dt = scene.contact_duration() / sc.engine_options("spring-dashpot")["steps_per_contact"]
    out, first = {}, 0.0
    for t in threads:
        t0 = time.perf_counter()
        out[t] = SpringDashpotEngine(scene, dt, integrator, t)
        out[t].advance(1)
        first = max(first, time.perf_counter() - t0)
        out[t].advance(max(10, 3_000_000 // n))  # into a settled state
    return out, first


def bench(n: int, velocity: float, integrator: str, threads: list[int], rounds: int, sets=()) -> tuple[float, dict]:
    """(first-call time s, {threads: (best, median) particle-steps per wall s})."""
    engs, first = engines(n, velocity, integrator, threads, sets)
    steps = max(10, 1_000_000 // n)  # a burst of about 0.03-0.1 s
    rates = {t: [] for t in threads}
    for _ in range(rounds):
        for t, eng in engs.items():
            t0 = time.perf_counter()
            reason = eng.advance(steps)
            wall = time.perf_counter() - t0
            if reason:
                raise RuntimeError(reason)
            rates[t].append(n * steps / wall)
    return first, {t: (max(r), statistics.median(r)) for t, r in rates.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20, help="bursts per thread count, taken in turn")
    ap.add_argument("--integrators", default="semi-implicit-euler,velocity-verlet,euler")
    ap.add_argument("--threads", default="1", help="comma-separated thread counts")
    ap.add_argument("--n", default="90,10000", help="comma-separated bed sizes")
    ap.add_argument("--velocities", default="0,60", help="comma-separated fluid velocities, m/s")
    ap.add_argument("--set", action="append", default=[], help="a scenario override, as pymunkbed run's --set")
    args = ap.parse_args()
    threads = [int(x) for x in args.threads.split(",")]
    print(
        f"{'N':>7} {'v_f m/s':>8} {'integrator':<20} {'threads':>7} {'first call s':>12} "
        f"{'best per s':>11} {'median per s':>12} {'speed-up':>8}"
    )
    for n in (int(x) for x in args.n.split(",")):
        for velocity in (float(v) for v in args.velocities.split(",")):
            for integrator in args.integrators.split(","):
                first, rates = bench(n, velocity, integrator, threads, args.rounds, args.set)
                for t, (best, median) in rates.items():
                    print(
                        f"{n:>7} {velocity:>8g} {integrator:<20} {t:>7} {first:>12.3f} {best:11.3e} "
                        f"{median:12.3e} {best / rates[threads[0]][0]:8.2f}",
                        flush=True,
                    )


if __name__ == "__main__":
    main()
