"""Fluid models: how the fluid a scene's particles move through is found, chosen by
``[flow] coupling``. Each is a :class:`~pymunkbed.fluids.base.FluidModel`
subclass, registered by name::

    from pymunkbed import fluids
    fluids.register("my-fluid", MyFluid)
    fluids.available()           # ('none', 'darcy', 'my-fluid')

Packages register theirs through the entry-point group ``pymunkbed.fluids``
(``my-fluid = "mypkg.fluid:MyFluid"``). ``none`` (the default) imposes the flow
through the scenario's drag law, as the paper does; ``darcy`` solves a fluid of
the scene's own on a grid. Nothing outside this package names a model or asks
what it is.
"""

from __future__ import annotations

from .. import plugins
from .base import FluidModel

ENTRY_POINT_GROUP = "pymunkbed.fluids"
DEFAULT = "none"  # [flow] coupling when a scenario names none: the flow imposed, as in the paper

_REGISTRY: dict[str, type[FluidModel]] = {}
_BUILTIN = ("pymunkbed.fluids.imposed", "pymunkbed.fluids.darcy")
_loaded = False


def register(name: str, cls: type[FluidModel]) -> type[FluidModel]:
    """Make ``cls`` the fluid model ``[flow] coupling = name`` chooses (``cls.name``
    is set to it). Returns ``cls``."""
    if not (isinstance(cls, type) and issubclass(cls, FluidModel)):
        raise TypeError(f"fluid model {name!r}: {cls!r} is not a subclass of pymunkbed.fluids.FluidModel")
    for other, known in _REGISTRY.items():
        if other != name and cls.section is not None and known.section == cls.section:
            raise ValueError(f"fluid model {name!r}: section [{cls.section}] is already fluid model {other!r}'s")
    cls.name = name
    _REGISTRY[name] = cls
    return cls


def unregister(name: str) -> None:
    """Remove fluid model ``name`` (a test's or a notebook's); unknown names are ignored."""
    _REGISTRY.pop(name, None)


def _load() -> None:
    """Import the built-in models and the entry points, once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    plugins.load(_BUILTIN, ENTRY_POINT_GROUP, _REGISTRY, register)


def available() -> tuple[str, ...]:
    """Every fluid model's name, in registration order."""
    _load()
    return tuple(_REGISTRY)


def get(name: str) -> type[FluidModel]:
    """The fluid model registered as ``name``; ValueError for an unknown one."""
    _load()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown fluid model {name!r}; known: {', '.join(available())}") from None


def default_model() -> FluidModel:
    """The model of a scene built by hand, with its drag among its forces: the
    :data:`DEFAULT` model's class called with no arguments."""
    return get(DEFAULT)()


def files() -> tuple[str, ...]:
    """The files the models write into a run's folder (``FluidModel.files``), each once."""
    _load()
    return tuple(dict.fromkeys(f for cls in _REGISTRY.values() for f in cls.files))


def sections() -> dict[str, type[FluidModel]]:
    """Every fluid model that owns a scenario section, by that section."""
    _load()
    return {cls.section: cls for cls in _REGISTRY.values() if cls.section is not None}


def tables() -> dict[str, tuple[str, dict]]:
    """The tables the models read beyond their sections, by dotted name
    (``"flow.inlet"``): each the model's name and the table's keys."""
    _load()
    return {table: (name, keys) for name, cls in _REGISTRY.items() for table, keys in cls.tables.items()}


__all__ = [
    "FluidModel",
    "DEFAULT",
    "ENTRY_POINT_GROUP",
    "register",
    "unregister",
    "available",
    "get",
    "default_model",
    "files",
    "sections",
    "tables",
]
