"""What ``--dump`` costs: the paper's run with and without a trajectory frame every
0.01 s of bed time (trajectory.extxyz, trajectory.xdmf and trajectory.h5).

    python benchmarks/bench_dump.py [--t-end 100] [--every 0.01] [--repeat 3] [--engine pymunk] [--in-process]

The two runs alternate in one process, so both see the same machine; the medians
of their whole ``run()`` wall times are compared, and the run's own CPU time
(the writer process's is not in it). The writers are also timed alone, per
frame. ``--in-process`` writes the files in the run's own process, as where no
writer process can be started.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from pymunkbed import load_scenario, run, trajectory


def timed_run(sc, args, out, dump):
    """(wall s, this process's CPU s, result): the writer process's CPU is not in the second."""
    t0, c0 = time.perf_counter(), time.process_time()
    res = run(sc, engine=args.engine, t_end=args.t_end, out=out, snapshot=False, dump=dump)
    return time.perf_counter() - t0, time.process_time() - c0, res


def per_frame(res, frames: int = 2000) -> float:
    """CPU seconds per frame of the two writers, in this process, on the run's final state."""

    class Sim:  # what a reporter reads
        t = 0.0

        def positions(self):
            return res.positions

        def velocities(self):
            return res.velocities

    with tempfile.TemporaryDirectory() as d:
        w = trajectory.Dump(res.scene, 1, Path(d), background=False)
        sim = Sim()
        t0 = time.process_time()
        for k in range(frames):
            sim.t = k * 0.01
            w.report(sim)
        w.finish(sim)
        return (time.process_time() - t0) / frames


def ase_per_frame(res, frames: int = 500) -> float | None:
    """CPU seconds per frame of ASE's own extxyz writer on the same frame (None without ASE)."""
    try:
        from ase import Atoms
        from ase.io.extxyz import write_extxyz
    except ImportError:
        return None
    import io

    n, buf = res.scene.n, io.StringIO()
    t0 = time.process_time()
    for k in range(frames):
        atoms = Atoms(
            symbols=["X"] * n,
            positions=trajectory._xyz(res.positions),
            cell=[res.scene.width, res.scene.height, res.scene.thickness],
            pbc=False,
        )
        atoms.arrays["velo"] = trajectory._xyz(res.velocities)
        atoms.arrays["radius"] = res.scene.radius.copy()
        atoms.info["Time"] = k * 0.01
        write_extxyz(buf, [atoms], columns=["symbols", "positions", "velo", "radius"])
    return (time.process_time() - t0) / frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--every", type=float, default=0.01)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--engine", default="pymunk")
    ap.add_argument("--in-process", action="store_true", help="no writer process")
    args = ap.parse_args()
    if args.in_process:
        trajectory._Remote.start = classmethod(lambda cls, scene, folder: None)
    sc = load_scenario()
    plain, dumped = [], []
    with tempfile.TemporaryDirectory() as d:
        timed_run(sc, argparse.Namespace(**{**vars(args), "t_end": 1.0}), Path(d) / "warm", args.every)
        for i in range(args.repeat):
            plain.append(timed_run(sc, args, Path(d) / f"a{i}", None)[:2])
            w, c, res = timed_run(sc, args, Path(d) / f"b{i}", args.every)
            dumped.append((w, c))
            size = sum(f.stat().st_size for f in (Path(d) / f"b{i}").glob("trajectory.*"))
            print(
                f"  pair {i}: {plain[-1][0]:.2f} s plain, {w:.2f} s with --dump {args.every:g} "
                f"(run's own CPU {plain[-1][1]:.2f} s, {c:.2f} s; {size / 1e6:.0f} MB of trajectory)"
            )
    frames = round(args.t_end / args.every) + 1
    print(f"{args.engine}, paper's run to t_end = {args.t_end:g} s, a frame every {args.every:g} s ({frames} frames):")
    for k, what in ((0, "wall time"), (1, "the run's own CPU time")):
        a, b = statistics.median(p[k] for p in plain), statistics.median(p[k] for p in dumped)
        print(
            f"  median {what}: {a:.2f} s plain, {b:.2f} s with --dump: {100 * (b - a) / a:+.1f} %"
            f" ({1e6 * (b - a) / frames:.0f} us a frame)"
        )
    print(f"  the writers' own CPU time: {1e6 * per_frame(res):.0f} us a frame (in the writer process)")
    ase = ase_per_frame(res)
    if ase is not None:
        print(f"  ASE's extxyz writer alone, for comparison: {1e6 * ase:.0f} us a frame")


if __name__ == "__main__":
    main()
