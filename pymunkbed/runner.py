"""One run: scene → engine step loop → samples → results on disk.

:func:`run` is what ``pymunkbed run`` calls, and what a notebook calls::

    from pymunkbed import load_scenario, run
    sc = load_scenario(overrides=["run.t_end=5"])
    res = run(sc, fluid="liquid", velocity=60.0)
    res.timeseries["mean_height"][-1]
"""

from __future__ import annotations

import csv
import json
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__, metrics, stability
from .engines import make_engine
from .scenario import Scenario, ScenarioError
from .scene import Scene, build_scene

COLUMNS = ("t", "mean_height", "max_height", "kinetic_energy", "n_in_box", "pressure_drop", "max_overlap")


@dataclass
class RunResult:
    """What a run produced. ``timeseries`` maps each of :data:`COLUMNS` to an
    array; ``summary`` is what ``summary.json`` holds; ``positions`` is the
    final state (N, 2) in m. ``status`` is ``"ok"`` or ``"failed"``."""

    summary: dict
    timeseries: dict[str, np.ndarray]
    positions: np.ndarray
    velocities: np.ndarray
    scene: Scene = field(repr=False)

    @property
    def ok(self) -> bool:
        return self.summary["status"] == "ok"


def resolve_dt(scenario: Scenario, scene: Scene, engine: str, dt: float | None = None) -> float:
    """The time step (s): ``dt`` if given; for spring-dashpot, ``[spring_dashpot] dt``
    or, when that is "auto", t_c / steps_per_contact; otherwise ``[run] dt``."""
    if dt is not None:
        return float(dt)
    if engine == "spring-dashpot":
        if scenario.sd_dt == "auto":
            return scene.contact_duration() / scenario.sd_steps_per_contact
        return float(scenario.sd_dt)
    return scenario.dt


def dt_name(scenario: Scenario, engine: str, dt: float | None = None) -> str:
    """The parameter that set the time step, for error messages."""
    own = scenario.dt if engine != "spring-dashpot" else scenario.sd_dt
    if dt is not None and dt != own:  # a caller (e.g. the sweep) may pass the scenario's own dt
        return "--dt"
    if engine == "spring-dashpot":
        return "[spring_dashpot] dt" + (" (auto: t_c/steps_per_contact)" if scenario.sd_dt == "auto" else "")
    return "[run] dt"


class StabilityWarning(UserWarning):
    """A run that the stability check refuses, run anyway with ``unsafe=True``."""


def stability_check(scenario: Scenario, scene: Scene, engine: str, step: float, integrator: str | None = None,
                    substeps: int | str | None = None, dt: float | None = None) -> tuple[int, list, str | None]:
    """Check ``scene`` at step ``step`` (s) split into ``substeps`` (an int, ``"auto"``
    or None for 1). Returns ``(substeps, findings, refusal)``: the substeps used, the
    :mod:`pymunkbed.stability` findings at the engine's step, and the one-line refusal
    (None when every limit passes). ``dt`` is the caller's explicit dt, if any."""
    integ = (integrator or scenario.sd_integrator) if engine == "spring-dashpot" else None
    if substeps is None:
        n = 1
    elif substeps == "auto":
        n = stability.auto_substeps(scene, engine, step, integ) or 1
    else:
        try:
            n = int(substeps)
        except (TypeError, ValueError):
            n = 0
        if n < 1 or str(n) != str(substeps).strip():
            raise ScenarioError(f"--substeps: must be a positive integer or 'auto', got {substeps!r}")
    findings = stability.check(scene, engine, step / n, integ)
    return n, findings, stability.refusal(findings, scenario.source, dt_name(scenario, engine, dt), step, n)


def engine_options(scenario: Scenario, engine: str, integrator: str | None = None) -> dict:
    """The engine-specific settings a scenario carries."""
    if engine == "pymunk":
        return {"iterations": scenario.pymunk_iterations, "slop": scenario.pymunk_slop}
    return {"integrator": integrator or scenario.sd_integrator}


class _Sampler:
    """Takes one sample of every observable, and streams it to CSV if asked."""

    def __init__(self, scene: Scene, path: Path | None):
        self.scene = scene
        self.rows: list[tuple] = []
        self._file = None
        if path is not None:
            self._file = open(path, "w", newline="")
            self._csv = csv.writer(self._file)
            self._csv.writerow(COLUMNS)

    def take(self, t: float, pos: np.ndarray, vel: np.ndarray) -> None:
        s = self.scene
        inside = metrics.in_box(pos, s.width, s.height)
        finite = np.isfinite(pos).all(axis=1)
        p = pos[finite]
        row = (
            t,
            metrics.mean_height(p) if len(p) else math.nan,
            metrics.max_height(p) if len(p) else math.nan,
            metrics.kinetic_energy(s.mass, vel),
            int(inside.sum()),
            metrics.pressure_drop(s.drag, vel, s.width, s.thickness, pos),
            metrics.max_overlap(p, s.radius[finite], s.width, s.height) / s.diameter,
        )
        self.rows.append(row)
        if self._file:
            self._csv.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in row])
            self._file.flush()

    def close(self) -> None:
        if self._file:
            self._file.close()

    def arrays(self) -> dict[str, np.ndarray]:
        data = np.array(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        return {c: data[:, i] for i, c in enumerate(COLUMNS)}


MAX_SUBSTEPS = 10_000


@dataclass
class Prepared:
    """A scene checked and ready to step: ``dt`` and ``t_end`` in s, the ``substeps``
    per dt, the stability ``findings`` and the ``refused`` line (None when safe)."""

    scene: Scene
    dt: float
    t_end: float
    substeps: int
    findings: list
    refused: str | None


def _check_number(name: str, value, positive: bool = False) -> None:
    if value is None:
        return
    ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > 0 or not positive)
    if not ok:
        raise ScenarioError(f"{name}: must be {'a positive' if positive else 'a finite'} number, got {value!r}")


def prepare(scenario: Scenario, fluid: str | None = None, velocity: float | None = None, *,
            t_end: float | None = None, dt: float | None = None, seed: int | None = None,
            engine: str | None = None, integrator: str | None = None, substeps: int | str | None = None,
            unsafe: bool = False, on_warning: Callable[[str], None] | None = None) -> Prepared:
    """Check the run's own inputs, build the scene and make the stability check:
    what :func:`run` and :func:`pymunkbed.animate.animate` do before they step."""
    engine = engine or scenario.engine
    _check_number("--velocity", velocity)
    _check_number("--t-end", t_end, positive=True)
    _check_number("--dt", dt, positive=True)
    if seed is not None and (not isinstance(seed, int) or seed < 0):
        raise ScenarioError(f"--seed: must be a non-negative integer, got {seed!r}")
    t_end = scenario.t_end if t_end is None else float(t_end)
    scene = build_scene(scenario, fluid, velocity, seed)
    step = resolve_dt(scenario, scene, engine, dt)
    if engine == "spring-dashpot" and dt is None and scenario.sd_dt == "auto" and 0 < step < t_end:
        step = t_end / math.ceil(t_end / step)  # auto dt: the nearest below that lands on t_end
    if not step > 0:
        raise ScenarioError(f"{scenario.source}: [run] dt: must be positive, got {step!r}")
    if step >= t_end:
        where = "--t-end" if t_end != scenario.t_end else f"{scenario.source}: [run] dt"
        raise ScenarioError(f"{where}: dt ({step:g} s) must be less than t_end ({t_end:g} s)")
    if isinstance(substeps, int) and substeps > MAX_SUBSTEPS:
        raise ScenarioError(f"--substeps: at most {MAX_SUBSTEPS}, got {substeps}")
    n_sub, findings, refused = stability_check(scenario, scene, engine, step, integrator, substeps, dt)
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
    return Prepared(scene, step, t_end, n_sub, findings, refused)


def run(
    scenario: Scenario,
    fluid: str | None = None,
    velocity: float | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    seed: int | None = None,
    engine: str | None = None,
    integrator: str | None = None,
    out: str | Path | None = None,
    snapshot: bool = True,
    progress: Callable[[int, int], None] | None = None,
    substeps: int | str | None = None,
    unsafe: bool = False,
    on_warning: Callable[[str], None] | None = None,
) -> RunResult:
    """Run one scene and return its :class:`RunResult`.

    ``fluid`` by name (``"none"`` for none), ``velocity`` the upward fluid
    velocity in m/s, ``t_end`` and ``dt`` in s. With ``out``, writes
    ``timeseries.csv`` as it goes, then ``summary.json`` and ``snapshot.png``.
    A run that hits a non-finite or escaped particle stops there, keeps what it
    has, and reports ``status = "failed"`` with the reason.

    Before it starts, the settings are checked (:func:`pymunkbed.stability.check`):
    unstable or tunnelling ones raise :class:`ScenarioError`, naming the parameter
    and the largest safe dt (or the smallest safe stiffness). ``substeps`` (an int
    N, or ``"auto"`` for the smallest N that passes) makes the engine take N steps
    of dt/N per dt. ``unsafe=True`` runs anyway, with a :class:`StabilityWarning`
    (or ``on_warning(message)`` if given).
    """
    engine = engine or scenario.engine
    prep = prepare(scenario, fluid, velocity, t_end=t_end, dt=dt, seed=seed, engine=engine, integrator=integrator,
                   substeps=substeps, unsafe=unsafe, on_warning=on_warning)
    scene, step, t_end, n_sub, findings, refused = (prep.scene, prep.dt, prep.t_end, prep.substeps,
                                                    prep.findings, prep.refused)
    engine_dt = step / n_sub
    steps = int(round(t_end / step))
    per_sample = max(1, int(round(scenario.sample_interval / step)))
    if scenario.sample_interval > t_end:
        per_sample = steps

    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    sim = make_engine(engine, scene, engine_dt, **engine_options(scenario, engine, integrator))
    sampler = _Sampler(scene, out_dir / "timeseries.csv" if out_dir else None)

    done, taken, wall, reason = 0, 0, 0.0, None  # steps of dt, and engine steps of dt/substeps
    try:
        sampler.take(0.0, sim.positions(), sim.velocities())
        while done < steps:
            chunk = min(per_sample, steps - done)
            t0 = time.perf_counter()
            reason = sim.advance(chunk * n_sub)
            wall += time.perf_counter() - t0
            # A failed chunk stops where the engine stopped, not at the chunk's end.
            taken += sim.steps_taken if reason else chunk * n_sub
            done = taken // n_sub
            sampler.take(taken * engine_dt, sim.positions(), sim.velocities())
            if progress:
                progress(done, steps)
            if reason:
                break
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        sampler.close()

    ts = sampler.arrays()
    pos, vel = sim.positions(), sim.velocities()
    fl = scene.fluid
    late = ts["t"] >= 0.8 * taken * engine_dt - 1e-12
    summary = {
        "status": "failed" if reason else "ok",
        "reason": reason,
        "scenario": scenario.source,
        "digest": scenario.digest(),
        "engine": engine,
        "fluid": fl.name if fl else "none",
        "fluid_velocity": scene.fluid_velocity,
        "dt": step,
        "substeps": n_sub,
        "engine_dt": engine_dt,
        "t_end": t_end,
        "t_reached": taken * engine_dt,
        "steps": done,
        "seed": scenario.particles.seed if seed is None else seed,
        "n_particles": scene.n,
        "n_in_box": int(metrics.in_box(pos, scene.width, scene.height).sum()),
        "mean_height": float(np.mean(ts["mean_height"][late])),
        "max_height": float(np.mean(ts["max_height"][late])),
        "pressure_drop": float(np.mean(ts["pressure_drop"][late])),
        "max_overlap": float(np.nanmax(ts["max_overlap"])),
        "wall_time_s": wall,
        "stiffness": scene.stiffness,
        "damping": scene.damping,
        "restitution_pair": scene.restitution_pair(),
        "restitution_wall": scene.restitution_wall(),
        "contact_duration": scene.contact_duration(),
        "steps_per_contact": scene.contact_duration() / engine_dt,
        "relaxation_time": scene.relaxation_time(),
        "stokes_terminal_velocity": scene.terminal_velocity(),
        "bed_weight_pressure": scene.bed_weight_pressure(),
        "engine_info": sim.info(),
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
    }
    result = RunResult(summary, ts, pos, vel, scene)
    if out_dir is not None:
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=json_default) + "\n")
        if snapshot:
            from .plotting import snapshot_figure

            snapshot_figure(result, out_dir / "snapshot.png")
    return result


def _pymunk_version() -> str:
    import importlib.metadata

    return importlib.metadata.version("pymunk")


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def json_default(x):
    """numpy scalars in results, as JSON numbers."""
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(type(x))


def one_line(summary: dict) -> str:
    """The line ``pymunkbed run`` prints at the end."""
    s = summary
    head = "FAILED: " + s["reason"] + " | " if s["status"] != "ok" else ""
    return (
        f"{head}{s['engine']} {s['fluid']} v_f={s['fluid_velocity']:g} m/s: "
        f"mean height {s['mean_height']:.4g} m, max {s['max_height']:.4g} m, "
        f"{s['n_in_box']}/{s['n_particles']} in box, max overlap {100 * s['max_overlap']:.2f}% d, "
        f"{s['steps']} steps in {s['wall_time_s']:.2f} s"
        # The spring-dashpot engine resolves each contact in time: say how finely.
        + (f", t_c {s['contact_duration']:.3g} s = {s['steps_per_contact']:.3g} steps per contact"
           if s["engine"] == "spring-dashpot" else "")
    )
