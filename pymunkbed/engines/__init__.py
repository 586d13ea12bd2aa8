"""Engines: interchangeable platforms that advance a :class:`~pymunkbed.scene.Scene`.

Each engine is one class, a subclass of :class:`~pymunkbed.engines.base.Engine`,
that declares its own options, default dt and stability limits. Engines are
registered by name::

    from pymunkbed import engines
    engines.register("my-engine", MyEngine)
    engines.available()          # ('pymunk', 'spring-dashpot', 'my-engine')

Packages register theirs through the entry-point group ``pymunkbed.engines``
(``my-engine = "mypkg.engine:MyEngine"``). Only engine modules import pymunk;
nothing outside this package names an engine.

An engine that cannot run here (an optional extra not installed) is registered
with ``missing=`` the one-line reason: its scenario section is still known, it is
left out of :func:`available`, and :func:`get` raises :class:`EngineUnavailable`
with that reason.
"""

from __future__ import annotations

from .. import plugins
from .base import CAPABILITIES, CHECKPOINT, EXPLICIT_EULER, FRICTION, FUSED_DRAG, SPECIES, THREADS, Engine, Option

ENTRY_POINT_GROUP = "pymunkbed.engines"
DEFAULT = "pymunk"  # a scenario's [run] engine when it names none: the paper's scene on Chipmunk

_REGISTRY: dict[str, type[Engine]] = {}
_MISSING: dict[str, str] = {}  # engines registered but unable to run here, with the reason
_BUILTIN = ("pymunkbed.engines.pymunk_engine", "pymunkbed.engines.spring_dashpot", "pymunkbed.engines.lammps_engine")
_loaded = False


class EngineUnavailable(ValueError):
    """An engine that is registered but cannot run here; the message says why and
    what to install."""


def register(name: str, cls: type[Engine], missing: str | None = None) -> type[Engine]:
    """Make ``cls`` available as engine ``name`` (``cls.name`` is set to it).
    Returns ``cls``, so it can be used as ``register("x", X)`` at a module's end.
    ``missing``: the one-line reason it cannot run here (None: it can)."""
    if not (isinstance(cls, type) and issubclass(cls, Engine)):
        raise TypeError(f"engine {name!r}: {cls!r} is not a subclass of pymunkbed.engines.Engine")
    if not cls.section:
        raise TypeError(f"engine {name!r}: declares no scenario section")
    for other, known in _REGISTRY.items():
        if other != name and known.section == cls.section:
            raise ValueError(f"engine {name!r}: section [{cls.section}] is already engine {other!r}'s")
    cls.name = name
    _REGISTRY[name] = cls
    _MISSING.pop(name, None)
    if missing:
        _MISSING[name] = missing
    return cls


def unregister(name: str) -> None:
    """Remove engine ``name`` (a test's or a notebook's); unknown names are ignored."""
    _REGISTRY.pop(name, None)
    _MISSING.pop(name, None)


def _load() -> None:
    """Import the built-in engines and the entry points, once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    plugins.load(_BUILTIN, ENTRY_POINT_GROUP, _REGISTRY, register)


def available() -> tuple[str, ...]:
    """The names of every engine that can run, in registration order."""
    _load()
    return tuple(name for name in _REGISTRY if name not in _MISSING)


def unavailable() -> dict[str, str]:
    """Engines registered but unable to run here, each with the one-line reason."""
    _load()
    return dict(_MISSING)


def get(name: str) -> type[Engine]:
    """The engine class registered as ``name``; ValueError for an unknown one,
    :class:`EngineUnavailable` (a ValueError) for one that cannot run here."""
    _load()
    if name in _MISSING:
        raise EngineUnavailable(_MISSING[name])
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown engine {name!r}; known: {', '.join(available())}") from None


def make_engine(name: str, scene, dt: float, **options) -> Engine:
    """Build engine ``name`` for ``scene`` at step ``dt`` (s), with ``options``
    (the engine's own; defaults for those not given)."""
    cls = get(name)
    return cls(scene, dt, **cls.init_options(cls.resolve_options(None, options)))


def sections() -> dict[str, type[Engine]]:
    """Every engine by the scenario section it owns (those that cannot run here too,
    so a scenario file that sets one still loads)."""
    _load()
    return {cls.section: cls for cls in _REGISTRY.values()}


__all__ = [
    "Engine",
    "Option",
    "DEFAULT",
    "EngineUnavailable",
    "register",
    "unregister",
    "available",
    "unavailable",
    "get",
    "make_engine",
    "sections",
    "ENTRY_POINT_GROUP",
    "CAPABILITIES",
    "CHECKPOINT",
    "EXPLICIT_EULER",
    "FRICTION",
    "FUSED_DRAG",
    "SPECIES",
    "THREADS",
]
