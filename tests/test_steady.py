"""``--until steady``: a run stops once its bed is stationary, with the same answers.

The criterion is :class:`pymunkbed.operations.SteadyState`: over a window of ten
relaxation times, every observable's drift, that drift carried on to t_end, and its
standard deviation stay under 1 % of its scale.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from pymunkbed import build_scene, load_scenario, run
from pymunkbed.cli import main
from pymunkbed.operations import relaxation_time
from pymunkbed.plotting import plt
from pymunkbed.sweep import sweep

QUIET = dict(snapshot=False, unsafe=True, on_warning=lambda m: None)


def test_relaxation_time_is_the_contact_damping_time_in_the_paper_scene():
    # τ_p = 11.09 s in the liquid, the wall contact's damping time 2m/γ is 30.5 ms: the contact binds.
    scene = build_scene(load_scenario(), "liquid", 0.0)
    assert relaxation_time(scene) == pytest.approx(2 * scene.mass[0] / scene.damping)
    assert relaxation_time(scene) == pytest.approx(0.0305, rel=1e-2)


@pytest.mark.parametrize("engine", ["pymunk", "spring-dashpot"])
@pytest.mark.parametrize("velocity", [30.0, 80.0])
def test_a_bed_at_rest_or_at_the_roof_stops_steady_with_the_full_runs_heights(engine, velocity):
    sc = load_scenario()
    steady = run(sc, "liquid", velocity, t_end=8.0, engine=engine, until="steady", **QUIET).summary
    full = run(sc, "liquid", velocity, t_end=8.0, engine=engine, **QUIET).summary
    assert steady["stopped"] == "steady" and steady["steady"] is True
    assert full["stopped"] == "t_end" and full["steady"] is None
    assert steady["t_reached"] < 0.5 * full["t_reached"]
    lo, hi = steady["averaged_over"]
    assert hi == pytest.approx(steady["t_reached"]) and 0 < lo < hi
    d = sc.particles.diameter
    assert abs(steady["mean_height"] - full["mean_height"]) < 0.01 * d
    assert abs(steady["max_height"] - full["max_height"]) < 0.01 * d


def test_a_bed_that_heats_itself_runs_to_t_end_and_says_it_was_not_steady():
    # Explicit Euler at dt = 4e-5 s gains energy at every contact: the bed never settles.
    res = run(
        load_scenario(),
        "liquid",
        0.0,
        t_end=2.0,
        engine="spring-dashpot",
        integrator="euler",
        dt=4e-5,
        until="steady",
        **QUIET,
    )
    s = res.summary
    assert s["status"] == "ok" and s["stopped"] == "t_end" and s["steady"] is False
    assert res.timeseries["kinetic_energy"][-1] > 0.0


def test_a_fluidized_gas_bed_under_a_bed_law_is_not_steady():
    # Gidaspow gas at twice Wen–Yu's u_mf: the bed is fluidized and keeps moving.
    sc = load_scenario(overrides=["flow.drag=gidaspow"])
    s = run(sc, "gas", 5.0, t_end=2.0, until="steady", **QUIET).summary
    assert s["stopped"] == "t_end" and s["steady"] is False


def test_slow_creep_is_not_taken_for_steady():
    # Just below v_t the lattice slumps slowly (the net weight is 0.75 % of the bed's): a
    # window alone would call it steady at 0.3 s; carried on to t_end the drift is too big.
    sc = load_scenario()
    steady = run(sc, "liquid", 54.0, t_end=10.0, until="steady", **QUIET).summary
    full = run(sc, "liquid", 54.0, t_end=10.0, **QUIET).summary
    assert abs(steady["mean_height"] - full["mean_height"]) < 0.01 * sc.particles.diameter


def test_sweep_until_steady_gives_the_full_sweeps_verdicts(tmp_path, monkeypatch):
    sc = load_scenario()
    kw = dict(velocities=[0.0, 50.0, 54.0, 55.0, 60.0], t_end=20.0, workers=2, figures=False)
    full = sweep(sc, ["liquid"], out=tmp_path / "full", **kw)["liquid"]
    fast = sweep(sc, ["liquid"], out=tmp_path / "steady", until="steady", **kw)["liquid"]
    assert [p["fluidized"] for p in fast.points] == [p["fluidized"] for p in full.points]
    assert fast.report["u_mf_bracket"] == full.report["u_mf_bracket"] == [54.0, 55.0]
    assert fast.report["settings"]["stop"] == "steady" and "steady window" in fast.report["criterion"]
    assert sum(p["t_reached"] for p in fast.points) < 0.5 * sum(p["t_reached"] for p in full.points)

    # Its figures say what was averaged and when each bed was drawn; the full sweep's as before.
    from pymunkbed.sweep import figures

    for res, window, title in (
        (fast, "steady window", "the bed where each run stopped, steady"),
        (full, "last fifth", "final bed at t = 20 s"),
    ):
        seen = {}
        monkeypatch.setattr(figures, "_save", lambda fig, path: seen.setdefault(Path(path).name, fig))
        figures.write_figures({"liquid": res}, res.folder.parent)
        legend = [t.get_text() for t in seen["bed_height.png"].axes[0].get_legend().get_texts()]
        assert any(window in text for text in legend) and not any(
            "fifth" in t for t in legend if window != "last fifth"
        )
        assert title in seen["snapshots.png"]._suptitle.get_text()
        for fig in seen.values():
            plt.close(fig)


def test_cli_until_and_the_scenario_key(tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "--velocity", "30", "--t-end", "5", "--until", "steady", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "steady from t =" in res.output
    assert json.loads((out / "summary.json").read_text())["stopped"] == "steady"
    sc = load_scenario(overrides=['run.stop="steady"'])
    assert sc.stop == "steady" and sc.digest() != load_scenario().digest()
    assert run(sc, "liquid", 30.0, t_end=5.0, **QUIET).summary["stopped"] == "steady"
    res = CliRunner().invoke(main, ["run", "--until", "never"])
    assert res.exit_code == 2 and "--until" in res.output
    res = CliRunner().invoke(main, ["run", "--set", "run.stop=never"])
    assert res.exit_code == 2 and "[run] stop" in res.output
