"""``pymunkbed tradeoff``: the CLI's files, the Pareto front, convergence, the choice.

Wall times are measured by the command, never asserted here.
"""

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import engines
from pymunkbed.cli import main
from pymunkbed.engines.spring_dashpot import SpringDashpotEngine
from pymunkbed.scenario import load_scenario
from pymunkbed.tradeoff import (
    COLUMNS,
    OBSERVABLES,
    QUICK,
    Setting,
    bounce_restitution,
    floor_scene,
    grid,
    pair_scene,
    pareto_front,
)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tradeoff")
    result = CliRunner().invoke(main, ["tradeoff", "--quick", "--out", str(out)])
    return result, out


def _rows(out):
    with open(out / "tradeoff.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_quick_cli_writes_csv_png_json(quick_run):
    result, out = quick_run
    assert result.exit_code == 0, result.output
    for name in ("tradeoff.csv", "tradeoff.png", "tradeoff.json", "tradeoff.md"):
        assert (out / name).stat().st_size > 0
    assert (out / "tradeoff.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out / "tradeoff.csv", newline="") as f:
        header = next(csv.reader(f))
    assert tuple(header) == COLUMNS
    assert {"engine", "integrator", "dt", "iterations", "wall_time_s", "max_error"} <= set(header)
    assert {f"error_{o}" for o in OBSERVABLES} <= set(header)
    rows = _rows(out)
    assert {r["engine"] for r in rows} == set(engines.available())  # every engine that can run here
    assert {r["integrator"] for r in rows if r["engine"] == "spring-dashpot"} == {
        "euler",
        "semi-implicit-euler",
        "velocity-verlet",
    }
    assert len({r["iterations"] for r in rows if r["engine"] == "pymunk"}) >= 2
    assert sum(r["reference"] == "bed_height" for r in rows) == 1
    data = json.loads((out / "tradeoff.json").read_text())
    assert set(data["observables"]) == set(OBSERVABLES)
    assert "cheapest within" in result.output


def test_refused_settings_are_measured_and_marked(quick_run):
    _, out = quick_run
    rows = _rows(out)
    refused = [r for r in rows if r["refused"] == "True"]
    # Explicit Euler at 10 steps per contact gains energy at every contact: refused, measured anyway.
    assert any(r["integrator"] == "euler" for r in refused)
    assert all(r["refusal"] and r["refused_for"] for r in refused)
    assert all(r["wall_time_s"] and float(r["wall_time_s"]) > 0 for r in refused)


def test_cheapest_setting_is_within_tolerance_per_its_own_row(quick_run):
    _, out = quick_run
    data = json.loads((out / "tradeoff.json").read_text())
    best = data["best"]
    assert best is not None
    tol = data["tolerance"]
    for o in data["observables"]:
        assert best[f"error_{o}"] is not None and best[f"error_{o}"] <= tol, o
    assert not best["refused"]
    # It is the cheapest of the accepted rows within the tolerance.
    ok = [r for r in data["rows"] if r["within_tolerance"] and not r["refused"]]
    assert best["wall_time_s"] == min(r["wall_time_s"] for r in ok)
    # And the CSV row of that setting agrees.
    row = next(
        r
        for r in _rows(out)
        if r["engine"] == best["engine"]
        and r["integrator"] == best["integrator"]
        and np.isclose(float(r["dt"]), best["dt"], rtol=1e-5)
        and r["iterations"] == str(best["iterations"])
    )
    assert all(float(row[f"error_{o}"]) <= tol for o in data["observables"])


def test_pareto_front_on_hand_made_points():
    costs = [1.0, 2.0, 3.0, 4.0, 2.0, 0.5, 5.0, 3.0]
    errs = [0.5, 0.1, 0.2, 0.01, 0.1, float("inf"), 0.01, float("nan")]
    assert pareto_front(costs, errs) == [
        True,  # cheapest finite point
        True,  # 2.0/0.1 ...
        False,  # dominated by (2.0, 0.1)
        True,
        True,  # ... and its exact duplicate: neither strictly beats the other
        False,  # infinite error (failed): never on the front
        False,  # same error as (4.0, 0.01), dearer
        False,  # nan
    ]
    assert pareto_front([], []) == []


def test_semi_implicit_restitution_error_falls_with_dt():
    sc = load_scenario()
    t_c = floor_scene(sc).contact_duration()
    refs = {"floor": floor_scene(sc).restitution_wall(), "pair": pair_scene(sc).restitution_pair()}
    for kind, ref in refs.items():
        errs = [
            np.abs(
                bounce_restitution(
                    Setting("spring-dashpot", t_c / n, {"integrator": "semi-implicit-euler"}), sc, kind, phases=8
                )
                / ref
                - 1
            ).max()
            for n in (10, 50, 200)
        ]
        assert errs[0] > errs[1] > errs[2], (kind, errs)
        assert errs[2] < errs[0] / 4, (kind, errs)


class _Twin(SpringDashpotEngine):
    """spring-dashpot under another name, with a grid of its own."""

    section = "twin_engine"

    @classmethod
    def fidelity_settings(cls, scene, quick):
        return [{"options": {"integrator": "velocity-verlet"}, "dt": scene.contact_duration() / 30}]


def test_grid_is_every_registered_engines_fidelity_settings():
    sc = load_scenario()
    engines.register("twin", _Twin)
    try:
        settings = grid(sc, QUICK)
        scene = floor_scene(sc)
        assert {s.engine for s in settings} == set(engines.available())
        for name in engines.available():
            declared = engines.get(name).fidelity_settings(scene, True)
            got = [s for s in settings if s.engine == name]
            assert [(s.options, s.dt) for s in got] == [(d["options"], d["dt"]) for d in declared], name
        twin = next(s for s in settings if s.engine == "twin")
        assert twin.name == "twin velocity-verlet" and not twin.reference
    finally:
        engines._REGISTRY.pop("twin")
