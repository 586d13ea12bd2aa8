"""``section.key=value`` assignments (``--set``, :meth:`Scenario.with_overrides`)
applied to a scenario's raw tables before they are checked."""

from __future__ import annotations

import re
import tomllib
from typing import Any

from .. import fluids as fluid_models
from ..errors import ScenarioError
from .schema import FLUID_SCHEMA, SPECIES_KEYS, SPECIES_SCHEMA, full_schema

_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value, or else a bare word taken as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except RecursionError:
        raise ScenarioError(f"--set: cannot read value {text[:40]!r}...: nested too deeply") from None
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.match(text.strip()):
            return text.strip()
        raise ScenarioError(f'--set: cannot read value {text!r} (use TOML: 1.5, [1, 2], "text")') from None


def apply_assignment(raw: dict, text: str) -> None:
    """Apply one ``section.key=value`` (or ``fluids.NAME.key=value``) to a raw dict."""
    if "=" not in text:
        raise ScenarioError(f"--set {text}: expected section.key=value")
    lhs, value = text.split("=", 1)
    parts = lhs.strip().split(".")
    if len(parts) == 3 and parts[0] == "fluids":
        section, name, key = parts
        if key not in FLUID_SCHEMA:
            raise ScenarioError(f"--set {text}: [fluids.{name}] has no key {key!r}")
        raw.setdefault("fluids", {}).setdefault(name, {})[key] = parse_value(value)
        return
    table, tables = ".".join(parts[:-1]), fluid_models.tables()
    if len(parts) == 3 and table in tables:  # a fluid model's subtable, [flow.inlet]
        if parts[2] not in tables[table][1]:
            raise ScenarioError(f"--set {text}: [{table}] has no key {parts[2]!r}")
        outer = raw.setdefault(parts[0], {})
        if not isinstance(outer.get(parts[1], {}), dict):
            raise ScenarioError(f"--set {text}: [{table}] must be a table")
        outer.setdefault(parts[1], {})[parts[2]] = parse_value(value)
        return
    if len(parts) == 3 and parts[0] == "species":
        _, name, key = parts
        if key not in SPECIES_SCHEMA or key == "name":
            raise ScenarioError(f"--set {text}: [species.{name}] has no key {key!r}")
        particles = raw.get("particles")
        if "species" not in raw and isinstance(particles, dict) and any(k in particles for k in SPECIES_KEYS):
            raise ScenarioError(
                f"--set {text}: this scenario has no [[species]] (its particles are one kind, given by "
                f"[particles] count, diameter and density): set particles.{key} instead"
            )
        tables = raw.setdefault("species", [])
        if not isinstance(tables, list):
            raise ScenarioError(f"--set {text}: [[species]] must be an array of tables")
        table = next((t for t in tables if isinstance(t, dict) and t.get("name") == name), None)
        if table is None:
            table = {"name": name}
            tables.append(table)
        table[key] = parse_value(value)
        return
    if len(parts) != 2 or not all(parts):
        raise ScenarioError(f"--set {text}: expected section.key=value")
    section, key = parts
    schema = full_schema()
    if section not in schema or key not in schema[section]:
        raise ScenarioError(f"--set {text}: unknown key {section}.{key}")
    if section == "contact" and key in ("damping", "restitution"):
        # The file gives one of the two, and so may --set: the one set here replaces it.
        other = "restitution" if key == "damping" else "damping"
        if isinstance(raw.get("contact"), dict):
            raw["contact"].pop(other, None)
    raw.setdefault(section, {})[key] = parse_value(value)
