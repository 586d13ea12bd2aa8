"""Validation cases of beds of several species and of friction, on every
registered engine, against analytic results:

- the unequal-pair rule: a head-on pair of mass ratio 8 rebounds with the pair's e,
  and each species meets the floor with the one e_wall;
- sliding to rolling: a sphere launched along the floor with no spin slides, then
  rolls at (5/7) v₀ from t = 2v₀/(7μg); with μ = 0 it never spins;
- friction loosens a poured bed (the voidage of each, reported);
- two densities under Stokes drag lift at their own v_t (full: a refined sweep);
- two sizes: the smaller lifts first, at its own v_t;
- segregation: a binary mixture fluidized by the bed-law liquid ends with the large
  species lower (the segregation index, reported).
"""

from __future__ import annotations

import math
import tempfile

import numpy as np

from .. import engines
from ..cases import (
    Method,
    floor_bounces,
    pair_bounce,
    poured_voidage,
    rolling_curve,
    rolling_scene,
    rolling_start,
    species_floor_scene,
    two_species,
    unequal_pair_scene,
)
from ..drag import wen_yu_u_mf
from ..runner import run
from ..scenario import load_scenario
from ..scene import build_scene, packed_bed_mean_height
from ..sweep.analysis import fluidized_threshold
from .checks import TOLERANCES, record

TOLERANCES.update(
    {
        "rolling_velocity": 0.01,  # vs (5/7) v₀
        "rolling_time": 0.02,  # vs 2v₀/(7μg), sampled every 0.75 % of it
        "spin_without_friction": 1e-9,  # max |ω| R / v₀
        "species_u_mf": 0.005,  # vs each species' Stokes v_t, after --refine
    }
)

ROLLING_FRICTION, ROLLING_V0 = 0.5, 0.5  # μ, and m/s


def _capable(scene) -> list[str]:
    """The engines that take ``scene`` (one that refuses its species or friction is left out)."""
    return [n for n in engines.available() if engines.get(n).refusal(scene, {}) is None]


def _mixed_engines() -> list[str]:
    """The engines that take beds of particles of unequal mass."""
    return _capable(unequal_pair_scene(load_scenario()))


def _friction_engines() -> list[str]:
    """The engines that take contacts with friction."""
    return _capable(rolling_scene(load_scenario(), ROLLING_FRICTION, ROLLING_V0))


#: Two densities of the paper's particle in its liquid, one row each (the heavy one on
#: the floor, where the light one cannot push it up), and two sizes d and 2d.
TWO_DENSITIES = ((14, 0.01, 3000.0), (14, 0.01, 2000.0), ("heavy", "light"))
TWO_SIZES = ((30, 0.01, 2000.0), (10, 0.02, 2000.0), ("small", "large"))
LIFT_T_END = 20.0  # s: about 2 τ_p, long enough for a bed 0.5 % below v_t to settle back


def case_unequal_pair(quick: bool) -> list[dict]:
    sc = load_scenario()
    scene = unequal_pair_scene(sc)
    ratio = float(scene.mass[1] / scene.mass[0])
    out = []
    for name in _capable(scene):
        eng = Method(name).build(sc, scene)
        e, dp = pair_bounce(eng, float(scene.radius.mean()), scene.mass)
        note = f"d and 2d, same density (mass ratio {ratio:g}), 1 and −0.5 m/s head-on, dt={eng.dt:.3g} s"
        out.append(
            record(
                "unequal_pair_e",
                name,
                e,
                scene.restitution_pair(),
                TOLERANCES["pair_e"],
                note=note + "; expected the rule's e, fixed for every pair",
            )
        )
        out.append(
            record(
                "unequal_pair_momentum",
                name,
                dp,
                0.0,
                TOLERANCES["pair_momentum"],
                mode="absolute",
                note="|ΔP|/|P| across the collision",
            )
        )
    scene = species_floor_scene(sc)
    for name in _capable(scene):
        e = floor_bounces(Method(name).build(sc, scene))
        for i, kind in enumerate(("small", "large")):
            out.append(
                record(
                    f"species_wall_e {kind}",
                    name,
                    e[i],
                    scene.restitution_wall(),
                    TOLERANCES["floor_bounce_e"],
                    note="1 m/s onto the floor, no gravity; expected the rule's one e_wall",
                )
            )
    return out


def case_rolling(quick: bool, curves: dict | None = None) -> list[dict]:
    sc = load_scenario()
    mu, v0 = ROLLING_FRICTION, ROLLING_V0
    t_roll = 2 * v0 / (7 * mu * sc.gravity)
    out = []
    for name in _friction_engines():
        for friction in (mu, 0.0):
            scene = rolling_scene(sc, friction, v0)
            r = float(scene.radius[0])
            dt = 1e-4 if not Method(name).choice(sc, scene).limits(scene).resolves_contacts else None
            t, v, w, reason = rolling_curve(Method(name, dt).build(sc, scene), 400, 3 * t_roll)
            if curves is not None:
                curves[(name, friction)] = (t, v, w * r)
            if friction > 0:
                out.append(
                    record(
                        "rolling: v = 5/7 v0",
                        name,
                        v[-1],
                        5 / 7 * v0,
                        TOLERANCES["rolling_velocity"],
                        units="m/s",
                        note=f"μ = {mu:g}, v0 = {v0:g} m/s, after {3 * t_roll:.3g} s; "
                        f"I = 2/5 m R²{'; ' + reason if reason else ''}",
                    )
                )
                out.append(
                    record(
                        "rolling: starts at 2v0/(7μg)",
                        name,
                        rolling_start(t, v, w, r, v0),
                        t_roll,
                        TOLERANCES["rolling_time"],
                        units="s",
                        note="first time the slip v + ωR is under 1 % of v0",
                    )
                )
            else:
                out.append(
                    record(
                        "rolling: μ = 0 never spins",
                        name,
                        float(np.abs(w).max()) * r / v0,
                        0.0,
                        TOLERANCES["spin_without_friction"],
                        mode="absolute",
                        note=f"max |ω| R / v0 over {3 * t_roll:.3g} s; v stays {v[-1]:.6g} m/s",
                    )
                )
    return out


def case_friction_packing(quick: bool) -> list[dict]:
    """The paper's bed poured at μ = 0.5 is looser than at μ = 0 (voidage from twice
    the mean centre height, :func:`pymunkbed.drag.bed_voidage`)."""
    sc = load_scenario(overrides=['particles.packing="poured"'])
    out = []
    for name in _friction_engines():
        loose, dense = poured_voidage(sc, 0.5, name), poured_voidage(sc, 0.0, name)
        out.append(
            record(
                "friction: poured bed looser",
                name,
                loose,
                dense,
                0.0,
                mode="above",
                note=f"voidage at μ = 0.5 vs μ = 0: {loose:.4f} vs {dense:.4f}; the paper's 90 particles "
                "poured with no fluid",
            )
        )
    return out


def species_fluidized(summary: dict, threshold: float) -> dict[str, bool]:
    """Whether each species' mean centre height (the run's last fifth) is above ``threshold`` (m)."""
    return {name: sp["mean_height"] > threshold for name, sp in summary["species"].items()}


def _lift_threshold(scenario) -> float:
    """The sweep's per-species criterion: the packed bed's top plus its fluidized rise (m)."""
    scene = build_scene(scenario, "liquid", 0.0)
    packed = packed_bed_mean_height(scene.radius, scene.width)
    return 2 * packed + fluidized_threshold(packed, scene.diameter)


def lift_records(case: str, scenario, which: str, factors, expect: dict, t_end: float = LIFT_T_END) -> list[dict]:
    """Runs at ``factors`` × species ``which``'s Stokes v_t; ``expect[factor]`` is the set
    of species that must be lifted there (all others not)."""
    threshold = _lift_threshold(scenario)
    v_t = build_scene(scenario, "liquid", 0.0).species_terminal_velocities()
    out = []
    for name in _mixed_engines():
        for f in factors:
            s = run(scenario, "liquid", f * v_t[which], t_end=t_end, engine=name).summary
            lifted = species_fluidized(s, threshold)
            want = expect[f]
            ok = s["status"] == "ok" and all(lifted[k] == (k in want) for k in lifted)
            heights = ", ".join(f"{k} {sp['mean_height']:.3g} m" for k, sp in s["species"].items())
            out.append(
                record(
                    f"{case}: {f:g} v_t({which})",
                    name,
                    float(sum(lifted.values())),
                    float(len(want)),
                    0.0,
                    mode="absolute",
                    passed=ok,
                    note=f"v_f = {f * v_t[which]:.5g} m/s, {t_end:g} s: lifted {sorted(k for k in lifted if lifted[k])}"
                    f", expected {sorted(want)}; mean heights {heights} vs {threshold:.3g} m",
                )
            )
    return out


def case_two_densities(quick: bool) -> list[dict]:
    """Quick: each species just below and above its own v_t (±0.5 %); full: the refined
    sweep's u_mf of each species against its v_t."""
    a, b, names = TWO_DENSITIES
    sc = two_species(load_scenario(), a, b, names=names)
    if quick:
        return lift_records(
            "two densities", sc, "light", (0.995, 1.005), {0.995: set(), 1.005: {"light"}}
        ) + lift_records("two densities", sc, "heavy", (0.995, 1.005), {0.995: {"light"}, 1.005: {"light", "heavy"}})
    from ..sweep import sweep

    out = []
    for name in _mixed_engines():
        with tempfile.TemporaryDirectory(prefix="pymunkbed-validate-") as tmp:
            res = sweep(
                sc,
                ["liquid"],
                (50.0, 60.0, 100.0, 120.0),
                t_end=LIFT_T_END,
                engine=name,
                refine=True,
                out=tmp,
                figures=False,
                workers=2,
            )["liquid"]
        for species, sp in res.report["species"].items():
            lo, hi = sp["u_mf_bracket"]
            out.append(
                record(
                    f"two densities: u_mf {species}",
                    name,
                    math.nan if hi is None else hi,
                    sp["stokes_terminal_velocity"],
                    TOLERANCES["species_u_mf"],
                    units="m/s",
                    note=f"sweep 50, 60, 100, 120 m/s --refine, {LIFT_T_END:g} s runs: bracket "
                    f"[{lo}, {hi}]; ρ_p = {sp['density']:g} kg/m³",
                )
            )
    return out


def case_two_sizes(quick: bool) -> list[dict]:
    """d and 2d of one density, mixed at random: the small species lifts at its own
    v_t, a quarter of the large one's, and the large stays down there."""
    a, b, names = TWO_SIZES
    sc = two_species(load_scenario(), a, b, 'particles.packing="poured"', names=names)
    v_t = build_scene(sc, "liquid", 0.0).species_terminal_velocities()
    out = [
        record("two sizes: v_t(large)/v_t(small)", "—", v_t["large"] / v_t["small"], 4.0, 1e-12, note="Stokes v_t ∝ d²")
    ]
    return out + lift_records("two sizes", sc, "small", (0.99, 1.01), {0.99: set(), 1.01: {"small"}})


def segregation_run(engine: str, t_end: float = 20.0):
    """mixture.toml's bed (d and 2d, one density, poured) in its bed-law liquid at 1.5 ×
    the small species' Wen–Yu u_mf: (segregation index at the start, over the run's
    last fifth, summary)."""
    sc = load_scenario("mixture")
    fl = sc.fluid("liquid")
    small = sc.particles.species[0]
    u = 1.5 * wen_yu_u_mf(small.nominal_diameter, small.density, fl.density, fl.viscosity, sc.gravity)
    res = run(sc, "liquid", u, t_end=t_end, engine=engine, substeps="auto", unsafe=True, on_warning=lambda *a: None)
    return float(res.timeseries["segregation_index"][0]), res.summary["segregation_index"], res.summary


def case_segregation(quick: bool) -> list[dict]:
    out = []
    for name in _mixed_engines():
        start, end, s = segregation_run(name, 5.0 if quick else 20.0)
        out.append(
            record(
                "segregation: large species lower",
                name,
                end,
                0.0,
                0.0,
                mode="above",
                passed=s["status"] == "ok" and end > 0 and end > start,
                note=f"mixture.toml at {s['fluid_velocity']:.3g} m/s (1.5 × small u_mf, Wen–Yu), "
                f"{s['t_reached']:g} s: index (h_small − h_large)/h {start:.3f} at the start, "
                f"{end:.3f} at the end; mean heights "
                + ", ".join(f"{k} {sp['mean_height']:.3g} m" for k, sp in s["species"].items()),
            )
        )
    return out
