"""One fluid's sweep in the parent process: its points, sweep.csv and
sweep.json (the text ``pymunkbed sweep`` prints of it is :mod:`.text`)."""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from .. import __version__, trajectory
from ..drag import archimedes_number, wen_yu_u_mf
from ..preparation import MAX_STEPS, StabilityWarning, choose_engine, prepare
from ..results import write_atomic, write_json
from ..scenario import Scenario, ScenarioError
from ..scene import packed_bed_mean_height
from .analysis import (
    OFF_LINE,
    PAPER,
    PLATEAU_BAND,
    REFINE_TOLERANCE,
    RISING_FRACTION,
    bracket,
    criterion_text,
    fluidized_threshold,
    pressure_fit,
)
from .points import _Job, point_key

CSV_COLUMNS = (
    "fluid_velocity",
    "mean_height",
    "max_height",
    "pressure_drop",
    "fluidized",
    "wall_time_s",
    "status",
    "kind",
)

#: What sweep.json keeps of each point.
REPORT_POINT_KEYS = (
    "fluid_velocity",
    "kind",
    "mean_height",
    "max_height",
    "pressure_drop",
    "fluidized",
    "status",
    "reason",
    "wall_time_s",
    "folder",
)
#: … and, for a bed of several species, these.
MIXED_POINT_KEYS = ("species_fluidized", "segregation_index")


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

    def trajectories(self) -> list[Path]:
        """Each point's trajectory files (``--dump``), in velocity order."""
        names = (trajectory.EXTXYZ, trajectory.XDMF, trajectory.HDF5)
        found = (self.folder / "points" / p["folder"] / n for p in self.points if p.get("folder") for n in names)
        return [f for f in found if f.exists()]


def _ignore(message: str) -> None:
    """``on_warning`` for :func:`~pymunkbed.runner.prepare`: the sweep warns itself, once per fluid."""


def _run_step(scenario: Scenario, scene, engine: str, dt: float | None) -> float:
    """The dt (s) every point's run is given, and its key holds: ``dt``, or the
    engine's own step *before* an automatic one is landed on t_end (no ``t_end``
    here), which ``Prepared.dt`` is. Sweeps have always passed this one, so the
    points' numbers (and their cache) stay the same."""
    return choose_engine(scenario, scene, engine, dt).dt


class _Fluid:
    """Bookkeeping of one fluid's sweep in the parent process: its points by
    velocity (m/s), the jobs still to run, sweep.csv and sweep.json."""

    def __init__(
        self,
        scenario,
        fluid,
        t_end,
        dt,
        engine,
        root: Path,
        substeps=None,
        unsafe=False,
        on_warning: Callable[[str], None] | None = None,
        dump=None,
        checkpoint_every=None,
        persist: bool = False,
        max_steps=MAX_STEPS,
    ):
        self.scenario, self.fluid, self.t_end, self.dt, self.engine = scenario, fluid, t_end, dt, engine
        self.substeps, self.unsafe, self.on_warning, self.warned = substeps, bool(unsafe), on_warning, False
        self.dump, self.checkpoint_every, self.persist, self.max_steps = dump, checkpoint_every, persist, max_steps
        self.folder = root / fluid
        self.points_dir = self.folder / "points"
        # The bed at rest: bad inputs raise here; its v_t and bed weight go in the report.
        self.scene = self._prepare(0.0).scene
        self.step = _run_step(scenario, self.scene, engine, dt)
        self.steps = int(round(t_end / self.step))  # of each point: what the progress counts
        p = scenario.particles
        self.diameter = p.diameter
        self.packed = packed_bed_mean_height(self.scene.radius, scenario.box.width)
        self.threshold = self.packed + fluidized_threshold(self.packed, p.diameter)
        # A bed of several species: each is fluidized when its own mean centre height is
        # above the packed bed's top (twice its mean centre height) by the bed's own rise:
        # a species that sits on top of another at rest is not fluidized.
        self.species = self.scene.species_names if self.scene.species is not None else ()
        self.species_threshold = 2 * self.packed + fluidized_threshold(self.packed, p.diameter)
        self.points: dict[float, dict] = {}
        self.computed = self.reused = 0

    # --- jobs ----------------------------------------------------------------------

    def job(self, velocity: float, kind: str, force: bool) -> _Job | None:
        """A job for ``velocity`` (m/s), or None when the point is known or a
        finished one was reused."""
        velocity = float(velocity)
        if velocity in self.points:
            return None
        n_sub = self.check(velocity)
        key = point_key(
            self.scenario, self.fluid, velocity, self.t_end, self.step, self.engine, n_sub, self.unsafe, self.dump
        )
        folder = self.points_dir / f"v{velocity:.10g}_{key}"
        if not force and self._reuse(folder, key, kind):
            return None
        if force:  # it is run again: not finished until rewritten
            (folder / "point.json").unlink(missing_ok=True)
        return _Job(
            self.scenario,
            self.fluid,
            velocity,
            self.t_end,
            self.step,
            self.engine,
            key,
            str(folder),
            kind,
            n_sub,
            self.unsafe,
            self.steps,
            self.dump,
            self.checkpoint_every,
            self.persist,
        )

    def reuse_finished(self, job: _Job) -> bool:
        """Take ``job``'s point if another sweep in this folder has finished it."""
        return self._reuse(Path(job.folder), job.key, job.kind)

    def _reuse(self, folder: Path, key: str, kind: str) -> bool:
        """Take the finished point in ``folder`` if its key is ``key``."""
        try:
            point = json.loads((folder / "point.json").read_text())
        except (OSError, ValueError):
            return False
        if not point or point.get("key") != key:
            return False
        # Asked for on the grid, it is a grid point, whichever round ran it first.
        point["kind"] = kind if kind == "grid" else point.get("kind", kind)
        self.add(point, reused=True)
        return True

    def _prepare(self, velocity: float, **options):
        # unsafe=True: prepare returns the refusal rather than raising it; check() decides.
        # ``options``: the engine's own, as a worker gets them (its threads).
        return prepare(
            self.scenario,
            self.fluid,
            velocity,
            t_end=self.t_end,
            dt=self.dt,
            engine=self.engine,
            substeps=self.substeps,
            unsafe=True,
            on_warning=_ignore,
            max_steps=self.max_steps,
            **options,
        )

    def check(self, velocity: float) -> int:
        """The stability check of :func:`pymunkbed.runner.run`, here in the parent
        so that a refused setting stops the sweep before any point runs. Returns
        the substeps a point at ``velocity`` (m/s) uses."""
        prep = self._prepare(velocity)
        if prep.refused and not self.unsafe:
            raise ScenarioError(prep.refused)
        if prep.refused and not self.warned:
            self.warned = True
            message = f"unsafe sweep ({self.fluid}, from {velocity:g} m/s): {prep.refused}"
            if self.on_warning is not None:
                self.on_warning(message)
            else:
                warnings.warn(message, StabilityWarning, stacklevel=3)
        return prep.substeps

    def refine_targets(self, count: int) -> list[float]:
        """``count`` evenly spaced velocities (m/s) inside the bracket (one: bisection),
        or [] when the bracket is closed to within :data:`REFINE_TOLERANCE`."""
        pts = self.sorted_points()
        brackets = [bracket(pts)] + [bracket(self._species_points(pts, name)) for name in self.species]
        open_ = list(
            dict.fromkeys(
                (lo, hi)
                for lo, hi in brackets
                if lo is not None and hi is not None and hi - lo > REFINE_TOLERANCE * abs(hi)
            )
        )
        if not open_:
            return []
        # Each open bracket (the bed's, each species') gets its share of the round.
        share = max(1, count // len(open_))
        return [lo + (hi - lo) * (i + 1) / (share + 1) for lo, hi in open_ for i in range(share)]

    @staticmethod
    def _species_points(pts: list[dict], name: str) -> list[dict]:
        """The points as :func:`bracket` reads them, fluidized meaning species ``name`` is."""
        return [
            {"fluid_velocity": q["fluid_velocity"], "fluidized": (q.get("species_fluidized") or {}).get(name)}
            for q in pts
        ]

    # --- points --------------------------------------------------------------------

    def add(self, point: dict, reused: bool = False) -> None:
        ok = point["status"] == "ok" and point["mean_height"] is not None and math.isfinite(point["mean_height"])
        point["fluidized"] = bool(point["mean_height"] > self.threshold) if ok else None
        if self.species:
            per = point.get("species") or {}
            point["species_fluidized"] = {
                name: (bool(per[name]["mean_height"] > self.species_threshold) if ok and name in per else None)
                for name in self.species
            }
        point["positions_file"] = str(self.points_dir / point["folder"] / "positions.npy")
        self.points[float(point["fluid_velocity"])] = point
        if reused:
            self.reused += 1
        else:
            self.computed += 1

    def sorted_points(self) -> list[dict]:
        return [self.points[v] for v in sorted(self.points)]

    # --- sweep.csv and sweep.json --------------------------------------------------

    def write_csv(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(CSV_COLUMNS)
        for p in self.sorted_points():
            fl = "" if p["fluidized"] is None else int(p["fluidized"])
            w.writerow(
                [
                    f"{p['fluid_velocity']:.10g}",
                    f"{p['mean_height']:.6g}",
                    f"{p['max_height']:.6g}",
                    f"{p['pressure_drop']:.6g}",
                    fl,
                    f"{p['wall_time_s']:.4f}",
                    p["status"],
                    p["kind"],
                ]
            )
        # Bytes, so the csv module's \r\n line ends are written as they are.
        write_atomic(self.folder / "sweep.csv", buf.getvalue().encode())

    def write_report(self, refined: bool, complete: bool, figures: dict | None = None) -> dict:
        rep = self.report(refined, complete, figures)
        write_json(self.folder / "sweep.json", rep)
        return rep

    def report(self, refined: bool, complete: bool, figures: dict | None = None) -> dict:
        """What sweep.json holds (its keys in this order). ``figures`` says which of
        the fluid's figures exist: ``{"status": ..., "files": [...]}``."""
        pts = self.sorted_points()
        lo, hi = bracket(pts)
        # A point whose run failed (a particle lost or non-finite) says nothing about
        # fluidization: name it, so the verdict is read with it in mind.
        failed = [
            {"fluid_velocity": q["fluid_velocity"], "reason": q.get("reason")} for q in pts if q["status"] != "ok"
        ]
        return {
            "fluid": self.fluid,
            "u_mf": hi,
            "u_mf_bracket": [lo, hi],
            "verdict": self._verdict(pts, lo, hi, failed),
            "criterion": criterion_text(self.packed, self.diameter, self.scenario.stop)
            + (
                f" Each species is fluidized when its own mean centre height is above "
                f"{self.species_threshold:.4g} m: the packed bed's top (twice its mean centre height) "
                "plus the same rise."
                if self.species
                else ""
            ),
            "packed_mean_height": self.packed,
            "fluidized_mean_height": self.threshold,
            "monotonic": all(
                q["fluidized"] == (hi is not None and q["fluid_velocity"] >= hi)
                for q in pts
                if q["fluidized"] is not None
            ),
            "refined": refined,
            "complete": complete,
            "figures": figures or {"status": "not drawn: the sweep stopped before its figures", "files": []},
            "failed_points": failed,
            **self._pressure(pts),
            **self._references(),
            **self._species_report(pts),
            "settings": self.settings([q["fluid_velocity"] for q in pts if q["kind"] == "grid"]),
            "points": [
                {k: q.get(k) for k in REPORT_POINT_KEYS + MIXED_POINT_KEYS if k in q or k in REPORT_POINT_KEYS}
                for q in pts
            ],
        }

    def _verdict(self, pts: list[dict], lo, hi, failed: list[dict]) -> str:
        """u_mf and its bracket in words, naming the failed points."""
        vs = [q["fluid_velocity"] for q in pts if q["status"] == "ok"]  # failed points show nothing
        v_t = self.scene.terminal_velocity()
        if not vs:
            verdict = "no point finished: u_mf is null"
        elif hi is None:
            verdict = f"the bed did not fluidize anywhere in {min(vs):g}–{max(vs):g} m/s: u_mf is null" + (
                f" (under Stokes drag the bed lifts only above v_t = {v_t:.4g} m/s)"
                if v_t and self.scenario.drag == "stokes"
                else ""
            )
        elif lo is None:
            verdict = f"the bed was already fluidized at the lowest velocity, {hi:g} m/s: u_mf <= {hi:g} m/s"
        else:
            verdict = f"u_mf = {hi:.6g} m/s: fixed at {lo:.6g} m/s, fluidized at {hi:.6g} m/s"
        if failed:
            verdict += f"; {len(failed)} point(s) failed and are left out: " + ", ".join(
                f"{f['fluid_velocity']:g} m/s ({f['reason']})" for f in failed
            )
        return verdict

    def _pressure(self, pts: list[dict]) -> dict:
        """The pressure-drop u_mf (m/s) and its fit, from the points that finished."""
        ok = [q for q in pts if q["status"] == "ok" and q["pressure_drop"] is not None]
        pf = pressure_fit(
            [q["fluid_velocity"] for q in ok], [q["pressure_drop"] for q in ok], self.scene.bed_weight_pressure()
        )
        return {
            "u_mf_pressure": pf.u_mf,
            "pressure_plateau_measured": pf.plateau_measured,
            "pressure_fit": {
                "form": "dP = a*U + b*U^2 (fixed bed, Ergun), meeting the plateau at u_mf_pressure",
                "a": pf.a,
                "b": pf.b,
                "plateau": pf.plateau,
                "rising_points": pf.rising,
                "plateau_points": pf.plateau_points,
                "why_null": pf.why,
                "criterion": (
                    f"fixed bed: U > 0 and dP < {RISING_FRACTION:g} x bed weight over area; plateau: "
                    f"dP within {PLATEAU_BAND:.0%} of it and over {OFF_LINE:.0%} below the fixed-bed "
                    "fit (else the bed weight itself); u_mf_pressure is null when no point reaches "
                    f"{1 - PLATEAU_BAND:g} x bed weight"
                ),
            },
        }

    def _references(self) -> dict:
        """What u_mf is compared with: v_t and Wen–Yu (m/s), Ar, the bed weight (Pa), the paper."""
        fl = self.scenario.fluid(self.fluid)
        p = self.scenario.particles
        g = self.scenario.gravity
        wen_yu = wen_yu_u_mf(p.diameter, p.density, fl.density, fl.viscosity, g) if fl.density > 0 else math.nan
        return {
            "stokes_terminal_velocity": self.scene.terminal_velocity(),
            "wen_yu_u_mf": wen_yu,
            "archimedes_number": archimedes_number(p.diameter, p.density, fl.density, fl.viscosity, g),
            "bed_weight_pressure": self.scene.bed_weight_pressure(),
            "paper": PAPER.get(self.fluid, {"simulation": None, "experiment": None}),
        }

    def _species_report(self, pts: list[dict]) -> dict:
        """Per species of a mixed bed: its u_mf and bracket (m/s), by its own mean height
        against the bed's threshold, with its Stokes v_t and Wen–Yu u_mf (m/s)."""
        if not self.species:
            return {}
        fl = self.scenario.fluid(self.fluid)
        g = self.scenario.gravity
        v_t = self.scene.species_terminal_velocities() or {}
        out = {}
        for i, name in enumerate(self.species):
            lo, hi = bracket(self._species_points(pts, name))
            mine = self.scene.species == i
            d, rho = float(2 * self.scene.radius[mine].mean()), float(self.scene.density[mine].mean())
            out[name] = {
                "u_mf": hi,
                "u_mf_bracket": [lo, hi],
                "diameter": d,
                "density": rho,
                "stokes_terminal_velocity": v_t.get(name),
                "wen_yu_u_mf": wen_yu_u_mf(d, rho, fl.density, fl.viscosity, g) if fl.density > 0 else None,
            }
        return {"species": out}

    def settings(self, velocities: list[float]) -> dict:
        """The inputs of the sweep over the grid ``velocities`` (m/s), as given
        (``substeps`` may be "auto"); ``dt`` in s."""
        return {
            "scenario": self.scenario.source,
            "digest": self.scenario.digest(),
            "engine": self.engine,
            "t_end": self.t_end,
            "dt": self.step,
            "substeps": self.substeps,
            "unsafe": self.unsafe,
            "stop": self.scenario.stop,
            "pymunkbed_version": __version__,
            "velocities": list(velocities),
        }


def load_sweep(folder: str | Path) -> dict:
    """A fluid's sweep.json, read back."""
    return json.loads((Path(folder) / "sweep.json").read_text())
