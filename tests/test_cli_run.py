"""`pymunkbed run` through click's CliRunner."""

import csv
import json
import os

import pytest
from click.testing import CliRunner

from pymunkbed.cli import main

SUMMARY_KEYS = {
    "scenario",
    "engine",
    "fluid",
    "fluid_velocity",
    "dt",
    "t_end",
    "steps",
    "seed",
    "n_particles",
    "n_in_box",
    "mean_height",
    "max_height",
    "max_overlap",
    "wall_time_s",
    "pymunkbed_version",
    "engine_info",
}


def test_run_writes_summary_timeseries_snapshot(tmp_path):
    out = tmp_path / "r"
    res = CliRunner().invoke(
        main, ["run", "--fluid", "liquid", "--velocity", "20", "--t-end", "0.5", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "liquid v_f=20 m/s" in res.output
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["steps"] == 500 and summary["n_particles"] == 90 and summary["status"] == "ok"
    rows = list(csv.DictReader((out / "timeseries.csv").open()))
    assert {"t", "mean_height", "max_height", "kinetic_energy", "n_in_box"} <= rows[0].keys()
    assert float(rows[0]["t"]) == 0.0 and float(rows[-1]["t"]) == 0.5
    assert len(rows) == 6  # every sample_interval = 0.1 s, from t = 0
    assert (out / "snapshot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_works_from_any_folder_with_embedded_default(tmp_path):
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        res = CliRunner().invoke(main, ["run", "--t-end", "0.05", "--set", "particles.count=1"])
    finally:
        os.chdir(cwd)
    assert res.exit_code == 0, res.output
    assert (tmp_path / "runs" / "run" / "summary.json").exists()


def test_escaped_particle_stops_keeps_results_and_says_why(tmp_path):
    # At 1e5 m/s the particles cross a wall's full thickness in one step (tunnelling);
    # the check refuses that, so --unsafe forces it to see the run stop and keep its data.
    out = tmp_path / "r"
    res = CliRunner().invoke(main, ["run", "--velocity", "1e5", "--t-end", "1", "--unsafe", "--out", str(out)])
    assert res.exit_code == 1
    assert "FAILED" in res.output and "left the box" in res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "left the box" in summary["reason"]
    assert 0 < summary["steps"] < 1000
    assert len((out / "timeseries.csv").read_text().splitlines()) >= 2


def test_named_bundled_scenario_and_seed(tmp_path):
    res = CliRunner().invoke(main, ["run", "pair", "--out", str(tmp_path), "--seed", "3"])
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "summary.json").read_text())["seed"] == 3


def test_spring_dashpot_run_reports_contact_time_and_steps_per_contact(tmp_path):
    res = CliRunner().invoke(main, ["run", "pair", "--engine", "spring-dashpot", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    # Default dt: the largest dt ≤ t_c/50 ([spring_dashpot] steps_per_contact) that divides t_end.
    assert 50.0 <= summary["steps_per_contact"] < 50.0 * (1 + summary["dt"] / summary["t_end"]) + 1e-9
    assert summary["t_reached"] == pytest.approx(summary["t_end"], rel=1e-12)
    assert "steps per contact" in res.output and f"{summary['contact_duration']:.3g}" in res.output


@pytest.mark.parametrize("engine", ["pymunk", "spring-dashpot"])
def test_failed_run_reports_the_step_it_failed_at_whatever_the_sampling(engine):
    # The escape happens at one step; summary and last sample must say that step, not the
    # end of the sampling chunk it fell in.
    from pymunkbed import load_scenario, run

    opts = dict(velocity=1e5, t_end=1.0, unsafe=True, engine=engine, on_warning=lambda m: None)
    if engine == "spring-dashpot":
        opts.update(fluid="gas", velocity=0.0, dt=1e-3, integrator="euler")
    reached = set()
    for sample in (1e-3, 0.1, 0.5):
        sc = load_scenario(overrides=[f"run.sample_interval={sample}"])
        res = run(sc, **opts)
        assert not res.ok
        assert res.timeseries["t"][-1] == pytest.approx(res.summary["t_reached"])
        reached.add(round(res.summary["t_reached"], 9))
    assert len(reached) == 1 and reached.pop() < 0.5


def test_a_run_without_a_fluid_says_so_and_names_no_velocity(tmp_path):
    res = CliRunner().invoke(main, ["run", "--fluid", "none", "--t-end", "0.2", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "pymunk no fluid: mean height " in res.output and "v_f=" not in res.output
    res = CliRunner().invoke(main, ["check", "--fluid", "none"])
    assert res.output.splitlines()[0].endswith(": pymunk, no fluid, dt 0.001 s")
