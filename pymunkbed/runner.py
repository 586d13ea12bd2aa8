"""One run: scene → engine step loop → samples → results on disk.

:func:`run` is what ``pymunkbed run`` calls, and what a notebook calls::

    from pymunkbed import load_scenario, run
    sc = load_scenario(overrides=["run.t_end=5"])
    res = run(sc, fluid="liquid", velocity=60.0)
    res.timeseries["mean_height"][-1]
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__, engines, metrics, stability
from .operations import SteadyState
from .reporters import Progress, Snapshot, Summary, Timeseries
from .scenario import STOPS, Scenario, ScenarioError
from .scene import Scene, build_scene
from .simulation import Simulation
from .stability import MAX_SUBSTEPS


@dataclass
class RunResult:
    """What a run produced. ``timeseries`` maps each of
    :data:`pymunkbed.reporters.COLUMNS` to an
    array; ``summary`` is what ``summary.json`` holds; ``positions`` is the
    final state (N, 2) in m. ``status`` is ``"ok"`` or ``"failed"``.
    ``writer``: whether this process wrote the files (under MPI, one rank does)."""

    summary: dict
    timeseries: dict[str, np.ndarray]
    positions: np.ndarray
    velocities: np.ndarray
    scene: Scene = field(repr=False)
    writer: bool = True

    @property
    def ok(self) -> bool:
        return self.summary["status"] == "ok"


class StabilityWarning(UserWarning):
    """A run that the stability check refuses, run anyway with ``unsafe=True``."""


@dataclass(frozen=True)
class EngineChoice:
    """An engine picked for one scene: its ``name``, class ``cls``, resolved
    ``options``, the step ``dt`` (s) and ``dt_source``, the key that set dt."""

    name: str
    cls: type
    options: dict
    dt: float
    dt_source: str

    def limits(self, scene):
        return self.cls.stability_limits(scene, self.options)

    def build(self, scene, substeps: int = 1):
        """The engine for ``scene``, stepping dt/``substeps``."""
        return self.cls(scene, self.dt / substeps, **self.cls.init_options(self.options))

    @property
    def label(self) -> str:
        return self.cls.label(self.options)


def choose_engine(scenario: Scenario, scene: Scene, engine: str | None = None, dt: float | None = None,
                  t_end: float | None = None, options: dict | None = None) -> EngineChoice:
    """Pick the engine (default ``[run] engine``), its options (its scenario section
    with ``options`` on top) and dt: ``dt`` if given, else the engine's default for
    the scene (landing on ``t_end`` where the engine's dt is automatic)."""
    name = engine or scenario.engine
    opts = scenario.engine_options(name, options)
    cls = engines.get(name)
    own, source = cls.default_dt(scene, opts, scenario.dt, t_end)
    if dt is not None and dt != own:  # a caller (e.g. the sweep) may pass the scenario's own dt
        own, source = float(dt), "--dt"
    return EngineChoice(name, cls, opts, own, source)


def stability_check(scenario: Scenario, scene: Scene, choice: EngineChoice,
                    substeps: int | str | None = None) -> tuple[int, list, str | None]:
    """Check ``scene`` at ``choice``'s step split into ``substeps`` (an int, ``"auto"``
    or None for 1). Returns ``(substeps, findings, refusal)``: the substeps used, the
    :mod:`pymunkbed.stability` findings at the engine's step, and the one-line refusal
    (None when every limit passes)."""
    limits, step = choice.limits(scene), choice.dt
    if substeps is None:
        n = 1
    elif substeps == "auto":
        n = stability.auto_substeps(scene, limits, step) or 1
    else:
        try:
            n = int(substeps)
        except (TypeError, ValueError):
            n = 0
        if n < 1 or str(n) != str(substeps).strip():
            raise ScenarioError(f"--substeps: must be a positive integer or 'auto', got {substeps!r}")
    findings = stability.check(scene, limits, step / n)
    return n, findings, stability.refusal(findings, scenario.source, choice.dt_source, step, n)


@dataclass
class Prepared:
    """A scene checked and ready to step: the engine ``choice`` (with ``dt`` in s),
    ``t_end`` in s, the ``substeps`` per dt, the stability ``findings`` and the
    ``refused`` line (None when safe)."""

    scene: Scene
    choice: EngineChoice
    t_end: float
    substeps: int
    findings: list
    refused: str | None

    @property
    def dt(self) -> float:
        return self.choice.dt

    def simulation(self, operations=(), reporters=(), engine=None) -> Simulation:
        """A :class:`~pymunkbed.simulation.Simulation` of this scene on its engine
        (``engine``, when it is already built)."""
        if engine is None:
            engine = self.choice.build(self.scene, self.substeps)
        return Simulation(self.scene, engine, substeps=self.substeps, operations=operations, reporters=reporters)


def _check_number(name: str, value, positive: bool = False) -> None:
    if value is None:
        return
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > 0 or not positive)
    if not ok:
        raise ScenarioError(f"{name}: must be {'a positive' if positive else 'a finite'} number, got {value!r}")


def _check_inputs(velocity, t_end, dt, seed) -> None:
    _check_number("--velocity", velocity)
    _check_number("--t-end", t_end, positive=True)
    _check_number("--dt", dt, positive=True)
    if seed is not None and (not isinstance(seed, int) or seed < 0):
        raise ScenarioError(f"--seed: must be a non-negative integer, got {seed!r}")


def prepare(scenario: Scenario, fluid: str | None = None, velocity: float | None = None, *,
            t_end: float | None = None, dt: float | None = None, seed: int | None = None,
            engine: str | None = None, substeps: int | str | None = None, unsafe: bool = False,
            on_warning: Callable[[str], None] | None = None, **options) -> Prepared:
    """Check the run's own inputs, build the scene, choose the engine and its dt,
    and make the stability check: what :func:`run` and
    :func:`pymunkbed.animate.animate` do before they step. ``options`` are the
    engine's own (e.g. ``integrator="euler"``), on top of its scenario section."""
    _check_inputs(velocity, t_end, dt, seed)
    t_end = scenario.t_end if t_end is None else float(t_end)
    scene = build_scene(scenario, fluid, velocity, seed)
    choice = choose_engine(scenario, scene, engine, dt, t_end, options)
    why = choice.cls.refusal(scene, choice.options)
    if why:
        raise ScenarioError(f"{scenario.source}: {why}")
    step = choice.dt
    if not step > 0:
        raise ScenarioError(f"{scenario.source}: {choice.dt_source}: must be positive, got {step!r}")
    if step >= t_end:
        where = "--t-end" if t_end != scenario.t_end else f"{scenario.source}: [run] dt"
        raise ScenarioError(f"{where}: dt ({step:g} s) must be less than t_end ({t_end:g} s)")
    if isinstance(substeps, int) and substeps > MAX_SUBSTEPS:
        raise ScenarioError(f"--substeps: at most {MAX_SUBSTEPS}, got {substeps}")
    n_sub, findings, refused = stability_check(scenario, scene, choice, substeps)
    if n_sub > MAX_SUBSTEPS:
        raise ScenarioError(f"--substeps: the step needs {n_sub} substeps, more than {MAX_SUBSTEPS}; lower dt")
    if refused and not unsafe:
        raise ScenarioError(refused)
    if refused:
        message = "unsafe run: " + refused
        if on_warning is not None:
            on_warning(message)
        else:
            warnings.warn(message, StabilityWarning, stacklevel=3)
    return Prepared(scene, choice, t_end, n_sub, findings, refused)


def run(
    scenario: Scenario,
    fluid: str | None = None,
    velocity: float | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    seed: int | None = None,
    engine: str | None = None,
    out: str | Path | None = None,
    snapshot: bool = True,
    progress: Callable[[int, int], None] | None = None,
    substeps: int | str | None = None,
    unsafe: bool = False,
    on_warning: Callable[[str], None] | None = None,
    until: str | None = None,
    **options,
) -> RunResult:
    """Run one scene and return its :class:`RunResult`.

    ``fluid`` by name (``"none"`` for none), ``velocity`` the upward fluid
    velocity in m/s, ``t_end`` and ``dt`` in s. ``engine`` by name (default
    ``[run] engine``); ``options`` are that engine's own, on top of its scenario
    section (``integrator="euler"`` for spring-dashpot). With ``out``, writes
    ``timeseries.csv`` as it goes, then ``summary.json`` and ``snapshot.png``
    (only from the process whose engine ``writes_output``: rank 0 under MPI).
    A run that hits a non-finite or escaped particle stops there, keeps what it
    has, and reports ``status = "failed"`` with the reason.

    Before it starts, the settings are checked (:func:`pymunkbed.stability.check`):
    unstable or tunnelling ones raise :class:`ScenarioError`, naming the parameter
    and the largest safe dt (or the smallest safe stiffness). ``substeps`` (an int
    N, or ``"auto"`` for the smallest N that passes) makes the engine take N steps
    of dt/N per dt. ``unsafe=True`` runs anyway, with a :class:`StabilityWarning`
    (or ``on_warning(message)`` if given).

    ``until`` (default ``[run] stop``) is ``"t_end"``, the paper's protocol, or
    ``"steady"``: stop once the bed is stationary
    (:class:`~pymunkbed.operations.SteadyState`), t_end staying the upper bound.
    The summary's averages are then over the steady window instead of the run's
    last fifth, and ``stopped`` says which it was.
    """
    until = scenario.stop if until is None else until
    if until not in STOPS:
        raise ScenarioError(f"--until: must be one of {', '.join(STOPS)}, got {until!r}")
    prep = prepare(scenario, fluid, velocity, t_end=t_end, dt=dt, seed=seed, engine=engine, substeps=substeps,
                   unsafe=unsafe, on_warning=on_warning, **options)
    steps = int(round(prep.t_end / prep.dt))
    per_sample = max(1, int(round(scenario.sample_interval / prep.dt)))
    if scenario.sample_interval > prep.t_end:
        per_sample = steps

    engine = prep.choice.build(prep.scene, prep.substeps)
    # Under MPI every rank steps the same loop; one of them writes.
    out_dir = Path(out) if out is not None and engine.writes_output else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    steady = SteadyState(prep.scene, prep.dt / prep.substeps, prep.t_end) if until == "steady" else None
    series = Timeseries(prep.scene, per_sample, out_dir / "timeseries.csv" if out_dir else None)
    summary = Summary(lambda sim: _summary(scenario, prep, sim, series.arrays(), seed, unsafe, steady),
                      out_dir / "summary.json" if out_dir else None)
    reporters = [series] + ([Progress(progress, per_sample, steps)] if progress else []) + [summary]
    if out_dir is not None and snapshot:
        reporters.append(Snapshot(out_dir / "snapshot.png", summary))
    sim = prep.simulation(operations=[steady] if steady else [], reporters=reporters, engine=engine)
    try:
        sim.run(steps)
    finally:
        series.close()
    sim.finish()
    return RunResult(summary.summary, series.arrays(), sim.positions(), sim.velocities(), prep.scene,
                     engine.writes_output)


def _stopped(sim: Simulation, steady: SteadyState | None) -> str:
    if sim.reason:
        return "interrupted" if sim.reason == "interrupted" else "failed"
    return "steady" if steady is not None and sim.stopped_by is steady else "t_end"


def _summary(scenario: Scenario, prep: Prepared, sim: Simulation, ts: dict, seed, unsafe: bool,
             steady: SteadyState | None = None) -> dict:
    """What ``summary.json`` holds: the run's settings, its status and the averages
    of the last fifth of the run, or of the steady window where it stopped steady (SI)."""
    scene, choice, findings, refused = prep.scene, prep.choice, prep.findings, prep.refused
    pos = sim.positions()
    engine_dt = sim.engine.dt
    fl = scene.fluid
    stopped = _stopped(sim, steady)
    late = ts["t"] >= 0.8 * sim.t - 1e-12
    means = {k: float(np.mean(ts[k][late])) for k in ("mean_height", "max_height", "pressure_drop")}
    if stopped == "steady":
        means = {k: steady.means[k] for k in means}
    return {
        "status": "failed" if sim.reason else "ok",
        "reason": sim.reason,
        "scenario": scenario.source,
        "digest": scenario.digest(),
        "engine": choice.name,
        "fluid": fl.name if fl else "none",
        "fluid_velocity": scene.fluid_velocity,
        "dt": choice.dt,
        "substeps": prep.substeps,
        "engine_dt": engine_dt,
        "t_end": prep.t_end,
        "t_reached": sim.t,
        "stopped": stopped,
        "until": "steady" if steady is not None else "t_end",
        "steady": None if steady is None else stopped == "steady",
        "averaged_over": ([steady.since, sim.t] if stopped == "steady"
                          else [float(ts["t"][late][0]) if late.any() else sim.t, sim.t]),
        "steps": sim.done,
        "seed": scenario.particles.seed if seed is None else seed,
        "n_particles": scene.n,
        "n_in_box": int(metrics.in_box(pos, scene.width, scene.height).sum()),
        "mean_height": means["mean_height"],
        "max_height": means["max_height"],
        "pressure_drop": means["pressure_drop"],
        "max_overlap": float(np.nanmax(ts["max_overlap"])),
        "wall_time_s": sim.wall,
        "stiffness": scene.stiffness,
        "damping": scene.damping,
        "restitution_pair": scene.restitution_pair(),
        "restitution_wall": scene.restitution_wall(),
        "contact_duration": scene.contact_duration(),
        "steps_per_contact": scene.contact_duration() / engine_dt,
        "relaxation_time": scene.relaxation_time(),
        "stokes_terminal_velocity": scene.terminal_velocity(),
        "bed_weight_pressure": scene.bed_weight_pressure(),
        "engine_info": sim.engine.info(),
        "stability": {
            "ok": refused is None,
            "unsafe": bool(refused) and unsafe,
            "refusal": refused,
            "largest_safe_dt": _finite(stability.largest_safe_dt(findings)),
            "binding": (lambda f: f.name if f else None)(stability.binding(findings)),
            "findings": [f.as_dict() for f in findings],
        },
        "pymunkbed_version": __version__,
        "pymunk_version": _pymunk_version(),
        # A bed of several species, or with friction, says so; a paper scene's summary is as it was.
        **_species_summary(scene, ts, late, sim),
        **({"friction": scene.friction, "max_spin": float(np.abs(sim.engine.angular_velocities()).max())}
           if scene.friction > 0 else {}),
    }


def _species_summary(scene: Scene, ts: dict, late: np.ndarray, sim: Simulation) -> dict:
    """Per species: count, mean diameter (m), density (kg/m³), Stokes v_t (m/s), and the
    mean and max centre heights (m) over the averaging window, with the count in the
    box at the end; and the segregation index over the same window."""
    if scene.species is None:
        return {}
    pos = sim.positions()
    v_t = scene.species_terminal_velocities() or {}
    inside = metrics.species_heights(pos, scene.species, len(scene.species_names), scene.width, scene.height)
    out = {}
    for i, name in enumerate(scene.species_names):
        mine = scene.species == i
        out[name] = {
            "count": int(mine.sum()),
            "diameter": float(2 * scene.radius[mine].mean()),
            "density": float(scene.density[mine].mean()),
            "stokes_terminal_velocity": v_t.get(name),
            "mean_height": float(np.mean(ts[f"mean_height_{name}"][late])),
            "max_height": float(np.mean(ts[f"max_height_{name}"][late])),
            "n_in_box": inside[i][2],
        }
    return {"species": out, "segregation_index": float(np.mean(ts["segregation_index"][late]))}


def _pymunk_version() -> str:
    import importlib.metadata

    return importlib.metadata.version("pymunk")


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def one_line(summary: dict) -> str:
    """The line ``pymunkbed run`` prints at the end."""
    s = summary
    head = "FAILED: " + s["reason"] + " | " if s["status"] != "ok" else ""
    return (
        f"{head}{s['engine']} {s['fluid']} v_f={s['fluid_velocity']:g} m/s: "
        f"mean height {s['mean_height']:.4g} m, max {s['max_height']:.4g} m, "
        f"{s['n_in_box']}/{s['n_particles']} in box, max overlap {100 * s['max_overlap']:.2f}% d, "
        f"{s['steps']} steps in {s['wall_time_s']:.2f} s"
        + (f", steady from t = {s['averaged_over'][0]:.3g} s" if s.get("stopped") == "steady" else "")
        + (", not steady by t_end" if s.get("steady") is False and s["status"] == "ok" else "")
        + engines.get(s["engine"]).summary_note(s)
    )
