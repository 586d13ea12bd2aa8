"""pymunk's spatial index, chosen by measurement: Chipmunk's bounding-box tree
against its spatial hash at several cells and against ``"auto"`` (the default: the
tree until the bed moves, then the hash at 2 d), on beds at rest, lifting and
fluidized, at N = 90, 1,040 and 10,000.

    python benchmarks/bench_spatial_index.py [--n 90,1040,10000] [--cells 0,0.5,1,1.5,2,3]
        [--seconds 1.5] [--warm 3] [--repeat 3] [--json OUT.json]

The beds (each from a state reached first, with the hash at 2 d, then built anew
for every setting from that state's positions and velocities, so that no setting
pays another's warm-up):

- ``resting``: ``pymunkbed bench``'s resting bed (the paper's, widened by N/90),
  liquid at 30 m/s, below v_t = 54.4 m/s: after 0.05 s, on the floor;
- ``lifting``: the same bed at 60 m/s, after 0.3 s: a plug rising to the roof;
- ``fluidized``: ``pymunkbed bench``'s active bed (d = 1.2 mm, Gidaspow gas at
  0.9 m/s, dt = 1e-4 s), after 0.15 s: bubbling.

Each setting steps ``--warm`` s of wall time first (its index settled into the
bed), then is timed for about ``--seconds`` of wall time (at least 10 steps),
through :class:`~pymunkbed.simulation.Simulation` (the drag and the escape check
included, as a run has them). Settings are alternated within each round, and the
median of the rounds is reported as ms per step and as a ratio to the tree
measured in the same round.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time

from pymunkbed import build_scene
from pymunkbed.bench import bed_scenario, bed_scene
from pymunkbed.preparation import choose_engine
from pymunkbed.simulation import Simulation

BEDS = {"resting": (30.0, 0.05), "lifting": (60.0, 0.3), "fluidized": (None, 0.15)}


def start_state(n: int, bed: str):
    """(scenario, scene) of ``bed`` with N particles, at the state it is timed from."""
    velocity, settle = BEDS[bed]
    if velocity is None:
        sc, scene = bed_scene(n, "active")
    else:
        sc = bed_scenario(n)
        scene = build_scene(sc, "liquid", velocity)
    choice = choose_engine(sc, scene, "pymunk", options={"spatial_hash": 2.0})
    sim = Simulation(scene, choice.build(scene))
    sim.run(int(round(settle / choice.dt)))
    # "auto" then starts from this state: at rest it keeps the tree, moving it takes the hash.
    pos, vel = sim.positions().copy(), sim.velocities().copy()
    return sc, dataclasses.replace(scene, positions=pos, velocities=vel)


def time_setting(sc, scene, cell, seconds: float, warm: float = 0.0) -> float:
    """ms per step of pymunk with the hash's ``cell`` (d; 0: the tree; "auto") from ``scene``,
    after ``warm`` s of wall time stepping it (its index grown into the moving bed)."""
    choice = choose_engine(sc, scene, "pymunk", options={"spatial_hash": cell})
    sim = Simulation(scene, choice.build(scene))
    t0 = time.perf_counter()
    sim.run(3)
    per = (time.perf_counter() - t0) / 3
    if warm > 0:
        sim.run(max(1, int(warm / max(per, 1e-9))))
    steps = max(10, int(seconds / max(per, 1e-9)))
    t0 = time.perf_counter()
    reason = sim.run(steps)
    if reason:
        raise RuntimeError(f"{cell} d: {reason}")
    return 1e3 * (time.perf_counter() - t0) / steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="90,1040,10000")
    ap.add_argument("--cells", default="0,auto,1,2,3", help='hash cells in d; 0 is the tree, "auto" the default')
    ap.add_argument("--beds", default=",".join(BEDS))
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--warm", type=float, default=3.0, help="wall s each setting steps before it is timed")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args()
    cells = [c if c == "auto" else float(c) for c in args.cells.split(",")]
    if 0.0 not in cells:
        cells.insert(0, 0.0)
    results = []
    for n in (int(x) for x in args.n.split(",")):
        for bed in args.beds.split(","):
            sc, scene = start_state(n, bed)
            rounds = {c: [] for c in cells}
            for r in range(args.repeat):
                order = cells if r % 2 == 0 else cells[::-1]  # alternated: drift does not favour one
                for c in order:
                    rounds[c].append(time_setting(sc, scene, c, args.seconds, args.warm))
            tree = rounds[0.0]
            for c in cells:
                ratio = statistics.median(a / b for a, b in zip(rounds[c], tree))
                row = {"n": n, "bed": bed, "cell_d": c, "ms_per_step": statistics.median(rounds[c]), "vs_tree": ratio}
                row["ratios"] = [a / b for a, b in zip(rounds[c], tree)]
                results.append(row)
                name = "auto" if c == "auto" else "tree" if c == 0 else f"hash {c:g} d"
                spread = f"{min(row['ratios']):.2f}–{max(row['ratios']):.2f}"
                print(f"N={n:>6} {bed:<9} {name:<11} {row['ms_per_step']:9.3f} ms/step  {ratio:5.2f}× tree ({spread})")
            print(flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
