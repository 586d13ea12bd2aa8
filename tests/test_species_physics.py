"""Issue 12's physics on both engines, against analytic results: the unequal-pair
rule, sliding to rolling, friction and packing, two densities and two sizes under
Stokes drag, segregation. Each runs a case of pymunkbed.validate.species (the same
records `pymunkbed validate` reports); the refined two-density sweep is slow."""

import pytest

from pymunkbed.validate import species as cases


def passed(records):
    bad = [r for r in records if r["passed"] is False]
    assert not bad, "\n".join(f"{r['case']} {r['engine']}: {r['measured']} vs {r['expected']} ({r['note']})"
                              for r in bad)
    return {(r["case"], r["engine"]): r for r in records}


def test_unequal_pair_rebounds_with_the_rules_e_on_both_engines():
    got = passed(cases.case_unequal_pair(quick=True))
    for engine in ("pymunk", "spring-dashpot"):
        assert got[("unequal_pair_e", engine)]["measured"] == pytest.approx(0.9, rel=0.02)
        assert got[("species_wall_e small", engine)]["expected"] == got[("species_wall_e large", engine)]["expected"]


def test_sliding_sphere_rolls_at_five_sevenths_and_never_spins_without_friction():
    got = passed(cases.case_rolling(quick=True))
    for engine in ("pymunk", "spring-dashpot"):
        assert got[("rolling: v = 5/7 v0", engine)]["expected"] == pytest.approx(5 / 7 * cases.ROLLING_V0)
        assert got[("rolling: μ = 0 never spins", engine)]["measured"] < 1e-9


def test_friction_makes_the_poured_bed_looser(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    got = passed(cases.case_friction_packing(quick=True))
    for engine in ("pymunk", "spring-dashpot"):
        r = got[("friction: poured bed looser", engine)]
        assert r["measured"] > r["expected"] > 0.3  # ε at μ = 0.5 above ε at μ = 0


def test_two_densities_lift_each_at_its_own_stokes_v_t():
    # Quick form: 0.5 % below and above each species' v_t; the refined sweep is slow.
    records = cases.case_two_densities(quick=True)
    assert {r["engine"] for r in records} == {"pymunk", "spring-dashpot"} and len(records) == 8
    passed(records)


def test_two_sizes_the_smaller_lifts_first_at_its_own_v_t(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    passed(cases.case_two_sizes(quick=True))


def test_binary_mixture_segregates_with_the_large_species_lower(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    got = passed(cases.case_segregation(quick=True))
    assert all(r["measured"] > 0 for r in got.values())


@pytest.mark.slow
def test_two_densities_refined_sweep_finds_each_v_t_within_half_a_percent():
    got = passed(cases.case_two_densities(quick=False))
    assert len(got) == 4  # two species on two engines
