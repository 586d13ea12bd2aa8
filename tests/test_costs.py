"""Estimates learned from earlier runs (pymunkbed.costs): the history's rules, its
safety under processes writing at once, and the lines run and sweep print."""

import multiprocessing
import re

import pytest
from click.testing import CliRunner

from pymunkbed import costs
from pymunkbed.cli import main
from pymunkbed.sweep.estimate import makespan


@pytest.fixture
def history(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    return tmp_path / "costs.json"


def test_same_run_is_measured_others_interpolated_and_t_end_kept_apart(history):
    assert costs.learned("k", 10.0, 5.0) is None
    costs.record("k", 10.0, 5.0, steps=1000, wall=1.0)
    costs.record("k", 10.0, 5.0, steps=1000, wall=3.0)
    costs.record("k", 10.0, 5.0, steps=1000, wall=2.0)
    assert costs.learned("k", 10.0, 5.0) == (pytest.approx(2e-3), "measured", 1000)  # the median
    costs.record("k", 30.0, 5.0, steps=1000, wall=6.0)
    # Between 10 (median 2 ms) and 30 m/s (6 ms), linearly in velocity.
    assert costs.learned("k", 20.0, 5.0) == (pytest.approx(4e-3), "interpolated", None)
    assert costs.learned("k", 50.0, 5.0) == (pytest.approx(6e-3), "interpolated", None)  # the nearest
    assert costs.learned("k", 10.0, 7.0) is None  # another t_end: another bed history
    assert costs.learned("other", 10.0, 5.0) is None
    costs.record("k", 10.0, 5.0, steps=0, wall=1.0)  # nothing run: nothing learned
    assert len(costs._read()["k"]) == 4


def test_at_most_keep_records_a_scene_the_oldest_dropped(history):
    for i in range(costs.KEEP + 5):
        costs.record("k", float(i), 1.0, steps=1, wall=1.0)
    kept = costs._read()["k"]
    assert len(kept) == costs.KEEP and kept[0]["velocity"] == 5.0


def test_at_most_scenes_kept_the_least_recently_run_dropped(history, monkeypatch):
    monkeypatch.setattr(costs, "SCENES", 3)
    for key in ("a", "b", "c"):
        costs.record(key, 1.0, 1.0, steps=1, wall=1.0)
    costs.record("a", 1.0, 1.0, steps=1, wall=1.0)  # run again: the most recent
    costs.record("d", 1.0, 1.0, steps=1, wall=1.0)
    assert list(costs._read()) == ["c", "a", "d"]


def test_an_unreadable_history_is_ignored_and_replaced(history):
    history.write_text("{not json")
    assert costs.learned("k", 1.0, 1.0) is None
    costs.record("k", 1.0, 1.0, steps=10, wall=1.0)
    assert costs.learned("k", 1.0, 1.0) == (pytest.approx(0.1), "measured", 10)


def _record_many(worker: int) -> None:
    for i in range(5):
        costs.record("k", float(10 * worker + i), 1.0, steps=1, wall=1.0)


def test_processes_recording_at_once_lose_no_record(history):
    with multiprocessing.get_context("fork").Pool(4) as pool:
        pool.map(_record_many, range(4))
    assert len(costs._read()["k"]) == 20


def test_makespan_lays_the_longest_first():
    assert makespan([4.0, 1.0, 1.0, 1.0, 1.0], 2) == 4.0
    assert makespan([1.0, 1.0, 1.0], 1) == 3.0
    assert makespan([2.0], 8) == 2.0


SMALL = ["--set", "particles.count=4", "--t-end", "0.05"]


def test_a_run_repeated_is_estimated_from_the_first(history, tmp_path):
    first = CliRunner().invoke(main, ["run", *SMALL, "--out", str(tmp_path / "a")])
    assert first.exit_code == 0, first.output
    assert "timed as the bed starts" in first.output
    again = CliRunner().invoke(main, ["run", *SMALL, "--out", str(tmp_path / "b")])
    line = next(ln for ln in again.output.splitlines() if "of wall time" in ln)
    assert "as this scene's earlier runs here" in line and "±15%" in line
    measured = costs._read()
    (runs,) = measured.values()
    assert len(runs) == 2 and all(r["velocity"] == 60.0 and r["t_end"] == 0.05 for r in runs)


def test_a_sweep_states_its_cost_before_its_points_run(history, tmp_path):
    args = ["sweep", *SMALL, "--fluid", "liquid", "--workers", "1", "--velocities", "0,60"]
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.output.splitlines() if ln.startswith("sweep: 2 points"))
    assert re.search(r"to run on 1 worker: about [\d.]+ s of wall time \(up to twice that; 2 timed", line), line
    # Its points taught the history: another folder's same sweep is estimated from them.
    res = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "b")])
    assert "(±15%; 2 as earlier runs here)" in res.output, res.output
