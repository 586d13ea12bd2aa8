"""Speed against accuracy: engine × integrator × dt (× Chipmunk iterations), measured.

:func:`tradeoff` is what ``pymunkbed tradeoff`` calls::

    from pymunkbed.tradeoff import tradeoff
    result = tradeoff(quick=True, out="runs/tradeoff")
    result["best"]           # the cheapest setting within the tolerance, or None
    result["rows"][0]        # one setting: its wall time and the error of each observable

For every setting it measures the wall time (s, summed over the measurements
below) and the relative error of each observable against a converged reference:

- ``floor_e``: restitution of one floor bounce (1 m/s, no gravity), against the
  model's e_wall from (k, γ, m* = m) (:mod:`pymunkbed.contact`). The worst of
  ``phases`` starting heights spread over one step's travel, since a contact a
  few steps long lands differently on the step grid.
- ``pair_e``: a head-on pair (1 and −0.5 m/s), against e_pair (m* = m/2); worst phase.
- ``rise``: one particle released on the floor in an upward flow of 1.1 v_t, against
  the Stokes solution (:func:`pymunkbed.validate.stokes_rise_exact`): max |y − y_exact|
  over the run, over the displacement at its end.
- ``bed_height``: the liquid bed's mean centre height (m) at v_f = 0 after settling,
  against the finest-dt spring-dashpot semi-implicit-Euler run of the grid (no
  analytic result; that row's error is zero by construction).
- ``u_mf``: a short bisection of the fluid velocity (m/s) in [0.9, 1.1] v_t, as in
  :func:`pymunkbed.validate.minimum_fluidization`, against Stokes' v_t = 54.41 m/s.

``wall_time_s`` is the wall time of all of a setting's measurements (engine
construction included, numba compiled beforehand); ``bed_s_per_sim_s`` is the
bed's ``advance`` alone, wall seconds per simulated second, over the settling run
and the u_mf bisection's runs (beds at and just above u_mf, where contacts are
light, so a packed bed costs pymunk more than this). Wall times are measured on a shared
machine: differences under about :data:`NEAR_TIE` are noise.

With a drag law other than Stokes the rise is compared with the reference run
instead, and u_mf is not measured (no analytic bracket). Every setting is measured,
even those :func:`pymunkbed.stability.check` refuses (the engine is built
directly); those rows say so in ``refused_for`` and ``refusal``. A measurement that
blows up or loses a particle has infinite error, and its reason in ``failures``.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import stability
from .engines import make_engine
from .runner import engine_options
from .scenario import Scenario, load_scenario
from .scene import Scene, build_scene
from .validate import bisect_fluidization, floor_bounce, pair_bounce, place, stokes_rise_exact

OBSERVABLES = ("floor_e", "pair_e", "rise", "bed_height", "u_mf")

SETTING_COLUMNS = ("engine", "integrator", "iterations", "dt", "steps_per_contact")
COLUMNS = SETTING_COLUMNS + (
    "wall_time_s", "bed_s_per_sim_s",
    "floor_e", "pair_e", "bed_height", "u_mf",
    *(f"error_{o}" for o in OBSERVABLES), "max_error",
    "within_tolerance", "refused", "refused_for", "refusal", "failures", "reference",
)


@dataclass(frozen=True)
class Plan:
    """How much each measurement runs. Times in s."""

    sd_steps_per_contact: tuple[float, ...]  # spring-dashpot dt = t_c / n, t_c the pair contact duration
    integrators: tuple[str, ...]
    pymunk_dts: tuple[float, ...]
    pymunk_iterations: tuple[int, ...]
    phases: int  # starting heights per bounce
    rise_t_end: float
    settle_t_end: float  # bed height
    bisect_steps: int  # u_mf
    bisect_t_end: float


QUICK = Plan((10.0, 20.0, 50.0), ("euler", "semi-implicit-euler", "velocity-verlet"), (1e-3, 3e-4), (1, 3, 10),
             phases=4, rise_t_end=0.5, settle_t_end=0.3, bisect_steps=4, bisect_t_end=0.5)
FULL = Plan((2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0), ("euler", "semi-implicit-euler", "velocity-verlet"),
            (1e-2, 3e-3, 1e-3, 3e-4, 1e-4), (1, 3, 10, 30),
            phases=8, rise_t_end=1.0, settle_t_end=1.0, bisect_steps=8, bisect_t_end=2.0)

RISE_FLOW = 1.1  # the rise case's fluid velocity, in units of v_t
RISE_SAMPLES = 20
BOUNCE_GAP = 2e-3  # m between surfaces at the start of a bounce
ERROR_FLOOR = 1e-6  # the plot's lowest error (exact results sit here)
NEAR_TIE = 0.10  # wall times closer than this (relative) are within a shared machine's timing noise


@dataclass(frozen=True)
class Setting:
    """One point of the grid. ``integrator`` is spring-dashpot's; ``iterations`` pymunk's."""

    engine: str
    dt: float  # s
    integrator: str | None = None
    iterations: int | None = None

    def make(self, scenario: Scenario, scene: Scene):
        """The engine for ``scene``, built directly (no stability refusal)."""
        opts = engine_options(scenario, self.engine, self.integrator)
        if self.engine == "pymunk":
            opts["iterations"] = self.iterations
        return make_engine(self.engine, scene, self.dt, **opts)

    @property
    def label(self) -> str:
        if self.engine == "pymunk":
            return f"pymunk it={self.iterations} dt={self.dt:.3g}"
        return f"spring-dashpot {self.integrator} dt={self.dt:.3g}"


def grid(scenario: Scenario, plan: Plan) -> list[Setting]:
    """Every setting of ``plan`` for ``scenario``."""
    t_c = build_scene(scenario, "none").contact_duration()
    out = [Setting("spring-dashpot", t_c / n, integrator=i) for i in plan.integrators for n in plan.sd_steps_per_contact]
    out += [Setting("pymunk", dt, iterations=it) for it in plan.pymunk_iterations for dt in plan.pymunk_dts]
    return out


# --- scenes --------------------------------------------------------------------


def _few(scenario: Scenario, count: int, *more: str) -> Scenario:
    """The scenario with ``count`` particles, placed explicitly (the caller moves them)."""
    w, h = scenario.box.width, scenario.box.height
    pos = [[w * (i + 1) / (count + 1), h / 2] for i in range(count)]
    return scenario.with_overrides(f"particles.count={count}", 'particles.packing="explicit"',
                                   f"particles.positions={pos!r}", f"particles.velocities={[[0.0, 0.0]] * count!r}",
                                   *more)


def _free(scenario: Scenario, count: int) -> Scene:
    """``count`` of the scenario's particles, no gravity, no fluid (placed by the caller)."""
    return build_scene(_few(scenario, count, "gravity.acceleration=0"), "none")


def floor_scene(scenario: Scenario, gap: float = BOUNCE_GAP) -> Scene:
    base = _free(scenario, 1)
    r = float(base.radius[0])
    return place(base, [[base.width / 2, r + gap]], [[0.0, -1.0]])


def pair_scene(scenario: Scenario, gap: float = BOUNCE_GAP) -> Scene:
    base = _free(scenario, 2)
    r, c, h = float(base.radius[0]), base.width / 2, base.height / 2
    # Unequal speeds, as in validate's pair case.
    return place(base, [[c - r - gap / 2, h], [c + r + gap / 2, h]], [[1.0, 0.0], [-0.5, 0.0]])


def bed_fluid(scenario: Scenario) -> str | None:
    """The fluid of the rise, bed and u_mf cases: "liquid" if the scenario has one."""
    if "liquid" in scenario.fluids:
        return "liquid"
    return scenario.default_fluid or next(iter(scenario.fluids), None)


def rise_scene(scenario: Scenario, fluid: str) -> Scene:
    sc = _few(scenario, 1)
    base = build_scene(sc, fluid, 0.0)
    v_f = RISE_FLOW * base.terminal_velocity()
    base = build_scene(sc, fluid, v_f)
    r = float(base.radius[0])
    return place(base, [[base.width / 2, r]], [[0.0, 0.0]])


# --- measurements ----------------------------------------------------------------


def bounce_restitution(setting: Setting, scenario: Scenario, kind: str = "floor", phases: int = 4) -> np.ndarray:
    """e of one ``kind`` ("floor" or "pair") bounce at ``phases`` starting gaps spread
    over one step's travel (nan where the engine lost the particle)."""
    out = []
    for j in range(phases):
        if kind == "floor":
            scene = floor_scene(scenario, BOUNCE_GAP + (j + 0.5) / phases * 1.0 * setting.dt)
            e = floor_bounce(setting.make(scenario, scene), float(scene.radius[0]), _max_steps(setting.dt))
        else:
            scene = pair_scene(scenario, BOUNCE_GAP + (j + 0.5) / phases * 1.5 * setting.dt)
            e, _ = pair_bounce(setting.make(scenario, scene), float(scene.radius[0]), scene.mass,
                               _max_steps(setting.dt))
        out.append(e)
    return np.array(out, dtype=float)


def _max_steps(dt: float) -> int:
    return max(100, int(0.1 / dt))  # a bounce takes under 10 ms


def rise_curve(setting: Setting, scenario: Scenario, fluid: str, t_end: float) -> tuple[np.ndarray, np.ndarray, str | None]:
    """(t, y, failure) of the rise case, sampled about :data:`RISE_SAMPLES` times."""
    scene = rise_scene(scenario, fluid)
    eng = setting.make(scenario, scene)
    every = max(1, int(round(t_end / RISE_SAMPLES / setting.dt)))
    samples = max(1, int(round(t_end / (every * setting.dt))))
    y = [float(eng.positions()[0, 1])]
    for _ in range(samples):
        reason = eng.advance(every)
        if reason:
            return np.arange(len(y)) * every * setting.dt, np.array(y), reason
        y.append(float(eng.positions()[0, 1]))
    return np.arange(samples + 1) * every * setting.dt, np.array(y), None


def _advance_bed(eng, setting: Setting, t_end: float, clock: list | None) -> str | None:
    """Advance the bed ``t_end`` s; add (wall s of advance alone, simulated s) to ``clock``."""
    steps = int(round(t_end / setting.dt))
    t0 = time.perf_counter()
    reason = eng.advance(steps)
    if clock is not None:
        clock[0] += time.perf_counter() - t0
        clock[1] += steps * setting.dt  # a failed run stops early: an upper bound on its cost
    return reason


def bed_height(setting: Setting, scenario: Scenario, fluid: str | None, t_end: float,
               clock: list | None = None) -> tuple[float, str | None]:
    """(mean centre height in m after ``t_end`` s at v_f = 0, failure)."""
    scene = build_scene(scenario, fluid or "none", 0.0)
    eng = setting.make(scenario, scene)
    reason = _advance_bed(eng, setting, t_end, clock)
    return (math.nan if reason else float(eng.positions()[:, 1].mean())), reason


def bed_rise(setting: Setting, scenario: Scenario, fluid: str, velocity: float, t_end: float,
             clock: list | None = None) -> tuple[float, str | None]:
    """(centroid rise in diameters after ``t_end`` s at ``velocity`` m/s, failure)."""
    scene = build_scene(scenario, fluid, velocity)
    eng = setting.make(scenario, scene)
    h0 = float(eng.positions()[:, 1].mean())
    reason = _advance_bed(eng, setting, t_end, clock)
    if reason:
        return math.inf, reason
    return (float(eng.positions()[:, 1].mean()) - h0) / scene.diameter, None


def minimum_fluidization(setting: Setting, scenario: Scenario, fluid: str, v_t: float, t_end: float,
                         iterations: int, clock: list | None = None) -> tuple[float, list[str]]:
    """(u_mf in m/s, failures): :func:`pymunkbed.validate.bisect_fluidization` in
    [0.9, 1.1] v_t, on this setting's engine, dt and options. A run that fails counts
    as fluidized (as there) and is listed in the failures."""
    failures = []

    def rise(v):
        r, reason = bed_rise(setting, scenario, fluid, v, t_end, clock)
        if reason:
            failures.append(f"u_mf at v_f={v:.4g} m/s: {reason}")
        return r

    return bisect_fluidization(rise, v_t, iterations), failures


def _stability(setting: Setting, scenario: Scenario, scenes: dict[str, Scene]) -> tuple[list[str], str | None]:
    """(observables whose scene stability.check refuses at this setting, the first refusal)."""
    refused, first = [], None
    for name, scene in scenes.items():
        findings = stability.check(scene, setting.engine, setting.dt, setting.integrator)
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
    clock = [0.0, 0.0]  # the bed's advance() alone: wall s, simulated s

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
        t, y, reason = timed("rise", lambda: rise_curve(setting, scenario, fluid, plan.rise_t_end))
        raw["rise"] = (t, y)
        if reason:
            raw["failures"].append(f"rise: {reason}")
        scenes["rise"] = rise_scene(scenario, fluid)
    h, reason = timed("bed_height", lambda: bed_height(setting, scenario, fluid, plan.settle_t_end, clock))
    raw["bed_height"] = h
    if reason:
        raw["failures"].append(f"bed_height: {reason}")
    scenes["bed_height"] = build_scene(scenario, fluid or "none", 0.0)
    if fluid is not None and stokes:
        v_t = scenes["rise"].terminal_velocity()
        u, fails = timed("u_mf", lambda: minimum_fluidization(setting, scenario, fluid, v_t, plan.bisect_t_end,
                                                               plan.bisect_steps, clock))
        raw["u_mf"] = u
        raw["failures"].extend(fails)
        scenes["u_mf"] = build_scene(scenario, fluid, 1.1 * v_t)  # the fastest bed of the bracket
    raw["bed_s_per_sim_s"] = clock[0] / clock[1]
    raw["refused_for"], raw["refusal"] = _stability(setting, scenario, scenes)
    return raw


# --- errors, the front, the choice ---------------------------------------------------


def _rel(value: float, ref: float) -> float:
    if value is None or ref is None or not math.isfinite(value):
        return math.inf
    return abs(value - ref) / abs(ref)


def _worst(values: np.ndarray, ref: float) -> float:
    return max((_rel(float(v), ref) for v in values), default=math.inf)


def references(scenario: Scenario, reference_raw: dict, plan: Plan) -> dict:
    """The value each error is taken against, and where it comes from."""
    fluid = bed_fluid(scenario)
    stokes = scenario.drag == "stokes"
    floor, pair = floor_scene(scenario), pair_scene(scenario)
    refs = {
        "floor_e": {"value": floor.restitution_wall(), "source": "analytic: e_wall from (k, gamma, m*=m)"},
        "pair_e": {"value": pair.restitution_pair(), "source": "analytic: e_pair from (k, gamma, m*=m/2)"},
        "bed_height": {"value": reference_raw["bed_height"], "units": "m",
                       "source": f"finest-dt spring-dashpot semi-implicit-euler run, {plan.settle_t_end} s at v_f=0"},
    }
    if fluid is not None:
        scene = rise_scene(scenario, fluid)
        v_t, tau = scene.terminal_velocity(), scene.relaxation_time()
        v_f, y0 = scene.fluid_velocity, float(scene.positions[0, 1])
        if stokes:
            refs["rise"] = {"source": f"analytic: Stokes rise, v_f={v_f:.4g} m/s, v_t={v_t:.4g} m/s, tau={tau:.4g} s",
                            "curve": lambda t: stokes_rise_exact(t, y0, v_f, v_t, tau)}
            refs["u_mf"] = {"value": v_t, "units": "m/s", "source": "analytic: Stokes terminal velocity v_t",
                            "resolution": 0.1 / 2**plan.bisect_steps}  # half the last bracket, relative
        else:
            t_ref, y_ref = reference_raw["rise"]
            refs["rise"] = {"source": f"finest-dt spring-dashpot semi-implicit-euler run ({scenario.drag} drag)",
                            "curve": lambda t: np.interp(t, t_ref, y_ref)}
    return refs


def errors(raw: dict, refs: dict) -> dict:
    """The relative error of each observable with a reference (math.inf when it failed)."""
    out = {}
    if "floor_e" in refs:
        out["floor_e"] = _worst(raw["floor_e"], refs["floor_e"]["value"])
    if "pair_e" in refs:
        out["pair_e"] = _worst(raw["pair_e"], refs["pair_e"]["value"])
    if "rise" in refs:
        t, y = raw["rise"]
        exact = refs["rise"]["curve"](t)
        displacement = abs(float(exact[-1]) - float(exact[0]))
        failed = any(f.startswith("rise:") for f in raw["failures"])
        out["rise"] = math.inf if failed or displacement == 0 else float(np.abs(y - exact).max()) / displacement
    if "bed_height" in refs:
        out["bed_height"] = _rel(raw["bed_height"], refs["bed_height"]["value"])
    if "u_mf" in refs:
        bad = any(f.startswith("u_mf") for f in raw["failures"])
        out["u_mf"] = math.inf if bad else _rel(raw["u_mf"], refs["u_mf"]["value"])
    return out


def pareto_front(costs, errs) -> list[bool]:
    """Whether each point (cost, error) is on the Pareto front: no other point is at
    least as cheap and at least as accurate, and strictly better in one. Points with
    a non-finite cost or error are never on it."""
    c = np.asarray(costs, dtype=float)
    e = np.asarray(errs, dtype=float)
    ok = np.isfinite(c) & np.isfinite(e)
    front = []
    for i in range(len(c)):
        if not ok[i]:
            front.append(False)
            continue
        dominated = ok & (c <= c[i]) & (e <= e[i]) & ((c < c[i]) | (e < e[i]))
        front.append(not bool(dominated.any()))
    return front


def cheapest(rows: list[dict], include_refused: bool = False) -> dict | None:
    """The row with the least wall time among those within the tolerance."""
    ok = [r for r in rows if r["within_tolerance"] and (include_refused or not r["refused"])]
    return min(ok, key=lambda r: r["wall_time_s"], default=None)


# --- the whole trade-off ----------------------------------------------------------


def _warm_up(scenario: Scenario, settings: list[Setting]) -> None:
    """Compile numba's kernels (or load them from cache) before anything is timed."""
    scene = floor_scene(scenario)
    for s in {(s.engine, s.integrator, s.iterations): s for s in settings}.values():
        s.make(scenario, scene).advance(2)


def tradeoff(scenario: Scenario | str | Path | None = None, quick: bool = False, tolerance: float = 0.02,
             out: str | Path | None = None, progress: Callable[[int, int], None] | None = None,
             plan: Plan | None = None) -> dict:
    """Measure every setting of the grid (:data:`QUICK` or :data:`FULL`, or ``plan``).

    ``scenario`` is a :class:`~pymunkbed.scenario.Scenario`, a path, or None for the
    paper's. ``tolerance`` is the relative error every observable must stay within.
    With ``out``, writes tradeoff.csv, tradeoff.json, tradeoff.md and tradeoff.png.
    Returns ``{"rows", "references", "best", "best_unsafe", "tolerance", ...}``;
    ``best`` is the cheapest setting within the tolerance that stability.check accepts,
    ``best_unsafe`` the cheapest within the tolerance at all.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    plan = plan or (QUICK if quick else FULL)
    settings = grid(scenario, plan)
    t_start = time.perf_counter()
    _warm_up(scenario, settings)
    reference = max((s for s in settings if s.engine == "spring-dashpot" and s.integrator == "semi-implicit-euler"),
                    key=lambda s: -s.dt, default=None)
    if reference is None:
        raise ValueError("the grid needs a spring-dashpot semi-implicit-euler setting for the bed-height reference")
    raws = []
    for i, s in enumerate(settings):
        raws.append(measure(s, scenario, plan))
        if progress:
            progress(i + 1, len(settings))
    refs = references(scenario, raws[settings.index(reference)], plan)
    t_c = build_scene(scenario, "none").contact_duration()
    rows = []
    for s, raw in zip(settings, raws):
        err = errors(raw, refs)
        worst = max(err.values(), default=math.inf)
        row = {
            "engine": s.engine, "integrator": s.integrator or "", "iterations": s.iterations or "",
            "dt": s.dt, "steps_per_contact": t_c / s.dt,
            "wall_time_s": sum(raw["wall"].values()), "bed_s_per_sim_s": raw["bed_s_per_sim_s"],
            "floor_e": float(np.mean(raw["floor_e"])), "pair_e": float(np.mean(raw["pair_e"])),
            "bed_height": raw["bed_height"], "u_mf": raw.get("u_mf", math.nan),
            **{f"error_{o}": err.get(o, math.nan) for o in OBSERVABLES},
            "max_error": worst,
            "within_tolerance": bool(worst <= tolerance),
            "refused": bool(raw["refused_for"]), "refused_for": ";".join(raw["refused_for"]),
            "refusal": raw["refusal"] or "", "failures": "; ".join(raw["failures"]),
            "reference": "bed_height" if s == reference else "",
            "wall_by_observable": raw["wall"],
        }
        rows.append(row)
    for row, on in zip(rows, pareto_front([r["wall_time_s"] for r in rows], [r["max_error"] for r in rows])):
        row["pareto"] = on
    result = {
        "scenario": scenario.source,
        "quick": bool(plan is QUICK),
        "tolerance": tolerance,
        "plan": {k: v for k, v in plan.__dict__.items()},
        "observables": [o for o in OBSERVABLES if o in refs],
        "references": {k: {kk: vv for kk, vv in v.items() if kk != "curve"} for k, v in refs.items()},
        "rows": rows,
        "best": cheapest(rows),
        "best_unsafe": cheapest(rows, include_refused=True),
        "total_wall_s": time.perf_counter() - t_start,
    }
    if out is not None:
        write(result, out)
    return result


# --- output ------------------------------------------------------------------------


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:.6g}"
    return str(x)


def write(result: dict, out: str | Path) -> list[Path]:
    """tradeoff.csv, tradeoff.json, tradeoff.md and tradeoff.png into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "tradeoff.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for r in result["rows"]:
            w.writerow([_fmt(r[c]) for c in COLUMNS])
    (out / "tradeoff.json").write_text(json.dumps(_jsonable(result), indent=2) + "\n")
    (out / "tradeoff.md").write_text(markdown(result) + "\n")
    tradeoff_figure(result, out / "tradeoff.png")
    return [out / n for n in ("tradeoff.csv", "tradeoff.json", "tradeoff.md", "tradeoff.png")]


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None  # inf: failed; nan: not measured
    return x


def _pct(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if math.isinf(x):
        return "failed"
    return f"{100 * x:.3g}%" if x >= 1e-4 else "<0.01%"


def _setting(r: dict) -> tuple[str, str]:
    if r["engine"] == "pymunk":
        return "pymunk", f"iterations {r['iterations']}"
    return "spring-dashpot", r["integrator"]


def _flags(r: dict) -> str:
    f = []
    if r["reference"]:
        f.append("ref")
    if r["refused"]:
        f.append("refused")
    if r["failures"]:
        f.append("failed")
    if r["pareto"]:
        f.append("front")
    return ",".join(f)


def table(result: dict) -> str:
    """The plain-text table ``pymunkbed tradeoff`` prints, and the choice."""
    obs = result["observables"]
    head = f"{'engine':15s} {'integrator/iters':20s} {'dt (s)':>9s} {'wall (s)':>9s} " + " ".join(
        f"{o:>10s}" for o in obs) + f" {'max':>8s}  flags"
    lines = [head]
    for r in result["rows"]:
        eng, opt = _setting(r)
        lines.append(f"{eng:15s} {opt:20s} {r['dt']:9.3g} {r['wall_time_s']:9.3f} "
                     + " ".join(f"{_pct(r['error_' + o]):>10s}" for o in obs)
                     + f" {_pct(r['max_error']):>8s}  {_flags(r)}")
    lines.append(notes(result))
    lines.append(choice(result))
    return "\n".join(lines)


def notes(result: dict) -> str:
    """What the columns measure, in one line each."""
    refs = result["references"]
    lines = ["errors are relative, against: " + "; ".join(f"{k} {v['source']}" for k, v in refs.items())]
    if "u_mf" in refs:
        lines.append(f"u_mf's bisection resolves {100 * refs['u_mf']['resolution']:.3g}% of v_t: "
                     "errors at that level are the bisection's, not the setting's")
    lines.append("flags: ref = the bed-height reference (its bed error is 0 by construction); refused = "
                 "stability.check refuses it for the named cases (measured anyway); failed = a particle "
                 "was lost or a value went non-finite; front = on the Pareto front of wall time against max error")
    return "\n".join(lines)


def choice(result: dict) -> str:
    """One or two lines: the cheapest setting within the tolerance."""
    tol = result["tolerance"]
    best, unsafe = result["best"], result["best_unsafe"]
    if best is None and unsafe is None:
        return f"no setting is within {100 * tol:g}% on every observable"
    lines = []
    if best is not None:
        lines.append(f"cheapest within {100 * tol:g}% on every observable: {_describe(best)}")
    else:
        lines.append(f"no setting that stability.check accepts is within {100 * tol:g}% on every observable")
    if best is not None:
        close = [r for r in near_ties(result["rows"], best) if not r["refused"]]
        if close:
            lines.append(f"  as cheap within timing noise ({100 * NEAR_TIE:g}% of its wall time): "
                         + "; ".join(_describe(r) for r in close))
    if unsafe is not None and unsafe is not best:
        lines.append(f"cheaper, but refused by the stability check (run with --unsafe): {_describe(unsafe)}")
    return "\n".join(lines)


def near_ties(rows: list[dict], best: dict) -> list[dict]:
    """Other rows within the tolerance whose wall time is within :data:`NEAR_TIE` of ``best``'s."""
    return [r for r in rows if r is not best and r["within_tolerance"]
            and r["wall_time_s"] <= best["wall_time_s"] * (1 + NEAR_TIE)]


def _describe(r: dict) -> str:
    eng, opt = _setting(r)
    return (f"{eng} {opt}, dt={r['dt']:.3g} s ({r['steps_per_contact']:.3g} steps per contact): "
            f"{r['wall_time_s']:.3g} s wall ({r['bed_s_per_sim_s']:.3g} s per simulated s of the bed), "
            f"max error {_pct(r['max_error'])}")


def markdown(result: dict) -> str:
    """The measured table as markdown, for the README."""
    obs = result["observables"]
    lines = ["| engine | integrator / iterations | dt (s) | steps per t_c | wall (s) | bed s per sim s | "
             + " | ".join(f"{o} error" for o in obs) + " | max | notes |",
             "|" + "---|" * (8 + len(obs))]
    for r in result["rows"]:
        eng, opt = _setting(r)
        lines.append(f"| {eng} | {opt} | {r['dt']:.3g} | {r['steps_per_contact']:.3g} | {r['wall_time_s']:.3g} | "
                     f"{r['bed_s_per_sim_s']:.3g} | "
                     + " | ".join(_pct(r["error_" + o]) for o in obs)
                     + f" | {_pct(r['max_error'])} | {_flags(r)} |")
    return "\n".join(lines) + "\n\n" + notes(result).replace("\n", "\n\n") + "\n\n" + choice(result)


def tradeoff_figure(result: dict, path) -> None:
    """Max relative error against wall time, log–log, the Pareto front marked; then
    one small panel per observable."""
    from matplotlib.ticker import NullFormatter

    from .plotting import plt

    rows = result["rows"]
    groups: dict[str, list[dict]] = {}
    for r in rows:
        eng, opt = _setting(r)
        groups.setdefault(f"{eng} {opt}", []).append(r)
    keys = ["max_error"] + [f"error_{o}" for o in result["observables"]]
    finite = [r[k] for r in rows for k in keys if math.isfinite(r[k])]
    top = max(10.0, 3 * max(finite, default=1.0))
    bottom = max(ERROR_FLOOR, min((x for x in finite if x > 0), default=ERROR_FLOOR) / 3)
    cmap = plt.get_cmap("tab10")
    fig = plt.figure(figsize=(15, 7))
    grid_spec = fig.add_gridspec(2, 5)
    main = fig.add_subplot(grid_spec[:, :2])
    small = [fig.add_subplot(grid_spec[i // 3, 2 + i % 3]) for i in range(len(keys) - 1)]
    for ax, key in zip([main] + small, keys):
        for k, (name, rs) in enumerate(groups.items()):
            rs = sorted(rs, key=lambda r: -r["dt"])
            x = np.array([r["wall_time_s"] for r in rs])
            y = np.array([r[key] for r in rs])
            y = np.where(np.isfinite(y), np.maximum(y, bottom), top)
            color = cmap(k % 10)
            ax.plot(x, y, "-", color=color, lw=0.8, alpha=0.6)
            for xi, yi, r in zip(x, y, rs):
                ax.plot(xi, yi, "o" if math.isfinite(r[key]) else "x", color=color, ms=6 if ax is main else 4,
                        mfc="none" if r["refused"] else color, mew=1.2)
            if ax is main:
                ax.plot([], [], "o", color=color, label=name)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(bottom / 2, top * 2)
        ax.grid(True, which="both", alpha=0.2)
        if ax is not main:
            ax.axhline(result["tolerance"], color="0.4", ls="--", lw=1)
            ax.set_title(key.removeprefix("error_"), fontsize=9)
            ax.tick_params(labelsize=7)
            ax.xaxis.set_minor_formatter(NullFormatter())
    front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["wall_time_s"])
    if front:
        main.step([r["wall_time_s"] for r in front], [max(r["max_error"], bottom) for r in front], where="post",
                  color="k", lw=1.5, label="Pareto front")
    tol = result["tolerance"]
    main.axhline(tol, color="0.4", ls="--", lw=1, label=f"tolerance {100 * tol:g}%")
    best = result["best"]
    if best is not None:
        main.plot(best["wall_time_s"], max(best["max_error"], bottom), "*", color="gold", mec="k", ms=16,
                  label="cheapest within tolerance", zorder=5)
    main.plot([], [], "o", color="0.5", mfc="none", label="refused by stability.check")
    main.plot([], [], "x", color="0.5", label=f"failed (drawn at {top:.3g})")
    main.set_xlabel("wall time of the setting's measurements (s)")
    main.set_ylabel("max relative error over " + ", ".join(result["observables"]))
    main.set_title(f"speed against accuracy ({'quick' if result['quick'] else 'full'} grid; "
                   f"errors below {bottom:.2g} drawn at {bottom:.2g})", fontsize=9)
    main.legend(fontsize=7, loc="upper right", ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["tradeoff", "pareto_front", "cheapest", "grid", "Setting", "Plan", "QUICK", "FULL", "table", "markdown",
           "bounce_restitution"]
