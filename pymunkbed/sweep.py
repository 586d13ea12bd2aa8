"""Velocity sweeps: one :func:`pymunkbed.runner.run` per point, in parallel,
cached on disk, and the minimum fluidization velocity u_mf found from them.

From Python::

    from pymunkbed import load_scenario
    from pymunkbed.sweep import sweep
    res = sweep(load_scenario(), ["liquid"], t_end=20, refine=True, out="runs/sweep")
    res["liquid"].u_mf                  # m/s, or None when the bed never fluidized

Layout of ``out`` (one folder per fluid)::

    out/FLUID/points/v<velocity>_<key>/   summary.json, timeseries.csv, positions.npy, point.json
    out/FLUID/sweep.csv                    one row per velocity, rewritten as points finish
    out/FLUID/sweep.json                   u_mf, its bracket, the criterion and the references

A point is finished when its ``point.json`` exists. Its ``key`` hashes every
input that changes its result (the resolved scenario except ``[flow]``, the
fluid, velocity, t_end, dt, engine and the pymunkbed version), so a rerun
reuses finished points, and points from other inputs are never mixed in.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .runner import resolve_dt, run
from .scenario import Scenario, ScenarioError
from .scene import build_scene, packed_mean_height

CSV_COLUMNS = ("fluid_velocity", "mean_height", "max_height", "pressure_drop", "fluidized",
               "wall_time_s", "status", "kind")

#: The seed paper's reported minimum fluidization velocities, m/s.
PAPER = {
    "liquid": {"simulation": 60.0, "experiment": 0.0075},
    "gas": {"simulation": 70.0, "experiment": 0.05},
}

#: ``--refine`` stops when the bracket is narrower than this fraction of its upper end.
REFINE_TOLERANCE = 1e-3
REFINE_MAX_ROUNDS = 30


# --- pure helpers ---------------------------------------------------------------


def parse_velocities(text: str) -> tuple[float, ...]:
    """Velocities (m/s) from ``"0,10,20"`` or ``"0:100:10"`` (ends included), or a
    comma-separated mix of both. Sorted, duplicates dropped. Raises ValueError."""
    values: list[float] = []
    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise ValueError("no velocities given")
    for item in items:
        if not item:
            raise ValueError("empty item")
        if ":" in item:
            parts = item.split(":")
            if len(parts) != 3:
                raise ValueError(f"range {item!r} must be START:END:STEP")
            start, end, step = (_number(p) for p in parts)
            if step <= 0:
                raise ValueError(f"range {item!r}: STEP must be positive")
            if end < start:
                raise ValueError(f"range {item!r}: END must not be below START")
            count = int(math.floor((end - start) / step * (1 + 1e-12) + 1e-9)) + 1
            if count > 10000:
                raise ValueError(f"range {item!r} has {count} points (at most 10000)")
            values.extend(round(start + i * step, 12) for i in range(count))
        else:
            values.append(_number(item))
    return tuple(sorted(set(values)))


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{text.strip()!r} is not finite")
    return value


def archimedes_number(diameter: float, particle_density: float, fluid_density: float,
                      viscosity: float, g: float = 9.81) -> float:
    """Ar = d³ ρ_f (ρ_p − ρ_f) g / μ² (dimensionless); d in m, ρ in kg/m³, μ in Pa·s."""
    return diameter**3 * fluid_density * (particle_density - fluid_density) * g / viscosity**2


def wen_yu_u_mf(diameter: float, particle_density: float, fluid_density: float,
                viscosity: float, g: float = 9.81) -> float:
    """The Wen–Yu minimum fluidization velocity, m/s:
    Re_mf = √(33.7² + 0.0408 Ar) − 33.7, u_mf = Re_mf μ / (ρ_f d)."""
    if fluid_density <= 0:
        return math.nan
    ar = archimedes_number(diameter, particle_density, fluid_density, viscosity, g)
    re_mf = math.sqrt(33.7**2 + 0.0408 * ar) - 33.7
    return re_mf * viscosity / (fluid_density * diameter)


def fluidized_threshold(packed_height: float, diameter: float) -> float:
    """The rise (m) of the bed's centroid above the packed bed that counts as fluidized."""
    return max(diameter, 0.25 * packed_height)


def criterion_text(packed_height: float, diameter: float) -> str:
    """The criterion in words, for sweep.json."""
    rise = fluidized_threshold(packed_height, diameter)
    return (
        "fluidized when the bed's mean particle-centre height, averaged over the last fifth of the run, "
        f"exceeds the packed bed's ({packed_height:.4g} m, the densest lattice) by more than "
        f"max(one diameter, 25% of the packed height) = {rise:.4g} m, i.e. is above "
        f"{packed_height + rise:.4g} m. u_mf is the lowest swept velocity at which the bed is fluidized; "
        "u_mf_bracket is [highest velocity below it at which the bed stays fixed, u_mf]."
    )


def point_key(scenario: Scenario, fluid: str, velocity: float, t_end: float, dt: float, engine: str) -> str:
    """A short hash of every input that changes one point's result.

    The scenario's ``[flow]`` section (default fluid, velocity and grid) does not
    change a point, and t_end, dt and engine are given resolved, so their
    scenario keys are left out too."""
    raw = json.loads(json.dumps(scenario.raw, default=str))
    raw.pop("flow", None)
    for key in ("t_end", "dt", "engine"):
        raw.get("run", {}).pop(key, None)
    inputs = {
        "scenario": raw, "fluid": fluid, "velocity": float(velocity), "t_end": float(t_end),
        "dt": float(dt), "engine": engine, "version": __version__,
    }
    text = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def bracket(points: list[dict]) -> tuple[float | None, float | None]:
    """(highest fixed velocity below the lowest fluidized one, lowest fluidized velocity).
    Points whose state is unknown (``fluidized`` None) are ignored."""
    known = [p for p in points if p["fluidized"] is not None]
    up = [p["fluid_velocity"] for p in known if p["fluidized"]]
    hi = min(up) if up else None
    down = [p["fluid_velocity"] for p in known if not p["fluidized"] and (hi is None or p["fluid_velocity"] < hi)]
    lo = max(down) if down else None
    return lo, hi


# --- one point (runs in a worker process) -----------------------------------------


@dataclass(frozen=True)
class _Job:
    scenario: Scenario
    fluid: str
    velocity: float
    t_end: float
    dt: float | None
    engine: str
    key: str
    folder: str
    kind: str


def _ignore_sigint() -> None:
    # Workers leave Ctrl-C to the parent, which stops them; a point is either
    # finished (point.json written) or not, never half-written.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_point(job: _Job) -> dict:
    folder = Path(job.folder)
    result = run(job.scenario, job.fluid, job.velocity, t_end=job.t_end, dt=job.dt,
                 engine=job.engine, out=folder, snapshot=False)
    s = result.summary
    if s["reason"] == "interrupted":
        raise KeyboardInterrupt
    np.save(folder / "positions.npy", result.positions)
    point = {
        "key": job.key, "kind": job.kind, "fluid": job.fluid, "fluid_velocity": job.velocity,
        "folder": folder.name, "radius": float(result.scene.radius.max()), **_pick(s),
    }
    tmp = folder / "point.json.tmp"
    tmp.write_text(json.dumps(point, indent=2, default=_json_default) + "\n")
    os.replace(tmp, folder / "point.json")  # atomic: the point is finished
    return point


def _pick(s: dict) -> dict:
    keys = ("status", "reason", "mean_height", "max_height", "pressure_drop", "wall_time_s", "t_end",
            "t_reached", "dt", "engine", "n_particles", "n_in_box", "stokes_terminal_velocity",
            "bed_weight_pressure", "digest", "max_overlap")
    return {k: s.get(k) for k in keys}


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(type(x))


# --- the sweep ------------------------------------------------------------------


@dataclass
class SweepResult:
    """One fluid's sweep: ``points`` (dicts, sorted by velocity, with
    ``fluidized``), ``report`` (what sweep.json holds) and its ``folder``.
    ``computed`` and ``reused`` count the points run now and taken from disk."""

    fluid: str
    folder: Path
    points: list[dict]
    report: dict
    computed: int = 0
    reused: int = 0
    scenario: Scenario | None = field(default=None, repr=False)

    @property
    def u_mf(self) -> float | None:
        return self.report["u_mf"]

    @property
    def grid(self) -> list[dict]:
        """The points of the velocity grid (not the --refine bisection points)."""
        return [p for p in self.points if p["kind"] == "grid"]


class _Fluid:
    """Bookkeeping of one fluid's sweep in the parent process."""

    def __init__(self, scenario, fluid, t_end, dt, engine, root: Path):
        self.scenario, self.fluid, self.t_end, self.dt, self.engine = scenario, fluid, t_end, dt, engine
        self.folder = root / fluid
        self.points_dir = self.folder / "points"
        scene = build_scene(scenario, fluid, 0.0)
        self.step = resolve_dt(scenario, scene, engine, dt)
        if not self.step > 0 or self.step >= t_end:
            raise ScenarioError(f"{scenario.source}: [run] dt: must be positive and less than t_end "
                                f"({t_end} s), got {self.step!r}")
        p = scenario.particles
        self.diameter = p.diameter
        self.packed = packed_mean_height(p.count, scenario.box.width, p.diameter)
        self.threshold = self.packed + fluidized_threshold(self.packed, p.diameter)
        self.scene = scene
        self.points: dict[float, dict] = {}
        self.computed = self.reused = 0

    def job(self, velocity: float, kind: str, force: bool) -> _Job | None:
        """A job for ``velocity``, or None when a finished point was reused."""
        velocity = float(velocity)
        if velocity in self.points:
            return None
        key = point_key(self.scenario, self.fluid, velocity, self.t_end, self.step, self.engine)
        folder = self.points_dir / f"v{velocity:.10g}_{key}"
        marker = folder / "point.json"
        if not force and marker.exists():
            try:
                point = json.loads(marker.read_text())
            except (OSError, ValueError):
                point = None
            if point and point.get("key") == key:
                point["kind"] = kind if kind == "grid" else point.get("kind", kind)
                self.add(point, reused=True)
                return None
        if marker.exists():
            marker.unlink()
        return _Job(self.scenario, self.fluid, velocity, self.t_end, self.step, self.engine, key,
                    str(folder), kind)

    def add(self, point: dict, reused: bool = False) -> None:
        ok = point["status"] == "ok" and point["mean_height"] is not None and math.isfinite(point["mean_height"])
        point["fluidized"] = bool(point["mean_height"] > self.threshold) if ok else None
        point["positions_file"] = str(self.points_dir / point["folder"] / "positions.npy")
        self.points[float(point["fluid_velocity"])] = point
        if reused:
            self.reused += 1
        else:
            self.computed += 1

    def sorted_points(self) -> list[dict]:
        return [self.points[v] for v in sorted(self.points)]

    def write_csv(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / "sweep.csv.tmp"
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for p in self.sorted_points():
                fl = "" if p["fluidized"] is None else int(p["fluidized"])
                w.writerow([f"{p['fluid_velocity']:.10g}", f"{p['mean_height']:.6g}", f"{p['max_height']:.6g}",
                            f"{p['pressure_drop']:.6g}", fl, f"{p['wall_time_s']:.4f}", p["status"], p["kind"]])
        os.replace(tmp, self.folder / "sweep.csv")

    def report(self, refined: bool, complete: bool) -> dict:
        pts = self.sorted_points()
        lo, hi = bracket(pts)
        fl = self.scenario.fluid(self.fluid)
        p = self.scenario.particles
        g = self.scenario.gravity
        v_t = self.scene.terminal_velocity()
        vs = [q["fluid_velocity"] for q in pts]
        grid = [q["fluid_velocity"] for q in pts if q["kind"] == "grid"]
        monotonic = all(q["fluidized"] == (hi is not None and q["fluid_velocity"] >= hi)
                        for q in pts if q["fluidized"] is not None)
        if hi is None:
            verdict = (f"the bed did not fluidize anywhere in {min(vs):g}–{max(vs):g} m/s: u_mf is null"
                       + (f" (under Stokes drag the bed lifts only above v_t = {v_t:.4g} m/s)" if v_t else ""))
        elif lo is None:
            verdict = f"the bed was already fluidized at the lowest velocity, {hi:g} m/s: u_mf <= {hi:g} m/s"
        else:
            verdict = f"u_mf = {hi:.6g} m/s: fixed at {lo:.6g} m/s, fluidized at {hi:.6g} m/s"
        return {
            "fluid": self.fluid,
            "u_mf": hi,
            "u_mf_bracket": [lo, hi],
            "verdict": verdict,
            "criterion": criterion_text(self.packed, self.diameter),
            "packed_mean_height": self.packed,
            "fluidized_mean_height": self.threshold,
            "monotonic": monotonic,
            "refined": refined,
            "complete": complete,
            "stokes_terminal_velocity": v_t,
            "wen_yu_u_mf": wen_yu_u_mf(p.diameter, p.density, fl.density, fl.viscosity, g),
            "archimedes_number": archimedes_number(p.diameter, p.density, fl.density, fl.viscosity, g),
            "bed_weight_pressure": self.scene.bed_weight_pressure(),
            "paper": PAPER.get(self.fluid, {"simulation": None, "experiment": None}),
            "settings": {
                "scenario": self.scenario.source, "digest": self.scenario.digest(), "engine": self.engine,
                "t_end": self.t_end, "dt": self.step, "pymunkbed_version": __version__,
                "velocities": grid,
            },
            "points": [{k: q[k] for k in ("fluid_velocity", "kind", "mean_height", "max_height",
                                          "pressure_drop", "fluidized", "status", "wall_time_s", "folder")}
                       for q in pts],
        }

    def write_report(self, refined: bool, complete: bool) -> dict:
        rep = self.report(refined, complete)
        tmp = self.folder / "sweep.json.tmp"
        tmp.write_text(json.dumps(rep, indent=2, default=_json_default) + "\n")
        os.replace(tmp, self.folder / "sweep.json")
        return rep

    def refine_targets(self, count: int) -> list[float]:
        """``count`` evenly spaced velocities inside the bracket (one: bisection),
        or [] when the bracket is closed to within :data:`REFINE_TOLERANCE`."""
        lo, hi = bracket(self.sorted_points())
        if lo is None or hi is None or hi - lo <= REFINE_TOLERANCE * abs(hi):
            return []
        return [lo + (hi - lo) * (i + 1) / (count + 1) for i in range(count)]


def sweep(
    scenario: Scenario,
    fluids: list[str] | tuple[str, ...] | None = None,
    velocities: list[float] | tuple[float, ...] | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    engine: str | None = None,
    workers: int | None = None,
    out: str | Path = "runs/sweep",
    refine: bool = False,
    force: bool = False,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, SweepResult]:
    """Sweep every fluid over ``velocities`` (m/s; default ``[flow] velocities``)
    and return a :class:`SweepResult` per fluid.

    Points run in ``workers`` processes (default: every core) and are written
    as they finish. ``refine`` then bisects each fluid's bracket, one round of
    ``workers`` points at a time, until it is narrower than 0.1 % of u_mf.
    ``force`` recomputes finished points. ``figures`` draws bed_height.png,
    snapshots.png and pressure_drop.png per fluid, and fluids.png in ``out``
    when there are several. ``progress(done, total)`` counts points.
    """
    fluids = list(fluids) if fluids else list(scenario.fluids)
    if not fluids:
        raise ScenarioError(f"{scenario.source}: [fluids]: no fluid defined, nothing to sweep")
    for name in fluids:
        if scenario.fluid(name) is None:
            raise ScenarioError(f"{scenario.source}: a sweep needs a fluid, got {name!r}")
    grid = tuple(sorted(set(float(v) for v in (velocities if velocities else scenario.velocities))))
    t_end = scenario.t_end if t_end is None else float(t_end)
    if not t_end > 0:
        raise ScenarioError(f"{scenario.source}: [run] t_end: must be positive, got {t_end!r}")
    engine = engine or scenario.engine
    root = Path(out)
    states = {name: _Fluid(scenario, name, t_end, dt, engine, root) for name in dict.fromkeys(fluids)}
    workers = max(1, int(workers or os.cpu_count() or 1))

    for st in states.values():
        st.points_dir.mkdir(parents=True, exist_ok=True)
    jobs = [j for st in states.values() for v in grid if (j := st.job(v, "grid", force))]
    total = len(grid) * len(states)
    done = total - len(jobs)
    if progress:
        progress(done, total)

    size = workers if refine else min(workers, max(1, len(jobs)))
    pool = ProcessPoolExecutor(max_workers=size, initializer=_ignore_sigint)
    try:
        for st in states.values():
            st.write_csv()
        pending = {pool.submit(_run_point, j): j for j in jobs}
        while pending or refine:
            if not pending:
                # One refinement round per fluid whose bracket is still open.
                new, known = [], sum(len(st.points) for st in states.values())
                for st in states.values():
                    rounds = sum(1 for p in st.points.values() if p["kind"] == "refine")
                    if rounds // workers >= REFINE_MAX_ROUNDS:
                        continue
                    new += [j for v in st.refine_targets(workers) if (j := st.job(v, "refine", force))]
                if not new:
                    if sum(len(st.points) for st in states.values()) > known:
                        continue  # reused points moved a bracket: ask again
                    break
                total += len(new)
                pending = {pool.submit(_run_point, j): j for j in new}
                if progress:
                    progress(done, total)
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                job = pending.pop(fut)
                st = states[job.fluid]
                st.add(fut.result())
                st.write_csv()
                done += 1
                if progress:
                    progress(done, total)
    except (KeyboardInterrupt, BrokenProcessPool):
        for st in states.values():
            st.write_csv()
            st.write_report(refine, complete=False)
        _stop(pool)
        raise
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown()

    results = {}
    for name, st in states.items():
        rep = st.write_report(refine, complete=True)
        results[name] = SweepResult(name, st.folder, st.sorted_points(), rep, st.computed, st.reused, scenario)
    if figures:
        from .sweep_figures import write_figures

        write_figures(results, root)
    return results


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and stop the workers now (their points are lost,
    the finished ones are on disk)."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)


def load_sweep(folder: str | Path) -> dict:
    """A fluid's sweep.json, read back."""
    return json.loads((Path(folder) / "sweep.json").read_text())


def table(result: SweepResult) -> str:
    """The short table and the u_mf line ``pymunkbed sweep`` prints."""
    lines = [f"{result.fluid}: {len(result.points)} points ({result.computed} run, {result.reused} reused)",
             f"{'v_f m/s':>10} {'mean h m':>9} {'max h m':>9} {'dP Pa':>9}  fluidized  {'wall s':>6}"]
    for p in result.points:
        fl = "?" if p["fluidized"] is None else ("yes" if p["fluidized"] else "no")
        mark = "" if p["kind"] == "grid" else " (refine)"
        lines.append(f"{p['fluid_velocity']:>10.6g} {p['mean_height']:>9.4f} {p['max_height']:>9.4f} "
                     f"{p['pressure_drop']:>9.4g}  {fl:>9}  {p['wall_time_s']:>6.2f}{mark}")
    r = result.report
    lines.append(u_mf_line(r))
    return "\n".join(lines)


def u_mf_line(r: dict) -> str:
    """``FLUID: u_mf = … | v_t … | Wen–Yu … | paper …``."""
    lo, hi = r["u_mf_bracket"]
    if hi is None:
        head = f"{r['fluid']}: u_mf = none ({r['verdict']})"
    elif lo is None:
        head = f"{r['fluid']}: u_mf <= {hi:.6g} m/s (fluidized at the lowest velocity)"
    else:
        head = f"{r['fluid']}: u_mf = {hi:.6g} m/s, bracket [{lo:.6g}, {hi:.6g}]"
    vt = r["stokes_terminal_velocity"]
    paper = r["paper"]
    refs = f"Stokes v_t = {vt:.4g} m/s | Wen-Yu u_mf = {r['wen_yu_u_mf']:.3g} m/s"
    if paper.get("simulation") is not None:
        refs += f" | paper: {paper['simulation']:g} m/s simulated, {paper['experiment']:g} m/s measured"
    return f"{head} | {refs}"
