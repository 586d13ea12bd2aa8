"""Scenario files: TOML in SI units, checked key by key.

A scenario is read with :func:`load_scenario`, which returns a frozen
:class:`Scenario`. Every problem is a :class:`ScenarioError` whose message
names the file and the key, so the CLI can print it on one line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import tomllib
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from . import fluids as fluid_models
from . import placement
from .errors import Bounds, ScenarioError, ScenarioWarning
from .species import Species, check_diameter

PACKINGS = placement.available()  # [particles] packing: every registered placement
STOPS = ("t_end", "steady")  # [run] stop: at t_end (the paper's protocol), or once the bed is steady

# Keys added after the first release, at the default that leaves every result as it
# was: left out of the digest there, so digests (and the caches they key) stay valid.
_LATER_DEFAULTS = {("run", "stop"): "t_end", ("contact", "friction"): 0.0, ("flow", "coupling"): "none"}
NO_FLUID = "none"


#: The physical range of each key (SI). Engines declare their own options' ranges
#: (``Option.bounds``); a few limits between keys are checked in :func:`_check_derived`.
RANGES: dict[str, dict[str, Bounds]] = {
    "box": {
        "height": Bounds(1e-3, 100.0, "m"),
        "width": Bounds(1e-3, 100.0, "m"),
        "thickness": Bounds(1e-3, 100.0, "m"),
    },
    "particles": {
        "diameter": Bounds(
            1e-6,
            1.0,
            "m",
            refuse_lo=1e-9,
            why="below a nanometre a grain is no longer a solid sphere, and its mass and moment underflow",
        ),
        "density": Bounds(10.0, 3e4, "kg/m^3"),
    },
    "contact": {"stiffness": Bounds(1e-3, 1e9, "N/m")},
    "gravity": {"acceleration": Bounds(0.1, 1e3, "m/s^2", zero=True)},
    "flow": {"voidage_cell": Bounds(1e-6, 1.0, "m")},
}
FLUID_RANGES = {"density": Bounds(1e-2, 2e4, "kg/m^3", zero=True), "viscosity": Bounds(1e-6, 1e3, "Pa s")}


# --- schema -----------------------------------------------------------------
# Each key: (kind, required, default). Kinds: "pos" positive float, "nonneg",
# "float", "posint", "nonnegint", "str", "floatlist", "dt_or_auto", "engine" (a
# registered engine's name), "diameter" (a number or a size distribution, see
# pymunkbed.species), or a tuple of allowed strings. Each engine's own
# section comes from the engine (pymunkbed.engines), see _schema().

_SCHEMA: dict[str, dict[str, tuple[Any, bool, Any]]] = {
    "box": {
        "height": ("pos", True, None),
        "width": ("pos", True, None),
        "thickness": ("pos", True, None),
    },
    "particles": {
        # count, diameter and density: the one-species shorthand for [[species]].
        "count": ("posint", True, None),
        "diameter": ("diameter", True, None),
        "density": ("pos", True, None),
        "packing": (PACKINGS, False, "lattice"),
        "seed": ("nonnegint", False, 0),
        "positions": ("pointlist", False, None),
        "velocities": ("pointlist", False, None),
    },
    "contact": {
        "stiffness": ("pos", True, None),
        "damping": ("nonneg", False, None),
        "restitution": ("restitution", False, None),
        "friction": ("nonneg", False, 0.0),
    },
    "gravity": {
        "acceleration": ("nonneg", False, 9.81),
    },
    "flow": {
        "velocities": ("floatlist", False, [0.0]),
        "fluid": ("str", False, None),
        "velocity": ("float", False, 0.0),
        "drag": (("stokes", "schiller-naumann", "di-felice", "gidaspow"), False, "stokes"),
        "voidage_cell": ("pos", False, None),
        "voidage_model": (("monolayer", "hoomans"), False, "monolayer"),
        # "coupling": a registered fluid model's name (pymunkbed.fluids), see _schema().
    },
    "run": {
        "dt": ("pos", True, None),
        "t_end": ("pos", True, None),
        "sample_interval": ("pos", False, None),
        "stop": (STOPS, False, "t_end"),
        "engine": ("engine", False, None),  # None: pymunkbed.engines.DEFAULT
    },
}


def _later_defaults() -> dict[tuple[str, str], Any]:
    """(section, key) → default, for keys added after the first release (see _LATER_DEFAULTS)."""
    from . import engines

    out = dict(_LATER_DEFAULTS)
    for section, cls in engines.sections().items():
        out.update({(section, o.key): o.default for o in cls.options if o.added_later})
    return out


def _schema() -> dict[str, dict[str, tuple[Any, bool, Any]]]:
    """The sections above, [flow] coupling's registered fluid models with their
    sections, and one section per registered engine, as each declares it."""
    from . import engines  # the registry: engines declare their own sections

    out = dict(_SCHEMA)
    out["flow"] = dict(out["flow"], coupling=(fluid_models.available(), False, fluid_models.DEFAULT))
    for section, cls in fluid_models.sections().items():
        out[section] = dict(cls.schema)
    for section, cls in engines.sections().items():
        out[section] = {o.key: (o.kind, False, o.default) for o in cls.options}
    return out


def _ranges() -> dict[str, dict[str, Bounds]]:
    """:data:`RANGES` and every engine's declared option ranges."""
    from . import engines

    out = dict(RANGES)
    for section, cls in engines.sections().items():
        out[section] = {o.key: o.bounds for o in cls.options if getattr(o, "bounds", None) is not None}
    return out


_FLUID_SCHEMA = {"density": ("nonneg", True, None), "viscosity": ("pos", True, None)}
# [[species]]: an array of tables, each one kind of particle.
_SPECIES_SCHEMA = {
    "name": ("str", True, None),
    "count": ("posint", True, None),
    "diameter": ("diameter", True, None),
    "density": ("pos", True, None),
}
_SPECIES_KEYS = ("count", "diameter", "density")  # [particles] holds them only without [[species]]
_REQUIRED_SECTIONS = ("box", "particles", "contact", "run")
#: The largest area fraction a bed of mixed sizes may have, by packing: random
#: sequential addition jams near 0.55 in 2D; a poured bed settles near random
#: close packing, 0.82, and is poured from above the box when it must be.
MIXED_AREA_FRACTION = {"random": 0.5, "poured": 0.8, "explicit": 1.0}


# --- the frozen result --------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """The 2D box: ``height`` and ``width`` in m; ``thickness`` (m) is the third
    dimension, used only for the cross-section w·t of the pressure drop."""

    height: float
    width: float
    thickness: float


@dataclass(frozen=True)
class Particles:
    """The bed: ``count`` spheres in all, of the ``species``
    (:class:`~pymunkbed.species.Species`, at least one), placed by ``packing``
    with ``seed`` (which also draws size distributions). ``diameter`` (m) is the
    largest species' nominal diameter, the bed's length scale, and ``density``
    (kg/m³) the number-weighted mean; with one species of one size they are its own."""

    count: int
    diameter: float
    density: float
    packing: str
    seed: int
    positions: list | None = None  # m, for packing = "explicit"
    velocities: list | None = None  # m/s, initial velocities (default at rest)
    species: tuple = ()

    @property
    def mixed(self) -> bool:
        """True for a bed of more than one species."""
        return len(self.species) > 1


@dataclass(frozen=True)
class Contact:
    """Linear spring-dashpot: ``stiffness`` k_N (N/m) and ``damping`` γ_N (kg/s),
    or ``restitution`` e for particle–particle pairs, from which γ_N is derived
    per pair (see :mod:`pymunkbed.contact`). ``friction`` is the Coulomb μ, 0 for
    the paper's frictionless contact."""

    stiffness: float
    damping: float | None
    restitution: float | None
    friction: float = 0.0


@dataclass(frozen=True)
class Fluid:
    """A Newtonian fluid: ``density`` (kg/m³) and dynamic ``viscosity`` (Pa·s)."""

    name: str
    density: float
    viscosity: float


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs, validated. ``source`` names where it came from."""

    source: str
    box: Box
    particles: Particles
    contact: Contact
    gravity: float
    fluids: dict[str, Fluid]
    velocities: tuple[float, ...]
    default_fluid: str | None
    default_velocity: float
    drag: str
    voidage_cell: float | None
    voidage_model: str
    dt: float
    t_end: float
    sample_interval: float
    engine: str
    stop: str = "t_end"
    coupling: str = "none"  # [flow] coupling: the fluid model (pymunkbed.fluids)
    coupling_options: dict = dataclasses.field(default_factory=dict)  # what that model read: its section, its tables
    engine_sections: dict[str, dict] = dataclasses.field(repr=False, compare=False, default_factory=dict)
    raw: dict = dataclasses.field(repr=False, compare=False, default_factory=dict)

    def fluid(self, name: str | None) -> Fluid | None:
        """The named fluid, or None for ``"none"`` (vacuum: no drag, no buoyancy)."""
        if name is None:
            name = self.default_fluid or (next(iter(self.fluids)) if self.fluids else NO_FLUID)
        if name == NO_FLUID:
            return None
        if name not in self.fluids:
            known = ", ".join(list(self.fluids) + [NO_FLUID])
            raise ScenarioError(f"{self.source}: fluid {name!r} is not defined (known: {known})")
        return self.fluids[name]

    def engine_options(self, engine: str | None = None, overrides: dict | None = None) -> dict:
        """The options of ``engine`` (default ``[run] engine``): its own section's
        values, its defaults where absent, and ``overrides`` on top. Raises
        ScenarioError for an unknown engine or option."""
        from . import engines

        name = engine or self.engine
        try:
            cls = engines.get(name)
            return cls.resolve_options(self.engine_sections.get(cls.section), overrides)
        except ValueError as err:
            raise ScenarioError(f"{self.source}: {err}") from None

    def digest(self) -> str:
        """A short hash of the resolved inputs, to key cached results."""
        raw = {sec: dict(t) if isinstance(t, dict) else t for sec, t in self.raw.items()}
        for (sec, key), default in _later_defaults().items():
            if sec in raw and key in raw[sec] and raw[sec][key] == default:
                del raw[sec][key]
        text = json.dumps(raw, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_overrides(self, *assignments: str) -> Scenario:
        """A new scenario with ``section.key=value`` assignments applied."""
        return self._rebuilt(None, assignments)

    def with_species(self, species: list[dict], *assignments: str) -> Scenario:
        """The same scenario with its bed replaced by ``species``, [[species]] tables
        (``name``, ``count``, ``diameter``, ``density``), then ``assignments`` applied."""
        return self._rebuilt(species, assignments)

    def _rebuilt(self, species: list[dict] | None, assignments) -> Scenario:
        raw = json.loads(json.dumps(self.raw))
        # Resolved defaults of None mean "absent": drop them before re-checking.
        raw = {
            sec: ({k: v for k, v in t.items() if v is not None} if isinstance(t, dict) and sec != "fluids" else t)
            for sec, t in raw.items()
        }
        if species is not None:
            raw["species"] = [dict(t) for t in species]
            raw["particles"] = {k: v for k, v in raw["particles"].items() if k not in _SPECIES_KEYS}
        for text in assignments:
            apply_assignment(raw, text)
        return _build(raw, self.source)


def scenario_from_raw(raw: dict, source: str, assignments=()) -> Scenario:
    """The scenario whose resolved inputs are ``raw`` (a :attr:`Scenario.raw`, as a
    checkpoint keeps it), with ``section.key=value`` assignments applied."""
    raw = json.loads(json.dumps(raw))
    # Resolved defaults of None mean "absent": drop them before re-checking.
    raw = {
        sec: ({k: v for k, v in t.items() if v is not None} if isinstance(t, dict) and sec != "fluids" else t)
        for sec, t in raw.items()
    }
    for text in assignments:
        apply_assignment(raw, text)
    return _build(raw, source)


# --- loading ----------------------------------------------------------------


def default_scenario_path() -> Path:
    """The embedded default: the paper's Table 1."""
    return Path(str(resources.files("pymunkbed.scenarios").joinpath("paper.toml")))


def bundled_scenarios() -> dict[str, Path]:
    """Scenario files shipped with the package, by stem."""
    folder = resources.files("pymunkbed.scenarios")
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")}


def load_scenario(path: str | Path | None = None, overrides: tuple[str, ...] | list[str] = ()) -> Scenario:
    """Read a scenario file (default: the embedded paper.toml) and apply
    ``section.key=value`` overrides. A bare name like ``"drop"`` finds a
    bundled scenario."""
    if path is None:
        path = default_scenario_path()
    path = Path(path)
    if not path.is_file() and path.suffix == "" and str(path) in bundled_scenarios():  # a folder never shadows it
        path = bundled_scenarios()[str(path)]
    source = str(path)
    if path.is_dir():
        raise ScenarioError(f"{source}: is a folder, not a scenario file")
    if not path.exists() and path.suffix == "":
        raise ScenarioError(
            f"{source}: no such file, nor a bundled scenario ({', '.join(sorted(bundled_scenarios()))})"
        )
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is not an error
    except OSError as err:
        raise ScenarioError(f"{source}: cannot read file ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{source}: not a text (UTF-8) file ({err.reason} at byte {err.start})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML ({err})") from None
    except RecursionError:
        raise ScenarioError(f"{source}: not valid TOML here (arrays or tables nested too deeply)") from None
    for text in overrides:
        apply_assignment(raw, text)
    return _build(raw, source)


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
        if key not in _FLUID_SCHEMA:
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
        if key not in _SPECIES_SCHEMA or key == "name":
            raise ScenarioError(f"--set {text}: [species.{name}] has no key {key!r}")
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
    schema = _schema()
    if section not in schema or key not in schema[section]:
        raise ScenarioError(f"--set {text}: unknown key {section}.{key}")
    raw.setdefault(section, {})[key] = parse_value(value)


def _check(source: str, where: str, kind: Any, value: Any) -> Any:
    def bad(msg: str) -> ScenarioError:
        return ScenarioError(f"{source}: {where}: {msg}, got {value!r}")

    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "engine":
        from . import engines

        if value in engines.unavailable():
            raise ScenarioError(f"{source}: {where}: {engines.unavailable()[value]}")
        if value not in engines.available():
            raise bad("must be one of " + ", ".join(repr(k) for k in engines.available()))
        return value
    if isinstance(kind, tuple):
        if value not in kind:
            raise bad("must be one of " + ", ".join(repr(k) for k in kind))
        return value
    if kind in ("pos", "nonneg", "float", "restitution"):
        if not is_number:
            raise bad("must be a number")
        value = float(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise bad("must be finite")
        if kind == "pos" and value <= 0:
            raise bad("must be positive")
        if kind == "nonneg" and value < 0:
            raise bad("must not be negative")
        if kind == "restitution" and not 0 < value <= 1:
            raise bad("must be in (0, 1]")
        return value
    if kind in ("posint", "nonnegint"):
        if not isinstance(value, int) or isinstance(value, bool):
            raise bad("must be an integer")
        if kind == "posint" and value <= 0:
            raise bad("must be positive")
        if value < 0:
            raise bad("must not be negative")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise bad("must be a string")
        return value
    if kind == "floatlist":
        if not isinstance(value, list) or not value:
            raise bad("must be a non-empty list of numbers")
        return [_check(source, where, "float", v) for v in value]
    if kind == "pointlist":
        if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 2 for v in value):
            raise bad("must be a list of [x, y] pairs")
        return [[_check(source, where, "float", c) for c in v] for v in value]
    if kind == "dt_or_auto":
        if value == "auto":
            return value
        return _check(source, where, "pos", value)
    if kind == "diameter":
        if isinstance(value, dict):
            return value  # a distribution: checked against the box in _read_species
        return _check(source, where, "pos", value)
    raise AssertionError(kind)


def _build(raw: dict, source: str) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: not a table")
    schema = _schema()
    for section in raw:
        if section not in schema and section not in ("fluids", "species"):
            raise ScenarioError(f"{source}: unknown section [{section}]")
    for section in _REQUIRED_SECTIONS:
        if section not in raw:
            raise ScenarioError(f"{source}: missing section [{section}]")
    if "species" in raw:
        # [[species]] holds count, diameter and density; [particles] only the packing.
        table = raw["particles"] if isinstance(raw["particles"], dict) else {}
        for key in _SPECIES_KEYS:
            if key in table:
                raise ScenarioError(
                    f"{source}: [particles] {key}: give it in each [[species]] table, "
                    "not in [particles], when the scenario has [[species]]"
                )
        schema = dict(schema)
        schema["particles"] = {k: v for k, v in schema["particles"].items() if k not in _SPECIES_KEYS}

    # The fluid models' subtables ([flow.inlet]): out of their sections, read by their model.
    tables_raw: dict[str, Any] = {}
    for table in fluid_models.tables():
        outer, inner = table.split(".")
        if isinstance(raw.get(outer), dict) and inner in raw[outer]:
            raw = dict(raw)
            raw[outer] = dict(raw[outer])
            tables_raw[table] = raw[outer].pop(inner)
    values = {section: _read_section(raw, source, section, keys) for section, keys in schema.items()}
    resolved: dict[str, Any] = dict(values)
    for section in fluid_models.sections():  # a fluid model's section joins the inputs only where given
        if section not in raw:
            resolved.pop(section)
    from . import engines

    # An engine that says so joins the resolved inputs (and so the digest) only where the file
    # sets its section: adding it leaves the digests of existing scenarios as they were.
    for section, cls in engines.sections().items():
        if not cls.digest_defaults and section not in raw:
            resolved.pop(section, None)
    fluids = _read_fluids(raw, source)
    resolved["fluids"] = {n: {"density": f.density, "viscosity": f.viscosity} for n, f in fluids.items()}

    contact = values["contact"]
    if (contact["damping"] is None) == (contact["restitution"] is None):
        raise ScenarioError(f"{source}: [contact]: give exactly one of damping or restitution")
    run = values["run"]
    run["sample_interval"] = _sample_interval(source, run)
    if run["engine"] is None:
        from .engines import DEFAULT

        run["engine"] = DEFAULT
    flow = values["flow"]
    if flow["fluid"] is not None and flow["fluid"] != NO_FLUID and flow["fluid"] not in fluids:
        raise ScenarioError(f"{source}: [flow] fluid: {flow['fluid']!r} is not a defined fluid")
    p, box = dict(values["particles"]), values["box"]  # a copy: raw keeps the particles as given
    species = _read_species(raw, source, box)
    if species is not None:
        resolved["species"] = [dict(vars(s)) for s in species]
    else:
        where = "[particles] diameter"
        species = (Species("particles", p["count"], _diameter(source, where, p["diameter"], box), p["density"]),)
    _check_fits(source, p, box, species, values["gravity"]["acceleration"])
    p["count"] = sum(s.count for s in species)
    p["diameter"] = max(s.nominal_diameter for s in species)
    p["density"] = sum(s.count * s.density for s in species) / p["count"] if len(species) > 1 else species[0].density
    _check_explicit(source, p, box, species)
    _check_derived(source, p, box, contact)
    coupling_options = _read_coupling(source, flow, tables_raw, values, raw, box, p["diameter"], resolved)
    return Scenario(
        source=source,
        box=Box(**box),
        particles=Particles(**p, species=species),
        contact=Contact(**contact),
        gravity=values["gravity"]["acceleration"],
        fluids=fluids,
        velocities=tuple(flow["velocities"]),
        default_fluid=flow["fluid"],
        default_velocity=flow["velocity"],
        drag=flow["drag"],
        voidage_cell=flow["voidage_cell"],
        voidage_model=flow["voidage_model"],
        dt=run["dt"],
        t_end=run["t_end"],
        sample_interval=run["sample_interval"],
        engine=run["engine"],
        stop=run["stop"],
        coupling=flow["coupling"],
        coupling_options=coupling_options,
        engine_sections={
            section: values[section]
            for section in schema
            if section not in _SCHEMA and section not in fluid_models.sections()
        },
        raw=resolved,
    )


def _read_coupling(
    source: str, flow: dict, tables_raw: dict, values: dict, raw: dict, box: dict, diameter: float, resolved: dict
) -> dict:
    """[flow] coupling's fluid model reads what it needs (its section, its tables),
    checked; its tables join ``resolved`` as it records them. Another model's
    section or tables are ignored, with a warning: the same file runs with another
    model (--set flow.coupling=none), for comparison."""
    name = flow["coupling"]
    model = fluid_models.get(name)
    for other, cls in ((n, fluid_models.get(n)) for n in fluid_models.available() if n != name):
        given = [f"[{t}]" for t in cls.tables if t in tables_raw] + ([f"[{cls.section}]"] if cls.section in raw else [])
        for label in given:
            warnings.warn(
                f'{source}: {label}: only read with [flow] coupling = "{other}"; ignored', ScenarioWarning, stacklevel=2
            )
    tables = {}
    for table, keys in model.tables.items():
        if table not in tables_raw:
            tables[table] = None
            continue
        if not isinstance(tables_raw[table], dict):
            raise ScenarioError(f"{source}: [{table}] must be a table")
        tables[table] = (_read_section({table: tables_raw[table]}, source, table, keys), tuple(tables_raw[table]))
    options, recorded = model.read(source, flow, tables, values.get(model.section), box, diameter)
    for table, value in recorded.items():
        outer, inner = table.split(".")
        resolved[outer] = dict(resolved[outer], **{inner: value})
    return options


def _read_section(raw: dict, source: str, section: str, keys: dict) -> dict:
    """One section's values, checked against their kind and range, with defaults
    for the keys not given."""
    table = raw.get(section, {})
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [{section}] must be a table")
    for key in table:
        if key not in keys:
            raise ScenarioError(f"{source}: [{section}] unknown key {key!r}")
    ranges = _ranges().get(section, {})
    out = {}
    for key, (kind, required, default) in keys.items():
        where = f"[{section}] {key}"
        if key in table:
            out[key] = _check(source, where, kind, table[key])
            if key in ranges:
                ranges[key].check(source, where, out[key])
        elif required:
            raise ScenarioError(f"{source}: {where}: missing")
        else:
            out[key] = default
    return out


def _diameter(source: str, where: str, value, box: dict):
    try:
        return check_diameter(value, where, box["width"], box["height"])
    except ValueError as err:
        raise ScenarioError(f"{source}: {err}") from None


def _read_species(raw: dict, source: str, box: dict) -> tuple[Species, ...] | None:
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
        kw = _read_table(source, label, table, _SPECIES_SCHEMA)
        if kw["name"] in names:
            raise ScenarioError(f"{source}: {label} name: {kw['name']!r} names two species")
        names.add(kw["name"])
        kw["diameter"] = _diameter(source, f"{label} diameter", kw["diameter"], box)
        out.append(Species(**kw))
    return tuple(out)


def _read_table(source: str, label: str, table: dict, schema: dict, ranges: dict | None = None) -> dict:
    """A table all of whose keys are required (a species', a fluid's), checked key by
    key, each against its physical range in ``ranges`` where given."""
    for key in table:
        if key not in schema:
            raise ScenarioError(f"{source}: {label} unknown key {key!r}")
    out = {}
    for key, (kind, _, _) in schema.items():
        if key not in table:
            raise ScenarioError(f"{source}: {label} {key}: missing")
        out[key] = _check(source, f"{label} {key}", kind, table[key])
        if ranges is not None:
            ranges[key].check(source, f"{label} {key}", out[key])
    return out


def _read_fluids(raw: dict, source: str) -> dict[str, Fluid]:
    fluids: dict[str, Fluid] = {}
    fluid_tables = raw.get("fluids", {})
    if not isinstance(fluid_tables, dict):
        raise ScenarioError(f"{source}: [fluids] must hold tables [fluids.NAME]")
    for name, table in fluid_tables.items():
        if name == NO_FLUID:
            raise ScenarioError(f"{source}: [fluids.{name}]: the name {NO_FLUID!r} is reserved for no fluid")
        if not isinstance(table, dict):
            raise ScenarioError(f"{source}: [fluids.{name}] must be a table")
        kw = _read_table(source, f"[fluids.{name}]", table, _FLUID_SCHEMA, FLUID_RANGES)
        fluids[name] = Fluid(name=name, **kw)
    return fluids


def _sample_interval(source: str, run: dict) -> float:
    """``[run] sample_interval``, or t_end/200 (at least dt) when not given."""
    if run["dt"] >= run["t_end"]:
        raise ScenarioError(f"{source}: [run] dt: must be less than t_end ({run['t_end']} s), got {run['dt']!r}")
    sample = run["sample_interval"] if run["sample_interval"] is not None else max(run["dt"], run["t_end"] / 200)
    if sample < run["dt"] or sample > run["t_end"]:
        raise ScenarioError(f"{source}: [run] sample_interval: must lie between dt and t_end, got {sample!r}")
    return sample


def _check_fits(source: str, p: dict, box: dict, species: tuple[Species, ...], g: float) -> None:
    """The particles are smaller than the box, and as many fit in it: on the densest
    lattice for one size, and under :data:`MIXED_AREA_FRACTION` for mixed sizes."""
    from .packing import lattice_capacity  # local import: packing needs no scenario
    from .species import draw_all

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


def _check_explicit(source: str, p: dict, box: dict, species: tuple[Species, ...]) -> None:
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
        from .species import draw_all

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


def _check_derived(source: str, p: dict, box: dict, contact: dict) -> None:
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
