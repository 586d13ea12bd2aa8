"""What the plugin registries (engines, fluid models) share: loading their plugins."""

from __future__ import annotations

from importlib import import_module, metadata
from typing import Callable


def load(modules: tuple[str, ...], group: str, registered: dict, register: Callable) -> None:
    """Import the built-in plugin ``modules`` (each registers itself), then register
    the entry points of ``group`` whose names are not in ``registered`` yet. The
    built-in ones then come first in ``registered``, in the order of ``modules``,
    however early one of them was imported by itself."""
    for module in modules:
        import_module(module)

    def rank(item) -> int:
        where = item[1].__module__
        return next((k for k, m in enumerate(modules) if where == m or where.startswith(m + ".")), len(modules))

    ordered = sorted(registered.items(), key=rank)  # stable: the others keep their order
    registered.clear()
    registered.update(ordered)
    for ep in metadata.entry_points(group=group):
        if ep.name not in registered:
            register(ep.name, ep.load())
