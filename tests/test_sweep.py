"""`pymunkbed sweep`: brackets, refinement, caching, gas, figures, the
pressure-drop u_mf, sub-m/s ranges, --substeps/--unsafe, bad input."""

import csv
import json
import math
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario
from pymunkbed import sweep as sweep_module
from pymunkbed.cli import main
from pymunkbed.drag import wen_yu_u_mf
from pymunkbed.sweep import bracket, ergun_fit, parse_velocities, point_key, pressure_fit, pressure_u_mf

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


def test_liquid_pressure_u_mf_is_stokes_terminal_velocity(liquid):
    """Under Stokes drag ΔP = N·6πμR·U/(w·t) for a resting bed, which meets the bed
    weight over area exactly at v_t: the lab's u_mf from ΔP is v_t."""
    out, output = liquid
    rep = json.loads((out / "liquid" / "sweep.json").read_text())
    v_t = stokes_v_t(load_scenario(), "liquid")
    assert abs(rep["u_mf_pressure"] - v_t) / v_t < 0.005
    assert rep["pressure_plateau_measured"] is None  # no point leaves the Stokes line
    assert rep["pressure_fit"]["plateau"] == pytest.approx(rep["bed_weight_pressure"])
    assert rep["pressure_fit"]["rising_points"] == 4  # 10–40 m/s
    assert f"from dP: u_mf = {rep['u_mf_pressure']:.4g} m/s" in output


def test_csv_has_one_row_per_velocity(liquid):
    out, _ = liquid
    rows = list(csv.DictReader((out / "liquid" / "sweep.csv").open()))
    assert [float(r["fluid_velocity"]) for r in rows] == [10.0 * i for i in range(11)]
    assert {"fluid_velocity", "mean_height", "max_height", "pressure_drop", "fluidized", "wall_time_s"} <= rows[
        0
    ].keys()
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
    res = invoke(
        "--fluid",
        "liquid",
        "--velocities",
        "50,60",
        "--t-end",
        3,
        "--workers",
        2,
        "--out",
        out,
        "--set",
        "contact.stiffness=3000",
        "--overwrite",  # another sweep's folder: refused without it
    )
    assert res.exit_code == 0, res.output
    assert "(2 run, 0 reused)" in res.output
    rows = list(csv.DictReader((out / "liquid" / "sweep.csv").open()))
    assert [float(r["fluid_velocity"]) for r in rows] == [50.0, 60.0]

    res = invoke(
        "--fluid", "liquid", "--velocities", "50", "--t-end", 3, "--workers", 1, "--out", out, "--force", "--overwrite"
    )
    assert "liquid: 1 point (1 run, 0 reused)" in res.output, res.output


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
    assert base == point_key(sc, "liquid", 50.0, 3.0, 1e-3, "pymunk", 1, False)
    assert base != point_key(sc, "liquid", 50.0, 3.0, 1e-3, "pymunk", 2)
    assert base != point_key(sc, "liquid", 50.0, 3.0, 1e-3, "pymunk", unsafe=True)


@pytest.mark.parametrize(
    "engine, own, other",
    [
        ("pymunk", "pymunk.iterations=20", "spring_dashpot.steps_per_contact=20"),
        ("spring-dashpot", "spring_dashpot.steps_per_contact=20", "pymunk.iterations=20"),
    ],
)
def test_point_key_hashes_only_the_running_engines_section(engine, own, other):
    """Editing another engine's section keeps the cached points; editing this one's does not."""
    sc = load_scenario()
    base = point_key(sc, "liquid", 50.0, 3.0, 1e-3, engine)
    assert base == point_key(sc.with_overrides(other), "liquid", 50.0, 3.0, 1e-3, engine)
    assert base != point_key(sc.with_overrides(own), "liquid", 50.0, 3.0, 1e-3, engine)


def test_refine_lands_on_stokes_terminal_velocity(tmp_path):
    # 8 s is enough: 0.1 % above v_t the plug still rises (v_f − v_t)(t − τ(1 − e^(−t/τ))) ≈ 12 d
    # (τ = 11.09 s), far past the lift criterion, and 0.1 % below it does not rise at all.
    v_t = stokes_v_t(load_scenario(), "liquid")
    res = invoke(
        "--fluid", "liquid", "--velocities", "50,60", "--t-end", 8, "--workers", 2, "--out", tmp_path, "--refine"
    )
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
    assert rep["u_mf_pressure"] is None  # ΔP stays far below the bed weight
    assert "from dP: u_mf = none" in res.output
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
    assert sweep_module.wen_yu_u_mf is wen_yu_u_mf  # one implementation, in drag.py


# --- the pressure-drop u_mf on synthetic curves ------------------------------------

A, B, W = 100.0, 2000.0, 500.0  # Pa·s/m, Pa·s²/m², Pa
U_MF = (-A + math.sqrt(A * A + 4 * B * W)) / (2 * B)  # a·U + b·U² = W: 0.47562 m/s


def ergun_curve(u, plateau=W):
    return np.minimum(A * u + B * u * u, plateau)


def test_pressure_u_mf_on_an_ergun_curve():
    u = np.arange(1, 21) * 0.05
    fit = pressure_fit(u, ergun_curve(u), W)
    assert fit.a == pytest.approx(A, rel=1e-9) and fit.b == pytest.approx(B, rel=1e-9)
    assert fit.u_mf == pytest.approx(U_MF, rel=1e-9)
    assert fit.plateau_measured == pytest.approx(W)
    assert fit.rising == 8  # ΔP < 0.8 W below U = 0.4 m/s
    assert pressure_u_mf(u, ergun_curve(u), W) == fit.u_mf


def test_pressure_u_mf_uses_the_measured_plateau():
    """A plateau measured 4 % below the bed weight moves u_mf to where the rise meets it."""
    u = np.arange(1, 21) * 0.05
    measured = 0.96 * W
    fit = pressure_fit(u, ergun_curve(u, measured), W)
    assert fit.plateau_measured == pytest.approx(measured)
    assert fit.u_mf == pytest.approx((-A + math.sqrt(A * A + 4 * B * measured)) / (2 * B), rel=1e-9)


def test_pressure_u_mf_points_on_the_rise_are_not_plateau():
    """A rising point inside the ±10 % band (ΔP = 0.92 W) is on the fit, not the plateau."""
    u = np.array([0.1, 0.2, 0.3, 0.4, 0.4525, 0.6, 0.8])
    fit = pressure_fit(u, ergun_curve(u), W)
    assert fit.plateau_points == 2
    assert fit.u_mf == pytest.approx(U_MF, rel=1e-9)


def test_pressure_u_mf_line_fallback_and_stokes_line():
    # Two fixed-bed points: a line through the origin.
    assert ergun_fit([0.1, 0.2], [10.0, 20.0]) == (pytest.approx(100.0), 0.0)
    # A straight line (Stokes) with no plateau point: the bed weight is the plateau.
    u = np.arange(0, 11) * 10.0
    fit = pressure_fit(u, 0.4 * u, 20.0)
    assert fit.plateau_measured is None and fit.b == pytest.approx(0.0, abs=1e-12)
    assert fit.u_mf == pytest.approx(50.0, rel=1e-9)


def test_pressure_u_mf_none_when_the_plateau_is_not_reached():
    u = np.arange(1, 8) * 0.05  # up to 0.35 m/s: ΔP ≤ 0.55 W
    assert pressure_u_mf(u, ergun_curve(u), W) is None
    assert pressure_u_mf([], [], W) is None
    assert pressure_u_mf([0.0, 0.5], [0.0, W], W) is None  # no fixed-bed point to fit
    assert "reaches" in pressure_fit(u, ergun_curve(u), W).why
    assert "fixed-bed" in pressure_fit([0.0, 0.5], [0.0, W], W).why


def test_ergun_fit_keeps_coefficients_non_negative():
    u = np.array([0.1, 0.2, 0.3, 0.4])
    a, b = ergun_fit(u, 50 * u - 20 * u * u)  # a concave curve: b would be negative
    assert a > 0 and b == 0.0
    a, b = ergun_fit(u, 3000 * u * u - 10 * u)  # a would be negative
    assert a == 0.0 and b > 0


def test_sub_m_s_sweep_with_bed_drag(tmp_path):
    """A real fluidization curve (gidaspow): a sub-m/s range keeps every velocity
    distinct, and ΔP rises to the bed-weight plateau, where u_mf from ΔP lies."""
    res = invoke(
        "--fluid",
        "liquid",
        "--velocities",
        "0.02:0.14:0.02",
        "--t-end",
        4,
        "--workers",
        2,
        "--set",
        "flow.drag=gidaspow",
        "--out",
        tmp_path,
    )
    assert res.exit_code == 0, res.output
    expect = [0.02, 0.04, 0.06, 0.08, 0.1, 0.12, 0.14]
    rows = list(csv.DictReader((tmp_path / "liquid" / "sweep.csv").open()))
    assert [r["fluid_velocity"] for r in rows] == [f"{v:g}" for v in expect]
    folders = sorted(p.name.split("_")[0] for p in (tmp_path / "liquid" / "points").iterdir())
    assert folders == sorted(f"v{v:g}" for v in expect)
    rep = json.loads((tmp_path / "liquid" / "sweep.json").read_text())
    assert 0.03 < rep["u_mf_pressure"] < 0.12
    assert rep["pressure_plateau_measured"] == pytest.approx(rep["bed_weight_pressure"], rel=0.1)
    assert rep["pressure_fit"]["b"] > 0
    assert (tmp_path / "liquid" / "pressure_drop.png").read_bytes()[:8] == PNG


# --- --substeps and --unsafe ---------------------------------------------------------

# One thread: explicit Euler's parallel kernel is compiled only by the slow thread tests.
EULER = (
    "--engine",
    "spring-dashpot",
    "--dt",
    "1e-3",
    "--set",
    "spring_dashpot.integrator=euler",
    "--set",
    "spring_dashpot.threads=1",
)


def test_refused_settings_stop_the_sweep_before_any_point(tmp_path):
    res = invoke("--fluid", "liquid", "--velocities", "50,60", "--t-end", 0.05, *EULER, "--out", tmp_path)
    assert res.exit_code == 2, res.output
    assert [line for line in res.output.splitlines() if line.startswith("Error")] == [res.output.strip()]
    assert "largest safe dt" in res.output
    assert not (tmp_path / "liquid").exists()  # refused in the parent, before any point


def test_substeps_and_unsafe_reach_the_runs_and_the_keys(tmp_path):
    res = invoke(
        "--fluid", "liquid", "--velocities", "60", "--t-end", 0.05, *EULER, "--substeps", "auto", "--out", tmp_path
    )
    assert res.exit_code == 0, res.output
    point = json.loads(next((tmp_path / "liquid" / "points").glob("*/point.json")).read_text())
    assert point["substeps"] > 1
    assert json.loads((tmp_path / "liquid" / "sweep.json").read_text())["settings"]["substeps"] == "auto"

    # The same N given explicitly is the same point; --unsafe is another.
    res = invoke(
        "--fluid",
        "liquid",
        "--velocities",
        "60",
        "--t-end",
        0.05,
        *EULER,
        "--substeps",
        point["substeps"],
        "--out",
        tmp_path,
        "--overwrite",  # another sweep's settings (substeps N, not "auto"), the same points
    )
    assert "(0 run, 1 reused)" in res.output, res.output
    res = invoke(
        "--fluid", "liquid", "--velocities", "60", "--t-end", 0.05, *EULER, "--unsafe", "--out", tmp_path, "--overwrite"
    )
    assert res.exit_code == 0, res.output
    assert "(1 run, 0 reused)" in res.output
    assert "Warning: unsafe sweep" in res.output
    unsafe = [json.loads(p.read_text()) for p in (tmp_path / "liquid" / "points").glob("*/point.json")]
    assert sorted(p["substeps"] for p in unsafe) == [1, point["substeps"]]


def test_bad_substeps_exits_2(tmp_path):
    res = invoke("--substeps", "0", "--out", tmp_path)
    assert res.exit_code == 2 and "--substeps" in res.output


@pytest.mark.parametrize(
    "text, expect",
    [
        ("0,10,20", (0.0, 10.0, 20.0)),
        ("0:100:10", tuple(10.0 * i for i in range(11))),
        ("0:1:0.1", tuple(round(0.1 * i, 12) for i in range(11))),
        ("0:25:10", (0.0, 10.0, 20.0)),
        ("20,0:10:10,10", (0.0, 10.0, 20.0)),
        ("5000:7000:500", (5000.0, 5500.0, 6000.0, 6500.0, 7000.0)),
        ("54.4", (54.4,)),
        ("0.01:0.1:0.01", tuple(round(0.01 * i, 12) for i in range(1, 11))),
        ("0:1e-5:1e-6", tuple(float(f"{i}e-6") for i in range(11))),
        ("1e-7:3e-7:1e-7", (1e-7, 2e-7, 3e-7)),
    ],
)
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


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--velocities", "0:100"], "--velocities"),
        (["--velocities", "x"], "--velocities"),
        (["--fluid", "water"], "water"),
        (["--t-end", "-1"], "--t-end"),
        (["--set", "contact.stiffness=-1"], "stiffness"),
        (["--set", "nope"], "--set"),
        (["--workers", "0"], "--workers"),
        (["--engine", "verlet"], "--engine"),
        (["no/such/file.toml"], "no/such/file.toml"),
    ],
)
def test_bad_input_exits_2(tmp_path, args, needle):
    res = invoke(*args, "--out", tmp_path)
    assert res.exit_code == 2, res.output
    assert needle in res.output
    errors = [line for line in res.output.splitlines() if line.startswith("Error")]
    assert len(errors) == 1


def test_scheduler_without_distributed_is_one_line_exit_2(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    res = invoke(
        "--fluid",
        "liquid",
        "--velocities",
        "50",
        "--t-end",
        1,
        "--scheduler",
        "tcp://127.0.0.1:8786",
        "--out",
        tmp_path,
    )
    assert res.exit_code == 2, res.output
    assert res.output.strip().splitlines() == [res.output.strip()]
    assert "pip install 'pymunkbed[dask]'" in res.output


def test_a_failed_point_is_named_and_fails_the_sweep(tmp_path):
    # 1e5 m/s tunnels through the roof (forced with --unsafe): that point is reported,
    # left out of the verdict, and the sweep exits 1 after writing everything.
    res = CliRunner().invoke(
        main,
        [
            "sweep",
            "--fluid",
            "liquid",
            "--velocities",
            "40,100000",
            "--t-end",
            "0.1",
            "--unsafe",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 1, res.output
    assert "FAILED point: liquid v_f=100000 m/s" in res.output and "left the box" in res.output
    rep = json.loads((tmp_path / "liquid" / "sweep.json").read_text())
    assert [f["fluid_velocity"] for f in rep["failed_points"]] == [100000.0]
    assert "left the box" in rep["failed_points"][0]["reason"]
    assert "in 40–40 m/s" in rep["verdict"] and "1 point(s) failed" in rep["verdict"]


def test_sweep_points_share_the_cores_through_the_engines_threads_option(tmp_path):
    # Two points on two workers: each point's spring-dashpot gets cores // 2 threads, and a
    # lone point would get every core; pymunk has no threads option and gets none.
    import json
    import os

    from pymunkbed.sweep.pools import _LocalPool
    from pymunkbed.sweep.run import _spare_threads

    cores = os.cpu_count() or 1
    pool = object.__new__(_LocalPool)
    sc = load_scenario()
    assert _spare_threads("spring-dashpot", pool, 1, sc) == (("threads", cores),)
    assert _spare_threads("spring-dashpot", pool, 2 * cores, sc) == (("threads", 1),)
    assert _spare_threads("pymunk", pool, 1, sc) == ()
    # A count the scenario sets itself is its own: the sweep leaves it.
    assert _spare_threads("spring-dashpot", pool, 1, load_scenario(overrides=["spring_dashpot.threads=1"])) == ()
    res = sweep_module.sweep(
        load_scenario(),
        ["liquid"],
        [0.0, 10.0],
        t_end=0.002,
        engine="spring-dashpot",
        workers=2,
        out=tmp_path,
        figures=False,
    )["liquid"]
    for p in res.points:
        summary = json.loads((tmp_path / "liquid" / "points" / p["folder"] / "summary.json").read_text())
        assert summary["engine_info"]["threads"] == max(1, cores // 2)


def test_the_paper_comparison_names_the_fluid_whose_pressure_u_mf_is_missing():
    from types import SimpleNamespace

    from pymunkbed.sweep import comparison_text

    def res(u):
        return SimpleNamespace(report={"u_mf_pressure": u}, scenario=SimpleNamespace(drag="gidaspow"), points=[])

    assert "not reached for the gas" in comparison_text({"liquid": res(0.1929), "gas": res(None)})
    assert "not reached for either fluid" in comparison_text({"liquid": res(None), "gas": res(None)})
    assert comparison_text({"liquid": res(0.19), "gas": res(1.2)}).endswith("as the paper concludes")
