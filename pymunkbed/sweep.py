"""Velocity sweeps: one :func:`pymunkbed.runner.run` per point, in parallel,
cached on disk, and the minimum fluidization velocity u_mf found from them.

From Python::

    from pymunkbed import load_scenario
    from pymunkbed.sweep import sweep
    res = sweep(load_scenario(), ["liquid"], t_end=20, refine=True, out="runs/sweep")
    res["liquid"].u_mf                  # m/s, or None when the bed never fluidized
    res["liquid"].report["u_mf_pressure"]   # m/s, from the pressure-drop curve

The same points run on a Dask cluster with ``scheduler="tcp://host:8786"`` (or a
``distributed.Client``); the results on disk are the same.

Layout of ``out`` (one folder per fluid)::

    out/FLUID/points/v<velocity>_<key>/   summary.json, timeseries.csv, positions.npy, point.json
    out/FLUID/sweep.csv                    one row per velocity, rewritten as points finish
    out/FLUID/sweep.json                   u_mf, its bracket, the criterion and the references

A point is finished when its ``point.json`` exists. Its ``key`` hashes every
input that changes its result (the resolved scenario except ``[flow]``, the
fluid, velocity, t_end, dt, engine, substeps, unsafe and the pymunkbed
version), so a rerun reuses finished points, and points from other inputs are
never mixed in. A point runs in a scratch folder on its worker and sends its
files back; the parent writes them, so a cluster needs no shared filesystem.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import signal
import tempfile
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .drag import archimedes_number, wen_yu_u_mf
from .runner import StabilityWarning, json_default, resolve_dt, run, stability_check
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

#: Pressure-drop u_mf (:func:`pressure_fit`): the fixed-bed branch is the points
#: below RISING_FRACTION of the bed weight over area; plateau points lie within
#: PLATEAU_BAND of it and more than OFF_LINE below the rising fit's extrapolation.
RISING_FRACTION = 0.8
PLATEAU_BAND = 0.1
OFF_LINE = 0.03

#: What ``pip install`` line makes ``--scheduler`` work.
DASK_EXTRA = "pip install 'pymunkbed[dask]'"


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be used: distributed is not installed, the
    scheduler does not answer, or its workers cannot run this pymunkbed."""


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
            # Round off the float error of start + i·step at 12 significant digits of
            # the range's scale, so that sub-m/s (or 1e-6 m/s) steps keep every point.
            digits = 11 - math.floor(math.log10(max(abs(start), abs(end), step)))
            values.extend(round(start + i * step, digits) + 0.0 for i in range(count))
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


def point_key(scenario: Scenario, fluid: str, velocity: float, t_end: float, dt: float, engine: str,
              substeps: int = 1, unsafe: bool = False) -> str:
    """A short hash of every input that changes one point's result.

    The scenario's ``[flow]`` section (default fluid, velocity and grid) does not
    change a point, and t_end, dt and engine are given resolved, so their
    scenario keys are left out too. ``substeps`` is the resolved count (so
    ``--substeps auto`` and the N it picks share points)."""
    raw = json.loads(json.dumps(scenario.raw, default=str))
    raw.pop("flow", None)
    for key in ("t_end", "dt", "engine"):
        raw.get("run", {}).pop(key, None)
    inputs = {
        "scenario": raw, "fluid": fluid, "velocity": float(velocity), "t_end": float(t_end),
        "dt": float(dt), "engine": engine, "substeps": int(substeps), "unsafe": bool(unsafe),
        "version": __version__,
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


@dataclass(frozen=True)
class PressureFit:
    """u_mf from the pressure-drop curve, as a laboratory finds it.

    ``a`` (Pa·s/m) and ``b`` (Pa·s²/m²) are the fixed-bed branch ΔP = a·U + b·U²
    (None without one); ``plateau`` (Pa) is the plateau it meets: the measured
    one, ``plateau_measured``, or else the bed weight over area. ``u_mf`` (m/s)
    is where they meet, None when no point reaches the plateau, and ``why`` then
    says so (or that there is no fixed-bed point). ``rising`` and
    ``plateau_points`` count the points each was taken from."""

    u_mf: float | None
    plateau: float
    plateau_measured: float | None
    a: float | None
    b: float | None
    rising: int
    plateau_points: int
    why: str | None = None


def ergun_fit(velocities, pressure_drops) -> tuple[float, float]:
    """Least squares ΔP = a·U + b·U² with a, b ≥ 0 (Pa, m/s); with fewer than 3
    points, a line through the origin (b = 0)."""
    u = np.asarray(velocities, dtype=float)
    dp = np.asarray(pressure_drops, dtype=float)
    if len(u) == 0 or not np.any(u):
        return 0.0, 0.0
    line = (max(0.0, float(u @ dp / (u @ u))), 0.0)
    if len(u) < 3:
        return line
    x = np.column_stack([u, u * u])
    a, b = np.linalg.lstsq(x, dp, rcond=None)[0]
    if a >= 0 and b >= 0:
        return float(a), float(b)
    # The constrained optimum of two coefficients lies on an edge: one of them is zero.
    u2 = u * u
    square = (0.0, max(0.0, float(u2 @ dp / (u2 @ u2))))
    return min(line, square, key=lambda ab: float(np.sum((ab[0] * u + ab[1] * u2 - dp) ** 2)))


def pressure_fit(velocities, pressure_drops, bed_weight: float) -> PressureFit:
    """Fit the fixed-bed branch and the plateau of a fluidization curve.

    ``velocities`` (m/s) and ``pressure_drops`` (Pa) are the swept points;
    ``bed_weight`` is the bed weight over area, N·m·(1 − ρ_f/ρ_p)·g/(w·t), Pa.

    - The fixed-bed branch is the points with U > 0 and ΔP below 0.8·bed_weight,
      fitted with the Ergun form ΔP = a·U + b·U² (:func:`ergun_fit`).
    - The measured plateau is the mean ΔP of the points within ±10 % of
      bed_weight that lie more than 3 % below the branch's extrapolation (the
      pressure stopped rising there); without such points, bed_weight itself.
    - u_mf is where the branch meets the plateau; None when no point reaches the
      plateau (ΔP ≥ 0.9·bed_weight) or there is no fixed-bed point.

    Under Stokes drag without voidage, ΔP stays on the line N·6πμR·U/(w·t), so
    no point leaves it, the plateau is bed_weight, and u_mf is the Stokes v_t.
    """
    u = np.asarray(velocities, dtype=float)
    dp = np.asarray(pressure_drops, dtype=float)
    ok = np.isfinite(u) & np.isfinite(dp)
    u, dp = u[ok], dp[ok]
    rising = (u > 0) & (dp < RISING_FRACTION * bed_weight)
    a, b = ergun_fit(u[rising], dp[rising])
    if not rising.any() or not (a > 0 or b > 0):
        return PressureFit(None, bed_weight, None, None, None, int(rising.sum()), 0,
                           f"no fixed-bed point to fit: none with U > 0 and dP < {RISING_FRACTION:g} x bed weight")
    extrapolated = a * u + b * u * u
    flat = (np.abs(dp - bed_weight) <= PLATEAU_BAND * bed_weight) & (dp < (1 - OFF_LINE) * extrapolated)
    measured = float(dp[flat].mean()) if flat.any() else None
    plateau = bed_weight if measured is None else measured
    if not np.any(dp >= (1 - PLATEAU_BAND) * bed_weight):
        return PressureFit(None, plateau, measured, a, b, int(rising.sum()), int(flat.sum()),
                           "no point reaches the bed-weight plateau")
    # a·U + b·U² = P, in the form that stays exact as b → 0.
    u_mf = 2 * plateau / (a + math.sqrt(a * a + 4 * b * plateau)) if b > 0 else plateau / a
    return PressureFit(u_mf, plateau, measured, a, b, int(rising.sum()), int(flat.sum()))


def pressure_u_mf(velocities, pressure_drops, plateau: float) -> float | None:
    """The pressure-drop u_mf (m/s) of :func:`pressure_fit`; ``plateau`` is the
    bed weight over area (Pa). None when no point reaches the plateau."""
    return pressure_fit(velocities, pressure_drops, plateau).u_mf


# --- one point (runs in a worker process, local or on a cluster) ------------------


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
    substeps: int = 1
    unsafe: bool = False


def _ignore_sigint() -> None:
    # Workers leave Ctrl-C to the parent, which stops them; a point is either
    # finished (point.json written) or not, never half-written.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_point(job: _Job) -> tuple[dict, dict[str, bytes]]:
    """Run one point in a scratch folder and return ``(point, files)``: the
    point.json record and the bytes of summary.json, timeseries.csv and
    positions.npy. The same function runs in a local worker process and on a
    Dask worker; :func:`_write_point` puts the files in place."""
    with tempfile.TemporaryDirectory(prefix="pymunkbed-point-") as scratch:
        result = run(job.scenario, job.fluid, job.velocity, t_end=job.t_end, dt=job.dt, engine=job.engine,
                     out=scratch, snapshot=False, substeps=job.substeps, unsafe=job.unsafe,
                     on_warning=lambda message: None)  # the parent warned once, before submitting
        files = {name: (Path(scratch) / name).read_bytes() for name in ("summary.json", "timeseries.csv")}
    s = result.summary
    if s["reason"] == "interrupted":
        raise KeyboardInterrupt
    buf = io.BytesIO()
    np.save(buf, result.positions)
    files["positions.npy"] = buf.getvalue()
    point = {
        "key": job.key, "kind": job.kind, "fluid": job.fluid, "fluid_velocity": job.velocity,
        "folder": Path(job.folder).name, "radius": float(result.scene.radius.max()), **_pick(s),
    }
    return point, files


def _write_point(folder: Path, point: dict, files: dict[str, bytes]) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    tmp = folder / "point.json.tmp"
    tmp.write_text(json.dumps(point, indent=2, default=json_default) + "\n")
    os.replace(tmp, folder / "point.json")  # atomic: the point is finished
    return point


def _worker_version() -> str:
    """This pymunkbed's version, asked of every Dask worker before a sweep."""
    return __version__


def _pick(s: dict) -> dict:
    keys = ("status", "reason", "mean_height", "max_height", "pressure_drop", "wall_time_s", "t_end",
            "t_reached", "dt", "substeps", "engine", "n_particles", "n_in_box", "stokes_terminal_velocity",
            "bed_weight_pressure", "digest", "max_overlap", "pymunkbed_version")
    return {k: s.get(k) for k in keys}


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

    def __init__(self, scenario, fluid, t_end, dt, engine, root: Path, substeps=None, unsafe=False,
                 on_warning: Callable[[str], None] | None = None):
        self.scenario, self.fluid, self.t_end, self.dt, self.engine = scenario, fluid, t_end, dt, engine
        self.substeps, self.unsafe, self.on_warning, self.warned = substeps, bool(unsafe), on_warning, False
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
        n_sub = self.check(velocity)
        key = point_key(self.scenario, self.fluid, velocity, self.t_end, self.step, self.engine, n_sub, self.unsafe)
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
                    str(folder), kind, n_sub, self.unsafe)

    def check(self, velocity: float) -> int:
        """The stability check of :func:`pymunkbed.runner.run`, here in the parent
        so that a refused setting stops the sweep before any point runs. Returns
        the substeps a point at ``velocity`` uses."""
        scene = build_scene(self.scenario, self.fluid, velocity)
        n_sub, _, refused = stability_check(self.scenario, scene, self.engine, self.step, None, self.substeps,
                                            self.dt)
        if refused and not self.unsafe:
            raise ScenarioError(refused)
        if refused and not self.warned:
            self.warned = True
            message = f"unsafe sweep ({self.fluid}, from {velocity:g} m/s): {refused}"
            if self.on_warning is not None:
                self.on_warning(message)
            else:
                warnings.warn(message, StabilityWarning, stacklevel=3)
        return n_sub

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
        vs = [q["fluid_velocity"] for q in pts if q["status"] == "ok"]  # failed points show nothing
        grid = [q["fluid_velocity"] for q in pts if q["kind"] == "grid"]
        monotonic = all(q["fluidized"] == (hi is not None and q["fluid_velocity"] >= hi)
                        for q in pts if q["fluidized"] is not None)
        weight = self.scene.bed_weight_pressure()
        ok = [q for q in pts if q["status"] == "ok" and q["pressure_drop"] is not None]
        pf = pressure_fit([q["fluid_velocity"] for q in ok], [q["pressure_drop"] for q in ok], weight)
        if not vs:
            verdict = "no point finished: u_mf is null"
        elif hi is None:
            verdict = (f"the bed did not fluidize anywhere in {min(vs):g}–{max(vs):g} m/s: u_mf is null"
                       + (f" (under Stokes drag the bed lifts only above v_t = {v_t:.4g} m/s)"
                          if v_t and self.scenario.drag == "stokes" else ""))
        elif lo is None:
            verdict = f"the bed was already fluidized at the lowest velocity, {hi:g} m/s: u_mf <= {hi:g} m/s"
        else:
            verdict = f"u_mf = {hi:.6g} m/s: fixed at {lo:.6g} m/s, fluidized at {hi:.6g} m/s"
        # A point whose run failed (a particle lost or non-finite) says nothing about
        # fluidization: name it, so the verdict is read with it in mind.
        failed = [{"fluid_velocity": q["fluid_velocity"], "reason": q.get("reason")}
                  for q in pts if q["status"] != "ok"]
        if failed:
            verdict += (f"; {len(failed)} point(s) failed and are left out: "
                        + ", ".join(f"{f['fluid_velocity']:g} m/s ({f['reason']})" for f in failed))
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
            "failed_points": failed,
            "u_mf_pressure": pf.u_mf,
            "pressure_plateau_measured": pf.plateau_measured,
            "pressure_fit": {
                "form": "dP = a*U + b*U^2 (fixed bed, Ergun), meeting the plateau at u_mf_pressure",
                "a": pf.a, "b": pf.b, "plateau": pf.plateau, "rising_points": pf.rising,
                "plateau_points": pf.plateau_points, "why_null": pf.why,
                "criterion": (f"fixed bed: U > 0 and dP < {RISING_FRACTION:g} x bed weight over area; plateau: "
                              f"dP within {PLATEAU_BAND:.0%} of it and over {OFF_LINE:.0%} below the fixed-bed "
                              "fit (else the bed weight itself); u_mf_pressure is null when no point reaches "
                              f"{1 - PLATEAU_BAND:g} x bed weight"),
            },
            "stokes_terminal_velocity": v_t,
            "wen_yu_u_mf": wen_yu_u_mf(p.diameter, p.density, fl.density, fl.viscosity, g) if fl.density > 0 else math.nan,
            "archimedes_number": archimedes_number(p.diameter, p.density, fl.density, fl.viscosity, g),
            "bed_weight_pressure": weight,
            "paper": PAPER.get(self.fluid, {"simulation": None, "experiment": None}),
            "settings": {
                "scenario": self.scenario.source, "digest": self.scenario.digest(), "engine": self.engine,
                "t_end": self.t_end, "dt": self.step, "substeps": self.substeps, "unsafe": self.unsafe,
                "pymunkbed_version": __version__, "velocities": grid,
            },
            "points": [{k: q.get(k) for k in ("fluid_velocity", "kind", "mean_height", "max_height",
                                              "pressure_drop", "fluidized", "status", "reason", "wall_time_s",
                                              "folder")}
                       for q in pts],
        }

    def write_report(self, refined: bool, complete: bool) -> dict:
        rep = self.report(refined, complete)
        tmp = self.folder / "sweep.json.tmp"
        tmp.write_text(json.dumps(rep, indent=2, default=json_default) + "\n")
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
    substeps: int | str | None = None,
    unsafe: bool = False,
    workers: int | None = None,
    scheduler=None,
    out: str | Path = "runs/sweep",
    refine: bool = False,
    force: bool = False,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
) -> dict[str, SweepResult]:
    """Sweep every fluid over ``velocities`` (m/s; default ``[flow] velocities``)
    and return a :class:`SweepResult` per fluid.

    Points run in ``workers`` processes (default: every core) and are written
    as they finish. With ``scheduler`` (a Dask scheduler address such as
    ``"tcp://host:8786"``, or a ``distributed.Client``) they run on that cluster
    instead, and ``workers`` defaults to its thread count; the files written are
    the same. ``substeps`` and ``unsafe`` are passed to every
    :func:`pymunkbed.runner.run`: settings the stability check refuses raise
    :class:`ScenarioError` before any point runs, unless ``unsafe`` (then one
    :class:`~pymunkbed.runner.StabilityWarning` per fluid, or ``on_warning(message)``).
    ``refine`` then bisects each fluid's bracket, one round of ``workers``
    points at a time, until it is narrower than 0.1 % of u_mf. ``force``
    recomputes finished points. ``figures`` draws bed_height.png,
    snapshots.png and pressure_drop.png per fluid, and fluids.png in ``out``
    when there are several. ``progress(done, total)`` counts points.
    Raises :class:`SchedulerError` when the scheduler cannot be used.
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
    states = {name: _Fluid(scenario, name, t_end, dt, engine, root, substeps, unsafe, on_warning)
              for name in dict.fromkeys(fluids)}
    jobs = [j for st in states.values() for v in grid if (j := st.job(v, "grid", force))]

    pool = _DaskPool(scheduler) if scheduler is not None else None
    if pool is not None:
        workers = workers or pool.threads()
    workers = max(1, int(workers or os.cpu_count() or 1))
    if pool is None:
        size = workers if refine else min(workers, max(1, len(jobs)))
        pool = _LocalPool(size)

    for st in states.values():
        st.points_dir.mkdir(parents=True, exist_ok=True)
    total = len(grid) * len(states)
    done = total - len(jobs)
    if progress:
        progress(done, total)

    try:
        for st in states.values():
            st.write_csv()
        pending = {pool.submit(j): j for j in jobs}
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
                pending = {pool.submit(j): j for j in new}
                if progress:
                    progress(done, total)
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                job = pending.pop(fut)
                st = states[job.fluid]
                point, files = fut.result()
                if point.get("pymunkbed_version") != __version__:
                    raise SchedulerError(f"a worker runs pymunkbed {point.get('pymunkbed_version')}, "
                                         f"this is {__version__}: install the same version on every worker")
                st.add(_write_point(Path(job.folder), point, files))
                st.write_csv()
                done += 1
                if progress:
                    progress(done, total)
    except BaseException as err:
        if isinstance(err, (KeyboardInterrupt, BrokenProcessPool)) or type(err).__name__ == "KilledWorker":
            # What finished is on disk; say so in the report.
            for st in states.values():
                st.write_csv()
                st.write_report(refine, complete=False)
        pool.stop()
        raise
    pool.close()

    results = {}
    for name, st in states.items():
        rep = st.write_report(refine, complete=True)
        results[name] = SweepResult(name, st.folder, st.sorted_points(), rep, st.computed, st.reused, scenario)
    if figures:
        from .sweep_figures import write_figures

        write_figures(results, root)
    return results


class _LocalPool:
    """Points in local worker processes."""

    def __init__(self, workers: int):
        self.executor = ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)

    def submit(self, job: _Job):
        return self.executor.submit(run_point, job)

    def close(self) -> None:
        self.executor.shutdown()

    def stop(self) -> None:
        """Cancel what has not started and stop the workers now (their points are
        lost, the finished ones are on disk)."""
        processes = list(getattr(self.executor, "_processes", {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        for proc in processes:
            proc.join(timeout=5)


class _DaskPool:
    """Points on a Dask distributed cluster: ``scheduler`` is its address, or a
    ``distributed.Client`` (left open at the end)."""

    def __init__(self, scheduler, timeout: float = 10.0):
        try:
            import distributed
        except ImportError:
            raise SchedulerError(f"Dask's distributed is not installed: {DASK_EXTRA}") from None
        if isinstance(scheduler, distributed.Client):
            self.client, self.own = scheduler, False
        else:
            try:
                # A malformed address is refused before a Client exists (a half-made one
                # hangs on exit).
                distributed.comm.resolve_address(str(scheduler))
                self.client = distributed.Client(str(scheduler), timeout=timeout, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as err:
                raise SchedulerError(f"cannot connect to the Dask scheduler at {scheduler}: "
                                     f"{str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
            self.own = True
        try:
            versions = self.client.run(_worker_version)
        except Exception as err:  # a worker that cannot import pymunkbed fails to unpickle the call
            self.close()
            raise SchedulerError(f"the cluster's workers cannot run pymunkbed ({type(err).__name__}: {err}): "
                                 f"install pymunkbed {__version__} on every worker") from None
        other = {addr: v for addr, v in versions.items() if v != __version__}
        if other:
            self.close()
            addr, v = next(iter(other.items()))
            raise SchedulerError(f"worker {addr} runs pymunkbed {v}, this is {__version__}: "
                                 "install the same version on every worker")
        self.executor = self.client.get_executor(pure=False)

    def threads(self) -> int:
        return sum(self.client.nthreads().values())

    def submit(self, job: _Job):
        return self.executor.submit(run_point, job)

    def close(self) -> None:
        if getattr(self, "executor", None) is not None:
            self.executor.shutdown(wait=True)
        if self.own:
            self.client.close()

    def stop(self) -> None:
        self.executor.shutdown(wait=False)  # cancels the points not finished
        if self.own:
            self.client.close()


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
    """``FLUID: u_mf = … (bed height) | from dP: u_mf = … | v_t … | Wen–Yu … | paper …``."""
    lo, hi = r["u_mf_bracket"]
    if hi is None:
        head = f"{r['fluid']}: u_mf = none ({r['verdict']})"
    elif lo is None:
        head = f"{r['fluid']}: u_mf <= {hi:.6g} m/s (fluidized at the lowest velocity)"
    else:
        head = f"{r['fluid']}: u_mf = {hi:.6g} m/s, bracket [{lo:.6g}, {hi:.6g}] from the bed height"
    up = r.get("u_mf_pressure")
    if up is None:
        why = (r.get("pressure_fit") or {}).get("why_null") or "no point reaches the bed-weight plateau"
        head += f" | from dP: u_mf = none ({why})"
    else:
        measured = r.get("pressure_plateau_measured")
        plateau = (f"measured plateau {measured:.4g} Pa" if measured is not None
                   else f"bed weight {r['bed_weight_pressure']:.4g} Pa")
        head += f" | from dP: u_mf = {up:.4g} m/s ({plateau})"
    vt = r["stokes_terminal_velocity"]
    paper = r["paper"]
    refs = f"Stokes v_t = {vt:.4g} m/s | Wen-Yu u_mf = {r['wen_yu_u_mf']:.3g} m/s"
    if paper.get("simulation") is not None:
        refs += f" | paper: {paper['simulation']:g} m/s simulated, {paper['experiment']:g} m/s measured"
    return f"{head} | {refs}"
