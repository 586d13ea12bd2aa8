"""The pymunk engine against analytic physics."""

import math

import numpy as np
import pytest

from pymunkbed import build_scene, contact, load_scenario, run
from pymunkbed.engines import make_engine
from pymunkbed.scene import packed_mean_height


def stokes_rise(t, y0, v_f, v_t, tau):
    """y(t) of a particle released at rest in an upward flow v_f (Stokes drag)."""
    return y0 + (v_f - v_t) * (t - tau * (1 - np.exp(-t / tau)))


def test_rise_in_liquid_follows_stokes_solution():
    sc = load_scenario("rise")
    res = run(sc)
    scene = res.scene
    d, rho_p, fl = scene.diameter, scene.particle_density, scene.fluid
    v_t = (rho_p - fl.density) * sc.gravity * d**2 / (18 * fl.viscosity)
    m = rho_p * math.pi * d**3 / 6
    tau = m / (6 * math.pi * fl.viscosity * d / 2)
    assert v_t == pytest.approx(54.41, abs=0.01) and tau == pytest.approx(11.09, abs=0.01)
    t, y = res.timeseries["t"], res.timeseries["mean_height"]
    expected = stokes_rise(t, d / 2, 60.0, v_t, tau)
    displacement = expected[-1] - d / 2
    assert t[-1] == pytest.approx(1.0)
    assert np.abs(y - expected).max() <= 1e-3 * displacement


def bounce_restitution(engine, axis=1, pair=False):
    """Measured e from velocities before and after a single contact."""
    v0 = engine.velocities().copy()
    for _ in range(20000):
        if engine.advance(1):
            raise AssertionError("left the box")
        v = engine.velocities()
        if pair:
            rel0, rel = v0[1, 0] - v0[0, 0], v[1, 0] - v[0, 0]
            if rel > 0:
                return rel / -rel0
        elif v[0, axis] > 0:
            return v[0, axis] / -v0[0, axis]
        v0 = v.copy()
    raise AssertionError("no bounce")


def test_floor_bounce_matches_wall_restitution():
    # No gravity, so the pre- and post-impact speeds are exact; wall pair m* = m.
    sc = load_scenario("drop", ["gravity.acceleration=0", "particles.velocities=[[0, -1.0]]"])
    scene = build_scene(sc)
    expected = contact.restitution(scene.stiffness, scene.damping, float(scene.mass[0]))
    assert expected == pytest.approx(scene.restitution_wall())
    assert expected != pytest.approx(0.9, abs=0.01)  # the wall e differs from the pair e
    e = bounce_restitution(make_engine("pymunk", scene, 1e-4))
    assert e == pytest.approx(expected, rel=0.02)


def test_drop_under_gravity_bounces_with_wall_restitution():
    sc = load_scenario("drop")
    scene = build_scene(sc)
    e = bounce_restitution(make_engine("pymunk", scene, 1e-4))
    assert e == pytest.approx(scene.restitution_wall(), rel=0.02)


def test_head_on_pair_matches_pair_restitution_and_conserves_momentum():
    sc = load_scenario("pair")
    scene = build_scene(sc)
    expected = contact.restitution(scene.stiffness, scene.damping, float(scene.mass[0]) / 2)
    assert expected == pytest.approx(0.9)
    engine = make_engine("pymunk", scene, 1e-4)
    p0 = (scene.mass[:, None] * engine.velocities()).sum(axis=0)
    e = bounce_restitution(engine, pair=True)
    assert e == pytest.approx(expected, rel=0.02)
    p1 = (scene.mass[:, None] * engine.velocities()).sum(axis=0)
    assert np.abs(p1 - p0).max() <= 1e-12 * np.abs(scene.mass[0] * 1.0)


@pytest.mark.parametrize("e_pair", [0.3, 0.6, 0.95])
def test_restitution_mapping_for_both_pair_kinds(e_pair):
    # Chipmunk multiplies elasticities: particle·particle and particle·wall must both come out right.
    sc = load_scenario("pair", [f"contact.restitution={e_pair}"])
    scene = build_scene(sc)
    assert bounce_restitution(make_engine("pymunk", scene, 1e-4), pair=True) == pytest.approx(e_pair, rel=0.02)
    sc = load_scenario(
        "drop", [f"contact.restitution={e_pair}", "gravity.acceleration=0", "particles.velocities=[[0, -1.0]]"]
    )
    scene = build_scene(sc)
    assert bounce_restitution(make_engine("pymunk", scene, 1e-4)) == pytest.approx(scene.restitution_wall(), rel=0.02)


def test_liquid_bed_packed_at_50_and_lifted_at_60():
    sc = load_scenario()
    packed = packed_mean_height(90, sc.box.width, sc.particles.diameter)
    below = run(sc, "liquid", 50.0, t_end=5.0)
    above = run(sc, "liquid", 60.0, t_end=5.0)
    assert below.ok and above.ok
    assert below.summary["mean_height"] == pytest.approx(packed, abs=0.1 * sc.particles.diameter)
    # Lifted to the roof: the packed bed turned upside down has its centroid at H − packed.
    assert above.summary["mean_height"] == pytest.approx(sc.box.height - packed, abs=0.5 * sc.particles.diameter)


def test_resting_bed_overlap_stays_small():
    res = run(load_scenario(), "gas", 0.0, t_end=3.0)
    late = res.timeseries["t"] > 2.0
    assert res.timeseries["max_overlap"][late].max() <= 0.01


def test_same_seed_same_result_random_packing():
    sc = load_scenario(overrides=["particles.packing=random", "particles.seed=7"])
    a = run(sc, "liquid", 30.0, t_end=0.5)
    b = run(sc, "liquid", 30.0, t_end=0.5)
    assert np.array_equal(a.positions, b.positions)
    c = run(sc, "liquid", 30.0, t_end=0.5, seed=8)
    assert not np.array_equal(a.positions, c.positions)


def test_no_fluid_means_no_drag_no_buoyancy():
    scene = build_scene(load_scenario(), "none")
    assert [type(f).__name__ for f in scene.forces] == ["Gravity"]
    scene = build_scene(load_scenario(), "gas", 10.0)
    assert [type(f).__name__ for f in scene.forces] == ["Gravity", "Buoyancy", "StokesDrag"]
