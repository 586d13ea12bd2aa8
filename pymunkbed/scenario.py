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

PACKINGS = ("lattice", "random", "explicit")
NO_FLUID = "none"


class ScenarioError(ValueError):
    """Bad input: the message names the file (or --set) and the key."""


class ScenarioWarning(UserWarning):
    """A value outside its key's physical range (:data:`RANGES`): the run goes on."""


@dataclass(frozen=True)
class Bounds:
    """A key's documented physical range, SI: outside [``lo``, ``hi``] loading warns
    (:class:`ScenarioWarning`), naming the key; outside [``refuse_lo``,
    ``refuse_hi``] it refuses, because the run would be meaningless (``why``).
    ``zero``: 0 is allowed as "none" (no gravity, no buoyancy)."""

    lo: float
    hi: float
    unit: str = ""
    refuse_lo: float = -math.inf
    refuse_hi: float = math.inf
    zero: bool = False
    why: str = ""

    def check(self, source: str, where: str, value) -> None:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or (self.zero and value == 0):
            return
        unit = f" {self.unit}" if self.unit else ""
        if not self.refuse_lo <= value <= self.refuse_hi:
            edge = (f"at least {self.refuse_lo:g}" if value < self.refuse_lo else f"at most {self.refuse_hi:g}")
            raise ScenarioError(f"{source}: {where}: must be {edge}{unit} ({self.why}), got {value!r}")
        if not self.lo <= value <= self.hi:
            warnings.warn(f"{source}: {where}: {value:g}{unit} is outside its physical range "
                          f"{self.lo:g} to {self.hi:g}{unit}", ScenarioWarning, stacklevel=2)


#: The physical range of each key (SI). Engines declare their own options' ranges
#: (``Option.bounds``); a few limits between keys are checked in :func:`_check_derived`.
RANGES: dict[str, dict[str, Bounds]] = {
    "box": {"height": Bounds(1e-3, 100.0, "m"), "width": Bounds(1e-3, 100.0, "m"),
            "thickness": Bounds(1e-3, 100.0, "m")},
    "particles": {"diameter": Bounds(1e-6, 1.0, "m", refuse_lo=1e-9, why="below a nanometre a grain is no longer "
                                     "a solid sphere, and its mass and moment underflow"),
                  "density": Bounds(10.0, 3e4, "kg/m^3")},
    "contact": {"stiffness": Bounds(1e-3, 1e9, "N/m")},
    "gravity": {"acceleration": Bounds(0.1, 1e3, "m/s^2", zero=True)},
    "flow": {"voidage_cell": Bounds(1e-6, 1.0, "m")},
}
FLUID_RANGES = {"density": Bounds(1e-2, 2e4, "kg/m^3", zero=True), "viscosity": Bounds(1e-6, 1e3, "Pa s")}


# --- schema -----------------------------------------------------------------
# Each key: (kind, required, default). Kinds: "pos" positive float, "nonneg",
# "float", "posint", "nonnegint", "str", "floatlist", "dt_or_auto", "engine" (a
# registered engine's name), or a tuple of allowed strings. Each engine's own
# section comes from the engine (pymunkbed.engines), see _schema().

_SCHEMA: dict[str, dict[str, tuple[Any, bool, Any]]] = {
    "box": {
        "height": ("pos", True, None),
        "width": ("pos", True, None),
        "thickness": ("pos", True, None),
    },
    "particles": {
        "count": ("posint", True, None),
        "diameter": ("pos", True, None),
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
    },
    "run": {
        "dt": ("pos", True, None),
        "t_end": ("pos", True, None),
        "sample_interval": ("pos", False, None),
        "engine": ("engine", False, None),  # None: pymunkbed.engines.DEFAULT
    },
}


def _schema() -> dict[str, dict[str, tuple[Any, bool, Any]]]:
    """The sections above and, after them, one per registered engine, as it declares it."""
    from . import engines  # the registry: engines declare their own sections

    out = dict(_SCHEMA)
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
_REQUIRED_SECTIONS = ("box", "particles", "contact", "run")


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
    """``count`` equal spheres of ``diameter`` (m) and ``density`` (kg/m³)."""

    count: int
    diameter: float
    density: float
    packing: str
    seed: int
    positions: list | None = None  # m, for packing = "explicit"
    velocities: list | None = None  # m/s, initial velocities (default at rest)


@dataclass(frozen=True)
class Contact:
    """Linear spring-dashpot: ``stiffness`` k_N (N/m) and ``damping`` γ_N (kg/s),
    or ``restitution`` e for particle–particle pairs, from which γ_N is derived."""

    stiffness: float
    damping: float | None
    restitution: float | None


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
        text = json.dumps(self.raw, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_overrides(self, *assignments: str) -> Scenario:
        """A new scenario with ``section.key=value`` assignments applied."""
        return scenario_from_raw(self.raw, self.source, assignments)


def scenario_from_raw(raw: dict, source: str, assignments=()) -> Scenario:
    """The scenario whose resolved inputs are ``raw`` (a :attr:`Scenario.raw`, as a
    checkpoint keeps it), with ``section.key=value`` assignments applied."""
    raw = json.loads(json.dumps(raw))
    # Resolved defaults of None mean "absent": drop them before re-checking.
    raw = {sec: ({k: v for k, v in t.items() if v is not None} if isinstance(t, dict) and sec != "fluids" else t)
           for sec, t in raw.items()}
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
    return {
        Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if str(p).endswith(".toml")
    }


def load_scenario(path: str | Path | None = None, overrides: tuple[str, ...] | list[str] = ()) -> Scenario:
    """Read a scenario file (default: the embedded paper.toml) and apply
    ``section.key=value`` overrides. A bare name like ``"drop"`` finds a
    bundled scenario."""
    if path is None:
        path = default_scenario_path()
    path = Path(path)
    if not path.exists() and path.suffix == "" and str(path) in bundled_scenarios():
        path = bundled_scenarios()[str(path)]
    source = str(path)
    if path.is_dir():
        raise ScenarioError(f"{source}: is a folder, not a scenario file")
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
        raise ScenarioError(f"--set: cannot read value {text!r} (use TOML: 1.5, [1, 2], \"text\")") from None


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
    raise AssertionError(kind)


def _build(raw: dict, source: str) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: not a table")
    schema = _schema()
    for section in raw:
        if section not in schema and section != "fluids":
            raise ScenarioError(f"{source}: unknown section [{section}]")
    for section in _REQUIRED_SECTIONS:
        if section not in raw:
            raise ScenarioError(f"{source}: missing section [{section}]")

    values = {section: _read_section(raw, source, section, keys) for section, keys in schema.items()}
    resolved: dict[str, Any] = dict(values)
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
    p, box = values["particles"], values["box"]
    _check_fits(source, p, box)
    _check_explicit(source, p, box)
    _check_derived(source, p, box, contact)
    return Scenario(
        source=source,
        box=Box(**box),
        particles=Particles(**p),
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
        engine_sections={section: values[section] for section in schema if section not in _SCHEMA},
        raw=resolved,
    )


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
        for key in table:
            if key not in _FLUID_SCHEMA:
                raise ScenarioError(f"{source}: [fluids.{name}] unknown key {key!r}")
        kw = {}
        for key, (kind, _, _) in _FLUID_SCHEMA.items():
            if key not in table:
                raise ScenarioError(f"{source}: [fluids.{name}] {key}: missing")
            kw[key] = _check(source, f"[fluids.{name}] {key}", kind, table[key])
            FLUID_RANGES[key].check(source, f"[fluids.{name}] {key}", kw[key])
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


def _check_fits(source: str, p: dict, box: dict) -> None:
    """The particles are smaller than the box, and as many fit in it."""
    if p["diameter"] >= min(box["width"], box["height"]):
        raise ScenarioError(f"{source}: [particles] diameter: must be smaller than the box, got {p['diameter']!r}")
    from .packing import lattice_capacity  # local import: packing needs no scenario

    capacity = lattice_capacity(box["width"], box["height"], p["diameter"])
    if p["count"] > capacity:
        raise ScenarioError(
            f"{source}: [particles] count: {p['count']} particles do not fit in the box "
            f"(at most {capacity} on the densest lattice)"
        )


def _check_explicit(source: str, p: dict, box: dict) -> None:
    """Explicit positions: one per particle, inside the box, not overlapping."""
    where = f"{source}: [particles]"
    if p["packing"] != "explicit":
        if p["positions"] is not None:
            raise ScenarioError(f"{where} positions: only used with packing = \"explicit\"")
    else:
        pos = p["positions"]
        if pos is None:
            raise ScenarioError(f"{where} positions: missing (packing = \"explicit\" needs one [x, y] per particle)")
        if len(pos) != p["count"]:
            raise ScenarioError(f"{where} positions: {len(pos)} given for count = {p['count']}")
        r = p["diameter"] / 2
        for i, (x, y) in enumerate(pos):
            if not (r <= x <= box["width"] - r and r <= y <= box["height"] - r):
                raise ScenarioError(f"{where} positions: particle {i} at [{x}, {y}] is not inside the box")
            for j in range(i):
                xj, yj = pos[j]
                if (x - xj) ** 2 + (y - yj) ** 2 < (2 * r) ** 2:
                    raise ScenarioError(f"{where} positions: particles {j} and {i} overlap")
    if p["velocities"] is not None and len(p["velocities"]) != p["count"]:
        raise ScenarioError(f"{where} velocities: {len(p['velocities'])} given for count = {p['count']}")


def _check_derived(source: str, p: dict, box: dict, contact: dict) -> None:
    """Limits between keys: a particle whose mass or moment underflows, a box
    thinner than a particle, a contact damped past critical."""
    d, rho = p["diameter"], p["density"]
    mass = rho * math.pi * d**3 / 6
    if not (math.isfinite(mass) and mass * d * d / 8 > 1e-290):  # the moment m r²/2 too, for pymunk
        raise ScenarioError(f"{source}: [particles] diameter, density: a particle of {d:g} m at {rho:g} kg/m^3 "
                            f"has a mass of {mass:g} kg, which underflows in the contact and drag laws")
    if box["thickness"] < d:
        raise ScenarioError(f"{source}: [box] thickness: {box['thickness']:g} m is thinner than a particle "
                            f"(diameter {d:g} m)")
    k, gamma = contact["stiffness"], contact["damping"]
    critical = 2 * math.sqrt(k * mass / 2)  # of a pair, m* = m/2
    if gamma is not None and gamma >= critical:
        warnings.warn(f"{source}: [contact] damping: {gamma:g} kg/s over-damps a pair contact (critical damping "
                      f"{critical:.3g} kg/s): it never rebounds (e = 0) and its duration is infinite",
                      ScenarioWarning, stacklevel=2)

