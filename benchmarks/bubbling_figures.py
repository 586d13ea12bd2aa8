"""figures/bubbling/ from two runs of scenarios/bubbling.toml: gas at 0.9 m/s (1.8 × its
Wen–Yu u_mf) and water at 1.8 × its own (3.66e-3 m/s), 5 s each on spring-dashpot:

    pymunkbed run bubbling --threads 1 --out runs/bubbling-gas
    pymunkbed run bubbling --fluid liquid --velocity 3.66e-3 --threads 1 --out runs/bubbling-liquid
    python benchmarks/bubbling_figures.py runs/bubbling-gas runs/bubbling-liquid figures/bubbling
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from pymunkbed.fluid_figures import fields_figure, pressure_figure


def main(gas: str, liquid: str, out: str) -> None:
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    stats = pressure_figure({"gas 0.9 m/s": gas, "water 3.66e-3 m/s": liquid}, out_dir / "pressure.png", skip=1.0)
    for name, folder in (("gas", gas), ("liquid", liquid)):
        fields_figure(folder, out_dir / f"voidage_{name}.png", times=[1.0, 1.4, 1.8, 2.2, 2.6, 3.0])
        shutil.copy(Path(folder) / "snapshot.png", out_dir / f"snapshot_{name}.png")
        summary = json.loads((Path(folder) / "summary.json").read_text())
        summary["scenario"] = "scenarios/bubbling.toml"
        (out_dir / f"summary_{name}.json").write_text(json.dumps(summary, indent=2))
    (out_dir / "pressure.json").write_text(json.dumps(stats, indent=2))
    print(json.dumps(stats, indent=2))


if __name__ == "__main__":
    main(*sys.argv[1:4])
