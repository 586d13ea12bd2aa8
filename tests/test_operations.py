"""Operations (pymunkbed.operations): re-linearising a state-dependent drag F = K (u − v) (DragRefresh):
every n steps with n·dt ≤ τ_p/100, τ_p = min m/K, and 1 ≤ n ≤ 10; none for Stokes drag,
whose K and u are fixed, nor without drag. The bed's relaxation time is the shorter of
τ_p and the wall contact's damping time 2m/γ.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from pymunkbed import build_scene, load_scenario
from pymunkbed import operations as ops


@pytest.mark.parametrize(
    "tau, dt, n",
    [(1.0, 1e-4, 10), (0.0512, 1e-4, 5), (0.0101, 1e-4, 1), (1e-3, 1e-4, 1), (0.0299, 1e-4, 2), (0.0512, 2e-4, 2)],
)
def test_the_drag_refresh_interval_keeps_n_dt_under_a_hundredth_of_tau(tau, dt, n):
    mass = np.array([2.0 * tau, 5.0])
    k = np.array([2.0, 1.0])  # τ = m/K: tau for the first, 5 s for the second
    got = ops.drag_refresh_interval(mass, k, dt)
    assert got == n
    assert 1 <= got <= ops.DRAG_REFRESH_MAX
    assert got == 1 or got * dt <= tau / 100 * (1 + 1e-12)


@pytest.mark.filterwarnings("ignore:divide by zero")
def test_a_vanishing_drag_is_refreshed_at_the_longest_interval():
    assert ops.drag_refresh_interval(np.array([1.0]), np.array([0.0]), 1e-4) == ops.DRAG_REFRESH_MAX


def test_a_refresh_runs_every_step_unless_told_otherwise():
    assert ops.DragRefresh(object()).every == 1
    assert ops.DragRefresh(object(), 1).every == 1
    assert ops.DragRefresh(object(), 0).every == 1  # at least every step
    assert ops.DragRefresh(object(), 7).every == 7


def test_a_bed_law_is_refreshed_at_its_relaxation_times_interval():
    s = build_scene(load_scenario(overrides=["flow.drag=gidaspow"]), "liquid", 0.0)
    dt = 1e-4
    op = ops.DragRefresh.for_scene(s, dt)
    assert isinstance(op, ops.DragRefresh) and op.drag is s.drag
    k, _ = s.drag.coefficients(s.positions, s.velocities)
    tau = float(np.min(s.mass / k))
    assert tau == pytest.approx(s.relaxation_time(), rel=1e-9)  # the bed at rest
    assert op.every == min(ops.DRAG_REFRESH_MAX, max(1, math.floor(tau / 100 / dt)))
    assert op.every > 1  # τ_p/100 is many steps here
    # A step as long as τ_p/100: every step.
    assert ops.DragRefresh.for_scene(s, tau / 100 * 1.5).every == 1


def test_stokes_drag_and_no_drag_need_no_refresh():
    assert ops.DragRefresh.for_scene(build_scene(load_scenario(), "liquid", 0.0), 1e-4) is None
    assert ops.DragRefresh.for_scene(build_scene(load_scenario(), "none"), 1e-4) is None


def test_a_drag_that_does_not_say_it_varies_is_taken_as_fixed():
    class Fixed:
        def coefficients(self, positions, velocities):
            return np.ones(len(positions)), np.zeros((len(positions), 2))

    scene = SimpleNamespace(drag=Fixed(), positions=np.zeros((2, 2)), velocities=np.zeros((2, 2)), mass=np.ones(2))
    assert ops.DragRefresh.for_scene(scene, 1e-4) is None


def test_relaxation_time_is_the_shorter_of_drag_and_contact_damping():
    liquid = build_scene(load_scenario(), "liquid", 0.0)
    dry = build_scene(load_scenario(), "none")
    m = float(liquid.mass.max())
    tau_p = float(np.min(liquid.mass / (6 * math.pi * liquid.fluid.viscosity * liquid.radius)))
    assert liquid.relaxation_time() == pytest.approx(tau_p)
    assert ops.relaxation_time(liquid) == pytest.approx(min(tau_p, 2 * m / liquid.damping))
    # Undamped contacts: the drag's τ_p alone.
    assert ops.relaxation_time(dataclasses.replace(liquid, damping=0.0)) == pytest.approx(tau_p)
    # No drag: the contact's damping time alone; no damping either: forever.
    assert ops.relaxation_time(dry) == pytest.approx(2 * float(dry.mass.max()) / dry.damping)
    assert ops.relaxation_time(dataclasses.replace(dry, damping=0.0)) == math.inf
