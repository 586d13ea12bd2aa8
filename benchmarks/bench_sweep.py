"""The full default liquid sweep (11 points × 1e5 steps, Table 1) on N workers.

    python benchmarks/bench_sweep.py [--workers 2] [--t-end 100] [--serial]

Times the whole sweep (fresh folder, every point computed, no figures) and, in
the same run, sums the points' own single-run wall times (``wall_time_s``: the
engine's stepping time of each run). Goals (2 workers on 2 cores):
total / sum ≤ 0.6 and total ≤ 60 s. ``--serial`` also runs the same sweep with
one worker, for the speed-up against a plain loop over the points.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

from pymunkbed import load_scenario
from pymunkbed.sweep import sweep


def timed_sweep(workers: int, t_end: float) -> dict:
    sc = load_scenario()
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        res = sweep(sc, ["liquid"], t_end=t_end, workers=workers, out=out, force=True, figures=False)
        total = time.perf_counter() - t0
    pts = res["liquid"].points
    single = sum(p["wall_time_s"] for p in pts)
    return {
        "workers": workers,
        "points": len(pts),
        "steps_per_point": round(t_end / sc.dt),
        "total_s": round(total, 2),
        "sum_point_wall_s": round(single, 2),
        "ratio": round(total / single, 3),
        "u_mf": res["liquid"].u_mf,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--serial", action="store_true", help="also run with one worker")
    args = ap.parse_args()
    rows = [timed_sweep(args.workers, args.t_end)]
    if args.serial:
        rows.append(timed_sweep(1, args.t_end))
    for r in rows:
        print(json.dumps(r))
    r = rows[0]
    print(
        f"{r['workers']} workers: {r['points']} points x {r['steps_per_point']} steps in {r['total_s']:.1f} s; "
        f"sum of single-run wall times {r['sum_point_wall_s']:.1f} s; ratio {r['ratio']:.2f} "
        f"(goal <= 0.6: {'met' if r['ratio'] <= 0.6 else 'NOT met'}; total goal <= 60 s: "
        f"{'met' if r['total_s'] <= 60 else 'NOT met'})"
    )
    if args.serial:
        print(f"speed-up over 1 worker: {rows[1]['total_s'] / r['total_s']:.2f}x")


if __name__ == "__main__":
    main()
