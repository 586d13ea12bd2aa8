"""Where a bed's particles start, by ``[particles] packing``: a registry of placements.

A placement is ``place(scenario, radius, mass, species, seed) -> positions``:
``radius`` (m) and ``mass`` (kg) per particle, ``species`` each particle's species
index, and it returns the centres, (N, 2) in m. ``lattice``, ``random`` and
``explicit`` are here; ``poured`` runs an engine, so its module
(:mod:`pymunkbed.pouring`) registers it and is loaded only when a scene asks for it.
"""

from __future__ import annotations

from importlib import import_module
from typing import Callable

import numpy as np

from .packing import lattice_positions, random_positions, random_positions_mixed

_PLACEMENTS: dict[str, Callable] = {}
# Placements that build on scenes and engines (a higher layer): imported by name on first use.
_LATER = {"poured": "pymunkbed.pouring"}


def register(name: str, place: Callable) -> Callable:
    """Make ``place`` the placement ``[particles] packing = name`` selects."""
    _PLACEMENTS[name] = place
    return place


def available() -> tuple[str, ...]:
    """Every placement's name, those loaded on first use included."""
    return tuple(_PLACEMENTS) + tuple(n for n in _LATER if n not in _PLACEMENTS)


def place(name: str, scenario, radius: np.ndarray, mass: np.ndarray, species: np.ndarray, seed: int) -> np.ndarray:
    """The starting centres (N, 2) in m of placement ``name``."""
    if name not in _PLACEMENTS and name in _LATER:
        import_module(_LATER[name])  # it registers itself
    return _PLACEMENTS[name](scenario, radius, mass, species, seed)


def _lattice(scenario, radius, mass, species, seed):
    # Species of one size fill the lattice in the order listed, the first on the floor.
    box = scenario.box
    return lattice_positions(len(radius), box.width, box.height, float(2 * radius[0]))


def _explicit(scenario, radius, mass, species, seed):
    return np.array(scenario.particles.positions, dtype=float).reshape(len(radius), 2)


def _random(scenario, radius, mass, species, seed):
    box = scenario.box
    if np.all(radius == radius[0]):
        return random_positions(len(radius), box.width, box.height, float(2 * radius[0]), seed)
    return random_positions_mixed(radius, box.width, box.height, seed)


register("lattice", _lattice)
register("random", _random)
register("explicit", _explicit)
