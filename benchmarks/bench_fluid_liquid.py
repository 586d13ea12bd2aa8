"""A homogeneous liquid bed: is the coupled fluid worth its cost there? The small bubbling
bed (1200 discs, 0.045 × 0.3 m) in water at 2 × its Wen–Yu u_mf (4.06e-3 m/s), 1.5 s on
spring-dashpot (one thread), coupled and with the imposed flow (the same bed law): process
CPU time, and over the second half the mean centre height (m), its std and the pressure
drop (Pa, the fluid force over w·t) against the bed's apparent weight over w·t.

    NUMBA_NUM_THREADS=1 python benchmarks/bench_fluid_liquid.py
"""

from __future__ import annotations

import time
import warnings

from pymunkbed import load_scenario, run

SMALL = ["particles.count=1200", "box.width=0.045", "box.height=0.3", "run.sample_interval=0.02"]


def main() -> None:
    warnings.simplefilter("ignore")  # coupling = none: the grid's tables are ignored, as it says
    run(
        load_scenario("bubbling", overrides=SMALL),
        fluid="liquid",
        velocity=4.06e-3,
        t_end=0.002,
        snapshot=False,
        threads=1,
    )  # numba compiles here, not in the timings
    cost = {}
    for coupling in ("darcy", "none"):
        sc = load_scenario("bubbling", overrides=SMALL + [f"flow.coupling={coupling}"])
        t0 = time.process_time()
        res = run(sc, fluid="liquid", velocity=4.06e-3, t_end=1.5, snapshot=False, threads=1)
        cost[coupling] = time.process_time() - t0
        ts = res.timeseries
        late = ts["t"] >= 0.75
        print(
            f"{coupling:6s} CPU {cost[coupling]:6.2f} s  mean height {ts['mean_height'][late].mean():.5f} m "
            f"(std {ts['mean_height'][late].std():.2e})  dP {ts['pressure_drop'][late].mean():.4g} Pa, "
            f"weight/(w t) {res.summary['bed_weight_pressure']:.4g} Pa"
        )
    print(f"coupled / imposed CPU: {cost['darcy'] / cost['none']:.2f}")


if __name__ == "__main__":
    main()
