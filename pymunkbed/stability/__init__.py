"""Time scales of a scene and the time-step limits they set, as pure functions.

:func:`check` lists one :class:`Finding` per limit: the value, the limit, whether
it can refuse a run on this engine (``binding``), whether it passes, and the
largest safe dt (or, for the contact stiffness, the smallest safe stiffness).
:func:`time_scales` gives the same numbers as a flat dict. Nothing here names an
engine: each engine declares its :class:`Limits` (its walls, whether it resolves
a contact in time, the step matrix of its integrator), and the limits below are
taken against them. Everything is SI.

The limits (see ``shared/PHYSICS.md``):

- **Steps per contact** t_c/dt ≥ :data:`MIN_STEPS_PER_CONTACT` (engines that
  resolve a contact in time; informative for impulse engines, which have no t_c).
- **Explicit drag** (an engine that integrates drag explicitly) needs dt ≤ τ_p,
  τ_p = m/6πμR: the update overshoots above τ_p and diverges above 2τ_p. Engines
  that solve the linear drag exactly have no such limit.
- **Displacement per step** v_max·dt ≤ R, else particles pass through each other
  (an engine without swept collision), and ≤ the wall: the engine's wall
  thickness, or R for planes, past which a centre is lost.
- **Stiffness** (engines with a contact spring): the static overlap of the bed's
  bottom contact and the impact overlap v_max·√(m/k) must stay under
  :data:`MAX_OVERLAP_FRACTION` of R.
- **Restitution of the discrete contact**: the integrator's own amplification
  over one contact, from its 2×2 step matrix of x'' + 2ζω x' + ω² x = 0. A contact
  that gains energy (e_eff ≥ 1 where the model's e < 1) or grows without bound is
  refused. For explicit Euler |λ| = √(1 − 2ζωdt + (ωdt)²) > 1 once ωdt > 2ζ,
  that is dt > γ/k, whatever m*; semi-implicit Euler and Verlet are stable for
  ω₀dt < 2 (and 2ζω₀dt < 2).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from ..engines.base import Limits
from .scales import (
    _hardest_hit,
    _omega_zeta,
    column_load,
    discrete_restitution,
    drag_terms,
    limits_of,
    max_speed,
    time_scales,
)

__all__ = [
    "MAX_OVERLAP_FRACTION",
    "MAX_SUBSTEPS",
    "MIN_STEPS_PER_CONTACT",
    "Finding",
    "Limits",
    "auto_substeps",
    "binding",
    "check",
    "column_load",
    "discrete_restitution",
    "drag_terms",
    "largest_safe_dt",
    "limits_of",
    "max_speed",
    "refusal",
    "time_scales",
]

MIN_STEPS_PER_CONTACT = 10.0
MAX_OVERLAP_FRACTION = 0.5  # of the radius R
MAX_SUBSTEPS = 10_000  # per dt: beyond this a run would crawl, so lower dt instead


@dataclass(frozen=True)
class Finding:
    """One limit. ``value`` and ``limit`` are in ``unit``; ``ok`` is whether the
    setting passes it; a ``binding`` finding that is not ``ok`` refuses the run.
    ``safe_dt`` (s) is the largest dt that passes (None: no dt limit);
    ``safe_stiffness`` (N/m) the smallest k that passes (stiffness findings)."""

    name: str
    label: str
    value: float
    limit: float | None
    unit: str
    binding: bool
    ok: bool
    safe_dt: float | None
    note: str
    parameter: str = "dt"
    safe_stiffness: float | None = None
    setting: float | None = None  # the parameter's current value: dt (s) or stiffness (N/m)

    @property
    def refuses(self) -> bool:
        return self.binding and not self.ok

    def line(self) -> str:
        """One line for ``pymunkbed check``."""
        status = ("REFUSED" if self.refuses else "ok") if self.binding else "info"
        safe = ""
        if self.safe_dt is not None and math.isfinite(self.safe_dt):
            safe = f"; largest safe dt {self.safe_dt:.3g} s"
        if self.safe_stiffness is not None:
            safe = f"; smallest safe stiffness {self.safe_stiffness:.3g} N/m"
        return f"{self.label:<28} {status:<8} {self.note}{safe}"

    def as_dict(self) -> dict:
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _euler_ok(e_eff: float, e_model: float) -> bool:
    return math.isfinite(e_eff) and (e_eff < 1 or e_eff <= e_model * (1 + 1e-9))


def _largest(ok, dt: float) -> float:
    """The largest step for which ``ok(step)`` holds, by bisection in log dt from
    ``dt`` (math.inf when every step up to 2⁶⁰ dt passes, 0 when none down to 2⁻²⁰⁰ dt)."""
    if ok(dt):
        hi = dt
        for _ in range(60):
            hi *= 2
            if not ok(hi):
                break
        else:
            return math.inf
        lo = hi / 2
    else:
        lo = dt
        for _ in range(200):
            lo /= 2
            if ok(lo):
                break
        else:
            return 0.0
        hi = lo * 2
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


# --- the check ----------------------------------------------------------------


def check(scene, engine, dt: float, options: dict | None = None) -> list[Finding]:
    """Every limit of ``scene`` on ``engine`` at step ``dt`` (s). ``engine`` is an
    engine name or class with its ``options`` (e.g. ``{"integrator": "euler"}``),
    or the engine's :class:`Limits`. A finding with ``refuses`` true makes the
    setting unsafe."""
    lim = limits_of(scene, engine, options)
    ts = time_scales(scene, lim, dt)
    return (
        _contact_duration(ts, lim)
        + _drag(scene, ts, lim, dt)
        + _displacement(ts, lim)
        + _restitution(scene, ts, lim, dt)
        + _stiffness(scene, ts, lim)
    )


def _contact_duration(ts: dict, lim: Limits) -> list[Finding]:
    t_c, t_w = ts["contact_duration_pair"], ts["contact_duration_wall"]
    n = ts["steps_per_contact"]
    binds = lim.resolves_contacts
    note = f"t_c {t_c:.3g} s pair (m*=m/2), {t_w:.3g} s wall (m*=m): {n:.3g} steps per contact"
    note += f", at least {MIN_STEPS_PER_CONTACT:g} needed" if binds else lim.note("steps_per_contact")
    return [
        Finding(
            "steps_per_contact",
            "contact duration",
            n,
            MIN_STEPS_PER_CONTACT,
            "steps",
            binds,
            n >= MIN_STEPS_PER_CONTACT * (1 - 1e-12),
            t_c / MIN_STEPS_PER_CONTACT if binds else None,
            note,
        )
    ]


def _drag(scene, ts: dict, lim: Limits, dt: float) -> list[Finding]:
    tau = ts["relaxation_time"]
    if tau is None:
        return [Finding("drag", "drag relaxation time", 0.0, None, "", False, True, None, "no fluid, no drag")]
    explicit = lim.explicit_drag
    law = getattr(scene.drag, "law", None)
    what = "m/6 pi mu R" if law is None else f"m/K ({law} drag, at rest)"
    note = f"tau_p = {what} = {tau:.4g} s, dt/tau_p = {dt / tau:.3g}"
    if explicit:
        note += " (explicit drag: overshoots above 1, diverges above 2)"
    else:
        note += " (drag integrated exactly: any dt)"
    return [
        Finding(
            "drag",
            "drag relaxation time",
            dt / tau,
            1.0 if explicit else None,
            "",
            explicit,
            (dt <= tau * (1 + 1e-12)) or not explicit,
            tau if explicit else None,
            note,
        )
    ]


def _displacement(ts: dict, lim: Limits) -> list[Finding]:
    v, disp, r = ts["max_speed"], ts["max_displacement"], ts["radius"]
    wall = lim.wall_reach
    return [
        Finding(
            "displacement_radius",
            "displacement per step",
            disp,
            r,
            "m",
            True,
            disp <= r * (1 + 1e-12),
            r / v if v > 0 else math.inf,
            f"v_max {v:.3g} m/s x dt = {_length(disp)} per step, radius {_length(r)}",
        ),
        Finding(
            "displacement_wall",
            "displacement vs wall",
            disp,
            wall,
            "m",
            True,
            disp <= wall * (1 + 1e-12),
            wall / v if v > 0 else math.inf,
            f"{_length(disp)} per step, {lim.wall_label} {_length(wall)}",
        ),
    ]


def _restitution(scene, ts: dict, lim: Limits, dt: float) -> list[Finding]:
    if lim.contact_step is None:
        note = lim.note("restitution").format(
            pair=f"{ts['restitution_pair']:.4g}", wall=f"{ts['restitution_wall']:.4g}"
        )
        return [
            Finding("restitution", "contact restitution", ts["restitution_pair"], None, "", False, True, None, note)
        ]
    out = []
    m = float(scene.mass.min())
    for kind, m_eff in (("pair", m / 2), ("wall", m)):
        w, z = _omega_zeta(scene, m_eff)
        e_model = ts[f"restitution_{kind}"]
        e_eff = ts[f"restitution_{kind}_discrete"]

        def ok(step, w=w, z=z, e_model=e_model):
            return _euler_ok(discrete_restitution(lim.contact_step(w, z, step)), e_model)

        good = ok(dt)
        note = f"{lim.integrator}: effective e {_e(e_eff)} vs model e {e_model:.4g} ({kind}), omega0 dt = {w * dt:.3g}"
        if not good:
            note += " (the contact gains energy)" if math.isfinite(e_eff) else " (unstable)"
        out.append(
            Finding(
                f"restitution_{kind}",
                f"discrete restitution {kind}",
                e_eff,
                e_model,
                "",
                True,
                good,
                _largest(ok, dt),
                note,
            )
        )
    return out


def _stiffness(scene, ts: dict, lim: Limits) -> list[Finding]:
    """Static and impact overlap: they bind only where the contact is a spring."""
    spring = lim.resolves_contacts
    k, r = scene.stiffness, ts["radius"]
    m, r_hit = _hardest_hit(scene)
    v = ts["max_speed"]
    limit = MAX_OVERLAP_FRACTION * r
    load = column_load(scene)
    static = load / k
    k_static = load / limit
    aside = "" if spring else lim.note("stiffness")
    impact = ts["impact_overlap"]
    limit_hit = MAX_OVERLAP_FRACTION * r_hit
    k_impact = m * v * v / (limit_hit * limit_hit)
    return [
        Finding(
            "stiffness_static",
            "static overlap",
            static,
            limit,
            "m",
            spring,
            static <= limit,
            None,
            f"bed column load {load:.3g} N / k {k:g} N/m = {_length(static)}, "
            f"{static / r:.3g} R (limit {MAX_OVERLAP_FRACTION:g} R){aside}",
            parameter="stiffness",
            safe_stiffness=k_static if spring and static > limit else None,
            setting=k,
        ),
        Finding(
            "stiffness_impact",
            "impact overlap",
            impact,
            limit_hit,
            "m",
            spring,
            impact <= limit_hit,
            None,
            f"v_max sqrt(m/k) = {_length(impact)}, {impact / r_hit:.3g} R (limit {MAX_OVERLAP_FRACTION:g} R){aside}",
            parameter="stiffness",
            safe_stiffness=max(k_impact, k_static) if spring and impact > limit else None,
            setting=k,
        ),
    ]


def largest_safe_dt(findings: list[Finding]) -> float:
    """The largest dt (s) that passes every binding dt limit (math.inf if none)."""
    values = [f.safe_dt for f in findings if f.binding and f.parameter == "dt" and f.safe_dt is not None]
    return min(values, default=math.inf)


def binding(findings: list[Finding]) -> Finding | None:
    """The limit that binds: a refusing stiffness finding first, else the binding
    dt limit with the smallest safe dt."""
    stiff = [f for f in findings if f.refuses and f.parameter == "stiffness"]
    if stiff:
        return max(stiff, key=lambda f: f.safe_stiffness or 0.0)
    dts = [f for f in findings if f.binding and f.parameter == "dt" and f.safe_dt is not None]
    return min(dts, key=lambda f: f.safe_dt, default=None)


def refusal(findings: list[Finding], source: str, dt_name: str, dt: float, substeps: int = 1) -> str | None:
    """The one-line refusal for unsafe findings, or None when every limit passes.
    ``dt_name`` is the parameter that set dt (e.g. ``"[run] dt"`` or ``"--dt"``)."""
    bad = [f for f in findings if f.refuses]
    if not bad:
        return None
    f = binding(findings)
    if f.parameter == "stiffness":
        return (
            f"{source}: [contact] stiffness: {f.setting:g} N/m is too soft: "
            f"the {f.label} {_length(f.value)} is more than {MAX_OVERLAP_FRACTION:g} R "
            f"(R = {_length(f.limit / MAX_OVERLAP_FRACTION)}), so particles pass through each other; smallest safe stiffness "
            f"{f.safe_stiffness:.2g} N/m"
        )
    f = min(bad, key=lambda x: x.safe_dt if x.safe_dt is not None else math.inf)
    step = f"{_num(dt)} s" if substeps == 1 else f"{_num(dt)} s with {substeps} substeps ({_num(dt / substeps)} s)"
    safe = largest_safe_dt(findings)
    what = _why(f)
    return f"{source}: {dt_name}: {step} {what}; largest safe dt {safe:.2g} s (or use --substeps auto)"


def auto_substeps(scene, engine, dt: float, options: dict | None = None) -> int | None:
    """The smallest N for which steps of dt/N pass every dt limit, or None when no
    N helps (a stiffness limit). Above :data:`MAX_SUBSTEPS` it returns the estimate
    dt / largest safe dt unchecked, so that the caller can say how many it needs."""
    lim = limits_of(scene, engine, options)
    findings = check(scene, lim, dt)
    if any(f.refuses and f.parameter == "stiffness" for f in findings):
        return None
    safe = largest_safe_dt(findings)
    if safe <= 0:
        return None
    n = max(1, math.ceil(dt / safe * (1 - 1e-9)))
    while n <= MAX_SUBSTEPS:
        if not any(f.refuses for f in check(scene, lim, dt / n)):
            return n
        n += 1
    return n


def _why(f: Finding) -> str:
    if f.name == "displacement_radius":
        return f"moves a particle up to {_length(f.value)} per step, more than its radius {_length(f.limit)}"
    if f.name == "displacement_wall":
        return f"moves a particle up to {_length(f.value)} per step, more than the wall ({_length(f.limit)})"
    if f.name == "steps_per_contact":
        return (
            f"gives {f.value:.3g} steps per contact (t_c {f.safe_dt * MIN_STEPS_PER_CONTACT:.3g} s), "
            f"fewer than {MIN_STEPS_PER_CONTACT:g}"
        )
    if f.name == "drag":
        return f"is {f.value:.3g} drag relaxation times; explicit drag (euler) needs dt <= tau_p"
    if f.name.startswith("restitution"):
        kind = f.name.split("_")[1]
        e = "grows without bound" if not math.isfinite(f.value) else f"has effective e {f.value:.3g}"
        return f"makes a {kind} contact gain energy: it {e} where the model's e is {f.limit:.3g}"
    return f.note


def _e(e: float) -> str:
    return "inf (unstable)" if not math.isfinite(e) else f"{e:.4g}"


def _num(x: float) -> str:
    return f"{x:.3g}"


def _length(x: float) -> str:
    """A length in m, printed in the unit that reads best."""
    ax = abs(x)
    if ax >= 1:
        return f"{x:.3g} m"
    if ax >= 1e-2:
        return f"{x * 100:.2g} cm"
    if ax >= 1e-3:
        return f"{x * 1e3:.2g} mm"
    return f"{x * 1e6:.3g} um"
