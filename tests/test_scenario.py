"""Scenario files: every bad input gets its one-line error, exit status 2."""

import math

import pytest
from click.testing import CliRunner

from pymunkbed import ScenarioError, load_scenario
from pymunkbed.cli import main
from pymunkbed.scenario import default_scenario_path, parse_value

PAPER = default_scenario_path().read_text()


def test_paper_scenario_is_table_1():
    sc = load_scenario()
    assert (sc.box.height, sc.box.width, sc.box.thickness) == (0.4, 0.15, 0.15)
    assert (sc.particles.count, sc.particles.diameter, sc.particles.density) == (90, 0.01, 2000.0)
    assert sc.fluids["liquid"].density == 1000.0 and sc.fluids["liquid"].viscosity == 1.0016e-3
    assert sc.fluids["gas"].density == 1.1644 and sc.fluids["gas"].viscosity == 1.85e-5
    assert sc.velocities == tuple(float(v) for v in range(0, 101, 10))
    assert (sc.dt, sc.t_end) == (1e-3, 100.0)


def test_top_level_paper_toml_is_the_embedded_default(scenario_dir):
    # The package ships scenarios/ itself (package-dir mapping), so the two are one file.
    assert (scenario_dir / "paper.toml").read_text() == PAPER


def test_set_overrides_and_bare_words():
    sc = load_scenario(
        overrides=[
            "particles.count=1",
            "particles.packing=random",
            "fluids.oil.density=900",
            "fluids.oil.viscosity=0.1",
            "flow.velocities=[1, 2.5]",
        ]
    )
    assert sc.particles.count == 1 and sc.particles.packing == "random"
    assert sc.fluids["oil"].viscosity == 0.1 and sc.velocities == (1.0, 2.5)
    assert parse_value("random") == "random" and parse_value("1e-3") == 1e-3


def test_resting_gas_bed_overlap_estimate_behind_default_stiffness():
    # The file's reasoning: a floor contact carrying ~7 apparent weights of the gas bed
    # must compress less than 1 % of d.
    sc = load_scenario()
    d, rho_p, gas = sc.particles.diameter, sc.particles.density, sc.fluids["gas"]
    weight = (rho_p - gas.density) * math.pi * d**3 / 6 * sc.gravity
    assert 7 * weight / sc.contact.stiffness <= 0.01 * d


BAD = [
    ("unknown key", ("[box]", "[box]\ncolour = 1"), "[box] unknown key 'colour'"),
    ("unknown section", ("[box]", "[lights]\non = true\n[box]"), "unknown section [lights]"),
    ("missing key", ("height = 0.4      # m\n", ""), "[box] height: missing"),
    ("wrong type", ("count = 90", 'count = "ninety"'), "[particles] count: must be an integer"),
    ("non-positive size", ("diameter = 0.01", "diameter = -0.01"), "[particles] diameter: must be positive"),
    ("non-positive density", ("density = 2000.0", "density = 0.0"), "[particles] density: must be positive"),
    ("non-positive viscosity", ("viscosity = 1.85e-5", "viscosity = 0"), "[fluids.gas] viscosity: must be positive"),
    ("non-positive dt", ("dt = 1e-3 ", "dt = -1e-3 "), "[run] dt: must be positive"),
    ("dt >= t_end", ("t_end = 100.0", "t_end = 0.0005"), "[run] dt: must be less than t_end"),
    ("too many particles", ("count = 90", "count = 5000"), "[particles] count: 5000 particles do not fit"),
    (
        "both damping and restitution",
        ("restitution = 0.9", "restitution = 0.9\ndamping = 0.1"),
        "exactly one of damping or restitution",
    ),
    ("bad default fluid", ('fluid = "liquid"', 'fluid = "honey"'), "[flow] fluid: 'honey'"),
]


@pytest.mark.parametrize("label,edit,message", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_one_line_exit_2(tmp_path, label, edit, message):
    path = tmp_path / "bad.toml"
    old, new = edit
    assert old in PAPER
    path.write_text(PAPER.replace(old, new, 1))
    with pytest.raises(ScenarioError, match="bad.toml"):
        load_scenario(path)
    res = CliRunner().invoke(main, ["run", str(path), "--t-end", "0.01", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output
    assert "bad.toml" in lines[0] and message in lines[0]


def test_not_toml(tmp_path):
    path = tmp_path / "x.toml"
    path.write_text("this is = = not toml")
    res = CliRunner().invoke(main, ["run", str(path)])
    assert res.exit_code == 2 and "x.toml: not valid TOML" in res.output


@pytest.mark.parametrize(
    "expr,message",
    [
        ("particles.count", "expected section.key=value"),
        ("particles.colour=1", "unknown key particles.colour"),
        ("particles.count=[1,", "cannot read value"),
        ("particles.count=0", "[particles] count: must be positive"),
    ],
)
def test_bad_set_expression(tmp_path, expr, message):
    res = CliRunner().invoke(main, ["run", "--set", expr, "--out", str(tmp_path)])
    assert res.exit_code == 2 and message in res.output and len(res.output.strip().splitlines()) == 1


def test_unknown_fluid_name(tmp_path):
    res = CliRunner().invoke(main, ["run", "--fluid", "honey", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "fluid 'honey' is not defined" in res.output and "paper.toml" in res.output


def test_explicit_positions_checked(tmp_path):
    with pytest.raises(ScenarioError, match=r"\[particles\] positions: particles 0 and 1 overlap"):
        load_scenario("pair", ["particles.positions=[[0.05, 0.2], [0.055, 0.2]]"])
    with pytest.raises(ScenarioError, match="not inside the box"):
        load_scenario("drop", ["particles.positions=[[0.075, 0.9]]"])


@pytest.mark.parametrize(
    "args,message",
    [
        (["run", "--velocity", "nan"], "--velocity"),
        (["run", "--t-end", "inf"], "--t-end"),
        (["run", "--t-end", "-1"], "--t-end"),
        (["run", "--seed", "-1"], "--seed"),
        (["check", "--dt", "-1"], "--dt"),
        (["sweep", "--workers", "0"], "--workers"),
        (["bench", "--seconds", "nan"], "--seconds"),
        (["bench", "--n", "100000000000"], "--n"),
        (["tradeoff", "--tolerance", "nan"], "--tolerance"),
        (["animate", "--t-end", "inf"], "--t-end"),
        (["run", "/"], "/: is a folder, not a scenario file"),
        (["run", "--t-end", "0.05", "--out", "/proc/pymunkbed-cannot-write"], "cannot write"),
    ],
)
def test_bad_options_one_line_exit_2(args, message):
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2, res.output
    assert message in res.output and len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output


def test_undecodable_and_bom_files(tmp_path):
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00bin")
    res = CliRunner().invoke(main, ["check", str(binary)])
    assert res.exit_code == 2 and "binary.toml: not a text (UTF-8) file" in res.output
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + (default_scenario_path().parent / "pair.toml").read_bytes())
    assert load_scenario(bom).particles.count == 2


def test_tiny_particles_do_not_hang_the_lattice():
    # A 1e-9 m particle in the paper's box: 1.5e8 sites a row; only the 90 needed are built.
    from pymunkbed.scenario import ScenarioWarning

    with pytest.warns(ScenarioWarning, match=r"\[particles\] diameter: 1e-09 m is outside its physical range"):
        sc = load_scenario(overrides=["particles.diameter=1e-9"])
    from pymunkbed import build_scene

    assert build_scene(sc).positions.shape == (90, 2)


def test_set_damping_replaces_the_files_restitution_and_back():
    from pymunkbed import build_scene, load_scenario

    sc = load_scenario(overrides=["contact.damping=0.05"])  # paper.toml gives restitution
    assert sc.contact.damping == 0.05 and sc.contact.restitution is None
    back = sc.with_overrides("contact.restitution=0.8")
    assert back.contact.restitution == 0.8 and back.contact.damping is None
    assert build_scene(back, "liquid", 0.0).restitution_pair() == pytest.approx(0.8, rel=1e-9)


def test_set_species_on_a_one_species_scenario_says_what_to_set():
    from pymunkbed import ScenarioError, load_scenario

    with pytest.raises(ScenarioError, match=r"no \[\[species\]\].*set particles\.count instead"):
        load_scenario(overrides=["species.x.count=5"])
