"""One point of a sweep: its cache key, its job, its run (in a worker process,
local or on a cluster) and its files on disk (written by the parent)."""

from __future__ import annotations

import hashlib
import io
import json
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__, engines
from ..results import write_json
from ..runner import run
from ..scenario import Scenario


@dataclass(frozen=True)
class _Job:
    """One point to run: ``velocity`` in m/s, ``t_end`` and ``dt`` in s; ``key``
    is its :func:`point_key`, ``folder`` where its files go, ``kind`` "grid" or "refine"."""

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
    options: tuple = ()  # engine options that leave the result as it is (threads), as (key, value) pairs


def point_key(scenario: Scenario, fluid: str, velocity: float, t_end: float, dt: float, engine: str,
              substeps: int = 1, unsafe: bool = False) -> str:
    """A short hash of every input that changes one point's result.

    The scenario's ``[flow]`` section (default fluid, velocity and grid) does not
    change a point, nor do the sections of engines other than ``engine``, and
    t_end, dt and engine are given resolved, so their scenario keys are left out
    too. ``substeps`` is the resolved count (so ``--substeps auto`` and the N it
    picks share points)."""
    raw = json.loads(json.dumps(scenario.raw, default=str))
    raw.pop("flow", None)
    own = engines.get(engine).section
    for section in engines.sections():
        if section != own:
            raw.pop(section, None)
    for key in ("t_end", "dt", "engine"):
        raw.get("run", {}).pop(key, None)
    inputs = {
        "scenario": raw, "fluid": fluid, "velocity": float(velocity), "t_end": float(t_end),
        "dt": float(dt), "engine": engine, "substeps": int(substeps), "unsafe": bool(unsafe),
        "version": __version__,
    }
    text = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_point(job: _Job) -> tuple[dict, dict[str, bytes]]:
    """Run one point in a scratch folder and return ``(point, files)``: the
    point.json record and the bytes of summary.json, timeseries.csv and
    positions.npy. The same function runs in a local worker process and on a
    Dask worker; :func:`_write_point` puts the files in place."""
    with tempfile.TemporaryDirectory(prefix="pymunkbed-point-") as scratch:
        result = run(job.scenario, job.fluid, job.velocity, t_end=job.t_end, dt=job.dt, engine=job.engine,
                     out=scratch, snapshot=False, substeps=job.substeps, unsafe=job.unsafe,
                     on_warning=lambda message: None,  # the parent warned once, before submitting
                     **dict(job.options))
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
    write_json(folder / "point.json", point)  # last, and atomic: the point is finished
    return point


def _pick(s: dict) -> dict:
    """The summary keys a point.json keeps."""
    keys = ("status", "reason", "mean_height", "max_height", "pressure_drop", "wall_time_s", "t_end",
            "t_reached", "dt", "substeps", "engine", "n_particles", "n_in_box", "stokes_terminal_velocity",
            "bed_weight_pressure", "digest", "max_overlap", "pymunkbed_version", "stopped", "averaged_over",
            "species", "segregation_index")
    return {k: s.get(k) for k in keys if k in s or k not in ("species", "segregation_index")}
