"""The canonical cases that ``pymunkbed validate`` and ``pymunkbed tradeoff`` share:
the scenes, how each is run, and what is measured.

A case runs on a :class:`Method`: an engine by name, its dt and its options, built
through :func:`pymunkbed.runner.choose_engine` and stepped by a
:class:`~pymunkbed.simulation.Simulation`. The scene builders take a scenario and
default to the paper's (paper.toml); they place the particles themselves.

- scenes: :func:`one_particle`, :func:`place`, :func:`floor_scene` (one particle
  falling onto the floor), :func:`pair_scene` (a head-on pair), :func:`rise_scene`
  (one particle at rest on the floor in an upward flow), :func:`bed_scene`;
- measurements of a placed scene, on its built engine: :func:`floor_bounce`,
  :func:`pair_bounce`, :func:`rise_curve`, against :func:`stokes_rise_exact`;
- the bed: :func:`bed_height`, :func:`bed_rise` and the u_mf bisection
  (:func:`bisect_fluidization`, :func:`minimum_fluidization`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from .operations import Operation
from .preparation import choose_engine
from .scenario import Scenario, load_scenario
from .scene import Scene, build_scene
from .simulation import Simulation

BOUNCE_GAP = 2e-3  # m between surfaces at the start of a bounce
FLUIDIZED_RISE = 0.5  # bed centroid rise, in diameters, that counts as fluidized
U_MF_BRACKET = (0.9, 1.1)  # the bisection's bracket, in units of v_t


@dataclass(frozen=True)
class Method:
    """How a case runs: ``engine`` by name (None: the scenario's [run] engine), the
    step ``dt`` in s (None: the engine's default for the scene) and ``options``, the
    engine's own, on top of its scenario section. Built directly: no stability refusal."""

    engine: str | None = None
    dt: float | None = None
    options: dict = field(default_factory=dict)

    def choice(self, scenario: Scenario, scene: Scene):
        return choose_engine(scenario, scene, self.engine, self.dt, options=self.options)

    def build(self, scenario: Scenario, scene: Scene):
        """The engine for ``scene``."""
        return self.choice(scenario, scene).build(scene)


@dataclass
class Clock:
    """Wall time spent inside the engine (s) against the simulated time (s), summed over runs."""

    wall: float = 0.0
    simulated: float = 0.0


def _paper(scenario: Scenario | None) -> Scenario:
    return load_scenario() if scenario is None else scenario


# --- scenes --------------------------------------------------------------------


def few(scenario: Scenario, count: int, *overrides: str) -> Scenario:
    """The scenario with ``count`` particles, placed explicitly (the caller moves them)."""
    w, h = scenario.box.width, scenario.box.height
    pos = [[w * (i + 1) / (count + 1), h / 2] for i in range(count)]
    return scenario.with_overrides(
        f"particles.count={count}",
        'particles.packing="explicit"',
        f"particles.positions={pos!r}",
        f"particles.velocities={[[0.0, 0.0]] * count!r}",
        *overrides,
    )


def one_particle(
    fluid: str = "none", velocity: float = 0.0, gravity: bool = True, scenario: Scenario | None = None
) -> Scene:
    """The scenario's particle, alone, in its box (placed by the caller); ``velocity``
    is the upward fluid velocity, m/s."""
    sets = () if gravity else ("gravity.acceleration=0",)
    return build_scene(few(_paper(scenario), 1, *sets), fluid, velocity)


def place(scene: Scene, positions, velocities, **changes) -> Scene:
    """The same scene with particles at ``positions`` (m) moving at ``velocities`` (m/s)."""
    return dataclasses.replace(
        scene, positions=np.array(positions, float), velocities=np.array(velocities, float), **changes
    )


def floor_scene(scenario: Scenario | None = None, gap: float = BOUNCE_GAP, **changes) -> Scene:
    """One particle ``gap`` (m) above the floor at 1 m/s down; no gravity, no fluid.
    ``changes`` replace scene fields (``stiffness``, ``damping``)."""
    base = one_particle(gravity=False, scenario=scenario)
    r = float(base.radius[0])
    return place(base, [[base.width / 2, r + gap]], [[0.0, -1.0]], **changes)


def pair_scene(scenario: Scenario | None = None, gap: float = BOUNCE_GAP) -> Scene:
    """Two particles ``gap`` (m) apart, head-on along x at 1 and −0.5 m/s (unequal
    speeds, so the total momentum is not zero); no gravity, no fluid."""
    base = build_scene(few(_paper(scenario), 2, "gravity.acceleration=0"), "none")
    r, c, h = float(base.radius[0]), base.width / 2, base.height / 2
    return place(base, [[c - r - gap / 2, h], [c + r + gap / 2, h]], [[1.0, 0.0], [-0.5, 0.0]])


def rise_scene(scenario: Scenario | None = None, fluid: str = "liquid", velocity: float = 0.0) -> Scene:
    """One particle at rest on the floor, in an upward flow of ``velocity`` (m/s)."""
    base = one_particle(fluid, velocity, scenario=scenario)
    r = float(base.radius[0])
    return place(base, [[base.width / 2, r]], [[0.0, 0.0]])


def bed_scene(scenario: Scenario | None = None, fluid: str | None = "liquid", velocity: float = 0.0) -> Scene:
    """The scenario's bed as it packs it, in ``fluid`` flowing up at ``velocity`` (m/s)."""
    return build_scene(_paper(scenario), fluid or "none", velocity)


# --- measurements of a placed scene ------------------------------------------------


class _Until(Operation):
    """Stops the run after the first step at which ``over(positions, velocities)`` holds."""

    every = 1

    def __init__(self, over):
        self.over = over

    def apply(self, sim) -> bool:
        return sim.taken > 0 and bool(self.over(sim.positions(), sim.velocities()))


def _step_until(engine, over, max_steps: int) -> Simulation | None:
    """Step ``engine`` (built for ``engine.scene``) until ``over``; the simulation,
    or None when the engine lost a particle or ``max_steps`` passed first."""
    stop = _Until(over)
    sim = Simulation(engine.scene, engine, operations=[stop])
    if sim.run(max_steps) or sim.stopped_by is not stop:
        return None
    return sim


def floor_bounce(engine, radius: float, max_steps: int = 10**6) -> float:
    """e = v_up / v_down of one bounce on the floor, measured once the contact is over
    (centre above R, in m, and moving up). No gravity, so both speeds are exact."""
    v0 = -engine.velocities()[0, 1]
    sim = _step_until(engine, lambda p, v: p[0, 1] > radius and v[0, 1] > 0, max_steps)
    return math.nan if sim is None else sim.velocities()[0, 1] / v0


def pair_bounce(engine, radius: float, mass, max_steps: int = 10**6) -> tuple[float, float]:
    """(e, |ΔP|/|P|) of a head-on pair along x, once the two have parted (radius in
    m, mass (2,) in kg)."""
    v = engine.velocities()
    p0 = float(mass @ v[:, 0])
    rel0 = v[0, 0] - v[1, 0]
    sim = _step_until(engine, lambda x, v: x[1, 0] - x[0, 0] > 2 * radius and v[1, 0] - v[0, 0] > 0, max_steps)
    if sim is None:
        return math.nan, math.nan
    v = sim.velocities()
    return (v[1, 0] - v[0, 0]) / rel0, abs(float(mass @ v[:, 0]) - p0) / abs(p0)


def rise_curve(engine, every: int, samples: int) -> tuple[np.ndarray, np.ndarray, str | None]:
    """(t in s, first particle's height y in m, failure) every ``every`` steps, ``samples``
    times after the start; a failed run stops its curve at the last good sample."""
    sim = Simulation(engine.scene, engine)
    y = [float(sim.positions()[0, 1])]
    reason = None
    for _ in range(samples):
        reason = sim.run(every)
        if reason:
            break
        y.append(float(sim.positions()[0, 1]))
    return np.arange(len(y)) * every * engine.dt, np.array(y), reason


def stokes_rise_exact(t, y0, v_f, v_t, tau):
    """y(t) (m) of a particle released at rest at y0 (m) in an upward flow v_f (m/s),
    Stokes drag: terminal velocity v_t (m/s), relaxation time tau (s)."""
    return y0 + (v_f - v_t) * (t - tau * (1 - np.exp(-np.asarray(t) / tau)))


# --- the bed -----------------------------------------------------------------------


def _settle(sim: Simulation, t_end: float, clock: Clock | None) -> str | None:
    """Run ``t_end`` s; add the engine's wall time and the simulated time to ``clock``."""
    steps = int(round(t_end / sim.engine.dt))
    reason = sim.run(steps)
    if clock is not None:
        clock.wall += sim.wall
        clock.simulated += steps * sim.engine.dt  # a failed run stops early: an upper bound on its cost
    return reason


def bed_height(
    scenario: Scenario | None, fluid: str | None, t_end: float, method: Method = Method(), clock: Clock | None = None
) -> tuple[float, str | None]:
    """(mean centre height in m after ``t_end`` s at v_f = 0, failure; nan when it failed)."""
    scenario = _paper(scenario)
    scene = bed_scene(scenario, fluid, 0.0)
    sim = Simulation(scene, method.build(scenario, scene))
    reason = _settle(sim, t_end, clock)
    return (math.nan if reason else float(sim.positions()[:, 1].mean())), reason


def bed_rise(
    scenario: Scenario | None,
    fluid: str,
    velocity: float,
    t_end: float,
    method: Method = Method(),
    clock: Clock | None = None,
) -> tuple[float, str | None]:
    """(centroid rise in diameters after ``t_end`` s at ``velocity`` m/s, failure; inf when it failed)."""
    scenario = _paper(scenario)
    scene = bed_scene(scenario, fluid, velocity)
    sim = Simulation(scene, method.build(scenario, scene))
    h0 = float(sim.positions()[:, 1].mean())
    reason = _settle(sim, t_end, clock)
    if reason:
        return math.inf, reason
    return (float(sim.positions()[:, 1].mean()) - h0) / scene.diameter, None


def bisect_fluidization(rise, v_t: float, iterations: int, trace: list | None = None) -> float:
    """Bisect the fluid velocity (m/s) in :data:`U_MF_BRACKET` × v_t.

    ``rise(velocity)`` gives the bed centroid's rise (in diameters) after the run;
    fluidized means a rise of more than :data:`FLUIDIZED_RISE`. Returns the midpoint
    of the last bracket; ``trace`` gets each (velocity, rise).
    """
    lo, hi = U_MF_BRACKET[0] * v_t, U_MF_BRACKET[1] * v_t
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        r = rise(mid)
        if trace is not None:
            trace.append((mid, r))
        if r > FLUIDIZED_RISE:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def minimum_fluidization(
    scenario: Scenario | None,
    fluid: str,
    v_t: float,
    t_end: float,
    iterations: int,
    method: Method = Method(),
    trace: list | None = None,
    clock: Clock | None = None,
) -> tuple[float, list[str]]:
    """(u_mf in m/s, failures) of the scenario's bed on ``method``: :func:`bisect_fluidization`
    of :func:`bed_rise` over runs of ``t_end`` s. A run that fails counts as fluidized
    and is listed in the failures."""
    failures = []

    def rise(v):
        r, reason = bed_rise(scenario, fluid, v, t_end, method, clock)
        if reason:
            failures.append(f"u_mf at v_f={v:.4g} m/s: {reason}")
        return r

    return bisect_fluidization(rise, v_t, iterations, trace), failures


# --- species and friction ------------------------------------------------------------


def two_species(
    scenario: Scenario | None,
    a: tuple[int, float, float],
    b: tuple[int, float, float],
    *overrides: str,
    names: tuple[str, str] = ("A", "B"),
) -> Scenario:
    """The scenario's box, contact and fluids with a bed of two species, ``a`` then
    ``b``, each (count, diameter m, density kg/m³); ``overrides`` as ``--set``."""
    tables = [{"name": name, "count": n, "diameter": d, "density": rho} for name, (n, d, rho) in zip(names, (a, b))]
    return _paper(scenario).with_species(tables, *overrides)


def unequal_pair_scene(scenario: Scenario | None = None, size_ratio: float = 2.0, gap: float = BOUNCE_GAP) -> Scene:
    """A head-on pair of one particle of the scenario's and one ``size_ratio`` times
    as wide, of the same density (mass ratio size_ratio³: 8 for 2), at 1 and −0.5 m/s
    along x; no gravity, no fluid."""
    sc = _paper(scenario)
    d, rho = sc.particles.diameter, sc.particles.density
    w, h = sc.box.width, sc.box.height
    two = two_species(
        sc,
        (1, d, rho),
        (1, size_ratio * d, rho),
        'particles.packing="explicit"',
        f"particles.positions={[[w / 4, h / 2], [3 * w / 4, h / 2]]!r}",
        "gravity.acceleration=0",
    )
    base = build_scene(two, "none")
    r0, r1 = base.radius
    c = w / 2
    return place(base, [[c - r0 - gap / 2, h / 2], [c + r1 + gap / 2, h / 2]], [[1.0, 0.0], [-0.5, 0.0]])


def species_floor_scene(scenario: Scenario | None = None, size_ratio: float = 2.0, gap: float = BOUNCE_GAP) -> Scene:
    """The two particles of :func:`unequal_pair_scene`, far apart, each ``gap`` (m)
    above the floor at 1 m/s down; no gravity, no fluid."""
    base = unequal_pair_scene(scenario, size_ratio, gap)
    r = base.radius
    return place(base, [[base.width / 4, r[0] + gap], [3 * base.width / 4, r[1] + gap]], [[0.0, -1.0], [0.0, -1.0]])


def floor_bounces(engine, max_steps: int = 10**6) -> np.ndarray:
    """e = v_up / v_down of each particle's bounce on the floor, each taken once its
    contact is over (centre above R, moving up); no gravity, so both speeds are exact."""
    r = engine.scene.radius
    v0 = -engine.velocities()[:, 1]
    done = np.full(len(r), np.nan)

    def over(p, v):
        up = (p[:, 1] > r) & (v[:, 1] > 0) & np.isnan(done)
        done[up] = v[up, 1] / v0[up]
        return not np.isnan(done).any()

    _step_until(engine, over, max_steps)
    return done


def rolling_scene(scenario: Scenario | None = None, friction: float = 0.5, v0: float = 0.5) -> Scene:
    """One of the scenario's particles resting on the floor (at its static overlap
    m g/k) and sliding along it at ``v0`` (m/s) with no spin, Coulomb ``friction``;
    no fluid."""
    sc = _paper(scenario).with_overrides(f"contact.friction={friction!r}")
    base = build_scene(few(sc, 1), "none")
    r, m = float(base.radius[0]), float(base.mass[0])
    return place(base, [[4 * r, r - m * base.gravity / base.stiffness]], [[v0, 0.0]])


def rolling_curve(engine, samples: int, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, str | None]:
    """(t s, v_x m/s, spin ω rad/s, failure) of the first particle, ``samples`` times
    over ``t_end`` s after the start."""
    sim = Simulation(engine.scene, engine)
    every = max(1, int(round(t_end / samples / engine.dt)))
    t, v, w = [0.0], [float(sim.velocities()[0, 0])], [float(engine.angular_velocities()[0])]
    reason = None
    while sim.t < t_end and not reason:
        reason = sim.run(every)
        t.append(sim.t)
        v.append(float(sim.velocities()[0, 0]))
        w.append(float(engine.angular_velocities()[0]))
    return np.array(t), np.array(v), np.array(w), reason


def rolling_start(t, v, w, radius: float, v0: float, tolerance: float = 0.01) -> float:
    """The first time (s) the contact point's slip v + ωR falls below ``tolerance`` × v0."""
    slip = np.abs(np.asarray(v) + np.asarray(w) * radius)
    below = np.flatnonzero(slip < tolerance * v0)
    return float(t[below[0]]) if len(below) else math.nan


def poured_voidage(scenario: Scenario | None, friction: float, engine: str | None = None) -> float:
    """The mean 3D voidage (:func:`pymunkbed.drag.bed_voidage`) of the scenario's bed
    poured (packing = "poured") at Coulomb ``friction`` on ``engine``."""
    from .drag import bed_voidage

    sc = _paper(scenario).with_overrides(
        'particles.packing="poured"', f"contact.friction={friction!r}", *((f'run.engine="{engine}"',) if engine else ())
    )
    scene = build_scene(sc, "none")
    return bed_voidage(scene.positions, scene.radius, scene.width)
