"""Operations: what runs between engine steps, every N steps (LAMMPS's fixes with
their every-N setting, HOOMD-blue's updaters with a periodic trigger).

An operation has ``every`` (engine steps) and ``apply(sim) -> bool | None``; it
returns True to stop the run there. The :class:`~pymunkbed.simulation.Simulation`
applies it at step 0 and then every ``every`` steps, unless the engine takes it
into its own loop (``engine.fuse(operation)``), as both built-in engines do with
the refresh of their scene's drag.
"""

from __future__ import annotations

import math

import numpy as np

#: A state-dependent drag is re-linearised so that n·dt ≤ τ_p/100 …
DRAG_REFRESH_FRACTION = 0.01
#: … and at least every this many steps.
DRAG_REFRESH_MAX = 10


class Operation:
    """Base class: ``every`` engine steps, :meth:`apply` is called with the simulation."""

    every: int = 1

    def apply(self, sim) -> bool | None:
        raise NotImplementedError


class Reporter:
    """Base class: what a reporter is called with, and when.

    ``every`` is in steps of dt (0: only at the start and the end). ``report(sim)``
    runs at step 0, every ``every`` steps, at the last step, and where a run stops
    early; ``finish(sim)`` once at the end, in the order reporters were attached.
    ``state()`` is what a checkpoint keeps of it (a dict: numpy arrays, or plain
    JSON values), and ``restore(state)`` takes it back when a run resumes."""

    every: int = 0

    def next_step(self, done: int, total: int) -> int:
        """The first step after ``done`` at which this reporter is due (≤ ``total``)."""
        if self.every <= 0:
            return total
        return min(total, (done // self.every + 1) * self.every)

    def report(self, sim) -> None:
        pass

    def finish(self, sim) -> None:
        pass

    def state(self) -> dict:
        return {}

    def restore(self, state: dict) -> None:
        pass


def drag_refresh_interval(mass: np.ndarray, coefficient: np.ndarray, dt: float) -> int:
    """Steps between re-linearisations of a drag F = K (u − v) whose K and u follow
    the bed: n·dt ≤ τ_p/100 with τ_p = min m/K (s), and 1 ≤ n ≤ 10. K and u change
    on the particles' relaxation time, far longer than a contact step."""
    tau = float(np.min(np.asarray(mass) / np.asarray(coefficient)))
    if not math.isfinite(tau):
        return DRAG_REFRESH_MAX
    return int(min(DRAG_REFRESH_MAX, max(1, DRAG_REFRESH_FRACTION * tau // dt)))


class DragRefresh(Operation):
    """Re-linearise a state-dependent drag law as F = K (u − v), per particle, and
    hand K (kg/s) and u (m/s) to the engine through ``engine.set_drag``.

    ``drag`` is anything with ``coefficients(positions, velocities) -> (K, u)``."""

    def __init__(self, drag, every: int = 1):
        self.drag, self.every = drag, max(1, int(every))

    @classmethod
    def for_scene(cls, scene, dt: float):
        """The refresh the scene's drag needs at step ``dt`` (s), or None when its K
        and u do not follow the state (Stokes drag) or there is no drag."""
        drag = scene.drag
        if drag is None or not getattr(drag, "varies_with_state", False):
            return None
        k, _ = drag.coefficients(scene.positions, scene.velocities)
        return cls(drag, drag_refresh_interval(scene.mass, k, dt))

    def apply(self, sim) -> None:
        k, u = self.drag.coefficients(sim.engine.positions(), sim.engine.velocities())
        sim.engine.set_drag(k, u)


#: Stationary means: over the window, the drift between its two halves and the standard
#: deviation stay below this fraction of each observable's scale.
STEADY_TOLERANCE = 1e-2
#: The window spans this many relaxation times …
STEADY_RELAXATION_TIMES = 10.0
#: … sampled this many times.
STEADY_SAMPLES = 20


def relaxation_time(scene) -> float:
    """The time (s) in which the bed forgets a disturbance: the shorter of the drag
    relaxation time τ_p = m/K and the contact's damping time 2m/γ (the slower
    decaying wall contact, m* = m). Infinite with no drag and no damping."""
    tau_p = scene.relaxation_time()
    m = float(scene.mass.max())
    damping = 2 * m / scene.damping if scene.damping > 0 else math.inf
    return min(tau_p if tau_p is not None else math.inf, damping)


class SteadyState(Operation):
    """Stops the run once the bed is stationary (``--until steady``).

    Every ``every`` engine steps it records the observables: mean and max centre
    height (m), kinetic energy (J) and the pressure drop (Pa). Over the last
    :data:`STEADY_SAMPLES` records, a window of :data:`STEADY_RELAXATION_TIMES` ×
    :func:`relaxation_time` (at least that many steps), the bed is steady when for
    each observable both the drift (the difference of the means of the window's two
    halves), that drift carried on to t_end (its rate times the time left), and
    the standard deviation are below ``tolerance`` × its scale: the
    largest diameter d for heights, the bed's weight over one diameter M g' d for
    the kinetic energy (g' = g (1 − ρ_f/ρ_p)), the bed weight over the
    cross-section for ΔP. ``since`` (s) is then the window's start and ``means``
    the observables' means over it."""

    NAMES = ("mean_height", "max_height", "kinetic_energy", "pressure_drop")

    def __init__(self, scene, dt: float, t_end: float, tolerance: float = STEADY_TOLERANCE):
        self.scene, self.dt, self.tolerance, self.t_end = scene, float(dt), float(tolerance), float(t_end)
        window = min(STEADY_RELAXATION_TIMES * relaxation_time(scene), t_end / 2)
        self.every = max(1, int(round(window / STEADY_SAMPLES / self.dt)))
        self.window = self.every * STEADY_SAMPLES * self.dt  # s
        d = scene.diameter
        rho_f = scene.fluid.density if scene.fluid else 0.0
        g_eff = scene.gravity * (1 - rho_f / scene.particle_density)
        weight = float(scene.mass.sum()) * g_eff
        energy = weight * d if weight > 0 else float(scene.mass.sum()) * (d / self.window) ** 2
        pressure = scene.bed_weight_pressure() if scene.drag is not None else 0.0
        self.scales = np.array([d, d, energy, pressure])
        # The fluid model's own observables too (a coupled fluid's bubbles), each with its scale.
        self._model = scene.fluid_model
        self.NAMES = self.NAMES + tuple(name for name, _ in self._model.steady)
        self.scales = np.append(self.scales, [scale for _, scale in self._model.steady])
        self.rows: list[tuple] = []
        self.since: float | None = None
        self.means: dict | None = None

    def observe(self, sim) -> tuple:
        """The observables at ``sim``'s state, in the order of :attr:`NAMES`."""
        from . import metrics  # observables are the metrics' own

        s, pos, vel = self.scene, sim.positions(), sim.velocities()
        out = (
            metrics.mean_height(pos),
            metrics.max_height(pos),
            metrics.kinetic_energy(s.mass, vel),
            metrics.pressure_drop(sim.drag, vel, s.width, s.thickness, pos),
        )
        seen = dict(zip(self._model.columns, self._model.observe(sim)))
        return out + tuple(seen[name] for name, _ in self._model.steady)

    def apply(self, sim) -> bool:
        self.rows.append((sim.t,) + self.observe(sim))
        if len(self.rows) <= STEADY_SAMPLES:  # a full window after the first record
            return False
        last = np.array(self.rows[-STEADY_SAMPLES:])
        values = last[:, 1:]
        half = STEADY_SAMPLES // 2
        drift = np.abs(values[half:].mean(axis=0) - values[:half].mean(axis=0))
        # A slow creep passes the window but not the rest of the run: carry it on to t_end.
        carried = drift / (last[half, 0] - last[0, 0]) * max(0.0, self.t_end - sim.t)
        spread = values.std(axis=0)
        limit = self.tolerance * self.scales
        if not bool(np.all((drift <= limit) & (carried <= limit) & (spread <= limit))):
            return False
        self.since = float(last[0, 0])
        self.means = dict(zip(self.NAMES, values.mean(axis=0).tolist()))
        return True
