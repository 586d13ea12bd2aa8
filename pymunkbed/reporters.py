"""Reporters: what a :class:`~pymunkbed.simulation.Simulation` writes as it runs
(OpenMM's reporters). Each says how often it runs (``every``, steps of dt) and
reads the state from the simulation; none knows which engine runs.

- :class:`Timeseries`: every observable, streamed to ``timeseries.csv`` as it is taken;
- :class:`Progress`: a ``progress(done, total)`` callback;
- :class:`Summary`: ``summary.json`` at the end;
- :class:`Snapshot`: ``snapshot.png`` of the final bed.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable

import numpy as np

from . import metrics
from .results import naming, replacing, write_json
from .simulation import Reporter

COLUMNS = ("t", "mean_height", "max_height", "kinetic_energy", "n_in_box", "pressure_drop", "max_overlap")


def species_columns(names) -> tuple[str, ...]:
    """The columns a bed of several species adds: per species its mean and max centre
    height (m) and its count in the box, then the segregation index."""
    return tuple(f"{what}_{name}" for name in names for what in ("mean_height", "max_height", "n_in_box")) + (
        "segregation_index",
    )


def _engine_pairs(sim, finite: np.ndarray):
    """The engine's own overlapping pairs, renumbered among the finite particles, or
    None (no engine at hand, or none of its own)."""
    pairs = sim.engine.overlapping_pairs() if sim is not None else None
    if pairs is None or finite.all():
        return pairs
    keep = finite[pairs[0]] & finite[pairs[1]]
    index = np.cumsum(finite) - 1
    return index[pairs[0][keep]], index[pairs[1][keep]]


class Timeseries(Reporter):
    """One row of every observable in :data:`COLUMNS` (SI; ``max_overlap`` in
    diameters) every ``every`` steps, streamed to CSV at ``path`` if given. A bed of
    several species adds :func:`species_columns`, and the scene's fluid model its
    own columns (``FluidModel.columns``)."""

    def __init__(self, scene, every: int, path: Path | None = None):
        self.scene, self.every, self.path = scene, every, path
        self.columns = COLUMNS + (species_columns(scene.species_names) if scene.species is not None else ())
        self.columns += scene.fluid_model.columns
        self.rows: list[tuple] = []
        self._file = None
        self._open()

    def _open(self) -> None:
        if self.path is not None:
            self._file = open(self.path, "w", newline="")
            self._csv = csv.writer(self._file)
            self._csv.writerow(self.columns)

    def report(self, sim) -> None:
        self.take(sim.t, sim.positions(), sim.velocities(), sim)

    def take(self, t: float, pos: np.ndarray, vel: np.ndarray, sim=None) -> None:
        """One row at this state; ``sim``, the run, for its fluid model's state (its
        drag as the run has it, its own columns)."""
        s = self.scene
        drag = s.drag if sim is None else sim.drag
        inside = metrics.in_box(pos, s.width, s.height)
        finite = np.isfinite(pos).all(axis=1)
        p = pos[finite]
        row = (
            t,
            metrics.mean_height(p) if len(p) else math.nan,
            metrics.max_height(p) if len(p) else math.nan,
            metrics.kinetic_energy(s.mass, vel),
            int(inside.sum()),
            metrics.pressure_drop(drag, vel, s.width, s.thickness, pos),
            metrics.max_overlap(p, s.radius[finite], s.width, s.height, _engine_pairs(sim, finite)) / s.diameter,
        )
        if s.species is not None:
            per = metrics.species_heights(pos, s.species, len(s.species_names), s.width, s.height)
            row += tuple(v for triple in per for v in triple)
            row += (metrics.segregation_index(p, s.species[finite]) if len(p) else math.nan,)
        row += tuple(s.fluid_model.observe(sim))
        with naming(self.path):
            self._write(row)
            if self._file:
                self._file.flush()  # written as it is produced: a killed run keeps its rows

    def _write(self, row: tuple) -> None:
        self.rows.append(row)
        if self._file:
            self._csv.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in row])

    def state(self) -> dict:
        return {"rows": np.array(self.rows, dtype=float).reshape(-1, len(self.columns))}

    def restore(self, state: dict) -> None:
        """The rows up to the checkpoint, and the CSV rewritten from them: the same
        bytes an uninterrupted run wrote, whatever a killed run left after them."""
        self.close()
        self.rows = []
        self._open()
        # Counts go back as integers, so the CSV is written as it was.
        whole = ("n_in_box",) + self.scene.fluid_model.counts
        counts = {i for i, c in enumerate(self.columns) if c in whole or c.startswith("n_in_box_")}
        for values in np.asarray(state["rows"], dtype=float):
            self._write(tuple(int(v) if i in counts else float(v) for i, v in enumerate(values)))
        if self._file:
            self._file.flush()

    def finish(self, sim) -> None:
        self.close()

    def close(self) -> None:
        if self._file:
            file, self._file = self._file, None
            with naming(self.path):
                file.close()

    def arrays(self) -> dict[str, np.ndarray]:
        data = np.array(self.rows, dtype=float).reshape(-1, len(self.columns))
        return {c: data[:, i] for i, c in enumerate(self.columns)}


class Progress(Reporter):
    """Calls ``callback(done, total)`` every ``every`` steps; ``total`` is the run's length."""

    def __init__(self, callback: Callable[[int, int], None], every: int, total: int):
        self.callback, self.every, self.total = callback, every, total
        self._first = True

    def report(self, sim) -> None:
        if self._first:  # step 0: nothing done yet
            self._first = False
            return
        self.callback(sim.done, self.total)

    def restore(self, state: dict) -> None:
        self._first = False  # resumed past step 0


class Summary(Reporter):
    """At the end, ``summary = build(sim)``; :meth:`write` puts it at ``path`` as
    JSON. The runner writes it last, after the snapshot, so that a summary on disk
    never speaks of files that are not there."""

    def __init__(self, build: Callable, path: Path | None = None):
        self.build, self.path = build, path
        self.summary: dict | None = None

    def finish(self, sim) -> None:
        self.summary = self.build(sim)

    def write(self) -> None:
        if self.path is not None and self.summary is not None:
            write_json(self.path, self.summary)


class Snapshot(Reporter):
    """At the end, the final bed as a PNG at ``path``, titled from ``summary``'s record;
    written whole or not at all."""

    def __init__(self, path: Path, summary: Summary):
        self.path, self.summary = path, summary

    def finish(self, sim) -> None:
        if sim.reason == "interrupted":  # Ctrl-C: stop now (the summary says it was not drawn)
            return
        from .plotting import snapshot_figure

        with replacing(self.path) as tmp:
            snapshot_figure(self.summary.summary, sim.scene, sim.positions(), tmp, velocities=sim.velocities(), sim=sim)
