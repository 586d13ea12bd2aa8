"""pymunkbed's overhead around LAMMPS's own step, on bench's bed.

    .venv/bin/python benchmarks/bench_lammps.py [--n 90 10000 100000] [--seconds 1] [--log PATH]
    .venv/bin/mpirun -np 2 .venv/bin/python benchmarks/bench_lammps.py --n 100000 --log runs/np2.log

The bed is ``pymunkbed bench``'s: the paper's liquid bed at v_f = 30 m/s (packed on
the floor), widened to N particles, dt = t_c/50. One engine, first settled for
0.05 s; then, interleaved four times (the machine is shared) and best of four:

- ``bare``: LAMMPS's own ``run`` of the same input with pymunkbed's ``fix halt``
  removed: what LAMMPS alone costs;
- ``ours``: the same steps through :class:`~pymunkbed.simulation.Simulation`
  (fix halt checks every step that every particle is in the box), the state
  gathered at the end; Stokes drag and the body forces by fix addforce + fix viscous;
- ``callback``: ``ours`` with the same drag handed over per particle, so that it
  goes through the fix external callback (the path a bed drag law takes).

With ``--log``, 300 more steps write LAMMPS's own timing breakdown (Pair, Comm,
Modify …, and its CPU use per rank) to PATH.N. Under mpirun every rank runs the
same steps (rank 0's counts) and rank 0 prints.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pymunkbed.bench import bed_scenario
from pymunkbed.runner import choose_engine
from pymunkbed.scene import build_scene
from pymunkbed.simulation import Simulation


def clock(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def measure(n: int, seconds: float, log: str | None = None) -> dict:
    """ms per step of each way (see the module notes) at N = ``n``."""
    sc = bed_scenario(n)
    scene = build_scene(sc, "liquid", 30.0)
    eng = choose_engine(sc, scene, "lammps").build(scene)
    sim = Simulation(scene, eng)
    k, u = scene.drag.coefficients(scene.positions, scene.velocities)
    per_particle = k * (1 + 1e-12 * (np.arange(n) == 0))  # the same drag, no longer uniform
    sim.run(int(0.05 / eng.dt))  # the lattice slumps into contact first
    steps = max(20, int(seconds / eng.shared(clock(lambda: sim.run(3)) / 3)))
    times = {"bare": [], "ours": [], "callback": []}
    in_callback = 0.0
    for _ in range(4):
        eng.set_drag(k, u)
        sim.run(1)
        times["ours"].append(clock(lambda: (sim.run(steps), sim.positions())))
        eng.command("unfix halt")
        times["bare"].append(clock(lambda: eng.lmp.command(f"run {steps} pre yes post no")))
        eng.command("fix halt all halt 1 v_outside > 0 error continue")
        eng.set_drag(per_particle, u)
        sim.run(1)
        before = eng.callback_seconds
        times["callback"].append(clock(lambda: (sim.run(steps), sim.positions())))
        in_callback = eng.callback_seconds - before
    out = {key: 1e3 * min(v) / steps for key, v in times.items()}
    out.update(n=n, steps=steps, in_callback=1e3 * in_callback / steps, writer=eng.writes_output)
    if log:
        eng.set_drag(k, u)
        eng.command(f"log {log}.{n}")
        eng.lmp.command("run 300 pre yes post yes")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[90, 10_000, 100_000])
    ap.add_argument("--seconds", type=float, default=1.0, help="wall time per timed run")
    ap.add_argument("--log", help="write LAMMPS's timing breakdown to LOG.N")
    args = ap.parse_args()
    header = (
        f"{'N':>7} {'steps':>6} {'bare ms':>9} {'ours ms':>9} {'overhead':>9} {'callback ms':>12} "
        f"{'overhead':>9} {'in Python':>10}"
    )
    for i, n in enumerate(args.n):
        r = measure(n, args.seconds, args.log)
        if not r["writer"]:
            continue
        if i == 0:
            print(header)
        print(
            f"{n:7d} {r['steps']:6d} {r['bare']:9.4f} {r['ours']:9.4f} {100 * (r['ours'] / r['bare'] - 1):+8.1f}% "
            f"{r['callback']:12.4f} {100 * (r['callback'] / r['bare'] - 1):+8.1f}% {r['in_callback']:10.4f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
