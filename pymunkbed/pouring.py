"""``packing = "poured"``: the particles fall under gravity, with no fluid, on the
scenario's own engine, until they settle; the settled bed is cached.

The particles start at rest, placed at random (largest first) in a box as wide
as the scenario's and tall enough to hold them at an area fraction of
:data:`START_FRACTION` (the scenario's own height, or more: the walls are the
box's, extended upward). They are **settled** once the fastest particle moves
slower than :data:`SETTLED_SPEED` × √(g d_min) at :data:`SETTLED_CHECKS`
checks in a row, one every :data:`CHECK_INTERVAL` s, after the time a particle
takes to fall the start box's height. A bed that is not settled after
:data:`MAX_TIME` s, or that settles taller than the box, is an error.

The settled positions are cached in ``$PYMUNKBED_CACHE`` (default
``~/.cache/pymunkbed``) under the scenario's digest, the seed and the pymunkbed
version, so the runs of a sweep pour once.
"""

from __future__ import annotations

import math
import os
import time
from contextlib import contextmanager
from contextvars import ContextVar
from functools import partial
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__, placement
from .costs import cache_root
from .forces import Gravity
from .operations import Operation, Reporter
from .packing import random_positions_mixed
from .scenario import Scenario, ScenarioError

START_FRACTION = 0.35
SETTLED_SPEED = 0.01
SETTLED_CHECKS = 3
CHECK_INTERVAL = 0.02  # s
MAX_TIME = 30.0  # s
SAY_EVERY = 2.0  # s of wall time between the pour's progress lines

#: Who is told of a pour (a line each :data:`SAY_EVERY` s), where someone asked: see :func:`telling`.
_LISTENER: ContextVar[Callable[[str], None] | None] = ContextVar("pour_listener", default=None)


@contextmanager
def telling(say: Callable[[str], None]):
    """Within it, a pour says that it starts, what it is at every :data:`SAY_EVERY` s of
    wall time, and when it is done, each as one line to ``say``: a pour of a large bed
    takes minutes, and the cost line of the run comes after it."""
    token = _LISTENER.set(say)
    try:
        yield
    finally:
        _LISTENER.reset(token)


class _Telling(Reporter):
    """The pour's progress, in bed time and the fastest particle's speed against the limit."""

    def __init__(self, say, stop):
        # At the settle check's own steps: the pour's chunks, and so its bed, are as without it.
        self.say, self.stop, self.every, self.last = say, stop, stop.every, time.monotonic()

    def report(self, sim) -> None:
        now = time.monotonic()
        if now - self.last >= SAY_EVERY:
            self.last = now
            self.say(
                f"pouring: t = {sim.t:.3g} s of bed time, fastest particle {self.stop.speed:.3g} m/s "
                f"(settled below {self.stop.limit:.3g} m/s)"
            )


def cache_dir() -> Path:
    """Where poured beds are kept: ``poured`` in :func:`pymunkbed.costs.cache_root`."""
    return cache_root() / "poured"


class Settled(Operation):
    """Stops the run once the bed has settled (see the module notes)."""

    def __init__(self, scene, dt: float, t_fall: float):
        self.every = max(1, int(round(CHECK_INTERVAL / dt)))
        self.limit = SETTLED_SPEED * math.sqrt(scene.gravity * 2 * float(scene.radius.min()))
        self.t_fall, self.calm, self.speed = t_fall, 0, math.inf

    def apply(self, sim) -> bool:
        v = sim.velocities()
        self.speed = float(np.sqrt((v * v).sum(axis=1)).max())
        self.calm = self.calm + 1 if self.speed < self.limit and sim.t >= self.t_fall else 0
        return self.calm >= SETTLED_CHECKS


@partial(placement.register, "poured")
def poured_positions(scenario: Scenario, radius: np.ndarray, mass: np.ndarray, species, seed: int) -> np.ndarray:
    """The settled bed's positions (N, 2) in m, from the cache or poured now."""
    path = cache_dir() / f"{scenario.digest()}-{seed}-{__version__}.npy"
    try:
        cached = np.load(path)
        if cached.shape == (len(radius), 2):
            return cached
    except (OSError, ValueError):
        pass
    positions = _pour(scenario, radius, mass, species, seed)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npy")
        np.save(tmp, positions)
        os.replace(tmp, path)  # atomic: parallel sweep points never read half a file
    except OSError:
        pass  # no cache: the bed is poured again next time
    return positions


def _pour(scenario: Scenario, radius, mass, species, seed: int) -> np.ndarray:
    from .preparation import choose_engine, stability_check  # preparation builds on scenes: import late
    from .scene import Scene, contact_damping
    from .simulation import Simulation

    box, g, where = scenario.box, scenario.gravity, f"{scenario.source}: [particles] packing: poured"
    area = float((math.pi * radius**2).sum())
    height = max(box.height, area / (START_FRACTION * box.width))
    start = random_positions_mixed(radius, box.width, height, seed)
    c = scenario.contact
    scene = Scene(
        width=box.width,
        height=height,
        thickness=box.thickness,
        radius=radius,
        mass=mass,
        positions=start,
        velocities=np.zeros_like(start),
        forces=[Gravity(mass, g)],
        stiffness=c.stiffness,
        damping=contact_damping(scenario, mass),
        gravity=g,
        particle_density=scenario.particles.density,
        species=species if scenario.particles.mixed else None,
        species_names=tuple(s.name for s in scenario.particles.species),
        friction=c.friction,
    )
    choice = choose_engine(scenario, scene)
    substeps, _, refused = stability_check(scenario, scene, choice, "auto")
    if refused:
        raise ScenarioError(f"{where}: {refused}")
    engine = choice.build(scene, substeps)
    t_fall = math.sqrt(2 * height / g)
    stop = Settled(scene, engine.dt, t_fall)
    say = _LISTENER.get()
    reporters = [] if say is None else [_Telling(say, stop)]
    if say is not None:
        say(
            f"pouring the bed: {len(radius):,} particles falling until they settle (at most {MAX_TIME:g} s of "
            f"bed time); poured once, then kept in {cache_dir()}"
        )
    started = time.monotonic()
    sim = Simulation(scene, engine, substeps=substeps, operations=[stop], reporters=reporters)
    reason = sim.run(int(math.ceil(MAX_TIME / choice.dt)))
    if reason == "interrupted":
        raise KeyboardInterrupt("while pouring the bed: nothing was kept, and the same command pours it again")
    if reason:
        raise ScenarioError(f"{where}: the bed failed while settling: {reason}")
    if sim.stopped_by is not stop:
        raise ScenarioError(
            f"{where}: the bed did not settle in {MAX_TIME:g} s (fastest particle "
            f"{stop.speed:.3g} m/s, settled below {stop.limit:.3g} m/s)"
        )
    if say is not None:
        say(f"poured: settled at t = {sim.t:.3g} s of bed time, in {time.monotonic() - started:.3g} s")
    pos = sim.positions()
    top = float((pos[:, 1] + radius).max())
    if top > box.height:
        raise ScenarioError(f"{where}: the settled bed is {top:.4g} m high, taller than the box ({box.height:g} m)")
    return pos
