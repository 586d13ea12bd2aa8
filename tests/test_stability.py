"""Time scales and time-step limits (pymunkbed.stability), `pymunkbed check`, and
the same check inside `run`."""

import json
import math

import pytest
from click.testing import CliRunner

from pymunkbed import ScenarioError, build_scene, contact, load_scenario, run
from pymunkbed.cli import main
from pymunkbed.engines.spring_dashpot import step_matrix
from pymunkbed.runner import StabilityWarning
from pymunkbed.stability import auto_substeps, check, discrete_restitution, largest_safe_dt, max_speed, time_scales

M = 2000 * math.pi * 0.01**3 / 6  # kg, the paper's particle
E09_ZETA = -math.log(0.9) / math.sqrt(math.pi**2 + math.log(0.9) ** 2)


def paper(*overrides):
    return load_scenario(overrides=list(overrides))


def by_name(findings):
    return {f.name: f for f in findings}


# --- analytic time scales ---------------------------------------------------------


@pytest.mark.parametrize("fluid, tau", [("liquid", 11.09), ("gas", 600.6)])
def test_relaxation_time_is_m_over_6_pi_mu_r(fluid, tau):
    ts = time_scales(build_scene(paper(), fluid, 0.0), "pymunk", 1e-3)
    assert ts["relaxation_time"] == pytest.approx(tau, rel=1e-3)
    assert ts["dt_over_relaxation_time"] == pytest.approx(1e-3 / tau, rel=1e-3)


def test_contact_durations_match_contact_module():
    scene = build_scene(paper(), "liquid", 0.0)
    ts = time_scales(scene, "spring-dashpot", 1e-4, {"integrator": "euler"})
    k, g = scene.stiffness, scene.damping
    assert ts["contact_duration_pair"] == pytest.approx(contact.contact_duration(k, g, M / 2), rel=1e-9)
    assert ts["contact_duration_wall"] == pytest.approx(contact.contact_duration(k, g, M), rel=1e-9)
    assert ts["steps_per_contact"] == pytest.approx(ts["contact_duration_pair"] / 1e-4)


def test_max_speed_bounds():
    # Liquid at 1e5 m/s: a = (c v_f − net weight)/m ≈ 9000 m/s², so √(2 a H) ≈ 85 m/s ≪ v_∞.
    scene = build_scene(paper(), "liquid", 1e5)
    c = 6 * math.pi * 1.0016e-3 * 0.005
    a = (c * 1e5 - (2000 - 1000) * M / 2000 * 9.81) / M
    assert a == pytest.approx(9010, rel=1e-3)
    assert max_speed(scene) == pytest.approx(math.sqrt(2 * a * 0.4), rel=1e-9)
    # No fluid: free fall across the box, √(2 g H).
    assert max_speed(build_scene(paper(), "none", 0.0)) == pytest.approx(math.sqrt(2 * 9.81 * 0.4))
    # Zero gravity: the initial speed.
    assert max_speed(build_scene(load_scenario("pair"))) == pytest.approx(1.0)


# --- the discrete contact's restitution ---------------------------------------


@pytest.mark.parametrize(
    "k, dt, measured",
    [(100, 1e-3, 1.46), (1000, 1e-3, 3.52), (1000, 1e-4, 1.05), (10000, 1e-4, 1.46), (1000, 1e-5, 0.91)],
)
def test_explicit_euler_restitution_matches_measured_table(k, dt, measured):
    # PHYSICS.md's single floor bounce (m* = m, e set to 0.9).
    e = discrete_restitution(step_matrix(math.sqrt(k / M), E09_ZETA, dt, "euler"))
    assert e == pytest.approx(measured, rel=0.03)


def test_explicit_euler_growth_factor_and_limit_dt_to_zero():
    scene = build_scene(paper(), "none", 0.0)
    w = math.sqrt(scene.stiffness / M)
    zeta = contact.damping_ratio(scene.stiffness, scene.damping, M)
    growth = math.sqrt(1 - 2 * zeta * w * 1e-3 + (w * 1e-3) ** 2)  # |λ| per step
    assert growth > 1
    e_wall = scene.restitution_wall()
    assert discrete_restitution(step_matrix(w, zeta, 1e-3, "euler")) > 1
    assert discrete_restitution(step_matrix(w, zeta, 1e-8, "euler")) == pytest.approx(e_wall, rel=1e-4)
    for integ in ("semi-implicit-euler", "velocity-verlet"):
        assert discrete_restitution(step_matrix(w, zeta, 1e-8, integ)) == pytest.approx(e_wall, rel=1e-4)
        assert discrete_restitution(step_matrix(w, zeta, 1.0 / w, integ)) == pytest.approx(e_wall, abs=0.02)  # ω dt = 1
        assert discrete_restitution(step_matrix(w, zeta, 2.1 / w, integ)) == math.inf  # ω dt > 2


def test_explicit_euler_gains_energy_above_gamma_over_k():
    # |λ| > 1 exactly when ω dt > 2ζ, i.e. dt > γ/k, for pairs and walls alike.
    scene = build_scene(paper(), "none", 0.0)
    f = by_name(check(scene, "spring-dashpot", 1e-3, {"integrator": "euler"}))
    limit = scene.damping / scene.stiffness
    assert f["restitution_pair"].safe_dt == pytest.approx(limit, rel=0.02)
    assert f["restitution_wall"].safe_dt == pytest.approx(limit, rel=0.02)
    assert f["restitution_pair"].refuses and f["restitution_pair"].value > 1


# --- check() --------------------------------------------------------------------


def test_paper_scene_is_safe_on_both_engines():
    scene = build_scene(paper(), "liquid", 60.0)
    assert not any(f.refuses for f in check(scene, "pymunk", 1e-3))
    sd = check(scene, "spring-dashpot", scene.contact_duration() / 50, {"integrator": "semi-implicit-euler"})
    assert not any(f.refuses for f in sd)
    # pymunk: the contact duration is informative only (1.6 steps per contact at dt = 1e-3).
    f = by_name(check(scene, "pymunk", 1e-3))["steps_per_contact"]
    assert not f.binding and f.value == pytest.approx(1.608, rel=1e-3)


def test_fast_flow_displacement_binds_and_substeps_fix_it():
    scene = build_scene(paper(), "liquid", 1e5)
    f = by_name(check(scene, "pymunk", 1e-3))
    assert f["displacement_radius"].refuses
    assert f["displacement_radius"].value == pytest.approx(0.0849, rel=1e-2)
    assert largest_safe_dt(list(f.values())) == pytest.approx(5.89e-5, rel=1e-2)
    n = auto_substeps(scene, "pymunk", 1e-3)
    assert n == 17
    assert not any(x.refuses for x in check(scene, "pymunk", 1e-3 / n))


def test_explicit_drag_binds_only_for_euler():
    sc = paper("particles.diameter=1e-4", "particles.count=10", "box.width=1.5e-3", "box.height=4e-3")
    scene = build_scene(sc, "liquid", 0.0)
    assert scene.relaxation_time() == pytest.approx(1.109e-3, rel=1e-3)
    dt = 3e-3  # > 2 τ_p
    assert by_name(check(scene, "spring-dashpot", dt, {"integrator": "euler"}))["drag"].refuses
    for engine, opts in (
        ("pymunk", None),
        ("spring-dashpot", {"integrator": "semi-implicit-euler"}),
        ("spring-dashpot", {"integrator": "velocity-verlet"}),
    ):
        f = by_name(check(scene, engine, dt, opts))["drag"]
        assert not f.binding and f.ok


# --- run() refuses, substeps, unsafe ---------------------------------------------


def test_run_refuses_fast_flow_with_one_line_naming_dt():
    with pytest.raises(ScenarioError) as err:
        run(paper(), "liquid", 1e5, t_end=0.01)
    text = str(err.value)
    assert "\n" not in text
    assert "[run] dt: 0.001 s moves a particle up to 8.5 cm per step, more than its radius 5 mm" in text
    assert "largest safe dt 5.9e-05 s" in text and "--substeps auto" in text


def test_run_unsafe_warns_and_records_findings():
    with pytest.warns(StabilityWarning, match="largest safe dt"):
        res = run(paper(), "liquid", 1e5, t_end=0.005, unsafe=True)
    st = res.summary["stability"]
    assert st["unsafe"] and not st["ok"] and st["binding"] == "displacement_radius"
    assert res.summary["substeps"] == 1


def test_run_substeps_integer_and_auto():
    res = run(paper(), "liquid", 1e5, t_end=0.01, substeps=20)
    assert res.ok and res.summary["substeps"] == 20 and res.summary["engine_dt"] == pytest.approx(5e-5)
    assert res.summary["steps"] == 10 and res.summary["stability"]["ok"]
    with pytest.raises(ScenarioError, match="with 2 substeps"):
        run(paper(), "liquid", 1e5, t_end=0.01, substeps=2)
    with pytest.raises(ScenarioError, match="--substeps"):
        run(paper(), "liquid", 0.0, t_end=0.01, substeps=0)


# --- the CLI ----------------------------------------------------------------------


def test_check_cli_paper_scene_safe():
    res = CliRunner().invoke(main, ["check"])
    assert res.exit_code == 0, res.output
    out = res.output
    for text in (
        "contact duration",
        "drag relaxation time",
        "tau_p = m/6 pi mu R = 11.09 s",
        "displacement per step",
        "binding limit: displacement per step",
        "largest safe dt",
    ):
        assert text in out
    assert out.strip().endswith("safe")


def test_check_cli_refuses_with_the_run_message():
    res = CliRunner().invoke(main, ["check", "--velocity", "1e5"])
    assert res.exit_code == 2
    assert "REFUSED" in res.output
    err = [line for line in res.output.splitlines() if line.startswith("Error:")]
    assert len(err) == 1 and "largest safe dt 5.9e-05 s" in err[0]
    ok = CliRunner().invoke(main, ["check", "--velocity", "1e5", "--substeps", "auto"])
    assert ok.exit_code == 0 and "17 substeps" in ok.output


def test_check_cli_spring_dashpot_euler_at_paper_dt():
    res = CliRunner().invoke(main, ["check", "--engine", "spring-dashpot", "--integrator", "euler", "--dt", "1e-3"])
    assert res.exit_code == 2
    assert "effective e" in res.output and "--dt: 0.001 s" in res.output


def test_run_cli_refusal_exit_2_and_unsafe(tmp_path):
    res = CliRunner().invoke(main, ["run", "--velocity", "1e5", "--t-end", "0.01", "--out", str(tmp_path / "a")])
    assert res.exit_code == 2
    assert res.output.count("\n") == 1 and res.output.startswith("Error:") and "[run] dt" in res.output
    assert not (tmp_path / "a" / "summary.json").exists()
    out = tmp_path / "b"
    res = CliRunner().invoke(
        main, ["run", "--velocity", "1e5", "--t-end", "0.01", "--substeps", "auto", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["substeps"] == 17 and summary["stability"]["ok"]
    names = {f["name"] for f in summary["stability"]["findings"]}
    assert {"steps_per_contact", "drag", "displacement_radius", "displacement_wall"} <= names
    res = CliRunner().invoke(
        main, ["run", "--velocity", "1e5", "--t-end", "0.005", "--unsafe", "--out", str(tmp_path / "c")]
    )
    assert "Warning: unsafe run" in res.output
    # Unsafe but not lost: Stokes τ_p = ρ_p d²/(18 μ) = 11 s, so in 5 ms the bed gains about
    # U t/τ_p = 45 m/s and rises about U t²/(2 τ_p) ≈ 0.1 m: its top (0.06 m) stays under the
    # roof (0.4 m), every particle stays in the box and the run ends ok, exit 0 (1 is a failed run).
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "c" / "summary.json").read_text())["status"] == "ok"
    bad = CliRunner().invoke(main, ["run", "--substeps", "x", "--out", str(tmp_path / "d")])
    assert bad.exit_code == 2
