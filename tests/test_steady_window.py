"""The steady-state criterion (pymunkbed.operations.SteadyState) and the drag refresh
interval, against their definitions: a window of ten relaxation times (at most half
the run) sampled twenty times; the scales d, M g (1 − ρ_f/ρ_p) d and the bed weight
over the cross-section; a stationary bed is steady after one full window, a creeping
or fluctuating one is not, and a creep of rate r stops the run once r (t_end − t) is
under the tolerance: the drift carried on to the end of the run.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pymunkbed import build_scene, load_scenario
from pymunkbed import operations as ops

G = 9.81


@pytest.fixture(scope="module")
def liquid():
    return build_scene(load_scenario(), "liquid", 0.0)


@pytest.fixture(scope="module")
def dry():
    return build_scene(load_scenario(), "none")


def _window_ok(steady, target, dt):
    assert steady.window == pytest.approx(steady.every * ops.STEADY_SAMPLES * dt, rel=1e-12)
    # every = round(target / 20 / dt): the window is within half a sample interval of the target.
    assert abs(steady.window - target) <= 0.5 * ops.STEADY_SAMPLES * dt + 1e-15


def test_the_window_is_ten_relaxation_times_in_a_long_run(liquid):
    dt = 1e-4
    tau = ops.relaxation_time(liquid)
    steady = ops.SteadyState(liquid, dt, t_end=1000.0)
    _window_ok(steady, 10 * tau, dt)


@pytest.mark.parametrize("t_end", [0.2, 0.1])
def test_the_window_is_half_a_short_run(liquid, t_end):
    dt = 1e-4
    assert 10 * ops.relaxation_time(liquid) > t_end / 2  # the run's half binds
    steady = ops.SteadyState(liquid, dt, t_end=t_end)
    _window_ok(steady, t_end / 2, dt)


def test_a_step_longer_than_a_sample_records_every_step(liquid):
    dt = 0.01  # window 0.1 s / 20 samples = 5 ms < dt
    steady = ops.SteadyState(liquid, dt, t_end=0.2)
    assert steady.every == 1
    assert steady.window == pytest.approx(ops.STEADY_SAMPLES * dt)


def test_the_scales_are_a_diameter_the_apparent_weight_over_a_diameter_and_the_bed_pressure(liquid):
    s = liquid
    steady = ops.SteadyState(s, 1e-4, t_end=1.0)
    d = s.diameter
    m = float(s.mass.sum())
    g_app = s.gravity * (1 - s.fluid.density / s.particle_density)
    assert 0 < g_app < s.gravity
    np.testing.assert_allclose(steady.scales[:2], [d, d])
    assert steady.scales[2] == pytest.approx(m * g_app * d, rel=1e-12)
    assert steady.scales[3] == pytest.approx(m * g_app / (s.width * s.thickness), rel=1e-12)
    assert steady.NAMES == ("mean_height", "max_height", "kinetic_energy", "pressure_drop")


def test_without_a_fluid_the_energy_scale_is_the_full_weight_and_there_is_no_pressure(dry):
    s = dry
    assert s.fluid is None and s.drag is None
    steady = ops.SteadyState(s, 1e-4, t_end=1.0)
    assert steady.scales[2] == pytest.approx(float(s.mass.sum()) * s.gravity * s.diameter, rel=1e-12)
    assert steady.scales[3] == 0.0


def test_a_neutrally_buoyant_bed_takes_the_energy_of_moving_a_diameter_per_window(liquid):
    s = dataclasses.replace(liquid, particle_density=liquid.fluid.density)  # g' = 0
    steady = ops.SteadyState(s, 1e-4, t_end=1.0)
    m, d = float(s.mass.sum()), s.diameter
    assert steady.scales[2] == pytest.approx(m * (d / steady.window) ** 2, rel=1e-12)


class _Sim:
    """What SteadyState.apply reads: t (s), positions(), velocities(), the drag as the
    run has it, and its operations (none: a coupled fluid converged at each state)."""

    def __init__(self, pos, vel, scene=None):
        self.t, self._pos, self._vel, self.scene, self.operations = 0.0, pos, vel, scene, []

    @property
    def drag(self):
        return self.scene.fluid_model.drag(self)

    def positions(self):
        return self._pos

    def velocities(self):
        return self._vel


def _drive(steady, sim, dt, shift=lambda k: 0.0, records=80, rate=0.0):
    """Apply the criterion ``records`` times, every ``steady.every`` steps, with the
    bed lifted by ``shift(k)`` m at record k plus ``rate`` (m/s) × t; the record at
    which it stopped, or None."""
    base = sim._pos.copy()
    for k in range(records):
        sim.t = k * steady.every * dt
        sim._pos = base + np.array([0.0, shift(k) + rate * sim.t])
        if steady.apply(sim):
            return k
    return None


def test_a_bed_at_rest_is_steady_after_one_full_window(dry):
    dt = 1e-4
    steady = ops.SteadyState(dry, dt, t_end=10.0)
    sim = _Sim(dry.positions.copy(), np.zeros_like(dry.positions), dry)
    k = _drive(steady, sim, dt)
    assert k == ops.STEADY_SAMPLES  # the first record that completes a window
    assert steady.since == pytest.approx(1 * steady.every * dt)  # that window's first record
    assert steady.means["mean_height"] == pytest.approx(float(dry.positions[:, 1].mean()))
    assert steady.means["max_height"] == pytest.approx(float(dry.positions[:, 1].max()))
    assert steady.means["kinetic_energy"] == 0.0


def test_a_slow_creep_is_steady_in_its_window_but_not_to_t_end(dry):
    """Creep of 0.2 % d per window: under the 1 % tolerance within the window, but carried
    on over a run 1000 windows long it is not."""
    dt = 1e-4
    d = dry.diameter
    short = ops.SteadyState(dry, dt, t_end=0.2)  # window = t_end/2: a window left when it fills
    rate = 0.002 * d / ops.STEADY_SAMPLES  # per record: 0.1 % d between the halves' means
    sim = _Sim(dry.positions.copy(), np.zeros_like(dry.positions), dry)
    k_short = _drive(short, sim, dt, shift=lambda k: rate * k, records=40)
    long = ops.SteadyState(dry, dt, t_end=1000.0 * short.window)
    sim = _Sim(dry.positions.copy(), np.zeros_like(dry.positions), dry)
    assert _drive(long, sim, dt, shift=lambda k: rate * k, records=60) is None
    assert k_short == ops.STEADY_SAMPLES  # the same creep in a run about to end is steady


def test_a_fluctuating_bed_is_not_steady(dry):
    dt = 1e-4
    d = dry.diameter
    steady = ops.SteadyState(dry, dt, t_end=10.0)
    sim = _Sim(dry.positions.copy(), np.zeros_like(dry.positions), dry)
    # ±5 % d alternating: no drift between the halves, but the spread exceeds 1 % d.
    assert _drive(steady, sim, dt, shift=lambda k: 0.05 * d * (-1) ** k) is None


def test_a_creep_stops_the_run_once_what_is_left_of_it_is_under_the_tolerance(dry):
    """A linear creep of r m/s: the drift between the window's halves over their
    separation is r, so the criterion holds from the first record k with
    r (t_end − t_k) ≤ 1 % d. Here that is record 35 of the 20 needed for a window."""
    dt = 1e-4
    d = dry.diameter
    t_end = 30 * ops.relaxation_time(dry)  # the window is 10 τ, a third of the run
    steady = ops.SteadyState(dry, dt, t_end=t_end)
    step = steady.every * dt  # s between records
    assert steady.window == pytest.approx(ops.STEADY_SAMPLES * step)
    assert t_end > 50 * step
    tol = ops.STEADY_TOLERANCE * d
    r = tol / (t_end - 34.5 * step)
    assert r * 10 * step < tol and r * step * math.sqrt((20**2 - 1) / 12) < tol  # drift and spread pass
    sim = _Sim(dry.positions.copy(), np.zeros_like(dry.positions), dry)
    k = _drive(steady, sim, dt, rate=r, records=int(t_end / step))
    assert k == 35
    t0 = (k - ops.STEADY_SAMPLES + 1) * step  # the window: the last 20 records
    assert steady.since == pytest.approx(t0)
    window_mean_t = t0 + (ops.STEADY_SAMPLES - 1) / 2 * step
    assert steady.means["mean_height"] == pytest.approx(float(dry.positions[:, 1].mean()) + r * window_mean_t)


def test_nothing_is_reported_before_a_window_is_full(dry):
    steady = ops.SteadyState(dry, 1e-4, t_end=10.0)
    assert steady.since is None and steady.means is None
    sim = _Sim(dry.positions.copy(), np.zeros_like(dry.positions), dry)
    assert _drive(steady, sim, 1e-4, records=ops.STEADY_SAMPLES) is None
    assert steady.since is None and steady.means is None


def test_the_pressure_drop_observed_is_the_total_stokes_drag_over_the_cross_section():
    """Particles at rest in an upflow U: ΔP = Σ 6πμR U / (w t)."""
    s = build_scene(load_scenario(), "liquid", 30.0)
    steady = ops.SteadyState(s, 1e-4, t_end=1.0)
    mu = s.fluid.viscosity
    obs = steady.observe(_Sim(s.positions, np.zeros_like(s.positions), s))
    assert len(obs) == 4
    expected = float((6 * math.pi * mu * s.radius).sum()) * 30.0 / (s.width * s.thickness)
    assert obs[3] == pytest.approx(expected, rel=1e-9)
    assert obs[0] == pytest.approx(float(s.positions[:, 1].mean()))
    assert obs[1] == pytest.approx(float(s.positions[:, 1].max()))
    assert obs[2] == 0.0


def test_a_coupled_fluid_adds_its_bubble_fraction_a_fraction_with_scale_one():
    """The bubbling bed at rest, packed: no bubbles yet."""
    s = build_scene(load_scenario("bubbling"))
    assert s.fluid_model.columns  # a fluid of its own, with observables of its own
    steady = ops.SteadyState(s, 1e-4, t_end=1.0)
    assert steady.NAMES == ("mean_height", "max_height", "kinetic_energy", "pressure_drop", "bubble_fraction")
    assert len(steady.scales) == 5 and steady.scales[4] == 1.0
    obs = steady.observe(_Sim(s.positions, np.zeros_like(s.positions), s))
    assert len(obs) == 5
    assert obs[4] == 0.0
    assert obs[0] == pytest.approx(float(s.positions[:, 1].mean()))
