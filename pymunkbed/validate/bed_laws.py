"""The validation cases of whole beds under the bed drag laws (Gidaspow, Di Felice):
u_mf from the pressure drop against Wen–Yu, the plateau at the bed's weight, and
the bed's expansion, on every registered engine in the full suite."""

from __future__ import annotations

import math

import numpy as np

from .. import engines
from ..preparation import prepare
from ..runner import run_prepared
from ..scenario import load_scenario
from .checks import TOLERANCES, record

BED_LAWS = ("gidaspow", "di-felice")


def fluidization_curve(
    law: str, fluid: str, engine: str, factors, t_end: float, replica: int = 0, settle: float | None = None
) -> list[dict]:
    """Runs of the paper's bed under a bed drag law at velocities factors × Wen–Yu u_mf.
    A ``replica`` k > 0 moves each particle's start by up to PLATEAU_JITTER_M (seeded
    by k), another realization of the same chaotic bed. Each row's
    ``settled_pressure_drop`` is the mean ΔP over t ≥ ``settle`` s (default: the
    summary's, the last fifth of the run).

    The stability check bounds a particle's speed by U/ε, far above what a bed near
    u_mf reaches, so these runs pass ``unsafe=True`` and record the overlap measured.
    """
    from ..drag import wen_yu_u_mf

    sc = load_scenario(overrides=[f"flow.drag={law}"])
    f, p = sc.fluids[fluid], sc.particles
    u_wy = wen_yu_u_mf(p.diameter, p.density, f.density, f.viscosity, sc.gravity)
    rows = []
    for x in factors:
        prep = prepare(
            sc, fluid, x * u_wy, t_end=t_end, engine=engine, substeps="auto", unsafe=True, on_warning=lambda *a: None
        )
        if replica:
            pos = prep.scene.positions
            pos += np.random.default_rng(replica).uniform(-PLATEAU_JITTER_M, PLATEAU_JITTER_M, pos.shape)
        r = run_prepared(prep)
        s = r.summary
        t, dp = r.timeseries["t"], r.timeseries["pressure_drop"]
        settled_dp = s["pressure_drop"] if settle is None else float(np.mean(dp[t >= settle - 1e-9]))
        rows.append(
            {
                "u": x * u_wy,
                "pressure_drop": s["pressure_drop"],
                "mean_height": s["mean_height"],
                "settled_pressure_drop": settled_dp,
                "max_overlap": s["max_overlap"],
                "bed_weight_pressure": s["bed_weight_pressure"],
                "wen_yu": u_wy,
                "positions": r.positions,
                "radius": r.scene.radius,
                "width": r.scene.width,
            }
        )
    return rows


def _bed_engines(quick: bool) -> tuple[str, ...]:
    """The bed-drag cases run on the paper's own engine only when quick."""
    return (load_scenario().engine,) if quick else engines.available()


# The plateau is a mean over independent realizations of a chaotic bed. In the gas
# the bed's ΔP lies 5–9 % under its weight (particles that fall through the voids
# feel only single-particle drag and rain onto the floor, which carries the rest),
# and one run's ΔP, averaged from PLATEAU_SETTLE_S on, scatters under 1e-12 m
# changes of its start by ~1.75 % of the weight at 1.5 × Wen–Yu, ~0.7 % at 2 ×
# (over the summary's last fifth ~2.1 % a run, and the mean of the two runs alone,
# the check as it was, by 1.55 %: a 1-in-5 chance of missing 10 %). So the full check
# repeats the curve's plateau runs in the gas with PLATEAU_REPLICAS more starts
# moved by ≤ PLATEAU_JITTER_M (most where the scatter is), and averages the mean
# at each velocity: 12 runs, a plateau whose sd is 0.34–0.38 % of the weight. The
# liquid's ΔP lies nearer the weight and scatters less; the quick check keeps the
# curve's own runs and the summary's average. The velocities stay the curve's: the
# Gidaspow gas bed's deficit grows past 2 × Wen–Yu (9–13 % at 2.25–4 × on pymunk).
PLATEAU_REPLICAS = {"liquid": {}, "gas": {1.5: 8, 2.0: 2}}
PLATEAU_SETTLE_S = 1.0
PLATEAU_JITTER_M = 1e-12


def case_bed_drag(quick: bool, curves: dict) -> list[dict]:
    """u_mf from the pressure drop within 25 % of Wen–Yu, the plateau at the
    bed weight, for the Gidaspow and Di Felice laws, liquid and gas."""
    factors = (0.5, 0.75, 1.0, 1.5, 2.0) if quick else (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
    t_end = 1.5 if quick else 3.0
    settle = None if quick else PLATEAU_SETTLE_S
    out = []
    for law in BED_LAWS:
        for fluid in ("liquid", "gas"):
            for name in _bed_engines(quick):
                rows = fluidization_curve(law, fluid, name, factors, t_end, settle=settle)
                curves[(law, fluid, name)] = rows
                more = [
                    r
                    for x, n in ({} if quick else PLATEAU_REPLICAS[fluid]).items()
                    for k in range(n)
                    for r in fluidization_curve(law, fluid, name, (x,), t_end, replica=1 + k, settle=settle)
                ]
                out += _bed_drag_records(law, fluid, name, rows, factors, t_end, more, settle)
    return out


def _bed_drag_records(
    law: str,
    fluid: str,
    name: str,
    rows: list[dict],
    factors,
    t_end: float,
    more: list[dict] = (),
    settle: float | None = None,
) -> list[dict]:
    """u_mf from the curve ``rows`` alone; the plateau from its rows at ≥ 1.5 × Wen–Yu
    and the replicas ``more``, each row's ``settled_pressure_drop`` (ΔP over t ≥ ``settle``)."""
    from ..sweep import pressure_u_mf

    plateau = rows[0]["bed_weight_pressure"]
    u_mf = pressure_u_mf([r["u"] for r in rows], [r["pressure_drop"] for r in rows], plateau)
    u_wy = rows[0]["wen_yu"]
    worst = max(r["max_overlap"] for r in rows)
    # Per velocity on the plateau (≥ 1.5 × Wen–Yu): its runs' ΔP; the plateau is the mean of their means.
    by_u: dict = {}
    for r in list(rows) + list(more):
        if r["u"] >= 1.5 * u_wy * (1 - 1e-9):
            by_u.setdefault(round(r["u"] / u_wy, 6), []).append(r["settled_pressure_drop"])
    at = sorted(by_u)
    means = np.array([np.mean(by_u[x]) for x in at])
    sds = {x: float(np.std(by_u[x], ddof=1)) for x in at if len(by_u[x]) > 1}
    # The plateau's sd from each velocity's own scatter, where each has replicas.
    sd_mean = math.sqrt(sum(sds[x] ** 2 / len(by_u[x]) for x in at)) / len(at) if len(sds) == len(at) else None
    n_runs = sum(len(v) for v in by_u.values())
    window = f"{settle:g}–{t_end:g} s" if settle is not None else f"the last fifth of {t_end:g} s"
    runs = ", ".join(f"{len(by_u[x])} at {x:g}" for x in at)
    spread = "; ".join(f"per-run sd at {x:g} × {100 * sds[x] / plateau:.2f} %" for x in at if x in sds)
    across = "" if len(at) < 2 else f"sd across velocities {100 * float(np.std(means, ddof=1)) / plateau:.2f} %; "
    return [
        record(
            f"u_mf, {law}, {fluid}",
            name,
            math.nan if u_mf is None else u_mf,
            u_wy,
            TOLERANCES["bed_drag_u_mf"],
            units="m/s",
            passed=None if u_mf is not None else False,
            note=f"where the fixed-bed ΔP meets the plateau; {t_end} s runs at "
            f"{', '.join(f'{x:g}' for x in factors)} × Wen–Yu; max overlap {100 * worst:.2f} % d",
        ),
        record(
            f"ΔP plateau, {law}, {fluid}",
            name,
            float(means.mean()),
            plateau,
            TOLERANCES["bed_drag_plateau"],
            units="Pa",
            note=f"mean over {', '.join(f'{x:g}' for x in at)} × Wen–Yu u_mf of the mean ΔP of "
            f"{n_runs} runs ({runs}{'; replicas: starts moved by ≤ %g m' % PLATEAU_JITTER_M if more else ''}"
            f"), each over {window}, vs N m (1 − ρ_f/ρ_p) g / (w t); {spread + '; ' if spread else ''}"
            f"{across}"
            + (
                "sd of the plateau ≈ %.2f %% of the weight" % (100 * sd_mean / plateau)
                if sd_mean is not None
                else "no replicas"
            ),
        ),
    ]


def case_expansion(quick: bool, curves: dict) -> list[dict]:
    """Above u_mf the liquid bed expands, ε rising with u, compared with
    Richardson–Zaki u/u_t = εⁿ (u_t from Schiller–Naumann, n from Rowe 1987)."""
    from ..drag import bed_voidage, richardson_zaki_exponent, richardson_zaki_voidage, terminal_velocity

    sc = load_scenario()
    f, p = sc.fluids["liquid"], sc.particles
    u_t = terminal_velocity(p.diameter, p.density, f.density, f.viscosity, sc.gravity)
    n = richardson_zaki_exponent(f.density * u_t * p.diameter / f.viscosity)
    factors = (1.5, 3.0) if quick else (1.5, 2.5, 3.5, 5.0)
    out = []
    for name in _bed_engines(quick):
        rows = fluidization_curve("gidaspow", "liquid", name, factors, 2.0 if quick else 4.0)
        eps = [bed_voidage(r["positions"], r["radius"], r["width"]) for r in rows]
        curves[("expansion", name)] = [(r["u"], e, richardson_zaki_voidage(r["u"], u_t, n)) for r, e in zip(rows, eps)]
        rising = all(b > a for a, b in zip(eps, eps[1:]))
        out.append(
            record(
                "expansion: ε rises with u",
                name,
                eps[-1] - eps[0],
                0.0,
                0.0,
                mode="above",
                passed=rising,
                note="gidaspow, liquid: ε at "
                + ", ".join(f"{r['u']:.3g}" for r in rows)
                + " m/s = "
                + ", ".join(f"{e:.3f}" for e in eps),
            )
        )
        for r, e in zip(rows, eps):
            out.append(
                record(
                    f"ε vs Richardson–Zaki at {r['u']:.3g} m/s",
                    name,
                    e,
                    richardson_zaki_voidage(r["u"], u_t, n),
                    0.0,
                    mode="compare",
                    note=f"u_t = {u_t:.3g} m/s, n = {n:.2f}; ε from twice the mean centre height",
                )
            )
    return out
