"""Beds of several species and friction on both engines, against analytic results: the unequal-pair
rule, sliding to rolling, friction and packing, two densities and two sizes under
Stokes drag, segregation. Each runs a case of pymunkbed.validate.species (the same
records `pymunkbed validate` reports); the refined two-density sweep is slow."""

import math

import pytest

from pymunkbed import load_scenario
from pymunkbed.validate import species as cases

#: The engines that take beds of several species: each case must have records of each.
CORE = {"pymunk", "spring-dashpot"}


def passed(records):
    bad = [r for r in records if r["passed"] is False]
    assert not bad, "\n".join(
        f"{r['case']} {r['engine']}: {r['measured']} vs {r['expected']} ({r['note']})" for r in bad
    )
    return {(r["case"], r["engine"]): r for r in records}


def test_unequal_pair_rebounds_with_the_rules_e_on_both_engines():
    got = passed(cases.case_unequal_pair(quick=True))
    # The rule (contact.py): e = 0.9 for every pair, ζ = −ln e / √(π² + ln² e), and every
    # particle meets a wall with ζ' = ζ/√2, so e_wall = exp(−ζ'π/√(1 − ζ'²)) ≈ 0.928 for both
    # sizes. (One γ for both would give the large one, 8 times the mass, ζ/√16: e = 0.974.)
    e = 0.9
    zeta = -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2) / math.sqrt(2)
    e_wall = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    for engine in ("pymunk", "spring-dashpot"):
        assert got[("unequal_pair_e", engine)]["measured"] == pytest.approx(e, rel=0.02)
        for size in ("small", "large"):
            assert got[(f"species_wall_e {size}", engine)]["measured"] == pytest.approx(e_wall, rel=0.01)


def test_sliding_sphere_rolls_at_five_sevenths_and_never_spins_without_friction():
    got = passed(cases.case_rolling(quick=True))
    # A sphere (I = 2/5 m R²) launched at v0 without spin: friction μ m g slows it and spins it
    # up until v = ωR, at v = 5/7 v0, after t = 2 v0 / (7 μ g).
    v0, mu, g = cases.ROLLING_V0, cases.ROLLING_FRICTION, load_scenario().gravity
    for engine in ("pymunk", "spring-dashpot"):
        assert got[("rolling: v = 5/7 v0", engine)]["measured"] == pytest.approx(5 / 7 * v0, rel=0.01)
        assert got[("rolling: starts at 2v0/(7μg)", engine)]["measured"] == pytest.approx(
            2 * v0 / (7 * mu * g), rel=0.02
        )
        assert got[("rolling: μ = 0 never spins", engine)]["measured"] < 1e-9


def test_friction_makes_the_poured_bed_looser(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    got = passed(cases.case_friction_packing(quick=True))
    for engine in ("pymunk", "spring-dashpot"):
        r = got[("friction: poured bed looser", engine)]
        assert r["measured"] > r["expected"] > 0.3  # ε at μ = 0.5 above ε at μ = 0


# Whole beds lifting, 4–6 s each: slow, like the other whole-bed validations. `pymunkbed validate`
# runs their full form (a refined sweep per species); `pytest -m slow` runs these quick ones.
@pytest.mark.slow
def test_two_densities_lift_each_at_its_own_stokes_v_t():
    # Quick form: 0.5 % below and above each species' v_t; the refined sweep is slow.
    records = cases.case_two_densities(quick=True)
    assert {r["engine"] for r in records} == {"pymunk", "spring-dashpot"} and len(records) == 8
    passed(records)


@pytest.mark.slow
def test_two_sizes_the_smaller_lifts_first_at_its_own_v_t(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    got = passed(cases.case_two_sizes(quick=True))
    # Not vacuous: each core engine ran just below and just above the small species' v_t.
    runs = {engine for (case, engine) in got if case.startswith("two sizes: 0.99 ")} & {
        engine for (case, engine) in got if case.startswith("two sizes: 1.01 ")
    }
    assert CORE <= runs, sorted(got)


def test_binary_mixture_segregates_with_the_large_species_lower(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    got = passed(cases.case_segregation(quick=True))
    assert CORE <= {engine for (_, engine) in got}, sorted(got)  # not vacuous: each core engine ran it
    assert all(r["measured"] > 0 for r in got.values())


@pytest.mark.slow
def test_two_densities_refined_sweep_finds_each_v_t_within_half_a_percent():
    got = passed(cases.case_two_densities(quick=False))
    assert len(got) == 4  # two species on two engines
