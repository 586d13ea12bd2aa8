"""What every engine declares, and the small interface the step loop drives.

An engine is one class in one module, registered with
:func:`pymunkbed.engines.register`. Before a run it answers, as class methods:

- its ``name`` and the scenario section it owns (``section``), with its
  ``options`` (:class:`Option`: key, kind, default, help and an optional CLI flag);
- :meth:`Engine.default_dt`: its time step for a scene, and which key set it;
- :meth:`Engine.stability_limits`: what :func:`pymunkbed.stability.check` asks
  of it (wall thickness, whether contacts are resolved in time, the discrete
  restitution of its integrator, which limits bind);
- :meth:`Engine.summary_note`: what its line in ``pymunkbed run``'s output adds.

A built engine has:

- ``Engine(scene, dt, **options)``;
- ``advance(steps) -> str | None``: take ``steps`` steps of ``dt`` seconds; return
  None, or the reason the moment a particle is non-finite or outside the box (the
  state is kept as it was at that step); ``steps_taken`` says how many were taken;
- ``positions()``, ``velocities()``: (N, 2) arrays in particle order (m, m/s);
  ``angular_velocities()``: (N,) rad/s, zero where the scene has no friction;
- ``set_drag(coefficient, fluid_velocity)``: the per-particle fluid seam. Each
  particle i feels F_i = K_i (u_i − v_i), K (N,) in kg/s and u (N, 2) in m/s,
  integrated exactly over each step, until the next call;
- ``fuse(operation) -> bool``: take an every-N-steps operation into the engine's
  own loop (a compiled kernel, say) instead of having the
  :class:`~pymunkbed.simulation.Simulation` call it between chunks;
- ``info() -> dict``: settings worth recording in a summary;
- ``writes_output``: whether this process writes the run's files (False on all
  but one rank of an engine that runs under MPI, where every rank steps the
  same loop); ``ranks``: how many processes step the scene;
- ``library_seconds`` (optional): wall time spent inside the wrapped library's
  own step, so that ``pymunkbed bench`` can tell the engine's overhead from it;
- ``shared(value)``: ``value`` as the writing process has it, for a decision each
  process would otherwise take from its own clock (how many steps to time): under
  MPI every rank must take the same steps.
- ``state() -> dict`` and ``restore(state)``: everything needed to continue a run
  from where it is (a checkpoint), as a dict of numpy arrays, and back.

``advance``, ``positions`` and ``velocities`` are abstract: an engine without one
cannot be built. What an engine can do beyond them it declares in
``capabilities`` (:data:`CHECKPOINT`, :data:`SPECIES`, :data:`FRICTION`,
:data:`THREADS`, :data:`FUSED_DRAG`, :data:`EXPLICIT_EULER`), and the rest of
pymunkbed asks :meth:`Engine.can` instead of guessing from its methods or options.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np


@dataclass(frozen=True)
class Option:
    """One engine option: ``key`` in the engine's scenario section, its ``kind``
    (a scenario schema kind such as ``"posint"``, or a tuple of allowed strings),
    its ``default``, a ``help`` line (units included) and, if the command line
    has one, its ``flag`` (``"--integrator"``). ``init=False`` marks an option that
    only chooses dt (read by :meth:`Engine.default_dt`), not passed to the engine.
    ``added_later=True`` marks an option added after the first release whose default
    leaves every result as it was: at its default it is left out of a scenario's
    digest, so digests (and the caches they key) stay valid. ``bounds``: its physical
    range (a :class:`pymunkbed.errors.Bounds`), where it has one: outside it a
    scenario warns, or refuses."""

    key: str
    kind: Any
    default: Any
    help: str
    flag: str | None = None
    init: bool = True
    added_later: bool = False
    bounds: Any = None


def contact_dt(section: str, scene, options: dict, t_end: float | None = None) -> tuple[float, str]:
    """(dt in s, the keys that set it) for an engine that resolves each contact in time:
    ``[section] dt``, or when it is "auto" t_c / steps_per_contact, brought down to the
    nearest step that lands on ``t_end``."""
    if options["dt"] != "auto":
        return float(options["dt"]), f"[{section}] dt"
    t_c, n = scene.contact_duration(), options["steps_per_contact"]
    if not math.isfinite(t_c):  # over-damped: no rebound, so resolve the undamped half period
        t_c = math.pi / math.sqrt(scene.stiffness / (float(scene.mass.min()) / 2))
    step = t_c / n
    if t_end is not None and 0 < step < t_end:
        step = t_end / math.ceil(t_end / step)
    # Named by the keys that set it: a message about this dt is about them.
    return step, (f'[{section}] steps_per_contact (dt = "auto": t_c/{n:g}, t_c {t_c:.3g} s from [contact] stiffness)')


@dataclass(frozen=True)
class Limits:
    """What an engine is, as far as the time-step limits go (each engine builds its own).

    ``engine``: its name; ``integrator``: its integrator's name, where it has a choice.
    ``wall_thickness`` (m): its walls' thickness (0 for planes); ``wall_reach`` (m):
    how far a particle may move in one step before it is lost through a wall, and
    ``wall_label`` says why. ``resolves_contacts``: a spring contact resolved in
    time, so steps per contact and the overlap of the spring bind.
    ``contact_step(omega, zeta, dt)``: the 2×2 step matrix of the damped contact
    oscillator under its integrator (None: impulse contacts, whose restitution is
    exact at any dt). ``explicit_drag``: drag integrated explicitly, so dt ≤ τ_p
    binds. ``notes``: what a non-binding limit says about this engine, by finding
    name (``"steps_per_contact"``, ``"restitution"`` with ``{pair}`` and ``{wall}``
    fields, ``"stiffness"``)."""

    engine: str
    wall_thickness: float
    wall_reach: float
    wall_label: str
    resolves_contacts: bool
    contact_step: Callable[[float, float, float], np.ndarray] | None = None
    explicit_drag: bool = False
    integrator: str | None = None
    notes: tuple[tuple[str, str], ...] = ()

    def note(self, name: str) -> str:
        return dict(self.notes).get(name, "")


#: Capabilities an engine declares (``Engine.capabilities``):
#: ``state()``/``restore()``, so runs checkpoint and resume;
CHECKPOINT = "checkpoint"
#: beds of several species (unequal sizes and masses);
SPECIES = "species"
#: Coulomb friction at contacts ([contact] friction > 0), with spin;
FRICTION = "friction"
#: a ``threads`` option, whose results do not depend on it;
THREADS = "threads"
#: the scene's bed-drag refresh taken into its own loop (``fuse``);
FUSED_DRAG = "fused-drag"
#: the paper's explicit Euler among its integrators (:meth:`Engine.integrator_options`).
EXPLICIT_EULER = "explicit-euler"
CAPABILITIES = (CHECKPOINT, SPECIES, FRICTION, THREADS, FUSED_DRAG, EXPLICIT_EULER)


class Engine(ABC):
    """Base class of the engines. Subclasses set ``name``, ``section``, ``options``
    and ``capabilities``, and implement the stepping interface (see the module notes)."""

    name: ClassVar[str] = ""
    section: ClassVar[str] = ""
    options: ClassVar[tuple[Option, ...]] = ()
    #: What this engine can do beyond stepping a frictionless bed of one species (:data:`CAPABILITIES`).
    capabilities: ClassVar[frozenset[str]] = frozenset()
    #: Whether the section's defaults enter every scenario's digest (False: only where a
    #: scenario file sets the section). An engine added later says False, so that adding it
    #: changes no existing scenario's digest, nor the summaries that record it.
    digest_defaults: ClassVar[bool] = True
    #: The peak memory a particle adds to a run, bytes: the engine's arrays, the scene's
    #: and a sample's metrics, measured (:mod:`pymunkbed.memory`); None: not known, no
    #: estimate and no refusal.
    bytes_per_particle: ClassVar[float | None] = None

    # --- declared before a run -------------------------------------------------

    @classmethod
    def can(cls, capability: str) -> bool:
        """Whether this engine declares ``capability`` (one of :data:`CAPABILITIES`)."""
        if capability not in CAPABILITIES:
            raise ValueError(f"unknown engine capability {capability!r} (known: {', '.join(CAPABILITIES)})")
        return capability in cls.capabilities

    @classmethod
    def integrator_options(cls, integrator: str) -> dict | None:
        """The options that select ``integrator`` (e.g. ``"euler"``) on this engine, or
        None where it has no such integrator (the default: no choice of integrator)."""
        return None

    @classmethod
    def option_defaults(cls) -> dict:
        return {o.key: o.default for o in cls.options}

    @classmethod
    def resolve_options(cls, section: dict | None, overrides: dict | None = None) -> dict:
        """The options of one run: the scenario section's values (defaults where
        absent), with ``overrides`` (command line, Python keywords) on top.
        Unknown override keys raise ValueError naming the engine's options."""
        out = cls.option_defaults()
        out.update({k: v for k, v in (section or {}).items() if k in out and v is not None})
        for key, value in (overrides or {}).items():
            if key not in out:
                known = ", ".join(out) or "none"
                raise ValueError(f"engine {cls.name!r} has no option {key!r} (its options: {known})")
            if value is not None:
                out[key] = value
        return out

    @classmethod
    def declared(cls, options: dict) -> dict:
        """Those of ``options`` (key → value) that this engine declares: settings meant
        for several engines, each taking its own (``threads`` where there is one)."""
        keys = {o.key for o in cls.options}
        return {k: v for k, v in options.items() if k in keys}

    @classmethod
    def init_options(cls, options: dict) -> dict:
        """The options the constructor takes (those with ``init``)."""
        keep = {o.key for o in cls.options if o.init}
        return {k: v for k, v in options.items() if k in keep}

    @classmethod
    def refusal(cls, scene, options: dict) -> str | None:
        """What of ``scene`` this engine cannot do, as a one-line reason naming the key
        at fault, or None. Refused scenes are never approximated silently."""
        return None

    @classmethod
    def default_dt(cls, scene, options: dict, run_dt: float, t_end: float | None = None) -> tuple[float, str]:
        """(dt in s, the key that set it) for ``scene``: by default the scenario's
        ``[run] dt`` (``run_dt``). ``t_end`` (s) lets an automatic dt land on it."""
        return float(run_dt), "[run] dt"

    @classmethod
    def stability_limits(cls, scene, options: dict):
        """The :class:`Limits` of this engine and options."""
        raise NotImplementedError

    @classmethod
    def fidelity_settings(cls, scene, quick: bool) -> list[dict]:
        """The settings ``pymunkbed tradeoff`` measures on this engine, cheapest
        method first: each ``{"options": {...}, "dt": s}``, and ``"reference": True``
        on the one (if any) converged enough to be the reference of observables
        that have no analytic value. ``quick`` asks for a small grid."""
        return []

    @classmethod
    def summary_note(cls, summary: dict) -> str:
        """Text appended to the run's one-line summary (empty by default)."""
        return ""

    @classmethod
    def label(cls, options: dict) -> str:
        """The engine and the options that name its method, for headers."""
        return cls.name

    # --- a built engine ----------------------------------------------------------

    steps_taken: int = 0
    writes_output: bool = True
    ranks: int = 1

    @abstractmethod
    def advance(self, steps: int) -> str | None:
        """Take ``steps`` steps of dt; None, or why the run must stop (see the module notes)."""

    @abstractmethod
    def positions(self) -> np.ndarray:
        """Centres (N, 2), m, in particle order."""

    @abstractmethod
    def velocities(self) -> np.ndarray:
        """Velocities (N, 2), m/s, in particle order."""

    def fuse(self, operation) -> bool:
        """Run ``operation`` inside this engine's own loop; False: it cannot."""
        return False

    def overlapping_pairs(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The pairs (i < j, particle numbers) whose discs overlap now, from the engine's
        own neighbour search, or None: the timeseries then finds them itself (a k-d
        tree, O(N log N) a sample)."""
        return None

    def angular_velocities(self):
        """Spin ω (N,), rad/s, counter-clockwise: zero for particles that do not rotate."""
        return np.zeros(self.scene.n)

    def set_drag(self, coefficient, fluid_velocity) -> None:
        raise NotImplementedError(f"engine {self.name!r} has no per-particle drag")

    def info(self) -> dict:
        return {}

    def shared(self, value: float) -> float:
        return value

    def state(self) -> dict:
        """Everything this engine needs to continue from where it is, as a dict of
        numpy arrays (a checkpoint holds it). An engine that draws random numbers
        while stepping includes its generator's state; the built-in ones draw none."""
        raise NotImplementedError(f"engine {self.name!r} cannot save its state (no checkpoints)")

    def restore(self, state: dict) -> None:
        """Continue from ``state``, taken by :meth:`state` from an engine built for the
        same scene, dt and options."""
        raise NotImplementedError(f"engine {self.name!r} cannot restore a state (no checkpoints)")
