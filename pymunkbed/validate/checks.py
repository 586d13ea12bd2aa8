"""The validation cases: each runs the shared :mod:`pymunkbed.cases` on every
registered engine (or on those with the capability the case needs) and returns
records against an analytic result or another engine."""

from __future__ import annotations

import math

import numpy as np

from .. import contact, engines
from ..cases import (
    FLUIDIZED_RISE,
    U_MF_BRACKET,
    Method,
    bed_height,
    floor_bounce,
    floor_scene,
    minimum_fluidization,
    one_particle,
    pair_bounce,
    pair_scene,
    place,
    rise_curve,
    rise_scene,
    stokes_rise_exact,
)
from ..preparation import choose_engine, prepare
from ..runner import run_prepared
from ..scenario import load_scenario
from ..scene import build_scene, packed_mean_height
from ..simulation import Simulation

# One tolerance per case, relative to the expected value unless the case says
# otherwise. Every engine meets the same ones; the cases that only some engines
# have pick them by capability (resolves_contacts, an "euler" integrator).
TOLERANCES = {
    "floor_bounce_e": 0.02,
    "pair_e": 0.02,
    "pair_momentum": 1e-12,  # |ΔP| / |P|
    "resting_overlap": 0.01,  # engines that resolve contacts: an impulse engine's overlap is its slop, not physics
    "stokes_rise": 1e-3,  # max |y − y_exact| / displacement at 1 s
    "bed_height": 0.03,  # vs the next engine
    "u_mf": 0.01,  # vs Stokes v_t
    "euler_energy_gain": 0.10,  # vs PHYSICS.md's table, where one exists
    "bed_drag_u_mf": 0.25,  # vs Wen–Yu, bed drag laws
    "bed_drag_plateau": 0.10,  # vs bed weight / area
}

BED_LAWS = ("gidaspow", "di-felice")

# PHYSICS.md: effective e of one floor bounce under explicit Euler, e set to 0.9.
EULER_TABLE = {
    (100.0, 1e-3): 1.46,
    (100.0, 1e-4): 0.94,
    (100.0, 1e-5): 0.90,
    (1000.0, 1e-3): 3.52,
    (1000.0, 1e-4): 1.05,
    (1000.0, 1e-5): 0.91,
    (10000.0, 1e-3): 21.0,
    (10000.0, 1e-4): 1.46,
    (10000.0, 1e-5): 0.94,
}
EULER = "euler"  # the explicit integrator's option value (paper Eq. 12)


def record(case, engine, measured, expected, tolerance, units="", mode="relative", note="", passed=None) -> dict:
    """One check: ``mode`` "relative" or "absolute" (to ``tolerance``), "above"
    (measured must exceed expected) or "compare" (reported, no pass/fail)."""
    if mode == "compare":
        passed = None
    elif mode == "above":
        passed = bool(measured > expected) if passed is None else passed
    elif passed is None:
        if mode == "relative":
            passed = abs(measured - expected) <= tolerance * abs(expected)
        elif mode == "absolute":
            passed = abs(measured - expected) <= tolerance
        else:
            raise ValueError(mode)
    return {
        "case": case,
        "engine": engine,
        "measured": float(measured),
        "expected": float(expected),
        "tolerance": float(tolerance),
        "mode": mode,
        "passed": None if passed is None else bool(passed),
        "units": units,
        "note": note,
    }


# --- engines by capability ------------------------------------------------------------


def resolving_engines(scene) -> list[str]:
    """The engines that resolve each contact in time (a spring, not an impulse)."""
    sc = load_scenario()
    return [n for n in engines.available() if choose_engine(sc, scene, n).limits(scene).resolves_contacts]


def impulse_engines(scene) -> list[str]:
    """The engines whose contacts are impulses, not resolved in time (pymunk's)."""
    sc = load_scenario()
    return [n for n in engines.available() if not choose_engine(sc, scene, n).limits(scene).resolves_contacts]


def euler_engines(scene) -> list[str]:
    """The contact-resolving engines that offer the paper's explicit Euler."""
    return [n for n in resolving_engines(scene) if engines.get(n).can(engines.EXPLICIT_EULER)]


# --- cases -----------------------------------------------------------------------------


def case_floor_bounce(quick: bool) -> list[dict]:
    sc = load_scenario()
    scene = floor_scene(sc)
    r = float(scene.radius[0])
    out = []
    for name in engines.available():
        eng = Method(name).build(sc, scene)
        note = f"1 m/s onto the floor, no gravity, dt={eng.dt:.3g} s; expected e_wall from (k, γ, m*=m)"
        out.append(
            record(
                "floor_bounce_e",
                name,
                floor_bounce(eng, r),
                scene.restitution_wall(),
                TOLERANCES["floor_bounce_e"],
                note=note,
            )
        )
    return out


def case_pair(quick: bool) -> list[dict]:
    sc = load_scenario()
    scene = pair_scene(sc)
    r = float(scene.radius[0])
    out = []
    for name in engines.available():
        eng = Method(name).build(sc, scene)
        e, dp = pair_bounce(eng, r, scene.mass)
        note = f"1 and −0.5 m/s head-on, no gravity, dt={eng.dt:.3g} s"
        out.append(record("pair_e", name, e, scene.restitution_pair(), TOLERANCES["pair_e"], note=note))
        out.append(
            record(
                "pair_momentum",
                name,
                dp,
                0.0,
                TOLERANCES["pair_momentum"],
                mode="absolute",
                note="|ΔP|/|P| across the collision",
            )
        )
    return out


def case_resting_overlap(quick: bool) -> list[dict]:
    sc = load_scenario()
    scene = rise_scene(sc, "liquid", 0.0)
    r, m = float(scene.radius[0]), float(scene.mass[0])
    g_eff = scene.gravity * (1 - scene.fluid.density / scene.particle_density)
    expected = m * g_eff / scene.stiffness
    t_end = 0.3 if quick else 1.0  # wall-contact decay time 1/(ζω₀) ≈ 30 ms
    out = []
    for name in resolving_engines(scene):
        sim = Simulation(scene, Method(name).build(sc, scene))
        sim.run(int(round(t_end / sim.engine.dt)))
        overlap = r - float(sim.positions()[0, 1])
        out.append(
            record(
                "resting_overlap",
                name,
                overlap,
                expected,
                TOLERANCES["resting_overlap"],
                units="m",
                note=f"one particle on the floor in liquid after {t_end} s; expected m g (1 − ρ_f/ρ_p) / k",
            )
        )
    return out


def case_stokes_rise(quick: bool, curves: dict) -> list[dict]:
    v_f, dt, t_end, every = 60.0, 1e-4, 1.0, 100
    sc = load_scenario()
    scene = rise_scene(sc, "liquid", v_f)
    r = float(scene.radius[0])
    v_t, tau = scene.terminal_velocity(), scene.relaxation_time()
    t = np.arange(0, int(round(t_end / dt)) + 1, every) * dt
    exact = stokes_rise_exact(t, r, v_f, v_t, tau)
    displacement = exact[-1] - r
    out = []
    for name in engines.available():
        _, y, reason = rise_curve(Method(name, dt).build(sc, scene), every, len(t) - 1)
        err = math.inf if reason else float(np.abs(y - exact).max()) / displacement
        curves[name] = (t[: len(y)], y)
        out.append(
            record(
                "stokes_rise",
                name,
                err,
                0.0,
                TOLERANCES["stokes_rise"],
                mode="absolute",
                note=f"max |y − y_exact| over 0–1 s / {displacement:.4g} m; v_f=60 m/s, "
                f"v_t={v_t:.2f} m/s, τ={tau:.2f} s, dt=1e-4 s",
            )
        )
    curves["exact"] = (t, exact)
    return out


def case_bed_height(quick: bool) -> list[dict]:
    """Each engine's settled bed height against the next engine's. The starting lattice
    is no reference: its rows have a diameter of slack in the box and slump by ~0.1 d."""
    t_end = 0.5 if quick else 5.0
    sc = load_scenario()
    scene = build_scene(sc, "liquid", 0.0)
    lattice = packed_mean_height(scene.n, scene.width, scene.diameter)
    names = engines.available()
    heights = {name: bed_height(sc, "liquid", t_end, Method(name))[0] for name in names}
    out = []
    for name, other in zip(names, names[1:] + names[:1]):
        out.append(
            record(
                "bed_height",
                name,
                heights[name],
                heights[other],
                TOLERANCES["bed_height"],
                units="m",
                note=f"90-particle liquid bed, v_f=0, after {t_end} s; expected = {other}'s "
                f"(starting lattice {lattice:.4g} m)",
            )
        )
    return out


def case_u_mf(quick: bool, traces: dict) -> list[dict]:
    t_end, iterations = (1.0, 5) if quick else (3.0, 10)
    sc = load_scenario()
    v_t = build_scene(sc, "liquid", 0.0).terminal_velocity()
    lo, hi = U_MF_BRACKET
    out = []
    for name in engines.available():
        traces[name] = []
        u, _ = minimum_fluidization(sc, "liquid", v_t, t_end, iterations, Method(name), trace=traces[name])
        out.append(
            record(
                "u_mf",
                name,
                u,
                v_t,
                TOLERANCES["u_mf"],
                units="m/s",
                note=f"bisection, {iterations} steps in [{lo}, {hi}] v_t; fluidized = centroid risen "
                f"> {FLUIDIZED_RISE} d after {t_end} s",
            )
        )
    return out


def euler_gain(name: str, k: float, dt: float, integrator: str = EULER, e: float = 0.9, phases: int = 8) -> np.ndarray:
    """Effective restitution of one floor bounce (1 m/s, no gravity) on engine ``name``
    with stiffness ``k`` (N/m), the wall e set to ``e``, at step ``dt`` (s), for
    ``phases`` starting heights spread over one step's travel: when a contact lasts
    only a few steps, e_eff depends on where the steps land."""
    sc = load_scenario()
    m = float(one_particle(gravity=False, scenario=sc).mass[0])
    base = floor_scene(sc, stiffness=k, damping=contact.damping_for_restitution(k, e, m))
    (x, y), r = base.positions[0], float(base.radius[0])
    out = []
    for j in range(phases):
        scene = place(base, [[x, y + (j + 0.5) / phases * dt]], base.velocities)
        out.append(floor_bounce(Method(name, dt, engines.get(name).integrator_options(integrator)).build(sc, scene), r))
    return np.array(out)


def case_euler(quick: bool, sweep: dict) -> list[dict]:
    """Explicit Euler's energy gain per bounce against PHYSICS.md, beside the
    engine's own (scenario) integrator, on each engine that offers it."""
    stiffnesses = (1000.0,) if quick else (100.0, 1000.0, 10000.0)
    dts = (1e-3, 1e-4, 1e-5)
    tol = TOLERANCES["euler_energy_gain"]
    sc = load_scenario()
    scene = floor_scene(sc)
    m = float(scene.mass[0])
    out = []
    for name in euler_engines(scene):
        own = choose_engine(sc, scene, name).limits(scene).integrator
        for k in stiffnesses:
            for integrator in dict.fromkeys((EULER, own)):
                sweep[(name, k, integrator)] = [(dt, euler_gain(name, k, dt, integrator)) for dt in dts]
            out += _euler_records(name, k, m, sweep[(name, k, EULER)], tol)
    return out


def _euler_records(name: str, k: float, m: float, gains: list, tol: float) -> list[dict]:
    out = []
    for dt, e_eff in gains:
        table = EULER_TABLE[(k, dt)]
        w_dt = math.sqrt(k / m) * dt
        note = (
            f"explicit Euler, k={k:g} N/m, dt={dt:g} s (ω₀dt={w_dt:.3g}), e set to 0.9; mean over "
            f"{len(e_eff)} landing phases (range {e_eff.min():.3g}–{e_eff.max():.3g}); expected = PHYSICS.md"
        )
        case = f"euler_energy_gain k={k:g} dt={dt:g}"
        if w_dt < 2:
            out.append(record(case, name, e_eff.mean(), table, tol, note=note))
        else:  # a contact of one or two steps: only the phase range is meaningful
            out.append(
                record(
                    case,
                    name,
                    e_eff.mean(),
                    table,
                    tol,
                    passed=e_eff.min() <= table <= e_eff.max(),
                    note=note + "; passes if in range",
                )
            )
    # The paper's step gains energy at every bounce.
    e_paper = dict(gains)[1e-3]
    out.append(
        record(
            f"euler_gains_energy k={k:g} dt=0.001",
            name,
            e_paper.min(),
            1.0,
            0.0,
            mode="above",
            passed=bool(e_paper.min() > 1.0),
            note="smallest e_eff over the landing phases; passes when > 1 (energy gained)",
        )
    )
    return out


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
