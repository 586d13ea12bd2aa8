"""One point of a sweep: its cache key, its job, its run (in a worker process,
local or on a cluster) and its files on disk (written by the parent)."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import __version__, checkpoint, engines, trajectory
from ..results import write_json
from ..runner import prepare, resume, run_prepared
from ..scenario import Scenario, ScenarioError

#: In a local worker process, the queue its points tell their steps to (set by the pool).
PROGRESS_QUEUE = None
#: Seconds between a running point's progress messages.
PROGRESS_EVERY = 0.5
#: A local point's working folder, inside its own: its checkpoint survives a killed sweep.
PARTIAL = "partial"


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
    steps: int = 0  # of dt, to t_end: what the sweep's progress counts
    dump: float | None = None  # s between trajectory frames
    checkpoint_every: float | None = None  # s between checkpoints
    persist: bool = False  # run in the point's own folder (local workers), so a rerun resumes it
    options: tuple = ()  # engine options that leave the result as it is (threads), as (key, value) pairs


def point_key(
    scenario: Scenario,
    fluid: str,
    velocity: float,
    t_end: float,
    dt: float,
    engine: str,
    substeps: int = 1,
    unsafe: bool = False,
    dump: float | None = None,
) -> str:
    """A short hash of every input that changes one point's result.

    The scenario's ``[flow]`` section (default fluid, velocity and grid) does not
    change a point, nor do the sections of engines other than ``engine``, and
    t_end, dt and engine are given resolved, so their scenario keys are left out
    too. ``substeps`` is the resolved count (so ``--substeps auto`` and the N it
    picks share points). ``dump`` (s) counts only where given: such a point has a
    trajectory, and its extra stops may move a bed-drag refresh on an engine that
    re-linearises every n steps. Checkpoints add no stop, so they are not in it."""
    raw = json.loads(json.dumps(scenario.raw, default=str))
    raw.pop("flow", None)
    own = engines.get(engine).section
    for section in engines.sections():
        if section != own:
            raw.pop(section, None)
    for key in ("t_end", "dt", "engine"):
        raw.get("run", {}).pop(key, None)
    inputs = {
        "scenario": raw,
        "fluid": fluid,
        "velocity": float(velocity),
        "t_end": float(t_end),
        "dt": float(dt),
        "engine": engine,
        "substeps": int(substeps),
        "unsafe": bool(unsafe),
        "version": __version__,
    }
    if dump is not None:
        inputs["dump"] = float(dump)
    text = json.dumps(inputs, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_point(job: _Job) -> tuple[dict, dict]:
    """Run one point and return ``(point, files)``: the point.json record and its
    files, summary.json, timeseries.csv, positions.npy and the trajectory where
    dumped. The same function runs in a local worker process and on a Dask
    worker; :func:`_write_point` puts the files in place.

    A local point (``job.persist``) runs in its folder's ``partial/``, so that with
    ``checkpoint_every`` a rerun of the sweep resumes it from its checkpoint; its
    files are then handed over as paths to move. A Dask point runs in a scratch
    folder on its worker and sends their bytes back."""
    if job.persist:
        return _run_in(job, Path(job.folder) / PARTIAL)
    with tempfile.TemporaryDirectory(prefix="pymunkbed-point-") as scratch:
        return _run_in(job, Path(scratch))


def _run_in(job: _Job, folder: Path) -> tuple[dict, dict]:
    progress = _progress(job.key)
    if job.checkpoint_every is not None and _tag(folder) == job.key:
        result = resume(folder, progress=progress)
    else:
        prep = prepare(
            job.scenario,
            job.fluid,
            job.velocity,
            t_end=job.t_end,
            dt=job.dt,
            engine=job.engine,
            substeps=job.substeps,
            unsafe=job.unsafe,
            on_warning=lambda message: None,  # the parent warned once, before submitting
            **dict(job.options),
        )
        result = run_prepared(
            prep,
            out=folder,
            snapshot=False,
            progress=progress,
            dump=job.dump,
            checkpoint_every=job.checkpoint_every,
            tag=job.key,
        )
    s = result.summary
    if s["status"] == "interrupted":
        raise KeyboardInterrupt
    names = ["summary.json", "timeseries.csv"]
    if job.dump is not None:
        names += [trajectory.EXTXYZ, trajectory.XDMF, trajectory.HDF5]
    files: dict = {name: (folder / name if job.persist else (folder / name).read_bytes()) for name in names}
    buf = io.BytesIO()
    np.save(buf, result.positions)
    files["positions.npy"] = buf.getvalue()
    point = {
        "key": job.key,
        "kind": job.kind,
        "fluid": job.fluid,
        "fluid_velocity": job.velocity,
        "folder": Path(job.folder).name,
        "radius": float(result.scene.radius.max()),
        **_pick(s),
    }
    return point, files


def _tag(folder: Path) -> str | None:
    """The point key kept in ``folder``'s checkpoint, if it has a readable one."""
    if not (folder / checkpoint.CHECKPOINT).exists():
        return None
    try:
        return checkpoint.read(folder)[0].get("tag")
    except ScenarioError:
        return None


def _progress(key: str):
    """A progress callback that tells this worker's queue (key, steps done), at most
    every :data:`PROGRESS_EVERY` s; None where there is no queue (a Dask worker)."""
    queue = PROGRESS_QUEUE
    if queue is None:
        return None
    last = [0.0]

    def tell(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= PROGRESS_EVERY or done >= total:
            last[0] = now
            queue.put((key, done))

    return tell


def _write_point(folder: Path, point: dict, files: dict) -> dict:
    """The point's files in ``folder`` (bytes written, or paths moved from ``partial/``),
    then point.json, last and atomic: the point is finished."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        if isinstance(data, (bytes, bytearray)):
            (folder / name).write_bytes(data)
        else:
            os.replace(data, folder / name)
    write_json(folder / "point.json", point)
    shutil.rmtree(folder / PARTIAL, ignore_errors=True)
    return point


def _pick(s: dict) -> dict:
    """The summary keys a point.json keeps."""
    keys = (
        "status",
        "reason",
        "mean_height",
        "max_height",
        "pressure_drop",
        "wall_time_s",
        "t_end",
        "t_reached",
        "dt",
        "substeps",
        "engine",
        "n_particles",
        "n_in_box",
        "stokes_terminal_velocity",
        "bed_weight_pressure",
        "digest",
        "max_overlap",
        "pymunkbed_version",
        "stopped",
        "averaged_over",
        "species",
        "segregation_index",
    )
    return {k: s.get(k) for k in keys if k in s or k not in ("species", "segregation_index")}
