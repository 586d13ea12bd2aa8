"""Does a central jet open a spout in the coupled (Darcy) bed? The bubbling box (0.09 m
wide) with N discs, a jet over a sixth of the width at F × the Wen–Yu u_mf and 0.8 u_mf
elsewhere, 1.5 s on spring-dashpot (k_N = 1000 N/m: the jet's worst-case impacts need it
above 3 u_mf). Prints, per bed, the share of the second half's samples with a spout: every
node row below the bed surface holds a node of ε > 0.8 above the jet
(:func:`pymunkbed.validate.fluid.spout_share`).

    NUMBA_NUM_THREADS=1 python benchmarks/jet_spout.py [--beds 3400:3,1200:3,1200:10]
"""

from __future__ import annotations

import argparse
import tempfile
import warnings

from pymunkbed import load_scenario, run
from pymunkbed.validate.fluid import spout_share

WIDTH = 0.09  # m
U_MF = 0.5096  # m/s, Wen–Yu for the bubbling bed's particles in air


def share(count: int, factor: float) -> tuple[float, float]:
    """(spout share, time-averaged bed surface m) of one bed."""
    sc = load_scenario(
        "bubbling",
        overrides=[
            "run.sample_interval=0.02",
            f"particles.count={count}",
            "contact.stiffness=1000.0",
            "flow.inlet.profile=jet",
            f"flow.inlet.jet_width={WIDTH / 6!r}",
            f"flow.inlet.jet_velocity={factor * U_MF!r}",
            f"flow.inlet.background_velocity={0.8 * U_MF!r}",
        ],
    )
    with tempfile.TemporaryDirectory() as folder:
        res = run(sc, t_end=1.5, out=folder, snapshot=False, threads=1)
        return spout_share(folder, WIDTH / 12), float(res.timeseries["bed_surface"][-38:].mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--beds",
        default="3400:3,3400:6,3400:10,1200:3,1200:6,1200:10",
        help="COUNT:FACTOR pairs: discs, and the jet's velocity over u_mf",
    )
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    print(" discs  jet/u_mf  bed surface m  spout share")
    for pair in args.beds.split(","):
        count, factor = pair.split(":")
        s, h = share(int(count), float(factor))
        print(f"{int(count):6d}  {float(factor):8g}  {h:13.4f}  {s:11.2f}")


if __name__ == "__main__":
    main()
