"""pymunkbed.stability's machinery against exact cases: the discrete restitution of a
step matrix with known eigenvalues (r e^(±iθ): e = r^(π/θ); real ones: no rebound, or
growth), the explicit-Euler contact's e from |λ|² = 1 − 2ζωdt + (ωdt)² and
tan θ = ωdt√(1−ζ²)/(1 − ζωdt), the energy test on e_eff, the bisection for the largest
passing step (with its 2⁶⁰ and 2⁻²⁰⁰ reach), which finding binds, and the smallest
number of substeps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pymunkbed import build_scene, load_scenario
from pymunkbed import stability as st
from pymunkbed.engines.spring_dashpot import step_matrix


def _rotation(r, theta):
    c, s = math.cos(theta), math.sin(theta)
    return r * np.array([[c, -s], [s, c]])


# --- discrete restitution ------------------------------------------------------------


@pytest.mark.parametrize("r, theta", [(0.99, 0.1), (0.9, 1.0), (1.0, 0.3), (1.001, 0.05), (0.5, 2.5)])
def test_discrete_restitution_of_a_rotation_is_its_radius_over_half_a_turn(r, theta):
    assert st.discrete_restitution(_rotation(r, theta)) == pytest.approx(r ** (math.pi / theta), rel=1e-12)


@pytest.mark.parametrize("lam", [(0.9, 0.5), (0.5, 0.9), (1.0, 0.3), (0.3, 1.0), (1.0, 1.0)])
def test_real_positive_eigenvalues_inside_the_unit_circle_never_rebound(lam):
    """Over-damped: the overlap decays without turning back, e = 0 (also at |λ| = 1)."""
    assert st.discrete_restitution(np.diag(lam)) == 0.0
    # The same in another basis: e depends on the eigenvalues only.
    p = np.array([[1.0, 0.3], [0.2, 1.0]])
    assert st.discrete_restitution(p @ np.diag(lam) @ np.linalg.inv(p)) == 0.0


@pytest.mark.parametrize("lam", [(1.5, 0.5), (0.5, 1.5), (1 + 1e-6, 0.2), (0.2, 1 + 1e-6), (-1.2, 0.5)])
def test_a_real_eigenvalue_outside_the_unit_circle_grows_without_bound(lam):
    assert st.discrete_restitution(np.diag(lam)) == math.inf


def test_a_step_that_overflows_is_unstable():
    assert st.discrete_restitution(np.array([[1.0, np.inf], [0.0, 1.0]])) == math.inf
    assert st.discrete_restitution(np.array([[np.nan, 0.0], [0.0, 1.0]])) == math.inf


@pytest.mark.parametrize("zeta, wdt", [(0.0334, 0.01), (0.0334, 0.06), (0.2, 0.3), (0.5, 0.9)])
def test_explicit_euler_contact_restitution_is_the_analytic_one(zeta, wdt):
    lam = math.sqrt(1 - 2 * zeta * wdt + wdt * wdt)
    theta = math.atan2(wdt * math.sqrt(1 - zeta * zeta), 1 - zeta * wdt)
    e = st.discrete_restitution(step_matrix(1.0, zeta, wdt, "euler"))
    assert e == pytest.approx(lam ** (math.pi / theta), rel=1e-10)
    # It gains energy (e > 1) exactly when ω dt > 2ζ.
    assert (e > 1) == (wdt > 2 * zeta)


# --- the energy test ------------------------------------------------------------------


def test_a_contact_that_keeps_all_its_energy_fails_a_dissipative_model():
    assert st._euler_ok(0.95, 0.9)  # dissipates, less than the model: fine
    assert not st._euler_ok(1.0, 0.9)  # e_eff = 1 where e < 1: the contact gains relative to the model
    assert not st._euler_ok(math.inf, 0.9)
    # An elastic model admits e_eff = 1 up to a relative 1e-9 of rounding, and no more.
    assert st._euler_ok(1.0, 1.0)
    assert st._euler_ok(1.0 * (1 + 1e-9), 1.0)
    assert st._euler_ok(1 + 5e-10, 1.0)
    assert not st._euler_ok(1 + 3e-9, 1.0)


# --- the bisection ------------------------------------------------------------------


@pytest.mark.parametrize("start", [1e-7, 1e-5, 3.7e-5, 1e-3, 1.0])
def test_largest_finds_the_threshold_from_either_side(start):
    t = 3.7e-5
    got = st._largest(lambda s: s <= t, start)
    assert got <= t and got == pytest.approx(t, rel=1e-12)


def test_largest_reaches_two_to_the_sixty_up_and_two_to_the_minus_two_hundred_down():
    dt = 1e-4
    up = dt * 2**59.5
    assert st._largest(lambda s: s <= up, dt) == pytest.approx(up, rel=1e-12)
    assert st._largest(lambda s: s <= dt * 2**60.5, dt) == math.inf  # past the reach: no limit
    assert st._largest(lambda s: True, dt) == math.inf
    down = dt * 2**-199.5
    assert st._largest(lambda s: s <= down, dt) == pytest.approx(down, rel=1e-12)
    assert st._largest(lambda s: s <= dt * 2**-200.5, dt) == 0.0  # past the reach: no step passes
    assert st._largest(lambda s: False, dt) == 0.0


# --- which finding binds -------------------------------------------------------------


def _f(name, binding=True, ok=True, safe_dt=None, parameter="dt", safe_stiffness=None):
    return st.Finding(
        name, name, 1.0, 1.0, "", binding, ok, safe_dt, "", parameter=parameter, safe_stiffness=safe_stiffness
    )


def test_the_binding_dt_limit_is_the_smallest_binding_safe_dt():
    fs = [
        _f("a", safe_dt=3e-4),
        _f("b", safe_dt=1e-4),
        _f("c", binding=False, safe_dt=1e-6),
        _f("d", safe_dt=None),
        _f("k", ok=True, parameter="stiffness"),
    ]
    assert st.binding(fs).name == "b"
    assert st.largest_safe_dt(fs) == 1e-4
    assert st.binding([_f("c", binding=False, safe_dt=1e-6), _f("d", safe_dt=None)]) is None
    assert st.binding([]) is None
    # No binding dt limit: no largest safe dt.
    assert st.largest_safe_dt([]) == math.inf
    assert st.largest_safe_dt([_f("c", binding=False, safe_dt=1e-6), _f("k", parameter="stiffness")]) == math.inf


def test_a_too_soft_contact_binds_before_any_dt_limit_the_stiffest_demand_first():
    fs = [
        _f("a", ok=False, safe_dt=1e-9),
        _f("soft1", ok=False, parameter="stiffness", safe_stiffness=200.0),
        _f("soft2", ok=False, parameter="stiffness", safe_stiffness=900.0),
        _f("fine", ok=True, parameter="stiffness", safe_stiffness=5000.0),
    ]
    assert st.binding(fs).name == "soft2"
    # A refusing stiffness finding with no number still binds.
    assert st.binding([_f("a", safe_dt=1e-9), _f("soft", ok=False, parameter="stiffness")]).name == "soft"
    # A known demand, however small, binds before one with no number.
    assert (
        st.binding(
            [
                _f("soft", ok=False, parameter="stiffness"),
                _f("tiny", ok=False, parameter="stiffness", safe_stiffness=0.5),
            ]
        ).name
        == "tiny"
    )


# --- substeps -----------------------------------------------------------------------


def _fast_flow():
    return build_scene(load_scenario(), "liquid", 1e5)


def test_substeps_are_the_smallest_number_that_passes_even_at_an_exact_multiple():
    """Under a fast flow the displacement binds, safe dt = R / v_max exactly: three of
    those per step need three substeps, not four."""
    scene = _fast_flow()
    fs = st.check(scene, "pymunk", 1e-3)
    safe = st.largest_safe_dt(fs)
    assert st.binding(fs).name.startswith("displacement")
    assert st.auto_substeps(scene, "pymunk", 3 * safe) == 3
    assert st.auto_substeps(scene, "pymunk", 0.5 * safe) == 1  # already safe
    assert st.auto_substeps(scene, "pymunk", 2.5 * safe) == 3


def test_substeps_follow_the_engines_options():
    """Explicit Euler's contact gains energy above dt = γ/k: it needs more substeps than
    the engine's default integrator at the same dt."""
    scene = build_scene(load_scenario(), "none", 0.0)
    dt = 1e-3
    n_euler = st.auto_substeps(scene, "spring-dashpot", dt, {"integrator": "euler"})
    n_default = st.auto_substeps(scene, "spring-dashpot", dt)
    assert n_euler > n_default
    assert dt / n_euler <= scene.damping / scene.stiffness * (1 + 1e-9)
    assert not any(f.refuses for f in st.check(scene, "spring-dashpot", dt / n_euler, {"integrator": "euler"}))
    assert any(f.refuses for f in st.check(scene, "spring-dashpot", dt / (n_euler - 1), {"integrator": "euler"}))


def test_no_number_of_substeps_helps_a_contact_unstable_at_every_step():
    scene = build_scene(load_scenario(), "none", 0.0)
    base = st.limits_of(scene, "spring-dashpot")
    growing = st.Limits(
        base.engine,
        base.wall_thickness,
        base.wall_reach,
        base.wall_label,
        True,
        contact_step=lambda w, z, dt: np.diag((1.5, 0.5)),
        integrator="growing",
    )
    fs = st.check(scene, growing, 1e-4)
    assert st.largest_safe_dt(fs) == 0.0
    assert st.auto_substeps(scene, growing, 1e-4) is None
