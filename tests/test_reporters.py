"""Reporters (pymunkbed.reporters): the timeseries' observables against their
definitions at a known state, written as they are produced, and taken back from a
checkpoint as the same bytes; progress at every sample."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from pymunkbed import build_scene, load_scenario
from pymunkbed.reporters import COLUMNS, Progress, Timeseries
from pymunkbed.scene import Scene


class NoSearch:
    """An engine with no neighbour search of its own: the timeseries finds the pairs."""

    def overlapping_pairs(self):
        return None


class At:
    """A simulation at one state, as a reporter sees it."""

    def __init__(self, scene, pos, vel, t=0.0, done=0):
        self.scene, self._pos, self._vel, self.t, self.done, self.operations = scene, pos, vel, t, done, []
        self.engine = NoSearch()

    def positions(self):
        return self._pos

    def velocities(self):
        return self._vel

    @property
    def drag(self):
        return self.scene.fluid_model.drag(self)


def dry(n=4, r=0.01):
    pos = np.array([[0.1, 0.01], [0.2, 0.01], [0.3, 0.05], [0.4, 0.5]])[:n]
    return Scene(
        width=1.0,
        height=1.0,
        thickness=0.02,
        radius=np.full(n, r),
        mass=np.arange(1.0, n + 1),
        positions=pos,
        velocities=np.zeros((n, 2)),
    )


def test_each_observable_is_its_definition_at_a_known_state():
    s = dry()
    vel = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0], [3.0, 4.0]])
    pos = s.positions.copy()
    pos[1, 0] = pos[0, 0] + 0.015  # 5 mm overlap of two 1 cm discs: half a radius
    ts = Timeseries(s, 1)
    ts.report(At(s, pos, vel, t=0.25))
    row = dict(zip(ts.columns, ts.rows[0]))
    assert ts.columns == COLUMNS
    assert row["t"] == 0.25
    assert row["mean_height"] == pytest.approx(pos[:, 1].mean())
    assert row["max_height"] == 0.5
    assert row["kinetic_energy"] == pytest.approx(0.5 * (1 * 1 + 2 * 4 + 0 + 4 * 25))  # ½ Σ m v², J
    assert row["n_in_box"] == 4
    assert row["pressure_drop"] == 0.0  # no fluid, no drag
    assert row["max_overlap"] == pytest.approx(0.005 / 0.02)  # in diameters
    pos[3, 1] = 2.0  # out through the roof: counted out, and its overlap with the roof is 50.5 d
    ts.report(At(s, pos, vel, t=0.5))
    row = dict(zip(ts.columns, ts.rows[1]))
    assert row["n_in_box"] == 3 and row["max_height"] == 2.0
    assert row["max_overlap"] == pytest.approx((2.0 + 0.01 - 1.0) / 0.02)


def test_the_pressure_drop_is_the_stokes_drag_on_the_bed_over_the_cross_section():
    s = build_scene(load_scenario(), "liquid", 30.0)
    ts = Timeseries(s, 1)
    ts.report(At(s, s.positions, np.zeros_like(s.positions)))
    mu = s.fluid.viscosity
    expected = float((6 * math.pi * mu * s.radius).sum()) * 30.0 / (s.width * s.thickness)
    assert dict(zip(ts.columns, ts.rows[0]))["pressure_drop"] == pytest.approx(expected, rel=1e-12)


def test_rows_are_on_disk_as_soon_as_they_are_taken(tmp_path):
    s = dry()
    ts = Timeseries(s, 1, tmp_path / "timeseries.csv")
    for k in range(3):
        ts.report(At(s, s.positions, s.velocities, t=0.1 * k, done=k))
        with open(tmp_path / "timeseries.csv", newline="") as fh:
            assert len(list(csv.reader(fh))) == k + 2  # the header and every row so far
    ts.close()


def test_a_restored_series_writes_the_bytes_the_run_wrote(tmp_path):
    s = dry()
    first = Timeseries(s, 1, tmp_path / "a.csv")
    for k in range(4):
        first.report(At(s, s.positions + 0.001 * k, s.velocities, t=0.1 * k, done=k))
    first.close()
    again = Timeseries(s, 1, tmp_path / "b.csv")
    again.report(At(s, s.positions * 0, s.velocities, t=9.0))  # what a killed run left after the checkpoint
    again.restore(first.state())
    again.close()
    text = (tmp_path / "b.csv").read_text()
    assert text == (tmp_path / "a.csv").read_text()
    assert text.splitlines()[1].split(",")[4] == "4"  # counts stay integers


def test_progress_is_called_with_done_and_total_at_each_sample_after_the_start():
    seen = []
    p = Progress(lambda done, total: seen.append((done, total)), 5, 20)
    for done in (0, 5, 10, 15, 20):
        p.report(At(dry(), None, None, done=done))
    assert seen == [(5, 20), (10, 20), (15, 20), (20, 20)]  # step 0: nothing done yet
