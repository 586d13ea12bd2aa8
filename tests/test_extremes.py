"""Stable at the extremes: for each case, no NaN and no particle leaves
the box, or else a clear refusal naming the parameter."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import ScenarioError, load_scenario, run
from pymunkbed.cli import main

# spring-dashpot is a core engine (numba is a core dependency): a broken import fails here,
# it is not skipped.
from pymunkbed.engines.spring_dashpot import SpringDashpotEngine  # noqa: F401
from pymunkbed.packing import lattice_capacity
from pymunkbed.runner import StabilityWarning
from pymunkbed.stability import check

ENGINES = ["pymunk", "spring-dashpot"]

TINY = ["particles.diameter=1e-4", "particles.count=20", "box.width=1.5e-3", "box.height=4e-3", "box.thickness=1.5e-3"]


def assert_stable(res):
    """No NaN anywhere, every particle in the box, the whole run done."""
    s, scene = res.summary, res.scene
    assert res.ok, s["reason"]
    assert np.isfinite(res.positions).all() and np.isfinite(res.velocities).all()
    x, y = res.positions.T
    assert ((x >= 0) & (x <= scene.width) & (y >= 0) & (y <= scene.height)).all()
    assert (res.timeseries["n_in_box"] == scene.n).all()
    assert s["t_reached"] == pytest.approx(s["t_end"], abs=s["dt"])


# --- tiny particles: τ_p ≈ dt, exact drag keeps any dt stable -------------------


@pytest.mark.parametrize("v_f", [0.0, 0.01])  # below and above v_t = 5.4 mm/s
def test_tiny_particles_pymunk_any_dt(v_f):
    sc = load_scenario(overrides=TINY)
    res = run(sc, "liquid", v_f, t_end=0.3, dt=3e-3, snapshot=False)  # dt = 2.7 τ_p
    assert res.summary["relaxation_time"] == pytest.approx(1.109e-3, rel=1e-3)
    assert_stable(res)
    if v_f > 0:  # lifted: the bed goes up at v_f − v_t
        assert res.summary["mean_height"] > res.scene.positions[:, 1].mean()


def test_tiny_particles_spring_dashpot_exact_drag():
    # A soft contact scaled to the particle (k = 0.01 N/m passes the stiffness check) at auto dt.
    sc = load_scenario(overrides=TINY + ["contact.stiffness=0.01"])
    assert_stable(run(sc, "liquid", 0.01, t_end=0.05, engine="spring-dashpot", snapshot=False))
    # One free particle at dt = 2.7 τ_p: exact drag relaxes to v_∞ = v_f − v_t without overshoot.
    one = load_scenario(
        overrides=TINY[:1]
        + TINY[2:]
        + [
            "particles.count=1",
            'particles.packing="explicit"',
            "particles.positions=[[7.5e-4, 2e-3]]",
            "contact.stiffness=0.01",
        ]
    )
    with pytest.warns(StabilityWarning, match="steps per contact"):  # only the (absent) contacts are unsafe
        res = run(
            one,
            "liquid",
            0.01,
            t_end=0.03,
            dt=3e-3,
            engine="spring-dashpot",
            unsafe=True,
            integrator="semi-implicit-euler",
            snapshot=False,
        )
    assert_stable(res)
    v_t = res.scene.terminal_velocity()
    assert res.velocities[0, 1] == pytest.approx(0.01 - v_t, rel=1e-3)
    # The paper's explicit Euler is refused there, naming the drag.
    f = {x.name: x for x in check(res.scene, "spring-dashpot", 3e-3, {"integrator": "euler"})}
    assert f["drag"].refuses and f["drag"].safe_dt == pytest.approx(1.109e-3, rel=1e-3)


# --- fast flow ----------------------------------------------------------------------


def test_fast_flow_refused_then_pinned_at_roof_with_substeps(tmp_path):
    res = CliRunner().invoke(main, ["run", "--velocity", "1e5", "--t-end", "0.05", "--out", str(tmp_path / "a")])
    assert res.exit_code == 2 and "largest safe dt 5.9e-05 s" in res.output
    out = tmp_path / "b"
    res = CliRunner().invoke(
        main, ["run", "--velocity", "1e5", "--t-end", "0.05", "--substeps", "auto", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["n_in_box"] == 90 and s["substeps"] == 17
    assert s["max_height"] > 0.4 - 0.006  # the top row touches the roof
    assert s["mean_height"] > 0.35


def test_fast_flow_spring_dashpot_refused_as_too_soft():
    with pytest.raises(ScenarioError, match=r"\[contact\] stiffness: 2000 N/m is too soft.*smallest safe stiffness"):
        run(load_scenario(), "liquid", 1e5, t_end=0.01, engine="spring-dashpot")


# --- restitution near 0 and near 1 -------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("e", [0.01, 0.999])
def test_restitution_extremes(engine, e):
    sc = load_scenario(overrides=[f"contact.restitution={e}"])
    res = run(sc, "none", 0.0, t_end=0.3, engine=engine, snapshot=False)
    assert_stable(res)
    assert res.summary["restitution_pair"] == pytest.approx(e, rel=1e-9)


# --- stiffness --------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_very_stiff(engine):
    sc = load_scenario(overrides=["contact.stiffness=1e6"])
    res = run(sc, "liquid", 0.0, t_end=0.02, engine=engine, snapshot=False)
    assert_stable(res)
    if engine == "spring-dashpot":
        t_c, t_end = res.scene.contact_duration(), res.summary["t_end"]
        assert res.summary["dt"] == pytest.approx(t_end / math.ceil(t_end / (t_c / 50)))  # ≤ t_c/50, lands on t_end
        assert res.summary["dt"] < 2e-6
    else:
        assert res.summary["dt"] == 1e-3  # impulse contacts: the stiffness sets only e


def test_very_soft_refused_naming_stiffness(tmp_path):
    res = CliRunner().invoke(
        main,
        ["run", "--engine", "spring-dashpot", "--set", "contact.stiffness=1", "--t-end", "0.1", "--out", str(tmp_path)],
    )
    assert res.exit_code == 2
    line = res.output.strip()
    assert "\n" not in line
    assert "[contact] stiffness: 1 N/m is too soft" in line and "smallest safe stiffness" in line


def test_very_soft_pymunk_unaffected():
    sc = load_scenario(overrides=["contact.stiffness=1"])
    assert_stable(run(sc, "liquid", 0.0, t_end=0.2, snapshot=False))


# --- packing -----------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_single_particle(engine):
    sc = load_scenario(overrides=["particles.count=1"])
    assert_stable(run(sc, "liquid", 0.0, t_end=0.2, engine=engine, snapshot=False))


@pytest.mark.parametrize("engine", ENGINES)
def test_box_packed_to_the_densest_lattice(engine):
    n = lattice_capacity(0.15, 0.4, 0.01)
    sc = load_scenario(overrides=[f"particles.count={n}"])
    res = run(sc, "liquid", 0.0, t_end=0.05, engine=engine, snapshot=False)
    assert res.scene.n == n
    assert_stable(res)


# --- fluid -------------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_no_fluid(engine, tmp_path):
    args = ["run", "--fluid", "none", "--t-end", "0.2", "--engine", engine, "--out", str(tmp_path)]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["fluid"] == "none" and s["relaxation_time"] is None and s["n_in_box"] == 90


MERCURY = ["--set", "fluids.mercury.density=13500", "--set", "fluids.mercury.viscosity=1.5e-3", "--fluid", "mercury"]


@pytest.mark.parametrize("engine", ENGINES)
def test_denser_fluid_floats_to_roof(engine, tmp_path):
    extra = ["--set", "contact.stiffness=1e4"] if engine == "spring-dashpot" else []  # 2000 N/m is too soft
    args = [
        "run",
        *MERCURY,
        *extra,
        "--velocity",
        "0",
        "--t-end",
        "0.4",
        "--engine",
        engine,
        "--substeps",
        "auto",
        "--out",
        str(tmp_path),
    ]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "ok" and s["n_in_box"] == 90
    assert s["max_height"] > 0.4 - 0.006 and s["mean_height"] > 0.3
    assert math.isfinite(s["max_overlap"])
