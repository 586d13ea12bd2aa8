"""From raw measurements to the trade-off: each observable's reference and error,
the rows, the Pareto front, and the cheapest setting within the tolerance."""

from __future__ import annotations

import math

import numpy as np

from ..cases import stokes_rise_exact
from ..scenario import Scenario
from .measure import OBSERVABLES, Plan, Setting, bed_fluid, floor_scene, flow_rise_scene, option_keys, pair_scene

NEAR_TIE = 0.10  # wall times closer than this (relative) are within a shared machine's timing noise


def _rel(value: float, ref: float) -> float:
    if value is None or ref is None or not math.isfinite(value):
        return math.inf
    return abs(value - ref) / abs(ref)


def _worst(values: np.ndarray, ref: float) -> float:
    return max((_rel(float(v), ref) for v in values), default=math.inf)


def reference_setting(settings: list[Setting]) -> Setting:
    """The setting an engine flags as its converged reference, the finest if several."""
    flagged = [s for s in settings if s.reference]
    if not flagged:
        raise ValueError(
            "the grid needs a setting that an engine's fidelity_settings flags as the reference "
            '("reference": True), for the bed height'
        )
    return min(flagged, key=lambda s: s.dt)


def references(scenario: Scenario, reference: Setting, reference_raw: dict, plan: Plan) -> dict:
    """The value each error is taken against, and where it comes from."""
    fluid = bed_fluid(scenario)
    stokes = scenario.drag == "stokes"
    floor, pair = floor_scene(scenario), pair_scene(scenario)
    refs = {
        "floor_e": {"value": floor.restitution_wall(), "source": "analytic: e_wall from (k, gamma, m*=m)"},
        "pair_e": {"value": pair.restitution_pair(), "source": "analytic: e_pair from (k, gamma, m*=m/2)"},
        "bed_height": {
            "value": reference_raw["bed_height"],
            "units": "m",
            "source": f"finest-dt {reference.name} run, {plan.settle_t_end} s at v_f=0",
        },
    }
    if fluid is not None:
        scene = flow_rise_scene(scenario, fluid)
        v_t, tau = scene.terminal_velocity(), scene.relaxation_time()
        v_f, y0 = scene.fluid_velocity, float(scene.positions[0, 1])
        if stokes:
            refs["rise"] = {
                "source": f"analytic: Stokes rise, v_f={v_f:.4g} m/s, v_t={v_t:.4g} m/s, tau={tau:.4g} s",
                "curve": lambda t: stokes_rise_exact(t, y0, v_f, v_t, tau),
            }
            refs["u_mf"] = {
                "value": v_t,
                "units": "m/s",
                "source": "analytic: Stokes terminal velocity v_t",
                "resolution": 0.1 / 2**plan.bisect_steps,
            }  # half the last of [0.9, 1.1] v_t, relative
        else:
            t_ref, y_ref = reference_raw["rise"]
            refs["rise"] = {
                "source": f"finest-dt {reference.name} run ({scenario.drag} drag)",
                "curve": lambda t: np.interp(t, t_ref, y_ref),
            }
    return refs


def errors(raw: dict, refs: dict) -> dict:
    """The relative error of each observable with a reference (math.inf when it failed)."""
    out = {}
    if "floor_e" in refs:
        out["floor_e"] = _worst(raw["floor_e"], refs["floor_e"]["value"])
    if "pair_e" in refs:
        out["pair_e"] = _worst(raw["pair_e"], refs["pair_e"]["value"])
    if "rise" in refs:
        t, y = raw["rise"]
        exact = refs["rise"]["curve"](t)
        displacement = abs(float(exact[-1]) - float(exact[0]))
        failed = any(f.startswith("rise:") for f in raw["failures"])
        out["rise"] = math.inf if failed or displacement == 0 else float(np.abs(y - exact).max()) / displacement
    if "bed_height" in refs:
        out["bed_height"] = _rel(raw["bed_height"], refs["bed_height"]["value"])
    if "u_mf" in refs:
        bad = any(f.startswith("u_mf") for f in raw["failures"])
        out["u_mf"] = math.inf if bad else _rel(raw["u_mf"], refs["u_mf"]["value"])
    return out


def rows(
    settings: list[Setting], raws: list[dict], refs: dict, reference: Setting, t_c: float, tolerance: float
) -> list[dict]:
    """One row per setting: the setting (engine, each option, dt), its wall time, raw
    values and errors, whether it is within ``tolerance``, and on the Pareto front.
    ``t_c`` (s) is the pair contact duration."""
    keys = option_keys(s.options for s in settings)
    out = []
    for s, raw in zip(settings, raws):
        err = errors(raw, refs)
        worst = max(err.values(), default=math.inf)
        out.append(
            {
                "engine": s.engine,
                **{k: s.options.get(k, "") for k in keys},
                "dt": s.dt,
                "steps_per_contact": t_c / s.dt,
                "wall_time_s": sum(raw["wall"].values()),
                "bed_s_per_sim_s": raw["bed_s_per_sim_s"],
                "floor_e": float(np.mean(raw["floor_e"])),
                "pair_e": float(np.mean(raw["pair_e"])),
                "bed_height": raw["bed_height"],
                "u_mf": raw.get("u_mf", math.nan),
                **{f"error_{o}": err.get(o, math.nan) for o in OBSERVABLES},
                "max_error": worst,
                "within_tolerance": bool(worst <= tolerance),
                "refused": bool(raw["refused_for"]),
                "refused_for": ";".join(raw["refused_for"]),
                "refusal": raw["refusal"] or "",
                "failures": "; ".join(raw["failures"]),
                "reference": "bed_height" if s == reference else "",
                "wall_by_observable": raw["wall"],
                "options": dict(s.options),
            }
        )
    for row, on in zip(out, pareto_front([r["wall_time_s"] for r in out], [r["max_error"] for r in out])):
        row["pareto"] = on
    return out


def pareto_front(costs, errs) -> list[bool]:
    """Whether each point (cost, error) is on the Pareto front: no other point is at
    least as cheap and at least as accurate, and strictly better in one. Points with
    a non-finite cost or error are never on it."""
    c = np.asarray(costs, dtype=float)
    e = np.asarray(errs, dtype=float)
    ok = np.isfinite(c) & np.isfinite(e)
    front = []
    for i in range(len(c)):
        if not ok[i]:
            front.append(False)
            continue
        dominated = ok & (c <= c[i]) & (e <= e[i]) & ((c < c[i]) | (e < e[i]))
        front.append(not bool(dominated.any()))
    return front


def cheapest(rows: list[dict], include_refused: bool = False) -> dict | None:
    """The row with the least wall time among those within the tolerance."""
    ok = [r for r in rows if r["within_tolerance"] and (include_refused or not r["refused"])]
    return min(ok, key=lambda r: r["wall_time_s"], default=None)


def near_ties(rows: list[dict], best: dict) -> list[dict]:
    """Other rows within the tolerance whose wall time is within :data:`NEAR_TIE` of ``best``'s."""
    return [
        r
        for r in rows
        if r is not best and r["within_tolerance"] and r["wall_time_s"] <= best["wall_time_s"] * (1 + NEAR_TIE)
    ]
