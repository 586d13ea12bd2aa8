"""Beds of several species: the scenario schema, size draws, packing,
the unequal-pair contact rule and the outputs. Physics on the engines is in
test_species_physics.py."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import ScenarioError, build_scene, contact, load_scenario, run
from pymunkbed.cli import main
from pymunkbed.scene import packed_bed_mean_height, packed_mean_height
from pymunkbed.species import clip_range, draw

MIXTURE = load_scenario("mixture")


def test_particles_is_the_one_species_shorthand():
    sc = load_scenario()
    (only,) = sc.particles.species
    assert (only.count, only.diameter, only.density) == (90, 0.01, 2000.0)
    scene = build_scene(sc)
    assert scene.species is None and scene.species_names == ("particles",) and scene.friction == 0
    # friction = 0 is today's contact: said or not, the digest (and every cache keyed by it) is the same
    assert sc.digest() == load_scenario(overrides=["contact.friction=0.0"]).digest()
    assert sc.digest() != load_scenario(overrides=["contact.friction=0.3"]).digest()


def test_species_tables_build_the_bed():
    sc = MIXTURE
    assert [s.name for s in sc.particles.species] == ["small", "large"]
    assert sc.particles.count == 100 and sc.particles.diameter == 0.02 and sc.particles.mixed
    scene = build_scene(sc, "liquid")
    assert list(np.bincount(scene.species)) == [80, 20]
    assert set(2 * scene.radius[scene.species == 0]) == {0.01} and set(2 * scene.radius[scene.species == 1]) == {0.02}
    assert np.allclose(scene.mass, 2000.0 * math.pi * (2 * scene.radius) ** 3 / 6)
    assert np.allclose(scene.density, 2000.0) and np.allclose(
        scene.moment_of_inertia, 0.4 * scene.mass * scene.radius**2
    )
    v_t = scene.species_terminal_velocities()
    assert v_t["large"] / v_t["small"] == pytest.approx(4.0)  # ∝ d²


def test_set_overrides_a_species_key():
    sc = MIXTURE.with_overrides("species.large.count=10", "species.small.density=2500")
    assert [s.count for s in sc.particles.species] == [80, 10] and sc.particles.species[0].density == 2500.0
    with pytest.raises(ScenarioError, match=r"\[species.large\] has no key 'colour'"):
        MIXTURE.with_overrides("species.large.colour=1")


def test_lognormal_draws_are_seeded_and_clipped():
    spec = {"distribution": "lognormal", "median": 1e-3, "sigma": 0.8}
    a = draw(spec, 5000, np.random.default_rng(1), 0.1, 0.1)
    assert np.array_equal(a, draw(spec, 5000, np.random.default_rng(1), 0.1, 0.1))
    assert not np.array_equal(a, draw(spec, 5000, np.random.default_rng(2), 0.1, 0.1))
    lo, hi = clip_range(spec, 0.1, 0.1)
    assert lo == pytest.approx(1e-4) and a.min() >= lo and a.max() <= hi
    assert np.median(a) == pytest.approx(1e-3, rel=0.05)  # ln d ~ N(ln median, σ): the median is kept
    assert np.std(np.log(a[(a > lo) & (a < hi)])) == pytest.approx(0.8, rel=0.1)
    tiny = draw({"distribution": "lognormal", "median": 0.02, "sigma": 3.0}, 2000, np.random.default_rng(0), 0.15, 0.4)
    assert tiny.min() == pytest.approx(0.002) and tiny.max() == pytest.approx(0.075)  # clipped both ways


def test_uniform_and_discrete_sizes():
    u = draw({"distribution": "uniform", "min": 1e-3, "max": 2e-3}, 1000, np.random.default_rng(0), 1, 1)
    assert u.min() >= 1e-3 and u.max() <= 2e-3 and u.std() > 2e-4
    d = draw({"sizes": [1e-3, 2e-3, 3e-3], "fractions": [0.5, 0.3, 0.2]}, 101, np.random.default_rng(0), 1, 1)
    counts = {s: int((d == s).sum()) for s in (1e-3, 2e-3, 3e-3)}
    assert counts == {1e-3: 51, 2e-3: 30, 3e-3: 20}  # N f by largest remainder: exact, whatever the seed
    sc = load_scenario(
        overrides=[
            'particles.diameter={distribution="lognormal", median=0.01, sigma=0.2}',
            'particles.packing="random"',
        ]
    )
    scene = build_scene(sc)
    assert len(set(scene.radius)) > 80 and scene.species is None  # one species of many sizes
    assert np.array_equal(scene.radius, build_scene(sc, seed=5).radius)  # --seed moves the particles, not their sizes


def test_random_packing_of_mixed_sizes_does_not_overlap():
    sc = MIXTURE.with_overrides('particles.packing="random"')
    scene = build_scene(sc)
    d = np.linalg.norm(scene.positions[:, None] - scene.positions[None], axis=-1)
    reach = scene.radius[:, None] + scene.radius[None]
    np.fill_diagonal(d, np.inf)
    assert (d >= reach).all()
    r, p = scene.radius, scene.positions
    assert (p[:, 0] >= r).all() and (p[:, 0] <= scene.width - r).all() and (p[:, 1] >= r).all()


def test_lattice_fills_species_of_one_size_in_order():
    sc = MIXTURE.with_species(
        [
            {"name": "heavy", "count": 14, "diameter": 0.01, "density": 3000.0},
            {"name": "light", "count": 14, "diameter": 0.01, "density": 2000.0},
        ],
        'particles.packing="lattice"',
    )
    scene = build_scene(sc)
    assert scene.positions[scene.species == 0, 1].max() < scene.positions[scene.species == 1, 1].min()


def test_poured_bed_settles_in_the_box_and_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    scene = build_scene(MIXTURE)
    r, p = scene.radius, scene.positions
    filled = math.pi * (r**2).sum() / scene.width  # m: the bed's height at an area fraction of 1
    assert ((p[:, 1] - r) >= -0.01 * r).all() and (p[:, 1] + r).max() < filled / 0.55  # down, in a packed bed
    assert np.linalg.norm(p[:, None] - p[None], axis=-1)[np.triu_indices(len(r), 1)].min() > 0.9 * 2 * r.min()
    cached = list((tmp_path / "poured").glob("*.npy"))
    assert len(cached) == 1 and MIXTURE.digest() in cached[0].name
    np.save(cached[0], p + 1e-6)  # the next build reads the cache, not a new pour
    assert np.array_equal(build_scene(MIXTURE).positions, p + 1e-6)


def test_unequal_pair_rule_fixes_e_for_every_pair():
    scene = build_scene(MIXTURE)
    m_small, m_large = scene.mass[scene.species == 0][0], scene.mass[scene.species == 1][0]
    k = scene.stiffness
    for m_eff in (m_small / 2, m_small * m_large / (m_small + m_large), m_large / 2):
        assert contact.restitution(k, scene.pair_damping(m_eff), m_eff) == pytest.approx(0.9)
    e_wall = [contact.restitution(k, g, m) for g, m in zip(scene.wall_damping(), scene.mass)]
    assert np.allclose(e_wall, scene.restitution_wall()) and scene.restitution_wall() == pytest.approx(0.928, abs=1e-3)


def test_packed_height_of_mixed_sizes():
    assert packed_bed_mean_height(np.full(90, 0.005), 0.15) == packed_mean_height(90, 0.15, 0.01)
    r = np.r_[np.full(80, 0.005), np.full(20, 0.01)]
    area = math.pi * (r**2).sum()
    assert packed_bed_mean_height(r, 0.15) == pytest.approx(area / (0.9069 * 0.15) / 2, rel=1e-3)


def test_mixed_run_reports_each_species_and_the_segregation_index(tmp_path):
    res = CliRunner().invoke(main, ["run", "mixture", "--t-end", "0.2", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    s = json.loads((tmp_path / "summary.json").read_text())
    assert set(s["species"]) == {"small", "large"}
    assert s["species"]["small"]["count"] == 80 and s["species"]["large"]["n_in_box"] == 20
    assert s["species"]["large"]["diameter"] == pytest.approx(0.02)
    header = (tmp_path / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert {"mean_height_small", "max_height_large", "n_in_box_large", "segregation_index"} <= set(header)
    rows = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    h = rows["mean_height"]
    index = (rows["mean_height_small"] - rows["mean_height_large"]) / h
    assert np.allclose(rows["segregation_index"], index, rtol=1e-6)


def test_one_species_run_adds_no_species_output():
    s = run(load_scenario(), t_end=0.05).summary
    assert "species" not in s and "segregation_index" not in s and "friction" not in s


# --- bad input: one line, exit 2, naming the key --------------------------------

BAD = [
    (
        "species count does not fit",
        ["--set", "species.large.count=500"],
        "[species.large] count: 500 particles do not fit in the box",
    ),
    (
        "negative sigma",
        ["--set", 'species.large.diameter={distribution="lognormal", median=0.02, sigma=-0.1}'],
        "[species.large] diameter.sigma: must be positive",
    ),
    (
        "negative fraction",
        ["--set", "species.large.diameter={sizes=[0.01, 0.02], fractions=[1.1, -0.1]}"],
        "[species.large] diameter.fractions: must not be negative",
    ),
    (
        "fractions do not sum to 1",
        ["--set", "species.large.diameter={sizes=[0.01, 0.02], fractions=[0.5, 0.4]}"],
        "[species.large] diameter.fractions: must sum to 1",
    ),
    (
        "unknown distribution",
        ["--set", 'species.large.diameter={distribution="gamma", median=0.02}'],
        "[species.large] diameter.distribution: must be one of",
    ),
    ("negative friction", ["--set", "contact.friction=-0.1"], "[contact] friction: must not be negative"),
    (
        "mixed sizes on a lattice",
        ["--set", "particles.packing=lattice"],
        '[particles] packing: "lattice" needs particles of one size',
    ),
    (
        "lognormal shorthand on a lattice",
        ["paper", "--set", 'particles.diameter={distribution="lognormal", median=0.01, sigma=0.2}'],
        '[particles] packing: "lattice" needs particles of one size',
    ),
    ("count in both places", ["--set", "particles.count=5"], "[particles] count: give it in each [[species]] table"),
]


@pytest.mark.parametrize("label,args,message", BAD, ids=[b[0] for b in BAD])
def test_bad_species_input_one_line_exit_2(label, args, message):
    scenario = [] if args[0] == "paper" else ["mixture"]
    res = CliRunner().invoke(main, ["check", *scenario, *args])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output and message in lines[0], lines


def test_one_damping_for_unequal_masses_is_refused(tmp_path, scenario_dir):
    # One γ for every pair would give each pair kind its own e: the rule fixes e instead.
    path = tmp_path / "damped.toml"
    path.write_text((scenario_dir / "mixture.toml").read_text().replace("restitution = 0.9", "damping = 0.07"))
    res = CliRunner().invoke(main, ["check", str(path)])
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1
    assert "damped.toml: [contact] damping: particles of unequal mass need restitution" in res.output
