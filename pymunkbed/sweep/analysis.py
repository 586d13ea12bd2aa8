"""The u_mf analysis, pure functions of the swept points: the velocity grid,
the bed-height criterion and its bracket, and the pressure-drop u_mf."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The seed paper's reported minimum fluidization velocities, m/s.
PAPER = {
    "liquid": {"simulation": 60.0, "experiment": 0.0075},
    "gas": {"simulation": 70.0, "experiment": 0.05},
}

#: ``--refine`` stops when the bracket is narrower than this fraction of its upper end.
REFINE_TOLERANCE = 1e-3
REFINE_MAX_ROUNDS = 30

#: Pressure-drop u_mf (:func:`pressure_fit`): the fixed-bed branch is the points
#: below RISING_FRACTION of the bed weight over area; plateau points lie within
#: PLATEAU_BAND of it and more than OFF_LINE below the rising fit's extrapolation.
RISING_FRACTION = 0.8
PLATEAU_BAND = 0.1
OFF_LINE = 0.03


def parse_velocities(text: str) -> tuple[float, ...]:
    """Velocities (m/s) from ``"0,10,20"`` or ``"0:100:10"`` (ends included), or a
    comma-separated mix of both. Sorted, duplicates dropped. Raises ValueError."""
    values: list[float] = []
    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise ValueError("no velocities given")
    for item in items:
        if not item:
            raise ValueError("empty item")
        if ":" in item:
            values.extend(_range(item))
        else:
            values.append(_number(item))
    return tuple(sorted(set(values)))


def _range(item: str) -> list[float]:
    """The velocities of one ``START:END:STEP`` item, ends included."""
    parts = item.split(":")
    if len(parts) != 3:
        raise ValueError(f"range {item!r} must be START:END:STEP")
    start, end, step = (_number(p) for p in parts)
    if step <= 0:
        raise ValueError(f"range {item!r}: STEP must be positive")
    if end < start:
        raise ValueError(f"range {item!r}: END must not be below START")
    span = (end - start) / step  # a float first: it may be huge, or infinite
    if not span < 10000:
        raise ValueError(f"range {item!r} has {span + 1:.3g} points (at most 10000)")
    count = int(math.floor(span * (1 + 1e-12) + 1e-9)) + 1
    # Round off the float error of start + i·step at 12 significant digits of
    # the range's scale, so that sub-m/s (or 1e-6 m/s) steps keep every point.
    digits = 11 - math.floor(math.log10(max(abs(start), abs(end), step)))
    return [round(start + i * step, digits) + 0.0 for i in range(count)]


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{text.strip()!r} is not finite")
    return value


def fluidized_threshold(packed_height: float, diameter: float) -> float:
    """The rise (m) of the bed's centroid above the packed bed that counts as fluidized."""
    return max(diameter, 0.25 * packed_height)


def criterion_text(packed_height: float, diameter: float, stop: str = "t_end") -> str:
    """The criterion in words, for sweep.json; ``stop`` is the points' ``[run] stop``."""
    rise = fluidized_threshold(packed_height, diameter)
    window = (
        "the last fifth of the run"
        if stop == "t_end"
        else "the steady window where the run stopped steady (else the last fifth of the run)"
    )
    return (
        f"fluidized when the bed's mean particle-centre height, averaged over {window}, "
        f"exceeds the packed bed's ({packed_height:.4g} m, the densest lattice) by more than "
        f"max(one diameter, 25% of the packed height) = {rise:.4g} m, i.e. is above "
        f"{packed_height + rise:.4g} m. u_mf is the lowest swept velocity at which the bed is fluidized; "
        "u_mf_bracket is [highest velocity below it at which the bed stays fixed, u_mf]."
    )


def bracket(points: list[dict]) -> tuple[float | None, float | None]:
    """(highest fixed velocity below the lowest fluidized one, lowest fluidized velocity).
    Points whose state is unknown (``fluidized`` None) are ignored."""
    known = [p for p in points if p["fluidized"] is not None]
    up = [p["fluid_velocity"] for p in known if p["fluidized"]]
    hi = min(up) if up else None
    down = [p["fluid_velocity"] for p in known if not p["fluidized"] and (hi is None or p["fluid_velocity"] < hi)]
    lo = max(down) if down else None
    return lo, hi


@dataclass(frozen=True)
class PressureFit:
    """u_mf from the pressure-drop curve, as a laboratory finds it.

    ``a`` (Pa·s/m) and ``b`` (Pa·s²/m²) are the fixed-bed branch ΔP = a·U + b·U²
    (None without one); ``plateau`` (Pa) is the plateau it meets: the measured
    one, ``plateau_measured``, or else the bed weight over area. ``u_mf`` (m/s)
    is where they meet, None when no point reaches the plateau, and ``why`` then
    says so (or that there is no fixed-bed point). ``rising`` and
    ``plateau_points`` count the points each was taken from."""

    u_mf: float | None
    plateau: float
    plateau_measured: float | None
    a: float | None
    b: float | None
    rising: int
    plateau_points: int
    why: str | None = None


def ergun_fit(velocities, pressure_drops) -> tuple[float, float]:
    """Least squares ΔP = a·U + b·U² with a, b ≥ 0 (Pa, m/s); with fewer than 3
    points, a line through the origin (b = 0)."""
    u = np.asarray(velocities, dtype=float)
    dp = np.asarray(pressure_drops, dtype=float)
    if len(u) == 0 or not np.any(u):
        return 0.0, 0.0
    u2 = u * u
    if not u @ u > 0:
        return 0.0, 0.0  # velocities so small that their squares underflow: nothing to fit
    line = (max(0.0, float(u @ dp / (u @ u))), 0.0)
    if len(u) < 3:
        return line
    x = np.column_stack([u, u * u])
    a, b = np.linalg.lstsq(x, dp, rcond=None)[0]
    if a >= 0 and b >= 0:
        return float(a), float(b)
    # The constrained optimum of two coefficients lies on an edge: one of them is zero.
    square = (0.0, max(0.0, float(u2 @ dp / (u2 @ u2)))) if u2 @ u2 > 0 else (0.0, 0.0)
    return min(line, square, key=lambda ab: float(np.sum((ab[0] * u + ab[1] * u2 - dp) ** 2)))


def pressure_fit(velocities, pressure_drops, bed_weight: float) -> PressureFit:
    """Fit the fixed-bed branch and the plateau of a fluidization curve.

    ``velocities`` (m/s) and ``pressure_drops`` (Pa) are the swept points;
    ``bed_weight`` is the bed weight over area, N·m·(1 − ρ_f/ρ_p)·g/(w·t), Pa.

    - The fixed-bed branch is the points with U > 0 and ΔP below 0.8·bed_weight,
      fitted with the Ergun form ΔP = a·U + b·U² (:func:`ergun_fit`).
    - The measured plateau is the mean ΔP of the points within ±10 % of
      bed_weight that lie more than 3 % below the branch's extrapolation (the
      pressure stopped rising there); without such points, bed_weight itself.
    - u_mf is where the branch meets the plateau; None when no point reaches the
      plateau (ΔP ≥ 0.9·bed_weight) or there is no fixed-bed point.

    Under Stokes drag without voidage, ΔP stays on the line N·6πμR·U/(w·t), so
    no point leaves it, the plateau is bed_weight, and u_mf is the Stokes v_t.
    """
    u = np.asarray(velocities, dtype=float)
    dp = np.asarray(pressure_drops, dtype=float)
    ok = np.isfinite(u) & np.isfinite(dp)
    u, dp = u[ok], dp[ok]
    rising = (u > 0) & (dp < RISING_FRACTION * bed_weight)
    a, b = ergun_fit(u[rising], dp[rising])
    if not rising.any() or not (a > 0 or b > 0):
        return PressureFit(
            None,
            bed_weight,
            None,
            None,
            None,
            int(rising.sum()),
            0,
            f"no fixed-bed point to fit: none with U > 0 and dP < {RISING_FRACTION:g} x bed weight",
        )
    extrapolated = a * u + b * u * u
    flat = (np.abs(dp - bed_weight) <= PLATEAU_BAND * bed_weight) & (dp < (1 - OFF_LINE) * extrapolated)
    measured = float(dp[flat].mean()) if flat.any() else None
    plateau = bed_weight if measured is None else measured
    if not np.any(dp >= (1 - PLATEAU_BAND) * bed_weight):
        return PressureFit(
            None, plateau, measured, a, b, int(rising.sum()), int(flat.sum()), "no point reaches the bed-weight plateau"
        )
    # a·U + b·U² = P, in the form that stays exact as b → 0.
    u_mf = 2 * plateau / (a + math.sqrt(a * a + 4 * b * plateau)) if b > 0 else plateau / a
    return PressureFit(u_mf, plateau, measured, a, b, int(rising.sum()), int(flat.sum()))


def pressure_u_mf(velocities, pressure_drops, plateau: float) -> float | None:
    """The pressure-drop u_mf (m/s) of :func:`pressure_fit`; ``plateau`` is the
    bed weight over area (Pa). None when no point reaches the plateau."""
    return pressure_fit(velocities, pressure_drops, plateau).u_mf
