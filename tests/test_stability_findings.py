"""Each finding of pymunkbed.stability.check against the limit it states.

- A dt limit's ``safe_dt`` is the largest dt that passes: the check passes at it
  exactly and fails just above it. It is t_c/10 for steps per contact, τ_p for
  explicit drag, R/v_max and (wall reach)/v_max for the displacement per step.
- Values and limits are in their units: steps, a dimensionless dt/τ_p and e, and m.
- The stiffness limits: the static overlap of a column of n/(w//d) particles is
  load/k, and the impact overlap v_max·√(m/k) of the particle heaviest for its
  size. Each must stay under R/2, and ``safe_stiffness`` is the smallest k that
  passes.
- The time scales: ω₀dt with m* = m/2 (pair) and m (wall), the over-damped
  contact's π/ω₀, and the discrete e tending to each pair kind's own e as dt → 0.
- The speed bound: Stokes settling at v_t, |U − v_t| in an upward flow, √(v₀² + 2aL).
- The messages: ``line()``, ``refusal()`` and the notes carry the numbers of the
  finding that binds, with lengths in m, cm, mm or µm. They never print None.

Private names used: ``_length`` (the unit a length is printed in).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from pymunkbed import build_scene, contact, engines, load_scenario
from pymunkbed.stability import (
    MAX_OVERLAP_FRACTION,
    MIN_STEPS_PER_CONTACT,
    Finding,
    _length,
    check,
    column_load,
    limits_of,
    max_speed,
    refusal,
    time_scales,
)

G = 9.81


def paper(fluid="liquid", u=0.0, *overrides, **changes):
    scene = build_scene(load_scenario(overrides=list(overrides)), fluid, u)
    return replace(scene, **changes) if changes else scene


def small_liquid(u=0.0):
    """The paper's bed at d = 0.1 mm in water: τ_p = 1.1 ms and v_t = 5.4 mm/s."""
    return paper("liquid", u, "particles.diameter=1e-4", "particles.count=10", "box.width=1.5e-3", "box.height=4e-3")


def pair(speed=1.0, **changes):
    """Two particles in zero gravity without a fluid, head on at ±speed."""
    scene = build_scene(load_scenario("pair"))
    return replace(scene, velocities=np.array([[speed, 0.0], [-speed, 0.0]]), **changes)


def by_name(findings):
    return {f.name: f for f in findings}


EULER = ("spring-dashpot", {"integrator": "euler"})


# --- a dt limit's safe dt is the largest dt that passes ---------------------------------------


CASES = [  # (scene, engine, options, dt): each binding dt limit bites in at least one
    (lambda: paper("none"), "spring-dashpot", {"integrator": "euler"}, 1e-3),
    (lambda: paper("none"), "spring-dashpot", None, 1e-3),
    (small_liquid, "spring-dashpot", {"integrator": "euler"}, 3e-3),
    (lambda: paper("liquid", 1e5), "pymunk", None, 1e-3),
    (lambda: pair(0.5), "pymunk", None, 1e-2),
]


@pytest.mark.parametrize("make, engine, options, dt", CASES)
def test_each_dt_limit_passes_at_its_safe_dt_and_fails_just_above(make, engine, options, dt):
    scene = make()
    for f in check(scene, engine, dt, options):
        if not (f.binding and f.parameter == "dt" and f.safe_dt is not None and math.isfinite(f.safe_dt)):
            continue
        at = by_name(check(scene, engine, f.safe_dt, options))[f.name]
        above = by_name(check(scene, engine, f.safe_dt * (1 + 1e-6), options))[f.name]
        assert at.ok, f.name
        assert not above.ok, f.name
        # dt limits are dt limits: the result does not depend on the dt asked about.
        assert at.safe_dt == pytest.approx(f.safe_dt, rel=1e-9)


@pytest.mark.parametrize("make, engine, options, dt", CASES)
def test_dt_limits_are_the_analytic_ones_in_their_units(make, engine, options, dt):
    scene = make()
    lim = limits_of(scene, engine, options)
    f = by_name(check(scene, engine, dt, options))
    m, r = float(scene.mass.min()), float(scene.radius.min())
    t_c = contact.contact_duration(scene.stiffness, scene.damping, m / 2)
    v = max_speed(scene)
    spc = f["steps_per_contact"]
    assert (spc.value, spc.limit, spc.unit, spc.binding) == (
        pytest.approx(t_c / dt),
        MIN_STEPS_PER_CONTACT,
        "steps",
        lim.resolves_contacts,
    )
    assert spc.ok == (t_c / dt >= MIN_STEPS_PER_CONTACT)
    assert spc.safe_dt == (pytest.approx(t_c / MIN_STEPS_PER_CONTACT) if lim.resolves_contacts else None)
    for name, reach in (("displacement_radius", r), ("displacement_wall", lim.wall_reach)):
        d = f[name]
        assert (d.value, d.limit, d.unit, d.binding) == (pytest.approx(v * dt), reach, "m", True)
        assert d.safe_dt == (pytest.approx(reach / v) if v > 0 else math.inf)
        assert d.ok == (v * dt <= reach)
    drag = f["drag"]
    tau = scene.relaxation_time()
    if tau is None:
        assert (drag.value, drag.limit, drag.unit, drag.binding, drag.ok, drag.safe_dt) == (
            0.0,
            None,
            "",
            False,
            True,
            None,
        )
    else:
        explicit = lim.explicit_drag
        assert (drag.value, drag.unit, drag.binding) == (pytest.approx(dt / tau), "", explicit)
        assert drag.limit == (1.0 if explicit else None)
        assert drag.safe_dt == (pytest.approx(tau) if explicit else None)
        assert drag.ok == ((dt <= tau) or not explicit)
    for x in f.values():
        assert isinstance(x.name, str) and isinstance(x.label, str) and x.label
        assert isinstance(x.note, str)
        assert "None" not in x.line()
        assert x.binding in (True, False) and x.ok in (True, False)


def test_an_explicit_drag_step_is_refused_above_tau_p_and_says_so():
    scene = small_liquid()
    tau = scene.relaxation_time()
    f = by_name(check(scene, *EULER[:1], 2 * tau, EULER[1]))["drag"]
    assert f.refuses and f.value == pytest.approx(2.0) and f.safe_dt == pytest.approx(tau)
    assert f"{tau:.4g} s" in f.note and "dt/tau_p = 2 " in f.note
    g = by_name(check(scene, *EULER[:1], 0.37 * tau, EULER[1]))["drag"]
    assert g.ok and "dt/tau_p = 0.37 " in g.note
    assert not by_name(check(scene, "spring-dashpot", 0.5 * tau, EULER[1]))["drag"].refuses


def test_a_bed_law_is_named_in_the_drag_note():
    scene = paper("liquid", 0.0, "flow.drag=gidaspow")
    f = by_name(check(scene, "pymunk", 1e-3))["drag"]
    assert scene.drag.law in f.note


def test_impulse_contacts_report_the_chipmunk_restitution_only():
    """pymunk's impulses give the model's e at any dt: informative, e of the pair, both e in the note."""
    scene = paper()
    lim = limits_of(scene, "pymunk")
    f = by_name(check(scene, "pymunk", 1e-2))["restitution"]
    e_pair, e_wall = scene.restitution_pair(), scene.restitution_wall()
    assert (f.value, f.limit, f.unit, f.binding, f.ok, f.safe_dt) == (e_pair, None, "", False, True, None)
    assert f"{e_pair:.4g}" in f.note and f"{e_wall:.4g}" in f.note
    assert f.note == lim.note("restitution").format(pair=f"{e_pair:.4g}", wall=f"{e_wall:.4g}")


def test_the_notes_of_a_limit_that_does_not_bind_are_the_engines():
    scene = paper()
    lim = limits_of(scene, "pymunk")
    assert lim.note("stiffness") == dict(lim.notes)["stiffness"] != ""
    assert lim.note("no such finding") == ""
    f = by_name(check(scene, "pymunk", 1e-3))
    assert lim.note("steps_per_contact") in f["steps_per_contact"].note
    assert f"{scene.contact_duration():.3g}" in f["steps_per_contact"].note
    assert f["steps_per_contact"].safe_dt is None  # informative: no dt limit
    sd = by_name(check(scene, "spring-dashpot", 1e-3))["steps_per_contact"]
    assert f"at least {MIN_STEPS_PER_CONTACT:g}" in sd.note and f"{scene.contact_duration():.3g}" in sd.note


# --- the engine's limits ----------------------------------------------------------------------


def test_limits_of_takes_a_name_a_class_or_limits_and_the_engines_options():
    scene = paper()
    cls = engines.get("spring-dashpot")
    assert limits_of(scene, cls, {"integrator": "euler"}).integrator == "euler"
    lim = limits_of(scene, "spring-dashpot", {"integrator": "euler"})
    assert limits_of(scene, lim) is lim
    with pytest.raises(ValueError):  # an unknown option is refused, not ignored
        limits_of(scene, "spring-dashpot", {"integratr": "euler"})
    ts = time_scales(scene, "spring-dashpot", 1e-4, {"integrator": "euler"})
    assert ts["integrator"] == "euler"


# --- time scales ------------------------------------------------------------------------------


def test_omega0_dt_and_overlaps_use_each_contacts_effective_mass():
    scene = paper()
    dt = 1e-4
    ts = time_scales(scene, "pymunk", dt)
    m, k = float(scene.mass.min()), scene.stiffness
    assert ts["omega0_dt_pair"] == pytest.approx(math.sqrt(2 * k / m) * dt, rel=1e-12)
    assert ts["omega0_dt_wall"] == pytest.approx(math.sqrt(k / m) * dt, rel=1e-12)
    assert ts["static_overlap"] == pytest.approx(column_load(scene) / k, rel=1e-12)
    assert ts["impact_overlap"] == pytest.approx(max_speed(scene) * math.sqrt(m / k), rel=1e-12)
    assert ts["impact_radius"] == float(scene.radius[0])
    assert ts["wall_thickness"] == pytest.approx(2 * scene.diameter)  # pymunk's walls: 2d thick
    assert time_scales(scene, "spring-dashpot", dt)["wall_thickness"] == 0.0  # planes


def test_an_over_damped_contact_lasts_the_undamped_half_period():
    scene = paper(damping=10.0)  # ζ ≫ 1 for pairs and walls
    ts = time_scales(scene, "spring-dashpot", 1e-5)
    m, k = float(scene.mass.min()), scene.stiffness
    assert math.isinf(contact.contact_duration(k, scene.damping, m / 2))
    assert ts["contact_duration_pair"] == pytest.approx(math.pi / math.sqrt(k / (m / 2)), rel=1e-12)
    assert ts["contact_duration_wall"] == pytest.approx(math.pi / math.sqrt(k / m), rel=1e-12)


@pytest.mark.parametrize("integrator", ["euler", "semi-implicit-euler", "velocity-verlet"])
def test_the_discrete_restitution_tends_to_each_contact_kinds_own_e(integrator):
    """The same (k, γ) gives a different e for a pair (m* = m/2) and a wall (m* = m); at a
    small step each discrete contact has its own kind's e."""
    scene = paper()
    ts = time_scales(scene, "spring-dashpot", 1e-8, {"integrator": integrator})
    assert ts["restitution_pair"] != pytest.approx(ts["restitution_wall"], rel=1e-2)
    assert ts["restitution_pair_discrete"] == pytest.approx(ts["restitution_pair"], rel=1e-4)
    assert ts["restitution_wall_discrete"] == pytest.approx(ts["restitution_wall"], rel=1e-4)
    f = by_name(check(scene, "spring-dashpot", 1e-8, {"integrator": integrator}))
    for kind in ("pair", "wall"):
        x = f[f"restitution_{kind}"]
        assert (x.value, x.limit, x.unit, x.binding, x.ok) == (
            ts[f"restitution_{kind}_discrete"],
            ts[f"restitution_{kind}"],
            "",
            True,
            True,
        )
        assert integrator in x.note and f"{x.value:.4g}" in x.note
        assert "gains energy" not in x.note and "unstable" not in x.note


@pytest.mark.parametrize("integrator", ["semi-implicit-euler", "velocity-verlet"])
def test_an_undamped_contact_is_stable_up_to_omega0_dt_2_for_each_kind(integrator):
    """Semi-implicit Euler and Verlet keep an undamped contact elastic (e = 1) for
    ω₀dt < 2 and blow up beyond: the largest safe dt is 2/ω₀, with ω₀ = √(k/m*) of
    m* = m/2 for a pair and m for a wall."""
    scene = paper("none", damping=0.0)
    m, k = float(scene.mass.min()), scene.stiffness
    f = by_name(check(scene, "spring-dashpot", 1e-4, {"integrator": integrator}))
    assert f["restitution_pair"].safe_dt == pytest.approx(2 / math.sqrt(k / (m / 2)), rel=1e-6)
    assert f["restitution_wall"].safe_dt == pytest.approx(2 / math.sqrt(k / m), rel=1e-6)


@pytest.mark.parametrize("integrator", ["euler", "semi-implicit-euler", "velocity-verlet"])
def test_a_contact_is_refused_exactly_when_it_gains_energy_or_grows(integrator):
    """The verdict follows the finding's own e_eff and model e: refused when e_eff is
    infinite, or at least 1 and above the model's e; ω₀dt in the note."""
    scene = paper("none")
    m = float(scene.mass.min())
    w_pair = math.sqrt(scene.stiffness / (m / 2))
    for wdt in (0.01, 0.5, 1.5, 1.9, 1.99, 2.01, 2.1, 2.2, 2.3, 3.0):
        dt = wdt / w_pair
        x = by_name(check(scene, "spring-dashpot", dt, {"integrator": integrator}))["restitution_pair"]
        gains = (not math.isfinite(x.value)) or (x.value >= 1 and x.value > x.limit * (1 + 1e-9))
        assert x.ok == (not gains), wdt
        assert f"omega0 dt = {wdt:.3g}" in x.note


def test_a_contact_that_gains_energy_or_grows_is_refused_and_says_which():
    scene = paper("none")
    # Explicit Euler above γ/k: |λ| > 1, e_eff > 1 but finite.
    f = by_name(check(scene, *EULER[:1], 3 * scene.damping / scene.stiffness, EULER[1]))["restitution_pair"]
    assert f.refuses and 1 < f.value < math.inf
    assert "gains energy" in f.note and "unstable" not in f.note and f"{f.value:.4g}" in f.note
    assert "euler" in f.note
    # Verlet at ω₀dt > 2: no rebound at all, it grows.
    m = float(scene.mass.min())
    dt = 2.5 / math.sqrt(scene.stiffness / (m / 2))
    g = by_name(check(scene, "spring-dashpot", dt, {"integrator": "velocity-verlet"}))["restitution_pair"]
    assert g.refuses and g.value == math.inf
    assert "effective e inf (unstable)" in g.note and "gains energy" not in g.note
    assert "velocity-verlet" in g.note


# --- the speed bound ----------------------------------------------------------------------------


def test_small_particles_settle_no_faster_than_stokes():
    """In still water the fastest a 0.1 mm particle falls is its Stokes v_t; in an upward
    flow U = v_t/2 the fastest it moves is |U − v_t| = v_t/2."""
    scene = small_liquid()
    v_t = scene.terminal_velocity()
    assert max_speed(scene) == pytest.approx(v_t, rel=1e-9)
    assert max_speed(small_liquid(0.5 * v_t)) == pytest.approx(0.5 * v_t, rel=1e-9)
    assert max_speed(small_liquid(3 * v_t)) == pytest.approx(2 * v_t, rel=1e-9)


def test_a_free_particle_is_bounded_by_its_speed_and_the_fall_across_the_box():
    assert max_speed(pair(0.5)) == pytest.approx(0.5, rel=1e-12)  # no force: its own speed
    assert max_speed(pair(0.0)) == 0.0
    # In water, √(v₀² + 2 a L) with a = g (1 − ρ_f/ρ_p), far below v_t = 54 m/s.
    scene = paper("liquid", velocities=np.full((90, 2), [0.5, 0.0]))
    a = G * (1 - 1000 / 2000)
    assert max_speed(scene) == pytest.approx(math.sqrt(0.5**2 + 2 * a * 0.4), rel=1e-9)


def test_a_resting_bed_with_nothing_moving_has_no_displacement_limit():
    f = by_name(check(pair(0.0), "pymunk", 1e-2))
    assert f["displacement_radius"].safe_dt == math.inf and f["displacement_wall"].safe_dt == math.inf
    slow = by_name(check(pair(0.5), "pymunk", 1e-2))
    assert slow["displacement_radius"].safe_dt == pytest.approx(0.005 / 0.5)
    assert slow["displacement_wall"].safe_dt == pytest.approx(2 * 0.01 / 0.5)


# --- stiffness -------------------------------------------------------------------------------


def test_the_column_load_is_a_column_of_net_weights_and_vanishes_at_v_t():
    """15 particles per row in a 0.155 m box, so 90 make a column of 6; each weighs
    (ρ_p − ρ_f) V g net in water. At U = v_t the flow carries the weight (no load);
    at 2 v_t the bed is held up against the roof with the same load."""
    w = (2000 - 1000) * math.pi * 0.01**3 / 6 * G
    scene = paper("liquid", 0.0, "box.width=0.155")
    assert column_load(scene) == pytest.approx(6 * w, rel=1e-12)
    v_t = scene.terminal_velocity()
    assert column_load(paper("liquid", v_t, "box.width=0.155")) == pytest.approx(0.0, abs=1e-9 * w)
    assert column_load(paper("liquid", 2 * v_t, "box.width=0.155")) == pytest.approx(6 * w, rel=1e-9)
    # A box narrower than two diameters holds one particle per row: the whole bed is a column.
    assert column_load(replace(scene, width=0.015)) == pytest.approx(90 * w, rel=1e-12)


def test_the_smallest_safe_stiffness_is_where_the_overlap_reaches_half_a_radius():
    scene = paper("liquid", stiffness=5.0)
    r = float(scene.radius.min())
    f = by_name(check(scene, "spring-dashpot", 1e-3))
    static, impact = f["stiffness_static"], f["stiffness_impact"]
    load, v, m = column_load(scene), max_speed(scene), float(scene.mass.min())
    for x, value in ((static, load / 5.0), (impact, v * math.sqrt(m / 5.0))):
        assert (x.value, x.limit, x.unit, x.binding, x.parameter, x.setting) == (
            pytest.approx(value),
            MAX_OVERLAP_FRACTION * r,
            "m",
            True,
            "stiffness",
            5.0,
        )
        assert x.refuses and x.safe_dt is None
        assert f"{x.value / r:.3g} R" in x.note
        assert "None" not in x.line()
    k_static = load / (MAX_OVERLAP_FRACTION * r)
    k_impact = m * v * v / (MAX_OVERLAP_FRACTION * r) ** 2
    assert static.safe_stiffness == pytest.approx(k_static)
    assert impact.safe_stiffness == pytest.approx(max(k_static, k_impact))
    # At the safe stiffness both pass, just below it the one it came from fails.
    for k, name in ((k_static, "stiffness_static"), (max(k_static, k_impact), "stiffness_impact")):
        assert by_name(check(replace(scene, stiffness=k * (1 + 1e-9)), "spring-dashpot", 1e-3))[name].ok
        below = by_name(check(replace(scene, stiffness=k * (1 - 1e-6)), "spring-dashpot", 1e-3))[name]
        assert below.refuses and below.safe_stiffness == pytest.approx(k, rel=1e-5)
    # A stiff contact passes and asks for nothing.
    for x in by_name(check(replace(scene, stiffness=1e5), "spring-dashpot", 1e-4)).values():
        if x.parameter == "stiffness":
            assert x.ok and x.safe_stiffness is None and x.setting == 1e5


def test_an_engine_without_a_spring_reports_overlaps_but_asks_for_no_stiffness():
    scene = paper("liquid", stiffness=5.0)
    lim = limits_of(scene, "pymunk")
    for x in check(scene, "pymunk", 1e-3):
        if x.parameter == "stiffness":
            assert not x.ok and not x.binding and x.safe_stiffness is None
            assert x.note.endswith(lim.note("stiffness"))
    # An engine with a spring does not append a non-binding note, even if it has one.
    spring = replace(limits_of(scene, "spring-dashpot"), notes=(("stiffness", "; a note"),))
    for x in check(scene, spring, 1e-3):
        if x.parameter == "stiffness":
            assert "a note" not in x.note


def test_the_impact_overlap_is_that_of_the_particle_heaviest_for_its_size():
    """v√(m/k) over R/2 is largest for the largest √m/R; here a small dense particle
    (R = 3 mm, 8000 kg/m³) among the paper's (R = 5 mm, 2000 kg/m³), not the first."""
    scene = paper("none")
    radius = np.full(scene.n, 0.005)
    rho = np.full(scene.n, 2000.0)
    radius[7], rho[7] = 0.003, 8000.0
    mass = rho * 4 / 3 * math.pi * radius**3
    scene = replace(scene, radius=radius, mass=mass)
    k = scene.stiffness
    f = by_name(check(scene, "spring-dashpot", 1e-5))["stiffness_impact"]
    v = max_speed(scene)
    ratio = v * np.sqrt(mass / k) / (MAX_OVERLAP_FRACTION * radius)
    assert int(np.argmax(ratio)) == 7
    assert f.value / f.limit == pytest.approx(ratio.max(), rel=1e-12)
    assert f.limit == pytest.approx(MAX_OVERLAP_FRACTION * 0.003)


# --- the messages --------------------------------------------------------------------------


def _f(name, value=1.0, limit=1.0, safe_dt=1e-4, ok=False, binding=True, **kw):
    return Finding(name, name, value, limit, "", binding, ok, safe_dt, "its note", **kw)


def test_a_line_says_info_ok_or_refused_and_the_safe_setting():
    assert " info " in _f("a", binding=False, ok=False).line()
    assert " ok " in _f("a", ok=True).line()
    assert " REFUSED " in _f("a").line()
    assert _f("a", safe_dt=2.5e-4).line().endswith("; largest safe dt 0.00025 s")
    assert _f("a", safe_dt=math.inf).line().endswith("its note")
    assert _f("a", safe_dt=None).line().endswith("its note")
    stiff = _f("k", safe_dt=None, parameter="stiffness", safe_stiffness=1234.0)
    assert stiff.line().endswith("; smallest safe stiffness 1.23e+03 N/m")


def test_a_finding_as_a_dict_is_valid_json():
    """Infinite numbers (no limit, unstable) become null; finite ones stay."""
    d = _f("a", value=math.inf, safe_dt=2e-4).as_dict()
    assert d["value"] is None and d["safe_dt"] == 2e-4 and d["limit"] == 1.0
    json.dumps(d, allow_nan=False)


@pytest.mark.parametrize(
    "x, text",
    [
        (1.0, "1 m"),
        (1.5, "1.5 m"),
        (0.01, "1 cm"),
        (0.05, "5 cm"),
        (0.001, "1 mm"),
        (0.0010495, "1 mm"),
        (0.009945, "9.9 mm"),
        (2.5e-4, "250 um"),
        (1.234999e-4, "123 um"),
        (-0.002, "-2 mm"),
    ],
)
def test_lengths_are_printed_in_the_unit_that_reads_best(x, text):
    assert _length(x) == text


def test_a_refusal_names_the_limit_with_the_smallest_safe_dt():
    fs = [
        _f("displacement_radius", value=0.02, limit=0.005, safe_dt=3e-4),
        _f("steps_per_contact", value=4.0, limit=10.0, safe_dt=1e-4),
        _f("drag", ok=True, safe_dt=1e-6),
    ]
    msg = refusal(fs, "src", "--dt", 4e-4)
    assert msg == refusal(fs, "src", "--dt", 4e-4, substeps=1)  # one step by default
    assert "substeps (" not in msg
    assert "steps per contact" in msg and "radius" not in msg
    assert f"t_c {1e-4 * MIN_STEPS_PER_CONTACT:.3g} s" in msg
    assert "largest safe dt 1e-06 s" in msg  # every binding limit counts, not only the refusing ones
    # A refusing finding without a dt limit ranks after every one with a limit.
    nolimit = [_f("displacement_radius", value=0.02, limit=0.005, safe_dt=None), _f("drag", value=2.5, safe_dt=1e-4)]
    assert "relaxation time" in refusal(nolimit, "src", "--dt", 4e-4)
    four = refusal(fs, "src", "--dt", 4e-4, substeps=4)
    assert "with 4 substeps (0.0001 s)" in four
    assert refusal([_f("a", ok=True)], "src", "--dt", 1e-3) is None


@pytest.mark.parametrize(
    "finding, words",
    [
        (_f("displacement_radius", value=0.02, limit=0.005), ["2 cm", "radius 5 mm"]),
        (_f("displacement_wall", value=0.02, limit=0.0025), ["2 cm", "wall (2.5 mm)"]),
        (_f("steps_per_contact", value=4.0, limit=10.0, safe_dt=1e-4), ["4 steps per contact", "t_c 0.001 s"]),
        (_f("drag", value=2.5, limit=1.0), ["2.5 drag relaxation times"]),
        (_f("restitution_pair", value=1.7, limit=0.9), ["pair contact", "effective e 1.7", "e is 0.9"]),
        (_f("restitution_wall", value=math.inf, limit=0.93), ["wall contact", "grows without bound", "e is 0.93"]),
    ],
)
def test_a_refusal_says_what_the_step_does_wrong(finding, words):
    msg = refusal([finding], "src", "--dt", 1e-3)
    for w in words:
        assert w in msg
    assert "None" not in msg
    others = {
        "displacement_radius": "its radius",
        "displacement_wall": "the wall",
        "steps_per_contact": "per contact",
        "drag": "relaxation",
        "restitution_pair": "gain energy",
        "restitution_wall": "gain energy",
    }
    for name, w in others.items():
        if w != others[finding.name]:
            assert w not in msg


def test_a_stiffness_refusal_names_the_stiffness_the_overlap_and_the_radius():
    scene = paper("liquid", stiffness=5.0)
    fs = check(scene, "spring-dashpot", 1e-3)
    msg = refusal(fs, "src", "--dt", 1e-3)
    f = by_name(fs)["stiffness_impact"]
    assert msg.startswith("src: [contact] stiffness: 5 N/m is too soft")
    assert _length(f.value) in msg and "(R = 5 mm)" in msg
    assert f"{f.safe_stiffness:.2g} N/m" in msg
