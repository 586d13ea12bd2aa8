"""Canonical cases on both engines, checked against analytic results and each other.

:func:`validate` is what ``pymunkbed validate`` calls::

    from pymunkbed.validate import validate
    records = validate(quick=True, out="runs/validate")
    [r for r in records if not r["passed"]]

Each record: ``case``, ``engine``, ``measured``, ``expected``, ``tolerance``
(relative unless ``mode`` says otherwise), ``passed``, ``units``, ``note``.
Every case starts from the paper's scenario (paper.toml) with ``--set``-style
overrides, and places the particles itself where the case needs it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from . import contact
from .engines import make_engine
from .runner import engine_options, resolve_dt
from .scenario import load_scenario
from .scene import Scene, build_scene, packed_mean_height

ENGINE_NAMES = ("pymunk", "spring-dashpot")

# Tolerances, per case and engine. Relative to the expected value unless noted.
TOLERANCES = {
    "floor_bounce_e": {"pymunk": 0.02, "spring-dashpot": 0.02},
    "pair_e": {"pymunk": 0.02, "spring-dashpot": 0.02},
    "pair_momentum": {"pymunk": 1e-12, "spring-dashpot": 1e-12},  # |ΔP| / |P|
    "resting_overlap": {"spring-dashpot": 0.01},  # pymunk's overlap is its slop, not physics
    "stokes_rise": {"pymunk": 1e-3, "spring-dashpot": 1e-3},  # max |y − y_exact| / displacement at 1 s
    "bed_height": {"pymunk": 0.03, "spring-dashpot": 0.03},  # vs the other engine
    "u_mf": {"pymunk": 0.01, "spring-dashpot": 0.01},  # vs Stokes v_t
    "euler_energy_gain": {"spring-dashpot": 0.10},  # vs PHYSICS.md's table, where one exists
    "bed_drag_u_mf": {"pymunk": 0.25, "spring-dashpot": 0.25},  # vs Wen–Yu, bed drag laws (issue 6)
    "bed_drag_plateau": {"pymunk": 0.10, "spring-dashpot": 0.10},  # vs bed weight / area
}

BED_LAWS = ("gidaspow", "di-felice")

# PHYSICS.md: effective e of one floor bounce under explicit Euler, e set to 0.9.
EULER_TABLE = {
    (100.0, 1e-3): 1.46, (100.0, 1e-4): 0.94, (100.0, 1e-5): 0.90,
    (1000.0, 1e-3): 3.52, (1000.0, 1e-4): 1.05, (1000.0, 1e-5): 0.91,
    (10000.0, 1e-3): 21.0, (10000.0, 1e-4): 1.46, (10000.0, 1e-5): 0.94,
}

PYMUNK_DT = 1e-3  # s: the paper's step, which Chipmunk's impulses allow
FLUIDIZED_RISE = 0.5  # bed centroid rise, in diameters, that counts as fluidized


def _record(case, engine, measured, expected, tolerance, units="", mode="relative", note="", passed=None):
    if mode == "compare":  # a comparison reported beside the checks, with no pass/fail of its own
        passed = None
    elif mode == "above":  # an inequality: measured must exceed expected (the caller may judge more)
        passed = bool(measured > expected) if passed is None else passed
    elif passed is None:
        if mode == "relative":
            passed = abs(measured - expected) <= tolerance * abs(expected)
        elif mode == "absolute":
            passed = abs(measured - expected) <= tolerance
        else:
            raise ValueError(mode)
    return {"case": case, "engine": engine, "measured": float(measured), "expected": float(expected),
            "tolerance": float(tolerance), "mode": mode, "passed": None if passed is None else bool(passed),
            "units": units, "note": note}


def _engine(name: str, scene: Scene, dt: float | None = None, integrator: str | None = None):
    sc = load_scenario()
    if dt is None:
        dt = resolve_dt(sc, scene, name) if name == "spring-dashpot" else PYMUNK_DT
    opts = engine_options(sc, name, integrator)
    return make_engine(name, scene, dt, **opts), dt


def one_particle(fluid: str = "none", velocity: float = 0.0, gravity: bool = True) -> Scene:
    """The paper's particle, alone, in the paper's box (placed by the caller)."""
    sets = ["particles.count=1"] + ([] if gravity else ["gravity.acceleration=0"])
    return build_scene(load_scenario(overrides=sets), fluid, velocity)


def place(scene: Scene, positions, velocities, **changes) -> Scene:
    """The same scene with particles at ``positions`` (m) moving at ``velocities`` (m/s)."""
    return dataclasses.replace(scene, positions=np.array(positions, float),
                               velocities=np.array(velocities, float), **changes)


def floor_bounce(engine, radius: float, max_steps: int = 10**6) -> float:
    """e = v_up / v_down of one bounce on the floor, measured once the contact is over
    (centre above R and moving up). No gravity, so both speeds are exact."""
    v0 = -engine.velocities()[0, 1]
    for _ in range(max_steps):
        if engine.advance(1):
            return math.nan
        p, v = engine.positions()[0], engine.velocities()[0]
        if p[1] > radius and v[1] > 0:
            return v[1] / v0
    return math.nan


def pair_bounce(engine, radius: float, mass, max_steps: int = 10**6) -> tuple[float, float]:
    """(e, |ΔP|/|P|) of a head-on pair along x, once the two have parted."""
    v = engine.velocities()
    p0 = float(mass @ v[:, 0])
    rel0 = v[0, 0] - v[1, 0]
    for _ in range(max_steps):
        if engine.advance(1):
            return math.nan, math.nan
        x, v = engine.positions(), engine.velocities()
        if x[1, 0] - x[0, 0] > 2 * radius and v[1, 0] - v[0, 0] > 0:
            return (v[1, 0] - v[0, 0]) / rel0, abs(float(mass @ v[:, 0]) - p0) / abs(p0)
    return math.nan, math.nan


def stokes_rise_exact(t, y0, v_f, v_t, tau):
    """y(t) (m) of a particle released at rest in an upward flow v_f (m/s), Stokes drag."""
    return y0 + (v_f - v_t) * (t - tau * (1 - np.exp(-np.asarray(t) / tau)))


def bed_rise(engine_name: str, velocity: float, t_end: float) -> tuple[float, float]:
    """(centroid at t_end, centroid at t = 0), m, of the paper's liquid bed at ``velocity``."""
    scene = build_scene(load_scenario(), "liquid", velocity)
    eng, dt = _engine(engine_name, scene)
    h0 = float(eng.positions()[:, 1].mean())
    reason = eng.advance(int(round(t_end / dt)))
    h = float(eng.positions()[:, 1].mean()) if reason is None else math.inf
    return h, h0


# --- cases -------------------------------------------------------------------


def case_floor_bounce(quick: bool) -> list[dict]:
    out = []
    base = one_particle(gravity=False)
    r = float(base.radius[0])
    scene = place(base, [[base.width / 2, r + 2e-3]], [[0.0, -1.0]])
    expected = scene.restitution_wall()
    for name in ENGINE_NAMES:
        eng, dt = _engine(name, scene)
        e = floor_bounce(eng, r)
        out.append(_record("floor_bounce_e", name, e, expected, TOLERANCES["floor_bounce_e"][name],
                           note=f"1 m/s onto the floor, no gravity, dt={dt:.3g} s; expected e_wall from (k, γ, m*=m)"))
    return out


def case_pair(quick: bool) -> list[dict]:
    out = []
    base = build_scene(load_scenario(overrides=["particles.count=2", "gravity.acceleration=0"]), "none")
    r = float(base.radius[0])
    c = base.width / 2
    # Unequal speeds, so the total momentum is not zero.
    scene = place(base, [[c - r - 1e-3, base.height / 2], [c + r + 1e-3, base.height / 2]], [[1.0, 0.0], [-0.5, 0.0]])
    expected = scene.restitution_pair()
    for name in ENGINE_NAMES:
        eng, dt = _engine(name, scene)
        e, dp = pair_bounce(eng, r, scene.mass)
        note = f"1 and −0.5 m/s head-on, no gravity, dt={dt:.3g} s"
        out.append(_record("pair_e", name, e, expected, TOLERANCES["pair_e"][name], note=note))
        out.append(_record("pair_momentum", name, dp, 0.0, TOLERANCES["pair_momentum"][name], mode="absolute",
                           note="|ΔP|/|P| across the collision"))
    return out


def case_resting_overlap(quick: bool) -> list[dict]:
    base = one_particle("liquid", 0.0)
    r = float(base.radius[0])
    scene = place(base, [[base.width / 2, r]], [[0.0, 0.0]])
    m = float(scene.mass[0])
    g_eff = scene.gravity * (1 - scene.fluid.density / scene.particle_density)
    expected = m * g_eff / scene.stiffness
    eng, dt = _engine("spring-dashpot", scene)
    t_end = 0.3 if quick else 1.0  # wall-contact decay time 1/(ζω₀) ≈ 30 ms
    eng.advance(int(round(t_end / dt)))
    overlap = r - float(eng.positions()[0, 1])
    return [_record("resting_overlap", "spring-dashpot", overlap, expected, TOLERANCES["resting_overlap"]["spring-dashpot"],
                    units="m", note=f"one particle on the floor in liquid after {t_end} s; expected m g (1 − ρ_f/ρ_p) / k")]


def case_stokes_rise(quick: bool, curves: dict) -> list[dict]:
    out = []
    v_f, dt, t_end = 60.0, 1e-4, 1.0
    base = one_particle("liquid", v_f)
    r = float(base.radius[0])
    scene = place(base, [[base.width / 2, r]], [[0.0, 0.0]])
    v_t, tau = scene.terminal_velocity(), scene.relaxation_time()
    every = 100
    t = np.arange(0, int(round(t_end / dt)) + 1, every) * dt
    exact = stokes_rise_exact(t, r, v_f, v_t, tau)
    displacement = exact[-1] - r
    for name in ENGINE_NAMES:
        eng, _ = _engine(name, scene, dt=dt)
        y = [r]
        for _ in range(len(t) - 1):
            eng.advance(every)
            y.append(float(eng.positions()[0, 1]))
        err = float(np.abs(np.array(y) - exact).max()) / displacement
        curves[name] = (t, np.array(y))
        out.append(_record("stokes_rise", name, err, 0.0, TOLERANCES["stokes_rise"][name], mode="absolute",
                           note=f"max |y − y_exact| over 0–1 s / {displacement:.4g} m; v_f=60 m/s, "
                                f"v_t={v_t:.2f} m/s, τ={tau:.2f} s, dt=1e-4 s"))
    curves["exact"] = (t, exact)
    return out


def case_bed_height(quick: bool) -> list[dict]:
    """Each engine's settled bed height against the other's. The starting lattice is
    no reference: its rows have a diameter of slack in the box and slump by ~0.1 d."""
    t_end = 0.5 if quick else 5.0
    scene = build_scene(load_scenario(), "liquid", 0.0)
    lattice = packed_mean_height(scene.n, scene.width, scene.diameter)
    heights = {}
    for name in ENGINE_NAMES:
        eng, dt = _engine(name, scene)
        reason = eng.advance(int(round(t_end / dt)))
        heights[name] = float(eng.positions()[:, 1].mean()) if reason is None else math.nan
    out = []
    for name, other in zip(ENGINE_NAMES, ENGINE_NAMES[::-1]):
        out.append(_record("bed_height", name, heights[name], heights[other], TOLERANCES["bed_height"][name], units="m",
                           note=f"90-particle liquid bed, v_f=0, after {t_end} s; expected = {other}'s "
                                f"(starting lattice {lattice:.4g} m)"))
    return out


def bisect_fluidization(rise, v_t: float, iterations: int, trace: list | None = None) -> float:
    """Bisect the fluid velocity (m/s) between 0.9 v_t and 1.1 v_t.

    ``rise(velocity)`` gives the bed centroid's rise (in diameters) after the run;
    fluidized means a rise of more than :data:`FLUIDIZED_RISE`. Returns the midpoint
    of the last bracket.
    """
    lo, hi = 0.9 * v_t, 1.1 * v_t
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        r = rise(mid)
        if trace is not None:
            trace.append((mid, r))
        if r > FLUIDIZED_RISE:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def minimum_fluidization(engine_name: str, v_t: float, t_end: float, iterations: int, trace: list | None = None) -> float:
    """u_mf (m/s) of the paper's liquid bed on one engine, by :func:`bisect_fluidization`."""
    d = load_scenario().particles.diameter

    def rise(v):
        h, h0 = bed_rise(engine_name, v, t_end)
        return (h - h0) / d

    return bisect_fluidization(rise, v_t, iterations, trace)


def case_u_mf(quick: bool, traces: dict) -> list[dict]:
    t_end, iterations = (1.0, 5) if quick else (3.0, 10)
    scene = build_scene(load_scenario(), "liquid", 0.0)
    v_t = scene.terminal_velocity()
    out = []
    for name in ENGINE_NAMES:
        traces[name] = []
        u = minimum_fluidization(name, v_t, t_end, iterations, traces[name])
        out.append(_record("u_mf", name, u, v_t, TOLERANCES["u_mf"][name], units="m/s",
                           note=f"bisection, {iterations} steps in [0.9, 1.1] v_t; fluidized = centroid risen "
                                f"> {FLUIDIZED_RISE} d after {t_end} s"))
    return out


def euler_gain(k: float, dt: float, integrator: str = "euler", e: float = 0.9, phases: int = 8) -> np.ndarray:
    """Effective restitution of one floor bounce (1 m/s, no gravity) with the wall e
    set to ``e``, for ``phases`` starting heights spread over one step's travel:
    when a contact lasts only a few steps, e_eff depends on where the steps land."""
    base = one_particle(gravity=False)
    r, m = float(base.radius[0]), float(base.mass[0])
    out = []
    for j in range(phases):
        scene = place(base, [[base.width / 2, r + 2e-3 + (j + 0.5) / phases * dt]], [[0.0, -1.0]], stiffness=k,
                      damping=contact.damping_for_restitution(k, e, m))
        out.append(floor_bounce(make_engine("spring-dashpot", scene, dt, integrator=integrator), r))
    return np.array(out)


def case_euler(quick: bool, sweep: dict) -> list[dict]:
    out = []
    stiffnesses = (1000.0,) if quick else (100.0, 1000.0, 10000.0)
    dts = (1e-3, 1e-4, 1e-5)
    tol = TOLERANCES["euler_energy_gain"]["spring-dashpot"]
    m = float(one_particle().mass[0])
    for k in stiffnesses:
        for integrator in ("euler", "semi-implicit-euler"):
            sweep[(k, integrator)] = [(dt, euler_gain(k, dt, integrator)) for dt in dts]
        for dt, e_eff in sweep[(k, "euler")]:
            table = EULER_TABLE[(k, dt)]
            w_dt = math.sqrt(k / m) * dt
            note = (f"explicit Euler, k={k:g} N/m, dt={dt:g} s (ω₀dt={w_dt:.3g}), e set to 0.9; mean over "
                    f"{len(e_eff)} landing phases (range {e_eff.min():.3g}–{e_eff.max():.3g}); expected = PHYSICS.md")
            if w_dt < 2:
                out.append(_record(f"euler_energy_gain k={k:g} dt={dt:g}", "spring-dashpot", e_eff.mean(), table, tol,
                                   note=note))
            else:  # a contact of one or two steps: only the phase range is meaningful
                out.append(_record(f"euler_energy_gain k={k:g} dt={dt:g}", "spring-dashpot", e_eff.mean(), table, tol,
                                   passed=e_eff.min() <= table <= e_eff.max(), note=note + "; passes if in range"))
        # The paper's step gains energy at every bounce.
        e_paper = dict(sweep[(k, "euler")])[1e-3]
        out.append(_record(f"euler_gains_energy k={k:g} dt=0.001", "spring-dashpot", e_paper.min(), 1.0, 0.0,
                           mode="above", passed=bool(e_paper.min() > 1.0),
                           note="smallest e_eff over the landing phases; passes when > 1 (energy gained)"))
    return out


def fluidization_curve(law: str, fluid: str, engine: str, factors, t_end: float) -> list[dict]:
    """Runs of the paper's bed under a bed drag law at velocities factors × Wen–Yu u_mf.

    The stability check bounds a particle's speed by U/ε, far above what a bed near
    u_mf reaches, so these runs pass ``unsafe=True`` and record the overlap measured.
    """
    from .drag import wen_yu_u_mf
    from .runner import run

    sc = load_scenario(overrides=[f"flow.drag={law}"])
    f, p = sc.fluids[fluid], sc.particles
    u_wy = wen_yu_u_mf(p.diameter, p.density, f.density, f.viscosity, sc.gravity)
    rows = []
    for x in factors:
        r = run(sc, fluid, x * u_wy, t_end=t_end, engine=engine, substeps="auto", unsafe=True,
                on_warning=lambda *a: None)
        s = r.summary
        rows.append({"u": x * u_wy, "pressure_drop": s["pressure_drop"], "mean_height": s["mean_height"],
                     "max_overlap": s["max_overlap"], "bed_weight_pressure": s["bed_weight_pressure"],
                     "wen_yu": u_wy, "positions": r.positions, "radius": r.scene.radius, "width": r.scene.width})
    return rows


def case_bed_drag(quick: bool, curves: dict) -> list[dict]:
    """Issue 6: u_mf from the pressure drop within 25 % of Wen–Yu, the plateau at the
    bed weight, for the Gidaspow and Di Felice laws, liquid and gas."""
    from .sweep import pressure_u_mf

    factors = (0.5, 0.75, 1.0, 1.5, 2.0) if quick else (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
    engines = ("pymunk",) if quick else ENGINE_NAMES
    t_end = 1.5 if quick else 3.0
    out = []
    for law in BED_LAWS:
        for fluid in ("liquid", "gas"):
            for name in engines:
                rows = fluidization_curve(law, fluid, name, factors, t_end)
                curves[(law, fluid, name)] = rows
                plateau = rows[0]["bed_weight_pressure"]
                u = [r["u"] for r in rows]
                dp = [r["pressure_drop"] for r in rows]
                u_mf = pressure_u_mf(u, dp, plateau)
                u_wy = rows[0]["wen_yu"]
                worst = max(r["max_overlap"] for r in rows)
                out.append(_record(f"u_mf, {law}, {fluid}", name, math.nan if u_mf is None else u_mf, u_wy,
                                   TOLERANCES["bed_drag_u_mf"][name], units="m/s",
                                   passed=None if u_mf is not None else False,
                                   note=f"where the fixed-bed ΔP meets the plateau; {t_end} s runs at "
                                        f"{', '.join(f'{x:g}' for x in factors)} × Wen–Yu; max overlap {100 * worst:.2f} % d"))
                high = [r["pressure_drop"] for r in rows if r["u"] >= 1.5 * u_wy]
                out.append(_record(f"ΔP plateau, {law}, {fluid}", name, float(np.mean(high)), plateau,
                                   TOLERANCES["bed_drag_plateau"][name], units="Pa",
                                   note="mean ΔP at ≥ 1.5 × Wen–Yu u_mf vs N m (1 − ρ_f/ρ_p) g / (w t)"))
    return out


def case_expansion(quick: bool, curves: dict) -> list[dict]:
    """Issue 6: above u_mf the liquid bed expands, ε rising with u, compared with
    Richardson–Zaki u/u_t = εⁿ (u_t from Schiller–Naumann, n from Rowe 1987)."""
    from .drag import bed_voidage, richardson_zaki_exponent, richardson_zaki_voidage, terminal_velocity

    sc = load_scenario()
    f, p = sc.fluids["liquid"], sc.particles
    u_t = terminal_velocity(p.diameter, p.density, f.density, f.viscosity, sc.gravity)
    n = richardson_zaki_exponent(f.density * u_t * p.diameter / f.viscosity)
    factors = (1.5, 3.0) if quick else (1.5, 2.5, 3.5, 5.0)
    out = []
    for name in ("pymunk",) if quick else ENGINE_NAMES:
        rows = fluidization_curve("gidaspow", "liquid", name, factors, 2.0 if quick else 4.0)
        eps = [bed_voidage(r["positions"], r["radius"], r["width"]) for r in rows]
        curves[("expansion", name)] = [(r["u"], e, richardson_zaki_voidage(r["u"], u_t, n)) for r, e in zip(rows, eps)]
        rising = all(b > a for a, b in zip(eps, eps[1:]))
        out.append(_record("expansion: ε rises with u", name, eps[-1] - eps[0], 0.0, 0.0, mode="above",
                           passed=rising, note="gidaspow, liquid: ε at " + ", ".join(f"{r['u']:.3g}" for r in rows)
                           + " m/s = " + ", ".join(f"{e:.3f}" for e in eps)))
        for r, e in zip(rows, eps):
            out.append(_record(f"ε vs Richardson–Zaki at {r['u']:.3g} m/s", name, e,
                               richardson_zaki_voidage(r["u"], u_t, n), 0.0, mode="compare",
                               note=f"u_t = {u_t:.3g} m/s, n = {n:.2f}; ε from twice the mean centre height"))
    return out


# --- the suite -----------------------------------------------------------------


def validate(quick: bool = False, out: str | Path | None = None) -> list[dict]:
    """Run every case; with ``out``, write validate.md, validate.json and validate.png there.
    Returns the records; the suite passed if every ``record["passed"]``."""
    curves, traces, sweep, beds, records, timing = {}, {}, {}, {}, [], {}
    cases = (
        ("floor bounce", lambda: case_floor_bounce(quick)),
        ("pair", lambda: case_pair(quick)),
        ("resting overlap", lambda: case_resting_overlap(quick)),
        ("stokes rise", lambda: case_stokes_rise(quick, curves)),
        ("bed height", lambda: case_bed_height(quick)),
        ("u_mf", lambda: case_u_mf(quick, traces)),
        ("euler", lambda: case_euler(quick, sweep)),
        ("bed drag", lambda: case_bed_drag(quick, beds)),
        ("expansion", lambda: case_expansion(quick, beds)),
    )
    for label, fn in cases:
        t0 = time.perf_counter()
        records.extend(fn())
        timing[label] = time.perf_counter() - t0
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "validate.json").write_text(json.dumps({"quick": quick, "records": records, "wall_time_s": timing},
                                                      indent=2) + "\n")
        (out / "validate.md").write_text(markdown(records, quick))
        figure(curves, traces, sweep, out / "validate.png")
        bed_figure(beds, out / "validate_beds.png")
    return records


def markdown(records: list[dict], quick: bool) -> str:
    lines = [f"# pymunkbed validate{' --quick' if quick else ''}", "",
             f"{sum(r['passed'] is True for r in records)}/{sum(r['passed'] is not None for r in records)} "
             "checks passed (rows marked 'compare' are comparisons with no tolerance of their own).", "",
             "| case | engine | measured | expected | tolerance | passed | note |",
             "|---|---|---|---|---|---|---|"]
    for r in records:
        tol = {"compare": "—", "above": "must exceed"}.get(
            r["mode"], f"{r['tolerance']:.3g}" + (" rel" if r["mode"] == "relative" else " abs"))
        verdict = "compare" if r["passed"] is None else ("yes" if r["passed"] else "**NO**")
        lines.append(f"| {r['case']} | {r['engine']} | {r['measured']:.6g} {r['units']} | {r['expected']:.6g} "
                     f"{r['units']} | {tol} | {verdict} | {r['note']} |")
    return "\n".join(lines) + "\n"


def figure(curves: dict, traces: dict, sweep: dict, path: Path) -> None:
    """One figure: Stokes rise error, the u_mf bisection, and explicit Euler's e_eff vs dt."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    t, exact = curves["exact"]
    for name in ENGINE_NAMES:
        ax[0].plot(t, (curves[name][1] - exact) * 1e6, label=name)
    ax[0].set(xlabel="t (s)", ylabel="y − y_exact (µm)", title="Stokes rise at v_f = 60 m/s (dt = 1e-4 s)")
    ax[0].legend()
    for name, marker in zip(ENGINE_NAMES, "os"):
        v, rise = zip(*traces[name])
        ax[1].plot(v, rise, marker, label=name, alpha=0.7)
    v_t = build_scene(load_scenario(), "liquid", 0.0).terminal_velocity()
    ax[1].axvline(v_t, color="k", lw=0.8, label=f"Stokes v_t = {v_t:.2f} m/s")
    ax[1].axhline(FLUIDIZED_RISE, color="gray", ls="--", lw=0.8, label="fluidized threshold")
    ax[1].set(xlabel="fluid velocity (m/s)", ylabel="centroid rise (d)", yscale="symlog",
              title="Minimum fluidization: bisection")
    ax[1].legend(fontsize=8)
    for (k, integrator), pts in sweep.items():
        dt = [p[0] for p in pts]
        e = [p[1].mean() for p in pts]
        ax[2].plot(dt, e, "o-" if integrator == "euler" else "s--", label=f"{integrator}, k={k:g} N/m")
    ax[2].axhline(0.9, color="k", lw=0.8, label="e set = 0.9")
    ax[2].axhline(1.0, color="r", lw=0.8, ls=":", label="energy gain above")
    ax[2].set(xscale="log", yscale="log", xlabel="dt (s)", ylabel="effective e, one floor bounce",
              title="Explicit Euler (paper Eq. 12) gains energy")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bed_figure(beds: dict, path: Path) -> None:
    """Fluidization curves under the bed drag laws, and the expansion against Richardson–Zaki."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    for i, fluid in enumerate(("liquid", "gas")):
        for (law, fl, name), rows in ((k, v) for k, v in beds.items() if len(k) == 3 and k[1] == fluid):
            u = [r["u"] / r["wen_yu"] for r in rows]
            dp = [r["pressure_drop"] / r["bed_weight_pressure"] for r in rows]
            ax[i].plot(u, dp, "o-" if name == "pymunk" else "s--", label=f"{law}, {name}", alpha=0.8)
        ax[i].axhline(1.0, color="k", lw=0.8, label="bed weight / area")
        ax[i].axvline(1.0, color="c", lw=0.8, ls="--", label="Wen–Yu u_mf")
        ax[i].set(xlabel="u / u_mf (Wen–Yu)", ylabel="ΔP / (bed weight / area)", title=f"paper's bed, {fluid}")
        ax[i].legend(fontsize=8)
    for key, pts in beds.items():
        if key[0] == "expansion":
            u, e, rz = zip(*pts)
            ax[2].plot(u, e, "o-", label=f"simulated, {key[1]}")
            ax[2].plot(u, rz, "k:", label="Richardson–Zaki")
    ax[2].set(xlabel="u (m/s)", ylabel="bed voidage ε", title="Liquid bed expansion (gidaspow)")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
