"""``--until steady`` against the full-length sweeps: the same answers, and the time saved.

    python benchmarks/bench_steady.py [--engines pymunk,spring-dashpot] [--skip-refine] [--out runs/bench_steady]

For each engine, each sweep runs twice in this one process, full length (t_end)
and with ``until="steady"``, on the same machine, one after the other:

- the paper's liquid and gas sweeps (v_f = 0, 10, …, 100 m/s, t_end = 100 s);
- the gas around its Stokes v_t = 5888 m/s (5000–7000 m/s);
- the bed-law sweeps (Gidaspow, liquid and gas, 0.25–2 × Wen–Yu u_mf, t_end = 20 s);
- the liquid sweep with ``--refine`` (to a 0.1 % bracket around u_mf).

It prints, per sweep, whether every point's fluidized verdict and the u_mf bracket
agree, the refined u_mf of each, and both wall times (with the figures, as
``pymunkbed sweep`` draws them) and their ratio; ``bench_steady.json`` holds it all.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from pymunkbed import load_scenario
from pymunkbed.drag import wen_yu_u_mf
from pymunkbed.sweep import sweep


def cases(refine: bool) -> list[tuple[str, object, list[str], dict]]:
    paper = load_scenario()
    law = paper.with_overrides("flow.drag=gidaspow")
    out = [
        ("liquid", paper, ["liquid"], {}),
        ("gas", paper, ["gas"], {}),
        ("gas 5000-7000", paper, ["gas"], {"velocities": [5000.0 + 200 * i for i in range(11)]}),
    ]
    p = paper.particles
    for fluid in ("liquid", "gas"):
        f = paper.fluids[fluid]
        u = wen_yu_u_mf(p.diameter, p.density, f.density, f.viscosity, paper.gravity)
        grid = [round(x * u, 6) for x in (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)]
        out.append((f"gidaspow {fluid}", law, [fluid], {"velocities": grid, "t_end": 20.0, "unsafe": True}))
    if refine:
        out.append(("liquid --refine", paper, ["liquid"], {"refine": True}))
    return out


def timed(scenario, fluids, folder: Path, **kw):
    t0 = time.perf_counter()
    res = sweep(scenario, fluids, out=folder, force=True, on_warning=lambda m: None, **kw)
    return time.perf_counter() - t0, next(iter(res.values()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engines", default="pymunk,spring-dashpot")
    ap.add_argument("--skip-refine", action="store_true")
    ap.add_argument("--out", default="runs/bench_steady")
    args = ap.parse_args()
    root, rows = Path(args.out), []
    for engine in args.engines.split(","):
        for name, sc, fluids, kw in cases(not args.skip_refine):
            folder = root / engine / name.replace(" ", "_")
            t_full, full = timed(sc, fluids, folder / "full", engine=engine, **kw)
            t_fast, fast = timed(sc, fluids, folder / "steady", engine=engine, until="steady", **kw)
            same = {p["fluid_velocity"]: p["fluidized"] for p in full.points} == {
                p["fluid_velocity"]: p["fluidized"] for p in fast.points
            }
            row = {
                "engine": engine,
                "sweep": name,
                "same_verdicts": same,
                "bracket_full": full.report["u_mf_bracket"],
                "bracket_steady": fast.report["u_mf_bracket"],
                "u_mf_full": full.u_mf,
                "u_mf_steady": fast.u_mf,
                "u_mf_pressure_full": full.report["u_mf_pressure"],
                "u_mf_pressure_steady": fast.report["u_mf_pressure"],
                "steady_points": sum(p.get("stopped") == "steady" for p in fast.points),
                "points": len(fast.points),
                "wall_full_s": t_full,
                "wall_steady_s": t_fast,
                "ratio": t_fast / t_full,
            }
            rows.append(row)
            print(
                f"{engine:15s} {name:17s} verdicts {'same' if same else 'DIFFER'}, bracket "
                f"{row['bracket_full']} / {row['bracket_steady']}, u_mf {full.u_mf} / {fast.u_mf}, "
                f"{row['steady_points']}/{row['points']} steady, {t_full:7.1f} s / {t_fast:6.1f} s "
                f"= {row['ratio']:.3f}",
                flush=True,
            )
    root.mkdir(parents=True, exist_ok=True)
    (root / "bench_steady.json").write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
