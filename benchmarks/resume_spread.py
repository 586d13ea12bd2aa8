"""The spread that a resumed pymunk run is judged against.

    python benchmarks/resume_spread.py [--seeds 10] [--t-end 20] [--velocity 60]

A resumed pymunk run cannot be its uninterrupted run bit for bit (Chipmunk's
spatial index and solver state are rebuilt: see ``PymunkEngine.state``), so the
tests compare the two on the summary's statistics over the run's last fifth.
This measures the bound: the same scene (the paper's liquid bed, randomly
placed) from ``--seeds`` seeds, and how far each statistic spreads between them;
then how far seed 0 resumed at several points lands from seed 0 uninterrupted.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from pymunkbed import load_scenario, run
from pymunkbed.runner import resume

STATS = ("mean_height", "max_height")


def scene(seed: int):
    return load_scenario(overrides=['particles.packing="random"', f"particles.seed={seed}"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--t-end", type=float, default=20.0, help="s")
    ap.add_argument("--velocity", type=float, default=60.0, help="m/s, liquid")
    ap.add_argument("--at", default="0.1,0.3,0.5,0.7,0.9", help="fractions of the run where it is stopped")
    args = ap.parse_args()
    kw = dict(engine="pymunk", fluid="liquid", velocity=args.velocity, t_end=args.t_end, snapshot=False)
    with tempfile.TemporaryDirectory() as d:
        rows = []
        for seed in range(args.seeds):
            s = run(scene(seed), out=Path(d) / f"s{seed}", **kw).summary
            rows.append([s[k] for k in STATS])
            print(f"seed {seed}: " + ", ".join(f"{k} {v:.6f} m" for k, v in zip(STATS, rows[-1])), flush=True)
        rows = np.array(rows)
        mean, sd = rows.mean(axis=0), rows.std(axis=0, ddof=1)
        for k, m, s in zip(STATS, mean, sd):
            print(f"between seeds: {k} {m:.6f} m, sd {s:.3g} m ({s / m:.3%})")
        whole = rows[0]
        for frac in (float(f) for f in args.at.split(",")):
            out = Path(d) / f"cut{frac}"

            def stop(done, total, frac=frac):
                if done >= frac * total:
                    raise KeyboardInterrupt

            run(scene(0), out=out, checkpoint_every=args.t_end / 20, progress=stop, **kw)
            s = resume(out).summary
            diff = [(s[k] - w) / sd_k for k, w, sd_k in zip(STATS, whole, sd)]
            print(
                f"resumed at {frac:.0%}: " + ", ".join(f"{k} off by {x:+.2f} sd" for k, x in zip(STATS, diff)),
                flush=True,
            )


if __name__ == "__main__":
    main()
