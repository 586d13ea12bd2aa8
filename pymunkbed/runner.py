"""One run: scene → engine step loop → samples → results on disk.

:func:`run` is what ``pymunkbed run`` calls, and what a notebook calls::

    from pymunkbed import load_scenario, run
    sc = load_scenario(overrides=["run.t_end=5"])
    res = run(sc, fluid="liquid", velocity=60.0)
    res.timeseries["mean_height"][-1]
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__, checkpoint, contact, engines, metrics, stability, trajectory
from .operations import SteadyState
from .reporters import FluidFields, Progress, Snapshot, Summary, Timeseries
from .scenario import STOPS, Scenario, ScenarioError, scenario_from_raw
from .scene import Scene, build_scene
from .simulation import Simulation
from .stability import MAX_SUBSTEPS


@dataclass
class RunResult:
    """What a run produced. ``timeseries`` maps each of
    :data:`pymunkbed.reporters.COLUMNS` to an
    array; ``summary`` is what ``summary.json`` holds; ``positions`` is the
    final state (N, 2) in m. ``status`` is ``"ok"`` or ``"failed"``."""

    summary: dict
    timeseries: dict[str, np.ndarray]
    positions: np.ndarray
    velocities: np.ndarray
    scene: Scene = field(repr=False)
    writer: bool = True  # whether this process wrote the files (under MPI, one rank does)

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


#: ``--max-steps``: a run of more engine steps than this is refused before it starts.
MAX_STEPS = 1e9


@dataclass
class Prepared:
    """A scene checked and ready to step: the ``scenario`` and the ``inputs`` it was
    prepared with, the engine ``choice`` (with ``dt`` in s), ``t_end`` in s, the
    ``substeps`` per dt, the stability ``findings`` and the ``refused`` line (None
    when safe)."""

    scene: Scene
    choice: EngineChoice
    t_end: float
    substeps: int
    findings: list
    refused: str | None
    scenario: Scenario | None = None
    inputs: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return self.choice.dt

    @property
    def steps(self) -> int:
        """Steps of dt to t_end."""
        return int(round(self.t_end / self.dt))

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


def _check_inputs(velocity, t_end, dt, seed, max_steps) -> None:
    _check_number("--velocity", velocity)
    _check_number("--t-end", t_end, positive=True)
    _check_number("--dt", dt, positive=True)
    _check_number("--max-steps", max_steps, positive=True)
    if seed is not None and (not isinstance(seed, int) or seed < 0):
        raise ScenarioError(f"--seed: must be a non-negative integer, got {seed!r}")


def prepare(scenario: Scenario, fluid: str | None = None, velocity: float | None = None, *,
            t_end: float | None = None, dt: float | None = None, seed: int | None = None,
            engine: str | None = None, substeps: int | str | None = None, unsafe: bool = False,
            on_warning: Callable[[str], None] | None = None, max_steps: float = MAX_STEPS,
            until: str | None = None, **options) -> Prepared:
    """Check the run's own inputs, build the scene, choose the engine and its dt,
    and make the stability check: what :func:`run` and
    :func:`pymunkbed.animate.animate` do before they step. ``options`` are the
    engine's own (e.g. ``integrator="euler"``), on top of its scenario section.
    A run of more than ``max_steps`` engine steps is refused, naming dt and the
    key that set it. ``until`` (default ``[run] stop``) is when the run stops (see :func:`run`)."""
    _check_inputs(velocity, t_end, dt, seed, max_steps)
    until = scenario.stop if until is None else until
    if until not in STOPS:
        raise ScenarioError(f"--until: must be one of {', '.join(STOPS)}, got {until!r}")
    inputs = dict(fluid=fluid, velocity=velocity, t_end=t_end, dt=dt, seed=seed, engine=engine,
                  substeps=substeps, unsafe=bool(unsafe), max_steps=max_steps, options=options, until=until)
    t_src = "--t-end" if t_end is not None and float(t_end) != scenario.t_end else "[run] t_end"
    t_end = scenario.t_end if t_end is None else float(t_end)
    scene = build_scene(scenario, fluid, velocity, seed)
    choice = choose_engine(scenario, scene, engine, dt, t_end, options)
    why = choice.cls.refusal(scene, choice.options)
    if why:
        raise ScenarioError(f"{scenario.source}: {why}")
    step = choice.dt
    where = f"{scenario.source}: {choice.dt_source}"
    if not step > 0:
        raise ScenarioError(f"{where}: must be positive, got {step!r}")
    if isinstance(substeps, int) and substeps > MAX_SUBSTEPS:
        raise ScenarioError(f"--substeps: at most {MAX_SUBSTEPS}, got {substeps}")
    _check_steps(where, step, 1, t_end, max_steps)  # before the check: a tiny dt must not cost its time
    n_sub, findings, refused = stability_check(scenario, scene, choice, substeps)
    if n_sub > MAX_SUBSTEPS:
        raise ScenarioError(f"--substeps: the step needs {n_sub} substeps, more than {MAX_SUBSTEPS}; lower dt")
    _check_steps(where, step, n_sub, t_end, max_steps)
    if refused and not unsafe:
        raise ScenarioError(refused)
    # After the stability check, which names the key at fault when dt is too long for the scene.
    if step >= t_end:
        raise ScenarioError(f"{where}: dt ({step:g} s) must be less than t_end ({t_end:g} s, {t_src})")
    if refused:
        message = "unsafe run: " + refused
        if on_warning is not None:
            on_warning(message)
        else:
            warnings.warn(message, StabilityWarning, stacklevel=3)
    return Prepared(scene, choice, t_end, n_sub, findings, refused, scenario, inputs)


def _check_steps(where: str, step: float, substeps: int, t_end: float, max_steps: float) -> None:
    count = t_end / step * substeps
    if count > max_steps:
        sub = f" in {substeps} substeps" if substeps > 1 else ""
        raise ScenarioError(f"{where}: {step:.3g} s{sub} gives {count:.3g} engine steps to t_end = {t_end:g} s, "
                            f"more than --max-steps {max_steps:.3g}")


def estimate(prep: Prepared, seconds: float = 0.2) -> tuple[float, int]:
    """``(wall seconds per step of dt, steps timed)``: the engine stepped on a copy of
    the scene for about ``seconds`` (never more steps than the run has), after one
    step that compiles what needs compiling, and at most a tenth of the run's steps.
    Reporters and sampling are not timed."""
    engine = prep.choice.build(prep.scene, prep.substeps)
    if engine.advance(prep.substeps):
        return math.nan, 0
    timed, spent, chunk, most = 0, 0.0, 1, max(1, prep.steps // 10)
    while spent < seconds and timed < most:
        chunk = min(chunk, most - timed)
        t0 = time.perf_counter()
        stopped = engine.advance(chunk * prep.substeps)
        spent += time.perf_counter() - t0
        timed += chunk
        if stopped:
            break
        chunk *= 2
    return spent / max(timed, 1), timed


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
    dump: float | None = None,
    checkpoint_every: float | None = None,
    max_steps: float = MAX_STEPS,
    until: str | None = None,
    **options,
) -> RunResult:
    """Run one scene and return its :class:`RunResult`.

    ``fluid`` by name (``"none"`` for none), ``velocity`` the upward fluid
    velocity in m/s, ``t_end`` and ``dt`` in s. ``engine`` by name (default
    ``[run] engine``); ``options`` are that engine's own, on top of its scenario
    section (``integrator="euler"`` for spring-dashpot). With ``out``, writes
    ``timeseries.csv`` as it goes, then ``snapshot.png`` and ``summary.json``.
    A run that hits a non-finite or escaped particle stops there, keeps what it
    has, and reports ``status = "failed"`` with the reason; Ctrl-C stops it with
    ``status = "interrupted"``.

    ``dump`` (s of bed time) writes the trajectory every ``dump`` seconds
    (:mod:`pymunkbed.trajectory`: ``trajectory.extxyz``, ``trajectory.xdmf`` and
    ``trajectory.h5``; needs ``pymunkbed[io]``). ``checkpoint_every`` (s) writes
    ``checkpoint.npz`` (:mod:`pymunkbed.checkpoint`), rounded up to whole sample
    intervals; :func:`resume` continues a killed run from it. Both need ``out``.

    Before it starts, the settings are checked (:func:`pymunkbed.stability.check`):
    unstable or tunnelling ones raise :class:`ScenarioError`, naming the parameter
    and the largest safe dt (or the smallest safe stiffness), and so does a run of
    more than ``max_steps`` engine steps. ``substeps`` (an int
    N, or ``"auto"`` for the smallest N that passes) makes the engine take N steps
    of dt/N per dt. ``unsafe=True`` runs anyway, with a :class:`StabilityWarning`
    (or ``on_warning(message)`` if given).

    ``until`` (default ``[run] stop``) is ``"t_end"``, the paper's protocol, or
    ``"steady"``: stop once the bed is stationary
    (:class:`~pymunkbed.operations.SteadyState`), t_end staying the upper bound.
    The summary's averages are then over the steady window instead of the run's
    last fifth, and ``stopped`` says which it was. Files are written only from the
    process whose engine ``writes_output`` (rank 0 under MPI).
    """
    prep = prepare(scenario, fluid, velocity, t_end=t_end, dt=dt, seed=seed, engine=engine, substeps=substeps,
                   unsafe=unsafe, on_warning=on_warning, max_steps=max_steps, until=until, **options)
    return run_prepared(prep, out=out, snapshot=snapshot, progress=progress, dump=dump,
                        checkpoint_every=checkpoint_every)


#: What a fresh run into a folder replaces: none of it may outlive the run it came from.
RUN_FILES = ("summary.json", "snapshot.png", "fields.npz", "pressure.png", checkpoint.CHECKPOINT) + (
    trajectory.EXTXYZ, trajectory.XDMF, trajectory.HDF5)


def run_prepared(prep: Prepared, *, out: str | Path | None = None, snapshot: bool = True,
                 progress: Callable[[int, int], None] | None = None, dump: float | None = None,
                 checkpoint_every: float | None = None, resume_state: dict | None = None,
                 tag: str | None = None) -> RunResult:
    """Step a :class:`Prepared` scene to t_end with its reporters (see :func:`run`).
    ``resume_state`` continues from a checkpoint's state (see :func:`resume`);
    ``tag`` is kept in the checkpoint for whoever resumes it (a sweep's point key)."""
    scenario, steps = prep.scenario, prep.steps
    per_sample = max(1, int(round(scenario.sample_interval / prep.dt)))
    if scenario.sample_interval > prep.t_end:
        per_sample = steps
    for name, value in (("--dump", dump), ("--checkpoint-every", checkpoint_every)):
        _check_number(name, value, positive=True)
        if value is not None and out is None:
            raise ScenarioError(f"{name}: needs an output folder (out)")
    if dump is not None:
        trajectory.require()
    if checkpoint_every is not None and prep.choice.cls.state is engines.Engine.state:
        raise ScenarioError(f"--checkpoint-every: engine {prep.choice.name!r} cannot save its state (it has no "
                            "state() and restore())")

    engine = prep.choice.build(prep.scene, prep.substeps)
    # Under MPI every rank steps the same loop; one of them writes.
    out_dir = Path(out) if out is not None and engine.writes_output else None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:  # a fresh run's outputs, or a resumed one's that it rewrites
            if resume_state is None or name in ("summary.json", "snapshot.png"):
                (out_dir / name).unlink(missing_ok=True)
    series = Timeseries(prep.scene, per_sample, out_dir / "timeseries.csv" if out_dir else None)
    resumed = {"step": int(resume_state["done"]), "t": resume_state["taken"] * prep.dt / prep.substeps} \
        if resume_state is not None else None
    drawn = out_dir is not None and snapshot
    until = prep.inputs.get("until", "t_end")
    steady = SteadyState(prep.scene, prep.dt / prep.substeps, prep.t_end) if until == "steady" else None
    summary = Summary(lambda sim: _summary(prep, sim, series.arrays(), resumed, out_dir, drawn, steady),
                      out_dir / "summary.json" if out_dir else None)
    # Progress at every sample, as the series: neither adds a stop to the step loop.
    reporters = [series, Progress(progress or (lambda done, total: None), per_sample, steps)]
    if prep.scene.coupled_fluid is not None:  # its fields at every sample
        reporters.append(FluidFields(prep.scene, per_sample, out_dir / "fields.npz" if out_dir else None))
    if dump is not None:
        reporters.append(trajectory.Dump(prep.scene, max(1, int(round(dump / prep.dt))), out_dir))
    reporters.append(summary)
    if out_dir is not None and snapshot:
        reporters.append(Snapshot(out_dir / "snapshot.png", summary))
    if checkpoint_every is not None:
        inputs = {"scenario": scenario.raw, "source": scenario.source, "digest": scenario.digest(),
                  "pymunkbed_version": __version__, **prep.inputs,
                  "snapshot": snapshot, "dump": dump, "checkpoint_every": checkpoint_every, "tag": tag}
        reporters.append(checkpoint.Checkpoint(out_dir / checkpoint.CHECKPOINT,
                                               checkpoint.interval(checkpoint_every, prep.dt, per_sample), inputs))
    sim = prep.simulation(operations=[steady] if steady else [], reporters=reporters, engine=engine)
    if resume_state is not None:
        try:
            sim.restore(resume_state)
        except (ValueError, KeyError) as err:
            series.close()
            raise ScenarioError(f"--resume {out_dir}: the checkpoint does not fit this run ({err})") from None
    try:
        sim.run(steps - sim.done)
    finally:
        series.close()
    try:
        sim.finish()  # trajectories closed, the summary made, the snapshot drawn
    except KeyboardInterrupt:
        if summary.summary is not None:  # say what is there, then stop
            summary.summary.update(status="interrupted",
                                   reason="interrupted while drawing snapshot.png, which was not written")
            summary.write()
        raise
    if drawn and prep.scene.coupled_fluid is not None and sim.reason != "interrupted":
        _pressure_figure(out_dir, sim.t)
    summary.write()  # last: a summary on disk is of a run whose files are all there
    if out_dir is not None and sim.reason != "interrupted":
        (out_dir / checkpoint.CHECKPOINT).unlink(missing_ok=True)  # finished: nothing left to resume
    return RunResult(summary.summary, series.arrays(), sim.positions(), sim.velocities(), prep.scene,
                     engine.writes_output)


def _pressure_figure(out_dir: Path, t_reached: float) -> None:
    """A coupled fluid's ``pressure.png``: ΔP_grid(t) and its spectrum, the run's first
    fifth (at most 1 s: the start-up) left out of the spectrum; written whole or not at all."""
    import os

    from .fluid_figures import pressure_figure

    tmp = out_dir / "pressure.tmp.png"
    pressure_figure({"pressure_drop_grid": out_dir}, tmp, skip=min(1.0, 0.2 * t_reached))
    os.replace(tmp, out_dir / "pressure.png")


def resume(folder: str | Path, *, progress: Callable[[int, int], None] | None = None,
           on_warning: Callable[[str], None] | None = None) -> RunResult:
    """Continue the run in ``folder`` from its last checkpoint (``checkpoint.npz``,
    written with ``checkpoint_every``) to its end, with the same outputs as an
    uninterrupted run. Everything the run needs comes from the checkpoint."""
    inputs, state = checkpoint.read(folder)
    if inputs.get("pymunkbed_version", __version__) != __version__:
        raise ScenarioError(f"--resume {folder}: written by pymunkbed {inputs['pymunkbed_version']}, "
                            f"this is {__version__}")
    sc = scenario_from_raw(inputs["scenario"], inputs["source"])
    if sc.digest() != inputs["digest"]:
        raise ScenarioError(f"--resume {folder}: the checkpoint's scenario reads differently in this pymunkbed")
    opts = dict(inputs["options"])
    prep = prepare(sc, inputs["fluid"], inputs["velocity"], t_end=inputs["t_end"], dt=inputs["dt"],
                   seed=inputs["seed"], engine=inputs["engine"], substeps=inputs["substeps"],
                   unsafe=inputs["unsafe"], on_warning=on_warning or (lambda m: None),
                   max_steps=inputs["max_steps"], until=inputs.get("until"), **opts)
    return run_prepared(prep, out=folder, snapshot=inputs["snapshot"], progress=progress, dump=inputs["dump"],
                        checkpoint_every=inputs["checkpoint_every"], resume_state=state, tag=inputs.get("tag"))


def _stopped(sim: Simulation, steady: SteadyState | None) -> str:
    if sim.reason:
        return "interrupted" if sim.reason == "interrupted" else "failed"
    return "steady" if steady is not None and sim.stopped_by is steady else "t_end"


def _summary(prep: Prepared, sim: Simulation, ts: dict, resumed: dict | None, out_dir: Path | None,
             snapshot: bool = False, steady: SteadyState | None = None) -> dict:
    """What ``summary.json`` holds: the run's settings, its status and the averages
    of the last fifth of the run, or of the steady window where it stopped steady
    (SI). A value that is not finite is written as null, and ``nulls`` says why."""
    scenario, scene, choice, findings, refused = prep.scenario, prep.scene, prep.choice, prep.findings, prep.refused
    seed, unsafe = prep.inputs.get("seed"), prep.inputs.get("unsafe", False)
    pos = sim.positions()
    engine_dt = sim.engine.dt
    fl = scene.fluid
    late = ts["t"] >= 0.8 * sim.t - 1e-12
    stopped = _stopped(sim, steady)
    means = {k: float(np.mean(ts[k][late])) for k in ("mean_height", "max_height", "pressure_drop")}
    if stopped == "steady":
        means = {k: steady.means[k] for k in means}
    status, reason = ("ok", None) if not sim.reason else ("failed", sim.reason)
    if sim.reason == "interrupted":
        status = "interrupted"
        reason = f"interrupted at step {sim.done} of {prep.steps} (t = {sim.t:.6g} s)"
        reason += "; snapshot.png not drawn" if snapshot else ""
        if out_dir is not None and (out_dir / checkpoint.CHECKPOINT).exists():
            reason += f"; checkpoint.npz is there: pymunkbed run --resume {out_dir}"
    out = {
        "status": status,
        "reason": reason,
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
        **_fluid_summary(scene, sim, ts, late if stopped != "steady" else ts["t"] >= steady.since - 1e-12),
    }
    if resumed is not None:
        out["resumed_from"] = resumed
    nulls = _nulls(out, scene)
    if nulls:
        out["nulls"] = nulls
    return out


def _nulls(summary: dict, scene: Scene) -> dict:
    """Why each value that JSON will hold as null (not finite) is so, by its path."""
    zeta = contact.damping_ratio(scene.stiffness, scene.damping, float(scene.mass.min()) / 2)
    over = (f"the pair contact is over-damped (damping ratio {zeta:.3g} >= 1): it never rebounds, "
            "so its duration is infinite")
    why = {"contact_duration": over, "steps_per_contact": over, "contact_duration_wall": over}
    out = {}

    def walk(value, path, leaf):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{path}.{k}" if path else k, k)
        elif isinstance(value, float) and not math.isfinite(value):
            out[path] = why.get(leaf, f"not finite ({value}): no value to record")

    walk({k: v for k, v in summary.items() if k != "stability"}, "", "")
    return out


def _fluid_summary(scene: Scene, sim: Simulation, ts: dict, window: np.ndarray) -> dict:
    """A coupled fluid's grid, its coupling's cost and the means of its observables over
    the averaging ``window`` (rows of ``ts``: the last fifth, or the steady window);
    nothing for a scene without one."""
    fluid = scene.coupled_fluid
    if fluid is None:
        return {}
    op = next((o for o in sim.operations if getattr(o, "fluid", None) is fluid), None)
    from .fluid_grid import COLUMNS

    return {"fluid_grid": {**fluid.describe(), **(op.info(sim.wall) if op else {}),
                           **{k: float(np.mean(ts[k][window])) for k in COLUMNS}}}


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


def cost_line(prep: Prepared, per_step: float, timed: int) -> str:
    """The steps of a run and its estimated wall time (:func:`estimate`), in one line."""
    c = prep.choice
    sub = f" in {prep.substeps} substeps" if prep.substeps > 1 else ""
    head = (f"{prep.steps:,} steps of dt = {c.dt:.3g} s{sub} ({c.dt_source}) to t_end = {prep.t_end:g} s")
    if not timed or not math.isfinite(per_step):
        return head + "; no estimate (the scene stops at once)"
    wall = per_step * prep.steps
    shown = f"{wall:.2g} s" if wall < 90 else (f"{wall / 60:.2g} min" if wall < 5400 else f"{wall / 3600:.3g} h")
    return f"{head}: about {shown} of wall time ({per_step * 1e6:.3g} us a step over {timed:,} timed steps)"


def fluid_line(prep: Prepared, per_step: float) -> str | None:
    """The coupled fluid's grid, its coupling interval and the cost of a coupling (a
    deposit, a pressure solve and the exchange, timed at the initial bed), against the
    engine's steps between couplings; None for a scene without one."""
    fluid = prep.scene.coupled_fluid
    if fluid is None:
        return None
    op = fluid.coupling(prep.scene, prep.dt / prep.substeps)
    tau = prep.scene.relaxation_time()
    pos, vel = prep.scene.positions, prep.scene.velocities
    dep = fluid.deposit(pos, vel)
    slip = fluid.solve(dep).slip
    t0, count = time.perf_counter(), 0
    while count < 3 or time.perf_counter() - t0 < 0.05:
        dep = fluid.deposit(pos, vel)
        fluid.exchange(dep, fluid.solve(dep, slip, fluid.iterations))
        count += 1
    cost = (time.perf_counter() - t0) / count
    g = fluid.describe()
    share = ""
    if math.isfinite(per_step) and per_step > 0:
        steps = op.every / prep.substeps
        share = f", {100 * cost / (cost + steps * per_step):.2g}% of the run"
    return (f"fluid grid: {g['cells'][0]} x {g['cells'][1]} cells of {1e3 * g['cell_m'][0]:.3g} x "
            f"{1e3 * g['cell_m'][1]:.3g} mm ({g['cell_diameters']:.3g} d), {g['law']} beta, inlet {g['inlet']}; "
            f"coupled every {op.every} engine steps (n dt = {op.every * prep.dt / prep.substeps:.3g} s, "
            f"tau_p/20 = {tau / 20:.3g} s), {fluid.iterations} pressure solve(s) a coupling: "
            f"{1e3 * cost:.3g} ms a coupling{share}")


def _fluid_note(summary: dict) -> str:
    """A coupled fluid's part of the run's line: its grid, its couplings' cost, ΔP_grid, bubbles."""
    g = summary.get("fluid_grid")
    if not g:
        return ""
    return (f", fluid grid {g['cells'][0]}x{g['cells'][1]} coupled every {g['every_steps']} steps "
            f"({g['seconds']:.3g} s), dP_grid {g['pressure_drop_grid']:.4g} Pa, "
            f"bubble count {g['bubble_count']:.2g}")


def one_line(summary: dict) -> str:
    """The line ``pymunkbed run`` prints at the end."""
    s = summary
    head = {"ok": "", "interrupted": "INTERRUPTED: "}.get(s["status"], "FAILED: ")
    head = head + s["reason"] + " | " if s["status"] != "ok" else ""
    return (
        f"{head}{s['engine']} {s['fluid']} v_f={s['fluid_velocity']:g} m/s: "
        f"mean height {s['mean_height']:.4g} m, max {s['max_height']:.4g} m, "
        f"{s['n_in_box']}/{s['n_particles']} in box, max overlap {100 * s['max_overlap']:.2f}% d, "
        f"{s['steps']} steps in {s['wall_time_s']:.2f} s"
        + (f" (resumed from t = {s['resumed_from']['t']:.6g} s)" if "resumed_from" in s else "")
        + (f", steady from t = {s['averaged_over'][0]:.3g} s" if s.get("stopped") == "steady" else "")
        + (", not steady by t_end" if s.get("steady") is False and s["status"] == "ok" else "")
        + _fluid_note(s)
        + engines.get(s["engine"]).summary_note(s)
    )
