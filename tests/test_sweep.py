"""`pymunkbed sweep`: brackets, refinement, caching, gas, figures, bad input."""

import csv
import json
import math

import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario
from pymunkbed.cli import main
from pymunkbed.sweep import bracket, parse_velocities, point_key, wen_yu_u_mf

PNG = b"\x89PNG\r\n\x1a\n"
FIGURES = ("bed_height.png", "snapshots.png", "pressure_drop.png")


def stokes_v_t(sc, fluid):
    """v_t = (ρ_p − ρ_f) g d² / 18μ from the scenario's own numbers."""
    p, f = sc.particles, sc.fluids[fluid]
    return (p.density - f.density) * sc.gravity * p.diameter**2 / (18 * f.viscosity)


def invoke(*args):
    return CliRunner().invoke(main, ["sweep", *map(str, args)])


@pytest.fixture(scope="module")
def liquid(tmp_path_factory):
    """The default liquid grid 0–100 m/s, t_end = 3 s (above v_t the bed reaches the roof in ~1 s)."""
    out = tmp_path_factory.mktemp("sweep")
    res = invoke("--fluid", "liquid", "--velocities", "0:100:10", "--t-end", 3, "--workers", 2, "--out", out)
    assert res.exit_code == 0, res.output
    return out, res.output


def test_liquid_bracket_50_60(liquid):
    out, output = liquid
    rep = json.loads((out / "liquid" / "sweep.json").read_text())
    assert rep["u_mf_bracket"] == [50.0, 60.0]
    assert rep["u_mf"] == 60.0
    assert rep["monotonic"] and rep["complete"]
    assert "fluidized when" in rep["criterion"]
    assert rep["paper"] == {"simulation": 60.0, "experiment": 0.0075}
    assert rep["stokes_terminal_velocity"] == pytest.approx(stokes_v_t(load_scenario(), "liquid"))
    assert rep["wen_yu_u_mf"] == pytest.approx(0.0600, abs=5e-4)
    assert "liquid: u_mf = 60 m/s, bracket [50, 60]" in output


def test_csv_has_one_row_per_velocity(liquid):
    out, _ = liquid
    rows = list(csv.DictReader((out / "liquid" / "sweep.csv").open()))
    assert [float(r["fluid_velocity"]) for r in rows] == [10.0 * i for i in range(11)]
    assert {"fluid_velocity", "mean_height", "max_height", "pressure_drop", "fluidized", "wall_time_s"} <= rows[0].keys()
    assert [r["fluidized"] for r in rows] == ["0"] * 6 + ["1"] * 5
    # ΔP = drag / (w·t): with the bed at rest, N·6πμR·v_f / (w·t)
    sc = load_scenario()
    c = 6 * math.pi * sc.fluids["liquid"].viscosity * sc.particles.diameter / 2
    expect = sc.particles.count * c * 30.0 / (sc.box.width * sc.box.thickness)
    assert float(rows[3]["pressure_drop"]) == pytest.approx(expect, rel=1e-3)


def test_figures_are_png(liquid):
    out, _ = liquid
    for name in FIGURES:
        assert (out / "liquid" / name).read_bytes()[:8] == PNG, name


def test_second_run_reuses_points_and_changed_inputs_recompute(liquid):
    out, _ = liquid
    points = sorted((out / "liquid" / "points").glob("*/point.json"))
    assert len(points) == 11
    stamps = {p: p.stat().st_mtime_ns for p in points}
    res = invoke("--fluid", "liquid", "--velocities", "0:100:10", "--t-end", 3, "--workers", 2, "--out", out)
    assert res.exit_code == 0, res.output
    assert "(0 run, 11 reused)" in res.output
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())

    # An interrupted point (no point.json) is run again; the others are reused.
    points[0].unlink()
    res = invoke("--fluid", "liquid", "--velocities", "0:100:10", "--t-end", 3, "--workers", 2, "--out", out)
    assert "(1 run, 10 reused)" in res.output, res.output

    # Changed inputs never reuse: a different stiffness recomputes, and the CSV holds only the new points.
    res = invoke("--fluid", "liquid", "--velocities", "50,60", "--t-end", 3, "--workers", 2, "--out", out,
                 "--set", "contact.stiffness=3000")
    assert res.exit_code == 0, res.output
    assert "(2 run, 0 reused)" in res.output
    rows = list(csv.DictReader((out / "liquid" / "sweep.csv").open()))
    assert [float(r["fluid_velocity"]) for r in rows] == [50.0, 60.0]

    res = invoke("--fluid", "liquid", "--velocities", "50", "--t-end", 3, "--workers", 1, "--out", out, "--force")
    assert "(1 run, 0 reused)" in res.output, res.output


def test_point_key_changes_with_inputs():
    sc = load_scenario()
    base = point_key(sc, "liquid", 50.0, 3.0, 1e-3, "pymunk")
    assert base == point_key(load_scenario(overrides=["flow.velocity=10"]), "liquid", 50.0, 3.0, 1e-3, "pymunk")
    assert base != point_key(load_scenario(overrides=["contact.stiffness=3000"]), "liquid", 50.0, 3.0, 1e-3, "pymunk")
    assert base != point_key(sc, "gas", 50.0, 3.0, 1e-3, "pymunk")
    assert base != point_key(sc, "liquid", 50.5, 3.0, 1e-3, "pymunk")
    assert base != point_key(sc, "liquid", 50.0, 4.0, 1e-3, "pymunk")
    assert base != point_key(sc, "liquid", 50.0, 3.0, 5e-4, "pymunk")
    assert base != point_key(sc, "liquid", 50.0, 3.0, 1e-3, "spring-dashpot")


def test_refine_lands_on_stokes_terminal_velocity(tmp_path):
    v_t = stokes_v_t(load_scenario(), "liquid")
    res = invoke("--fluid", "liquid", "--velocities", "50,60", "--t-end", 20, "--workers", 2, "--out", tmp_path,
                 "--refine")
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "liquid" / "sweep.json").read_text())
    lo, hi = rep["u_mf_bracket"]
    assert lo < v_t < hi
    assert (hi - lo) / hi < 1e-3
    assert abs(rep["u_mf"] - v_t) / v_t < 0.005
    assert rep["refined"]
    assert any(p["kind"] == "refine" for p in rep["points"])
    assert "(refine)" in res.output


def test_gas_never_fluidizes_below_100(tmp_path):
    res = invoke("--fluid", "gas", "--velocities", "0:100:10", "--t-end", 2, "--workers", 2, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "gas" / "sweep.json").read_text())
    assert rep["u_mf"] is None
    assert rep["u_mf_bracket"] == [100.0, None]
    assert "did not fluidize" in rep["verdict"]
    assert rep["stokes_terminal_velocity"] == pytest.approx(5888, rel=1e-3)
    assert rep["wen_yu_u_mf"] == pytest.approx(2.57, abs=0.01)
    assert rep["paper"] == {"simulation": 70.0, "experiment": 0.05}
    assert "gas: u_mf = none" in res.output
    for name in FIGURES:
        assert (tmp_path / "gas" / name).read_bytes()[:8] == PNG, name


def test_several_fluids_write_fluids_png(tmp_path):
    res = invoke("--velocities", "50,60", "--t-end", 3, "--workers", 2, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    assert (tmp_path / "fluids.png").read_bytes()[:8] == PNG
    assert "liquid lower" in res.output
    for fluid in ("liquid", "gas"):
        for name in FIGURES:
            assert (tmp_path / fluid / name).read_bytes()[:8] == PNG


def test_wen_yu_paper_particle():
    assert wen_yu_u_mf(0.01, 2000.0, 1000.0, 1.0016e-3) == pytest.approx(0.0600, abs=5e-4)
    assert wen_yu_u_mf(0.01, 2000.0, 1.1644, 1.85e-5) == pytest.approx(2.57, abs=0.01)


@pytest.mark.parametrize("text, expect", [
    ("0,10,20", (0.0, 10.0, 20.0)),
    ("0:100:10", tuple(10.0 * i for i in range(11))),
    ("0:1:0.1", tuple(round(0.1 * i, 12) for i in range(11))),
    ("0:25:10", (0.0, 10.0, 20.0)),
    ("20,0:10:10,10", (0.0, 10.0, 20.0)),
    ("5000:7000:500", (5000.0, 5500.0, 6000.0, 6500.0, 7000.0)),
    ("54.4", (54.4,)),
])
def test_parse_velocities(text, expect):
    assert parse_velocities(text) == expect


@pytest.mark.parametrize("text", ["", "a", "0:10", "0:10:0", "10:0:1", "0:10:-1", "1,,2", "nan", "0:1e9:1"])
def test_parse_velocities_rejects(text):
    with pytest.raises(ValueError):
        parse_velocities(text)


def test_bracket():
    pts = [{"fluid_velocity": v, "fluidized": f} for v, f in [(0, False), (10, False), (20, True), (30, None)]]
    assert bracket(pts) == (10, 20)
    assert bracket(pts[:2]) == (10, None)
    assert bracket(pts[2:]) == (None, 20)


@pytest.mark.parametrize("args, needle", [
    (["--velocities", "0:100"], "--velocities"),
    (["--velocities", "x"], "--velocities"),
    (["--fluid", "water"], "water"),
    (["--t-end", "-1"], "--t-end"),
    (["--set", "contact.stiffness=-1"], "stiffness"),
    (["--set", "nope"], "--set"),
    (["--workers", "0"], "--workers"),
    (["--engine", "verlet"], "--engine"),
    (["no/such/file.toml"], "no/such/file.toml"),
])
def test_bad_input_exits_2(tmp_path, args, needle):
    res = invoke(*args, "--out", tmp_path)
    assert res.exit_code == 2, res.output
    assert needle in res.output
    errors = [line for line in res.output.splitlines() if line.startswith("Error")]
    assert len(errors) == 1
