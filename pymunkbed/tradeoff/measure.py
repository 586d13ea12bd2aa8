"""The trade-off's grid and its measurements: every engine's fidelity settings
(:meth:`~pymunkbed.engines.base.Engine.fidelity_settings`), and for each the raw
value and wall time of every observable."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import engines, stability
from ..cases import (
    BOUNCE_GAP,
    Clock,
    Method,
    bed_height,
    bed_scene,
    floor_bounce,
    floor_scene,
    minimum_fluidization,
    one_particle,
    pair_bounce,
    pair_scene,
    rise_curve,
    rise_scene,
)
from ..scenario import Scenario
from ..scene import Scene, build_scene
from ..simulation import Simulation

OBSERVABLES = ("floor_e", "pair_e", "rise", "bed_height", "u_mf")
RESULT_COLUMNS = (
    "wall_time_s",
    "bed_s_per_sim_s",
    "floor_e",
    "pair_e",
    "bed_height",
    "u_mf",
    *(f"error_{o}" for o in OBSERVABLES),
    "max_error",
    "within_tolerance",
    "refused",
    "refused_for",
    "refusal",
    "failures",
    "reference",
)

RISE_FLOW = 1.1  # the rise case's fluid velocity, in units of v_t
RISE_SAMPLES = 20


@dataclass(frozen=True)
class Plan:
    """How much each measurement runs. Times in s."""

    quick_grid: bool  # ask each engine for its small grid
    phases: int  # starting heights per bounce
    rise_t_end: float
    settle_t_end: float  # bed height
    bisect_steps: int  # u_mf
    bisect_t_end: float


QUICK = Plan(True, phases=4, rise_t_end=0.5, settle_t_end=0.3, bisect_steps=4, bisect_t_end=0.5)
FULL = Plan(False, phases=8, rise_t_end=1.0, settle_t_end=1.0, bisect_steps=8, bisect_t_end=2.0)


def options_label(options: dict) -> str:
    """An engine's options for tables: a named choice stands alone ("semi-implicit-euler"),
    a number goes with its key ("iterations 10")."""
    return " ".join(str(v) if isinstance(v, str) else f"{k} {v}" for k, v in options.items())


def method_label(engine: str, options: dict) -> str:
    """The engine and its options ("pymunk iterations 10", "spring-dashpot euler")."""
    return " ".join(filter(None, (engine, options_label(options))))


@dataclass(frozen=True)
class Setting(Method):
    """One point of the grid: an engine, its step ``dt`` (s) and the ``options`` that
    set its fidelity; ``reference`` marks the converged one its engine offers."""

    reference: bool = False

    @property
    def name(self) -> str:
        return method_label(self.engine, self.options)

    @property
    def label(self) -> str:
        return f"{self.name} dt={self.dt:.3g}"


def grid(scenario: Scenario, plan: Plan) -> list[Setting]:
    """Every registered engine's fidelity settings for ``scenario``. The engine that
    holds the reference comes first: the table starts from its yardstick."""
    scene = build_scene(scenario, "none")
    out = [
        Setting(name, s["dt"], dict(s["options"]), bool(s.get("reference", False)))
        for name in engines.available()
        for s in engines.get(name).fidelity_settings(scene, plan.quick_grid)
    ]
    lead = {s.engine for s in out if s.reference}
    return sorted(out, key=lambda s: s.engine not in lead)


def option_keys(options) -> list[str]:
    """The option keys of every settings' ``options`` dict, sorted."""
    return sorted({k for o in options for k in o})


def columns(keys) -> tuple[str, ...]:
    """The CSV header: the setting (engine, its option ``keys``, dt), then the results."""
    return ("engine", *keys, "dt", "steps_per_contact") + RESULT_COLUMNS


# --- scenes --------------------------------------------------------------------


def bed_fluid(scenario: Scenario) -> str | None:
    """The fluid of the rise, bed and u_mf cases: "liquid" if the scenario has one."""
    if "liquid" in scenario.fluids:
        return "liquid"
    return scenario.default_fluid or next(iter(scenario.fluids), None)


def flow_rise_scene(scenario: Scenario, fluid: str) -> Scene:
    """One particle on the floor in an upward flow of :data:`RISE_FLOW` v_t."""
    v_t = one_particle(fluid, 0.0, scenario=scenario).terminal_velocity()
    return rise_scene(scenario, fluid, RISE_FLOW * v_t)


# --- measurements ----------------------------------------------------------------


def _max_steps(dt: float) -> int:
    return max(100, int(0.1 / dt))  # a bounce takes under 10 ms


def bounce_restitution(setting: Setting, scenario: Scenario, kind: str = "floor", phases: int = 4) -> np.ndarray:
    """e of one ``kind`` ("floor" or "pair") bounce at ``phases`` starting gaps spread
    over one step's travel (nan where the engine lost the particle)."""
    out = []
    for j in range(phases):
        if kind == "floor":
            scene = floor_scene(scenario, BOUNCE_GAP + (j + 0.5) / phases * 1.0 * setting.dt)
            e = floor_bounce(setting.build(scenario, scene), float(scene.radius[0]), _max_steps(setting.dt))
        else:
            scene = pair_scene(scenario, BOUNCE_GAP + (j + 0.5) / phases * 1.5 * setting.dt)
            e, _ = pair_bounce(
                setting.build(scenario, scene), float(scene.radius[0]), scene.mass, _max_steps(setting.dt)
            )
        out.append(e)
    return np.array(out, dtype=float)


def flow_rise(setting: Setting, scenario: Scenario, fluid: str, t_end: float):
    """(t, y, failure) of the rise case, sampled about :data:`RISE_SAMPLES` times."""
    scene = flow_rise_scene(scenario, fluid)
    every = max(1, int(round(t_end / RISE_SAMPLES / setting.dt)))
    samples = max(1, int(round(t_end / (every * setting.dt))))
    return rise_curve(setting.build(scenario, scene), every, samples)


def _stability(setting: Setting, scenario: Scenario, scenes: dict[str, Scene]) -> tuple[list[str], str | None]:
    """(observables whose scene stability.check refuses at this setting, the first refusal)."""
    refused, first = [], None
    for name, scene in scenes.items():
        findings = stability.check(scene, setting.choice(scenario, scene).limits(scene), setting.dt)
        line = stability.refusal(findings, scenario.source, "dt", setting.dt)
        if line:
            refused.append(name)
            first = first or f"{name}: {line}"
    return refused, first


def measure(setting: Setting, scenario: Scenario, plan: Plan) -> dict:
    """Every observable's raw value for one setting, with the wall time each took."""
    fluid = bed_fluid(scenario)
    stokes = scenario.drag == "stokes"
    raw: dict = {"failures": [], "wall": {}}
    clock = Clock()  # the bed's runs inside the engine alone

    def timed(name, fn):
        t0 = time.perf_counter()
        value = fn()
        raw["wall"][name] = time.perf_counter() - t0
        return value

    raw["floor_e"] = timed("floor_e", lambda: bounce_restitution(setting, scenario, "floor", plan.phases))
    raw["pair_e"] = timed("pair_e", lambda: bounce_restitution(setting, scenario, "pair", plan.phases))
    for name in ("floor_e", "pair_e"):
        if not np.isfinite(raw[name]).all():
            raw["failures"].append(f"{name}: particle lost or bounce not finished")
    scenes = {"floor_e": floor_scene(scenario), "pair_e": pair_scene(scenario)}
    if fluid is not None:
        t, y, reason = timed("rise", lambda: flow_rise(setting, scenario, fluid, plan.rise_t_end))
        raw["rise"] = (t, y)
        if reason:
            raw["failures"].append(f"rise: {reason}")
        scenes["rise"] = flow_rise_scene(scenario, fluid)
    h, reason = timed("bed_height", lambda: bed_height(scenario, fluid, plan.settle_t_end, setting, clock))
    raw["bed_height"] = h
    if reason:
        raw["failures"].append(f"bed_height: {reason}")
    scenes["bed_height"] = bed_scene(scenario, fluid, 0.0)
    if fluid is not None and stokes:
        v_t = scenes["rise"].terminal_velocity()
        u, fails = timed(
            "u_mf",
            lambda: minimum_fluidization(
                scenario, fluid, v_t, plan.bisect_t_end, plan.bisect_steps, setting, clock=clock
            ),
        )
        raw["u_mf"] = u
        raw["failures"].extend(fails)
        scenes["u_mf"] = build_scene(scenario, fluid, 1.1 * v_t)  # the fastest bed of the bracket
    raw["bed_s_per_sim_s"] = clock.wall / clock.simulated
    raw["refused_for"], raw["refusal"] = _stability(setting, scenario, scenes)
    return raw


def warm_up(scenario: Scenario, settings: list[Setting]) -> None:
    """Compile numba's kernels (or load them from cache) before anything is timed."""
    scene = floor_scene(scenario)
    methods = {(s.engine, tuple(sorted(s.options.items()))): s for s in settings}
    for s in methods.values():
        Simulation(scene, s.build(scenario, scene)).run(2)
