"""A scene's time scales, as pure functions of the scene and the engine's declared
:class:`~pymunkbed.engines.base.Limits`: contact durations, the drag relaxation
time, the fastest particle, the bed's column load, and the restitution of the
discrete contact under the engine's integrator. SI units."""

from __future__ import annotations

import math

import numpy as np

from .. import contact
from ..engines.base import Limits
from ..forces import constant_force


def limits_of(scene, engine, options: dict | None = None) -> Limits:
    """The :class:`Limits` of ``engine`` for ``scene``: a Limits is returned as it is;
    an engine name or class is asked for them with ``options`` (its defaults if None)."""
    if isinstance(engine, Limits):
        return engine
    from .. import engines  # the registry; no engine module is named here

    cls = engines.get(engine) if isinstance(engine, str) else engine
    return cls.stability_limits(scene, cls.resolve_options(None, options))


# --- time scales ---------------------------------------------------------------


def drag_terms(scene) -> tuple[np.ndarray, np.ndarray] | None:
    """The drag as F = c (u − v) at rest: per particle c (kg/s, (N,)) and the fluid
    target velocity u (m/s, (N, 2)); None without drag. Stokes drag has c = 6πμR and
    u = v_f; a bed drag law (voidage and Reynolds dependent) is taken at the initial
    positions with the particles at rest, where its slip, and so c, is largest."""
    drag = scene.drag
    if drag is None:
        return None
    c, target = drag.coefficients(scene.positions, np.zeros_like(scene.positions))
    return np.asarray(c, dtype=float), np.asarray(target, dtype=float).reshape(-1, 2)


def max_speed(scene) -> float:
    """An upper bound on any particle's speed, m/s: the larger of the initial
    speed and the speed reached crossing the box under the net body force at rest,
    √(v₀² + 2aL) with a = |F_const + c v_f|/m and L the box's larger side; with drag
    it is also bounded by the terminal speed |v_f + F_const/c| (or v₀ if faster)."""
    n = scene.n
    m = scene.mass
    v0 = np.hypot(scene.velocities[:, 0], scene.velocities[:, 1])
    f0 = constant_force(scene.forces, n)
    drag = drag_terms(scene)
    span = max(scene.width, scene.height)
    if drag is None:
        a = np.hypot(f0[:, 0], f0[:, 1]) / m
        v = np.sqrt(v0**2 + 2 * a * span)
    else:
        c, vf = drag
        rest = f0 + c[:, None] * vf
        a = np.hypot(rest[:, 0], rest[:, 1]) / m
        v_inf = np.hypot(*(vf + f0 / c[:, None]).T)
        v = np.minimum(np.sqrt(v0**2 + 2 * a * span), np.maximum(v0, v_inf))
    return float(v.max())


def column_load(scene) -> float:
    """Load on the bed's bottom (or, when the flow wins, top) contact, N: particles
    per column × the largest net body force per particle at rest, |F_const + c v_f|."""
    f = constant_force(scene.forces, scene.n)
    drag = drag_terms(scene)
    if drag is not None:
        f = f + drag[0][:, None] * drag[1]
    per_particle = float(np.hypot(f[:, 0], f[:, 1]).max())
    per_row = max(1, int(scene.width // scene.diameter))
    return math.ceil(scene.n / per_row) * per_particle


def _hardest_hit(scene) -> tuple[float, float]:
    """(mass in kg, radius in m) of the particle whose impact overlap v√(m/k) is the
    largest part of its radius: the heaviest for its size (the lightest particle
    sets the contact time scales instead)."""
    i = int(np.argmax(np.sqrt(scene.mass) / scene.radius))
    return float(scene.mass[i]), float(scene.radius[i])


def _omega_zeta(scene, m_eff: float) -> tuple[float, float]:
    return math.sqrt(scene.stiffness / m_eff), contact.damping_ratio(scene.stiffness, scene.damping, m_eff)


def _duration(scene, m_eff: float) -> float:
    """t_c (s); for an over-damped contact the undamped half period π/ω₀."""
    t_c = contact.contact_duration(scene.stiffness, scene.damping, m_eff)
    return t_c if math.isfinite(t_c) else math.pi / math.sqrt(scene.stiffness / m_eff)


def discrete_restitution(step: np.ndarray) -> float:
    """Restitution of the discrete contact whose one-step matrix (x, v) → A (x, v)
    is ``step`` (an engine's :attr:`Limits.contact_step`): |λ|^(π/θ) over the half
    turn that a contact lasts, λ = |λ| e^(iθ) its eigenvalue (math.inf when it
    grows without bound, 0 when it does not turn back). Tends to the model's
    e = exp(−ζπ/√(1−ζ²)) as dt → 0. For explicit Euler |λ|² = 1 − 2ζωdt + (ωdt)²
    and tan θ = ωdt√(1−ζ²)/(1 − ζωdt)."""
    if not np.isfinite(step).all():  # a dashpot so strong its step overflows
        return math.inf
    lam = np.linalg.eigvals(step)
    radius = float(np.abs(lam).max())
    if radius > 1 + 1e-12 and abs(lam[0].imag) < 1e-15:
        return math.inf
    theta = float(abs(np.angle(lam[0])))
    if theta < 1e-15:  # real positive eigenvalues: no rebound
        return 0.0 if radius <= 1 else math.inf
    return float(np.abs(lam[0])) ** (math.pi / theta)


def time_scales(scene, engine, dt: float, options: dict | None = None) -> dict:
    """The scene's time scales and what dt makes of them, SI units, flat.
    ``engine`` is an engine name, class or :class:`Limits` (see :func:`limits_of`)."""
    lim = limits_of(scene, engine, options)
    m = float(scene.mass.min())
    r = float(scene.radius.min())
    out: dict = {"engine": lim.engine, "integrator": lim.integrator, "dt": dt}
    out["contact_duration_pair"] = _duration(scene, m / 2)
    out["contact_duration_wall"] = _duration(scene, m)
    out["steps_per_contact"] = out["contact_duration_pair"] / dt
    out["omega0_dt_pair"] = math.sqrt(scene.stiffness / (m / 2)) * dt
    out["omega0_dt_wall"] = math.sqrt(scene.stiffness / m) * dt
    tau = scene.relaxation_time()
    out["relaxation_time"] = tau
    out["dt_over_relaxation_time"] = None if tau is None else dt / tau
    v = max_speed(scene)
    out["max_speed"] = v
    out["max_displacement"] = v * dt
    out["radius"] = r
    out["wall_thickness"] = lim.wall_thickness
    out["static_overlap"] = column_load(scene) / scene.stiffness
    m_hit, r_hit = _hardest_hit(scene)
    out["impact_overlap"] = v * math.sqrt(m_hit / scene.stiffness)
    out["impact_radius"] = r_hit
    out["restitution_pair"] = scene.restitution_pair()
    out["restitution_wall"] = scene.restitution_wall()
    if lim.contact_step is not None:
        for kind, m_eff in (("pair", m / 2), ("wall", m)):
            w, z = _omega_zeta(scene, m_eff)
            out[f"restitution_{kind}_discrete"] = discrete_restitution(lim.contact_step(w, z, dt))
    return out
