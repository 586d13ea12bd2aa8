"""Particle species: how many particles of each kind, and their sizes (SI units).

A scenario's bed is one or more species (``[[species]]``, or ``[particles]`` as
the one-species shorthand). Each has a ``count``, a ``density`` (kg/m³) and a
``diameter`` (m) that is a number or a distribution, drawn with the scenario's
seed:

- ``{ distribution = "lognormal", median = …, sigma = … }``: ln d is normal
  around ln(median) with standard deviation sigma;
- ``{ distribution = "uniform", min = …, max = … }``;
- ``{ sizes = […], fractions = […] }``: number fractions, summing to 1. The
  counts are N·f rounded by largest remainder, so they hold exactly; the order
  is shuffled with the seed.

Draws are clipped to [median/10, half the box's narrower side]
(:func:`clip_range`): no particle is below a tenth of the median, and none is
as wide as the box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

DISTRIBUTIONS = ("lognormal", "uniform")


@dataclass(frozen=True)
class Species:
    """One kind of particle: ``count`` spheres of ``density`` (kg/m³) whose
    ``diameter`` (m) is a number or a distribution table (see the module notes)."""

    name: str
    count: int
    diameter: Any
    density: float

    @property
    def nominal_diameter(self) -> float:
        """The species' typical diameter, m: the number, the median, the middle of
        a uniform range, or the number-weighted mean of discrete sizes."""
        return nominal(self.diameter)

    @property
    def sized(self) -> bool:
        """True when every particle of the species has the same diameter."""
        return not isinstance(self.diameter, dict) or len(set(self.diameter.get("sizes", ()))) == 1


def nominal(diameter) -> float:
    if not isinstance(diameter, dict):
        return float(diameter)
    if "sizes" in diameter:
        return float(np.dot(diameter["sizes"], diameter["fractions"]))
    if diameter["distribution"] == "lognormal":
        return float(diameter["median"])
    return 0.5 * (diameter["min"] + diameter["max"])


def clip_range(diameter, width: float, height: float) -> tuple[float, float]:
    """(smallest, largest) diameter a draw is clipped to, m."""
    return 0.1 * nominal(diameter), 0.5 * min(width, height)


def check_diameter(value, where: str, width: float, height: float) -> Any:
    """A diameter as given (a positive number, or a distribution table), checked.
    Returns it normalised (floats); raises ValueError whose message starts with
    the key at fault, relative to ``where`` (``"[species.small] diameter"``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, dict)):
        raise ValueError(f"{where}: must be a number or a distribution table, got {value!r}")
    if not isinstance(value, dict):
        return _positive(f"{where}", value)
    if "sizes" in value or "fractions" in value:
        extra = set(value) - {"sizes", "fractions"}
        if extra:
            raise ValueError(f"{where}: unknown key {sorted(extra)[0]!r} (sizes and fractions go together)")
        sizes, fractions = value.get("sizes"), value.get("fractions")
        for key, items in (("sizes", sizes), ("fractions", fractions)):
            if not isinstance(items, list) or not items:
                raise ValueError(f"{where}.{key}: must be a non-empty list of numbers, got {items!r}")
        if len(sizes) != len(fractions):
            raise ValueError(f"{where}.fractions: {len(fractions)} given for {len(sizes)} sizes")
        sizes = [_positive(f"{where}.sizes", s) for s in sizes]
        fractions = [_number(f"{where}.fractions", f) for f in fractions]
        if any(f < 0 for f in fractions):
            raise ValueError(f"{where}.fractions: must not be negative, got {fractions!r}")
        if abs(sum(fractions) - 1) > 1e-6:
            raise ValueError(f"{where}.fractions: must sum to 1, got {fractions!r} (sum {sum(fractions):.6g})")
        out = {"sizes": sizes, "fractions": fractions}
    else:
        kind = value.get("distribution")
        if kind not in DISTRIBUTIONS:
            raise ValueError(
                f"{where}.distribution: must be one of "
                + ", ".join(repr(k) for k in DISTRIBUTIONS)
                + f" (or sizes and fractions), got {kind!r}"
            )
        keys = ("median", "sigma") if kind == "lognormal" else ("min", "max")
        extra = set(value) - {"distribution", *keys}
        if extra:
            raise ValueError(f"{where}: unknown key {sorted(extra)[0]!r} for a {kind} distribution")
        out = {"distribution": kind}
        for key in keys:
            if key not in value:
                raise ValueError(f"{where}.{key}: missing")
            out[key] = _positive(f"{where}.{key}", value[key])
        if kind == "uniform" and not out["min"] < out["max"]:
            raise ValueError(f"{where}.max: must exceed min ({out['min']!r}), got {out['max']!r}")
    largest = max(out["sizes"]) if "sizes" in out else out.get("max", out.get("median"))
    if largest >= min(width, height):
        raise ValueError(f"{where}: must be smaller than the box, got {largest!r}")
    return out


def draw(diameter, count: int, rng: np.random.Generator, width: float, height: float) -> np.ndarray:
    """``count`` diameters (m) of one species, drawn from ``rng`` and clipped to
    :func:`clip_range`."""
    if not isinstance(diameter, dict):
        return np.full(count, float(diameter))
    if "sizes" in diameter:
        f = np.asarray(diameter["fractions"], dtype=float)
        f = f / f.sum() * count
        n = np.floor(f).astype(int)
        n[np.argsort(-(f - n), kind="stable")[: count - n.sum()]] += 1  # largest remainder
        return rng.permutation(np.repeat(np.asarray(diameter["sizes"], dtype=float), n))
    if diameter["distribution"] == "lognormal":
        d = diameter["median"] * np.exp(diameter["sigma"] * rng.standard_normal(count))
    else:
        d = rng.uniform(diameter["min"], diameter["max"], count)
    return np.clip(d, *clip_range(diameter, width, height))


def draw_all(species, seed: int, width: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Every particle's diameter (m) and species index, species after species.
    Each species draws from its own stream of ``seed``, so adding one leaves the
    others' sizes as they were."""
    diameters = [
        draw(s.diameter, s.count, np.random.default_rng([seed, i]), width, height) for i, s in enumerate(species)
    ]
    index = np.repeat(np.arange(len(species)), [s.count for s in species])
    return np.concatenate(diameters) if diameters else np.empty(0), index


def _number(where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: must be a finite number, got {value!r}")
    return float(value)


def _positive(where: str, value) -> float:
    value = _number(where, value)
    if value <= 0:
        raise ValueError(f"{where}: must be positive, got {value!r}")
    return value
