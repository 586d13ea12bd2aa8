"""How far a resumed run ends from an uninterrupted one.

    python benchmarks/bench_resume.py [SCENARIO] [--engine pymunk] [--fluid liquid] [--velocity 60] [--t-end T] [--at 0.5]

The run is stopped (Ctrl-C, as `pymunkbed run` sees it) just after the checkpoint
nearest ``--at`` of its length, resumed with :func:`pymunkbed.runner.resume`, and
compared with the same run uninterrupted: the largest position difference at
t_end, and the summary's bed heights (means over the last fifth of the run).

For pymunk it also measures what the cached contact impulses are worth: a second
engine is given only the positions and velocities at the same step (a fresh
Chipmunk space, no cached contacts) and stepped to t_end beside the original.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from pymunkbed import load_scenario, run
from pymunkbed.runner import prepare, resume


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=None, help="a scenario file or bundled name (default: the paper)")
    ap.add_argument("--engine", default="pymunk")
    ap.add_argument("--fluid", default="liquid")
    ap.add_argument("--velocity", type=float, default=60.0)
    ap.add_argument("--t-end", type=float, default=None, help="s (default: the scenario's)")
    ap.add_argument("--at", type=float, default=0.5, help="fraction of the run where it is stopped")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    args.t_end = args.t_end or sc.t_end
    kw = dict(engine=args.engine, t_end=args.t_end, snapshot=False)
    every = args.t_end / 10
    with tempfile.TemporaryDirectory() as d:
        whole = run(sc, args.fluid, args.velocity, out=Path(d) / "whole", **kw)

        def stop(done, total):
            if done >= args.at * total:
                raise KeyboardInterrupt

        run(sc, args.fluid, args.velocity, out=Path(d) / "cut", checkpoint_every=every, progress=stop, **kw)
        again = resume(Path(d) / "cut")
    d = float(whole.scene.diameter)
    t0 = again.summary["resumed_from"]["t"]
    dx = float(np.abs(again.positions - whole.positions).max())
    print(
        f"{Path(sc.source).stem}: {args.engine} {args.fluid} v_f={args.velocity:g} m/s, t_end {args.t_end:g} s, resumed at t = {t0:.6g} s:"
    )
    print(f"  max |position difference| at t_end: {dx:.3g} m ({dx / d:.3g} d)")
    for key in ("mean_height", "max_height", "pressure_drop"):
        a, b = whole.summary[key], again.summary[key]
        print(f"  {key}: {a:.6g} uninterrupted, {b:.6g} resumed ({(b - a) / a:+.2e} relative)")
    if args.engine == "pymunk":
        prep = prepare(sc, args.fluid, args.velocity, engine="pymunk", t_end=args.t_end)
        steps = again.summary["resumed_from"]["step"]
        a = prep.choice.build(prep.scene)
        a.advance(steps)
        b = prep.choice.build(prep.scene)
        for mine, theirs in zip(b.bodies, a.bodies):  # positions and velocities only
            mine.position, mine.velocity = theirs.position, theirs.velocity
        a.advance(prep.steps - steps)
        b.advance(prep.steps - steps)
        dx = float(np.abs(a.positions() - b.positions()).max())
        dh = abs(a.positions()[:, 1].mean() - b.positions()[:, 1].mean())
        print(
            f"  without the cached contact impulses (positions and velocities only): max |difference| {dx:.3g} m "
            f"({dx / d:.3g} d), mean height {dh:.3g} m apart at t_end"
        )


if __name__ == "__main__":
    main()
