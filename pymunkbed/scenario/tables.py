"""Reading a scenario's sections and tables, each key checked against its kind and
range, and the checks between keys: the particles fit in the box, explicit
positions lie inside it, masses do not underflow, a contact is not over-damped."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import ScenarioError, ScenarioWarning
from ..species import Species, check_diameter
from .schema import MIXED_AREA_FRACTION, SPECIES_SCHEMA, all_ranges, check_value


def read_section(raw: dict, source: str, section: str, keys: dict) -> dict:
    """One section's values, checked against their kind and range, with defaults
    for the keys not given."""
    table = raw.get(section, {})
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [{section}] must be a table")
    for key in table:
        if key not in keys:
            raise ScenarioError(f"{source}: [{section}] unknown key {key!r}")
    limits = all_ranges().get(section, {})
    out = {}
    for key, (kind, required, default) in keys.items():
        where = f"[{section}] {key}"
        if key in table:
            out[key] = check_value(source, where, kind, table[key])
            if key in limits:
                limits[key].check(source, where, out[key])
        elif required:
            raise ScenarioError(f"{source}: {where}: missing")
        else:
            out[key] = default
    return out


def diameter_of(source: str, where: str, value, box: dict):
    try:
        return check_diameter(value, where, box["width"], box["height"])
    except ValueError as err:
        raise ScenarioError(f"{source}: {err}") from None


def read_species(raw: dict, source: str, box: dict) -> tuple[Species, ...] | None:
    """The [[species]] tables, checked; None when the scenario has none."""
    if "species" not in raw:
        return None
    tables = raw["species"]
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise ScenarioError(f"{source}: [[species]] must be a non-empty array of tables")
    out, names = [], set()
    for i, table in enumerate(tables):
        name = table.get("name")
        label = f"[species.{name}]" if isinstance(name, str) else f"[[species]] {i + 1}"
        kw = read_table(source, label, table, SPECIES_SCHEMA)
        if kw["name"] in names:
            raise ScenarioError(f"{source}: {label} name: {kw['name']!r} names two species")
        names.add(kw["name"])
        kw["diameter"] = diameter_of(source, f"{label} diameter", kw["diameter"], box)
        out.append(Species(**kw))
    return tuple(out)


def read_table(source: str, label: str, table: dict, schema: dict, ranges: dict | None = None) -> dict:
    """A table all of whose keys are required (a species', a fluid's), checked key by
    key, each against its physical range in ``ranges`` where given."""
    for key in table:
        if key not in schema:
            raise ScenarioError(f"{source}: {label} unknown key {key!r}")
    out = {}
    for key, (kind, _, _) in schema.items():
        if key not in table:
            raise ScenarioError(f"{source}: {label} {key}: missing")
        out[key] = check_value(source, f"{label} {key}", kind, table[key])
        if ranges is not None:
            ranges[key].check(source, f"{label} {key}", out[key])
    return out


def sample_interval(source: str, run: dict) -> float:
    """``[run] sample_interval``, or t_end/200 (at least dt) when not given."""
    if run["dt"] >= run["t_end"]:
        raise ScenarioError(f"{source}: [run] dt: must be less than t_end ({run['t_end']} s), got {run['dt']!r}")
    sample = run["sample_interval"] if run["sample_interval"] is not None else max(run["dt"], run["t_end"] / 200)
    if sample < run["dt"] or sample > run["t_end"]:
        raise ScenarioError(f"{source}: [run] sample_interval: must lie between dt and t_end, got {sample!r}")
    return sample


def check_fits(source: str, p: dict, box: dict, species: tuple[Species, ...], g: float) -> None:
    """The particles are smaller than the box, and as many fit in it: on the densest
    lattice for one size, and under :data:`MIXED_AREA_FRACTION` for mixed sizes."""
    from ..packing import lattice_capacity  # local import: packing needs no scenario
    from ..species import draw_all

    packing = p["packing"]
    if packing == "poured" and g <= 0:
        raise ScenarioError(f'{source}: [particles] packing: "poured" needs gravity ([gravity] acceleration > 0)')
    shorthand = len(species) == 1 and species[0].name == "particles"

    def key(s: Species) -> str:
        return "[particles] count" if shorthand else f"[species.{s.name}] count"

    sizes = {s.nominal_diameter for s in species}
    if len(sizes) == 1 and all(s.sized for s in species):
        d = sizes.pop()
        if d >= min(box["width"], box["height"]):
            raise ScenarioError(f"{source}: [particles] diameter: must be smaller than the box, got {d!r}")
        capacity = lattice_capacity(box["width"], box["height"], d)
        total = 0
        for s in species:
            total += s.count
            if total > capacity:
                with_others = "" if total == s.count else f" (with the other species, {total})"
                raise ScenarioError(
                    f"{source}: {key(s)}: {s.count} particles{with_others} do not fit in the box "
                    f"(at most {capacity} on the densest lattice)"
                )
        return
    if packing == "lattice":
        raise ScenarioError(
            f'{source}: [particles] packing: "lattice" needs particles of one size, and this bed '
            'has several; use "random" or "poured"'
        )
    # Mixed sizes: the drawn particles' area against what the packing can place.
    diameters, index = draw_all(species, p["seed"], box["width"], box["height"])
    limit, area = MIXED_AREA_FRACTION[packing], box["width"] * box["height"]
    filled = np.cumsum([float((math.pi / 4 * diameters[index == i] ** 2).sum()) for i in range(len(species))])
    for s, f in zip(species, filled):
        if f > limit * area:
            raise ScenarioError(
                f"{source}: {key(s)}: {s.count} particles do not fit in the box: the bed's area "
                f'fraction would be {f / area:.3g}, above {limit:g} for packing = "{packing}"'
            )


def check_explicit(source: str, p: dict, box: dict, species: tuple[Species, ...]) -> None:
    """Explicit positions: one per particle (species after species), inside the box,
    not overlapping."""
    where = f"{source}: [particles]"
    if p["packing"] != "explicit":
        if p["positions"] is not None:
            raise ScenarioError(f'{where} positions: only used with packing = "explicit"')
    else:
        pos = p["positions"]
        if pos is None:
            raise ScenarioError(f'{where} positions: missing (packing = "explicit" needs one [x, y] per particle)')
        if len(pos) != p["count"]:
            raise ScenarioError(f"{where} positions: {len(pos)} given for count = {p['count']}")
        from ..species import draw_all

        radii = draw_all(species, p["seed"], box["width"], box["height"])[0] / 2
        for i, (x, y) in enumerate(pos):
            r = radii[i]
            if not (r <= x <= box["width"] - r and r <= y <= box["height"] - r):
                raise ScenarioError(f"{where} positions: particle {i} at [{x}, {y}] is not inside the box")
            for j in range(i):
                xj, yj = pos[j]
                if (x - xj) ** 2 + (y - yj) ** 2 < (r + radii[j]) ** 2:
                    raise ScenarioError(f"{where} positions: particles {j} and {i} overlap")
    if p["velocities"] is not None and len(p["velocities"]) != p["count"]:
        raise ScenarioError(f"{where} velocities: {len(p['velocities'])} given for count = {p['count']}")


def check_derived(source: str, p: dict, box: dict, contact: dict) -> None:
    """Limits between keys: a particle whose mass or moment underflows, a box
    thinner than a particle, a contact damped past critical."""
    d, rho = p["diameter"], p["density"]
    mass = rho * math.pi * d**3 / 6
    if not (math.isfinite(mass) and mass * d * d / 8 > 1e-290):  # the moment m r²/2 too, for pymunk
        raise ScenarioError(
            f"{source}: [particles] diameter, density: a particle of {d:g} m at {rho:g} kg/m^3 "
            f"has a mass of {mass:g} kg, which underflows in the contact and drag laws"
        )
    if box["thickness"] < d:
        raise ScenarioError(
            f"{source}: [box] thickness: {box['thickness']:g} m is thinner than a particle (diameter {d:g} m)"
        )
    k, gamma = contact["stiffness"], contact["damping"]
    critical = 2 * math.sqrt(k * mass / 2)  # of a pair, m* = m/2
    if gamma is not None and gamma >= critical:
        warnings.warn(
            f"{source}: [contact] damping: {gamma:g} kg/s over-damps a pair contact (critical damping "
            f"{critical:.3g} kg/s): it never rebounds (e = 0) and its duration is infinite",
            ScenarioWarning,
            stacklevel=2,
        )
