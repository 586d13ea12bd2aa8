"""What sampling costs a large bed, and its peak memory, by N.

    .venv/bin/python benchmarks/bench_sampling.py [--n 10000,100000,1000000] [--engine spring-dashpot]

Each N runs in a process of its own (so that its peak resident memory is its own):
the paper's bed widened to a square box of N discs (k = 1e4 N/m), stepped 5 steps to
compile and settle, then ``--rounds`` times 100 steps and one timeseries sample
(``Timeseries.report``, what a run with ``sample_interval`` = 100 steps does).
It prints particle-steps per second of the stepping, the sample's share of
100 steps plus a sample (best round of each), and the process's peak memory
against :func:`pymunkbed.memory.estimate`'s."""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
import warnings


def one(n: int, engine: str, rounds: int) -> dict:
    from pymunkbed import engines, load_scenario, memory
    from pymunkbed.preparation import prepare
    from pymunkbed.reporters import Timeseries

    side = 0.01 * math.sqrt(n / 0.8)  # m: the discs fill ~ 80 % of the box's height
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a box wider than the physical range
        sc = load_scenario(
            overrides=[
                f"particles.count={n}",
                f"box.width={side!r}",
                f"box.height={side!r}",
                "contact.stiffness=1e4",
                f'run.engine="{engine}"',
                "run.t_end=1.0",
            ]
        )
        prep = prepare(sc, unsafe=True, on_warning=lambda message: None)
    sim = prep.simulation()
    sim.run(5)
    series = Timeseries(prep.scene, 100)
    series.report(sim)  # its first allocations
    steps, sample = math.inf, math.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        sim.run(100)
        t1 = time.perf_counter()
        series.report(sim)
        t2 = time.perf_counter()
        steps, sample = min(steps, t1 - t0), min(sample, t2 - t1)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
    return {
        "n": n,
        "rate": n * 100 / steps,
        "sample_share": sample / (steps + sample),
        "peak_bytes": peak,
        "estimate_bytes": memory.estimate(n, engines.get(engine).bytes_per_particle),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="10000,100000,1000000")
    ap.add_argument("--engine", default="spring-dashpot")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.engine, args.rounds)))
        return
    print(f"{'N':>9} {'particle-steps/s':>17} {'sampling share':>15} {'peak MB':>8} {'estimate MB':>11}")
    for n in (int(x) for x in args.n.split(",")):
        cmd = [sys.executable, __file__, "--one", str(n), "--engine", args.engine, "--rounds", str(args.rounds)]
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.splitlines()[-1])
        est = r["estimate_bytes"]
        print(
            f"{n:>9} {r['rate']:17.3e} {r['sample_share']:15.1%} {r['peak_bytes'] / 1e6:8.0f} "
            f"{(est / 1e6 if est else math.nan):11.0f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
