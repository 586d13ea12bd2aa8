"""What the coupled fluid ([flow] coupling = "darcy") costs on the bubbling bed.

    .venv/bin/python benchmarks/bench_fluid.py [--t-end 0.3] [--engines spring-dashpot,pymunk] [--repeat 1] [--json PATH]
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_fluid.py --full [--json PATH]

scenarios/bubbling.toml (3400 discs), each engine (spring-dashpot on one
thread; pymunk with ``--spatial-hash`` d where it has that option), run through
:func:`pymunkbed.run` for ``--t-end`` s of bed time:

1. coupled (``iterations = 1``, lagged) against the uncoupled bed law (Gidaspow
   with the imposed 0.9 m/s: ``coupling = "none"``), same engine and dt: the
   process CPU time of each run (s), their ratio (goal <= 1.3) and the share of the
   coupled run's CPU time in the coupling (summary ``fluid_grid.seconds``:
   deposit + pressure solve + exchange; goal <= 30 %);
2. ``[fluid_grid] iterations`` = 1, 2, 4: the coupling's time per coupling (ms),
   solves per coupling, and how far the bed surface (m) and ``pressure_drop_grid``
   (Pa), each averaged over the run's second half, move from the iterations = 4
   run's, in %.

``--full`` runs instead 5 s of bed time on each engine, one core, and prints the
wall time (goal < 10 min on spring-dashpot) and the mean bed surface.

CPU time (time.process_time), not wall time, for 1 and 2: the machine is shared.
A short warm-up run per engine and coupling first, so that numba's compilation is
not timed. The coupling's own seconds are wall time (perf_counter), fine on one thread.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from pymunkbed import engines, load_scenario, run
from pymunkbed.scenario import scenario_from_raw

SCENE = Path(__file__).resolve().parent.parent / "scenarios" / "bubbling.toml"


def coupled(iterations: int = 1):
    """The bubbling scene, coupled, with ``iterations`` pressure solves per coupling."""
    return load_scenario(SCENE, overrides=[f"fluid_grid.iterations={iterations}"])


def uncoupled():
    """The same scene with the bed law's imposed flow: no [flow.inlet], no [fluid_grid]."""
    raw = copy.deepcopy(coupled().raw)
    raw.pop("fluid_grid", None)
    raw["flow"].pop("inlet", None)
    raw["flow"]["coupling"] = "none"
    return scenario_from_raw(raw, str(SCENE))


def options(engine: str, spatial_hash: float) -> dict:
    """One thread and the spatial hash (``spatial_hash`` > 0), where the engine declares them."""
    return engines.get(engine).declared({"threads": 1, **({"spatial_hash": spatial_hash} if spatial_hash > 0 else {})})


def timed(scenario, engine: str, t_end: float, dt: float | None, opts: dict):
    """(CPU s, wall s, summary, timeseries) of one run into a scratch folder."""
    with tempfile.TemporaryDirectory() as tmp:
        c0, w0 = time.process_time(), time.perf_counter()
        res = run(scenario, t_end=t_end, dt=dt, engine=engine, out=tmp, snapshot=False, **opts)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    if res.summary["status"] != "ok":
        print(f"  !! {engine}: status {res.summary['status']}: {res.summary['reason']}", flush=True)
    return cpu, wall, res.summary, res.timeseries


def late_mean(ts: dict, key: str) -> float:
    """The mean of a timeseries column over the run's second half."""
    t = np.asarray(ts["t"])
    return float(np.mean(np.asarray(ts[key])[t >= t[-1] / 2]))


def cost(engine: str, t_end: float, repeat: int, opts: dict) -> tuple[dict, dict]:
    """Item 1: coupled against uncoupled, alternated ``repeat`` times, medians."""
    c_cpu, u_cpu, shares, failed = [], [], [], []
    for _ in range(repeat):
        cpu, _, s, ts = timed(coupled(1), engine, t_end, None, opts)
        c_cpu.append(cpu)
        shares.append(s["fluid_grid"]["seconds"] / cpu)
        # The same dt as the coupled run: spring-dashpot's auto dt must not differ.
        cpu_u, _, s_u, _ = timed(uncoupled(), engine, t_end, s["dt"], opts)
        u_cpu.append(cpu_u)
        # A run that stopped early is cheaper: its ratio means nothing.
        failed += [name for name, x in (("coupled", s), ("uncoupled", s_u)) if x["status"] != "ok"]
    c, u = statistics.median(c_cpu), statistics.median(u_cpu)
    fg = s["fluid_grid"]
    row = {
        "engine": engine,
        "dt": s["dt"],
        "steps": s["steps"],
        "couplings": fg["couplings"],
        "every_steps": fg["every_steps"],
        "cpu_coupled_s": c,
        "cpu_uncoupled_s": u,
        "ratio": c / u,
        "coupling_share": statistics.median(shares),
        "runs": repeat,
        "failed": sorted(set(failed)),
    }
    return row, {"summary": s, "timeseries": ts, "cpu": c}


def picard(engine: str, t_end: float, opts: dict, lagged: dict) -> list[dict]:
    """Item 2: iterations 1 (the coupled run of item 1), 2 and 4, against 4."""
    runs = {1: lagged}
    for n in (2, 4):
        cpu, _, s, ts = timed(coupled(n), engine, t_end, None, opts)
        runs[n] = {"summary": s, "timeseries": ts, "cpu": cpu}
    ref = {k: late_mean(runs[4]["timeseries"], k) for k in ("bed_surface", "pressure_drop_grid")}
    rows = []
    for n, r in runs.items():
        fg = r["summary"]["fluid_grid"]
        row = {
            "engine": engine,
            "iterations": n,
            "status": r["summary"]["status"],
            "cpu_s": r["cpu"],
            "couplings": fg["couplings"],
            "solves_per_coupling": fg["solves"] / fg["couplings"],
            "ms_per_coupling": 1e3 * fg["seconds_per_coupling"],
            "coupling_share": fg["seconds"] / r["cpu"],
        }
        for k, v in ref.items():
            row[k] = late_mean(r["timeseries"], k)
            row[f"{k}_vs_4_pct"] = 100 * (row[k] / v - 1)
        rows.append(row)
    return rows


def full(engine: str, opts: dict) -> dict:
    """Item 3: 5 s of bed time, wall and CPU s, and the bed surface (m)."""
    cpu, wall, s, ts = timed(coupled(1), engine, 5.0, None, opts)
    fg = s["fluid_grid"]
    return {
        "engine": engine,
        "status": s["status"],
        "steps": s["steps"],
        "wall_s": wall,
        "cpu_s": cpu,
        "coupling_share": fg["seconds"] / cpu,
        "bed_surface_last_fifth": fg["bed_surface"],
        "bed_surface_second_half": late_mean(ts, "bed_surface"),
        "pressure_drop_grid_second_half": late_mean(ts, "pressure_drop_grid"),
        "bubble_count_last_fifth": fg["bubble_count"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.3, help="bed time per run, s")
    ap.add_argument("--engines", default="spring-dashpot,pymunk")
    ap.add_argument("--repeat", type=int, default=1, help="coupled/uncoupled pairs per engine (medians)")
    ap.add_argument("--spatial-hash", type=float, default=2.0, help="pymunk's hash cell, d (0: its tree)")
    ap.add_argument("--full", action="store_true", help="only the 5 s runs, wall time on one core")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    names = args.engines.split(",")
    if args.full and os.environ.get("NUMBA_NUM_THREADS") != "1":
        ap.error("--full: set NUMBA_NUM_THREADS=1 in the environment (one core)")
    for engine in names:  # compile (or load numba's cache) outside the timed runs
        for sc in (coupled(1), uncoupled()):
            timed(sc, engine, 0.002, None, options(engine, args.spatial_hash))
    out = {"scenario": str(SCENE), "options": {e: options(e, args.spatial_hash) for e in names}}

    if args.full:
        print(
            f"{'engine':15s} {'steps':>8} {'wall s':>8} {'CPU s':>8} {'coupling':>8} {'surface m':>9} "
            f"{'(2nd half)':>10} {'dP_grid Pa':>10}",
            flush=True,
        )
        out["full"] = []
        for engine in names:
            r = full(engine, options(engine, args.spatial_hash))
            out["full"].append(r)
            print(
                f"{engine:15s} {r['steps']:>8} {r['wall_s']:8.1f} {r['cpu_s']:8.1f} {100 * r['coupling_share']:7.1f}% "
                f"{r['bed_surface_last_fifth']:9.4f} {r['bed_surface_second_half']:10.4f} "
                f"{r['pressure_drop_grid_second_half']:10.1f}  {r['status']}",
                flush=True,
            )
        print("goal: wall < 600 s on spring-dashpot")
    else:
        out["t_end"], out["cost"], out["picard"] = args.t_end, [], []
        print(f"bubbling bed, {args.t_end:g} s of bed time; CPU s, median of {args.repeat}")
        print(
            f"{'engine':15s} {'dt s':>9} {'steps':>7} {'couplings':>9} {'coupled':>8} {'uncoupled':>9} "
            f"{'ratio':>6} {'coupling':>8}",
            flush=True,
        )
        lagged = {}
        for engine in names:
            row, lagged[engine] = cost(engine, args.t_end, args.repeat, options(engine, args.spatial_hash))
            out["cost"].append(row)
            print(
                f"{engine:15s} {row['dt']:9.3g} {row['steps']:>7} {row['couplings']:>9} {row['cpu_coupled_s']:8.2f} "
                f"{row['cpu_uncoupled_s']:9.2f} {row['ratio']:6.3f} {100 * row['coupling_share']:7.1f}%"
                + (f"  FAILED: {', '.join(row['failed'])}" if row["failed"] else ""),
                flush=True,
            )
        print("goals: ratio <= 1.3, coupling <= 30 %")
        print(
            f"\n{'engine':15s} {'iter':>4} {'CPU s':>7} {'solves/c':>8} {'ms/coupling':>11} {'share':>6} "
            f"{'surface m':>9} {'vs 4':>7} {'dP_grid Pa':>10} {'vs 4':>7}   (means over the second half)",
            flush=True,
        )
        for engine in names:
            for r in picard(engine, args.t_end, options(engine, args.spatial_hash), lagged[engine]):
                out["picard"].append(r)
                print(
                    f"{engine:15s} {r['iterations']:>4} {r['cpu_s']:7.2f} {r['solves_per_coupling']:8.2f} "
                    f"{r['ms_per_coupling']:11.2f} {100 * r['coupling_share']:5.1f}% {r['bed_surface']:9.4f} "
                    f"{r['bed_surface_vs_4_pct']:+6.2f}% {r['pressure_drop_grid']:10.1f} "
                    f"{r['pressure_drop_grid_vs_4_pct']:+6.2f}%" + ("" if r["status"] == "ok" else "  FAILED"),
                    flush=True,
                )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
