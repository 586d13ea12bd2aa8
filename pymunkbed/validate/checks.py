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
from ..preparation import choose_engine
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
