"""Speed against accuracy: every engine's fidelity settings (its method × dt), measured.

:func:`tradeoff` is what ``pymunkbed tradeoff`` calls::

    from pymunkbed.tradeoff import tradeoff
    result = tradeoff(quick=True, out="runs/tradeoff")
    result["best"]           # the cheapest setting within the tolerance, or None
    result["rows"][0]        # one setting: its wall time and the error of each observable

The grid is what each registered engine declares
(:meth:`~pymunkbed.engines.base.Engine.fidelity_settings`). For every setting it
measures the wall time (s, summed over the measurements below) and the relative
error of each observable against a converged reference (the cases are
:mod:`pymunkbed.cases`):

- ``floor_e``: restitution of one floor bounce (1 m/s, no gravity), against the
  model's e_wall from (k, γ, m* = m) (:mod:`pymunkbed.contact`). The worst of
  ``phases`` starting heights spread over one step's travel, since a contact a
  few steps long lands differently on the step grid.
- ``pair_e``: a head-on pair (1 and −0.5 m/s), against e_pair (m* = m/2); worst phase.
- ``rise``: one particle released on the floor in an upward flow of 1.1 v_t, against
  the Stokes solution (:func:`pymunkbed.cases.stokes_rise_exact`): max |y − y_exact|
  over the run, over the displacement at its end.
- ``bed_height``: the liquid bed's mean centre height (m) at v_f = 0 after settling,
  against the setting an engine flags as its converged reference, the finest if
  several (no analytic result; that row's error is zero by construction).
- ``u_mf``: a short bisection of the fluid velocity (m/s) in [0.9, 1.1] v_t
  (:func:`pymunkbed.cases.minimum_fluidization`), against Stokes' v_t = 54.41 m/s.

``wall_time_s`` is the wall time of all of a setting's measurements (engine
construction included, numba compiled beforehand); ``bed_s_per_sim_s`` is the
bed's time inside the engine alone, wall seconds per simulated second, over the
settling run and the u_mf bisection's runs (beds at and just above u_mf, where
contacts are light, so a packed bed costs an impulse engine more than this).
Wall times are measured on a shared machine: differences under about
:data:`NEAR_TIE` are noise.

With a drag law other than Stokes the rise is compared with the reference run
instead, and u_mf is not measured (no analytic bracket). Every setting is measured,
even those :func:`pymunkbed.stability.check` refuses (the engine is built
directly); those rows say so in ``refused_for`` and ``refusal``. A measurement that
blows up or loses a particle has infinite error, and its reason in ``failures``.

:mod:`.measure` holds the grid and the measurements, :mod:`.analysis` the errors,
the Pareto front and the choice, :mod:`.figure` the files and the table.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from .. import costs
from ..cases import BOUNCE_GAP, floor_scene, pair_scene
from ..scenario import Scenario, load_scenario
from ..scene import build_scene
from .analysis import NEAR_TIE, cheapest, errors, near_ties, pareto_front, reference_setting, references
from .analysis import rows as make_rows
from .figure import ERROR_FLOOR, choice, markdown, notes, table, tradeoff_figure, write
from .measure import (
    FULL,
    OBSERVABLES,
    QUICK,
    RISE_FLOW,
    RISE_SAMPLES,
    Plan,
    Setting,
    bed_fluid,
    bounce_restitution,
    columns,
    grid,
    measure,
    method_label,
    option_keys,
    warm_up,
)


def tradeoff(
    scenario: Scenario | str | Path | None = None,
    quick: bool = False,
    tolerance: float = 0.02,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    plan: Plan | None = None,
    on_cost: Callable[[dict], None] | None = None,
) -> dict:
    """Measure every setting of the grid (:data:`QUICK` or :data:`FULL`, or ``plan``).

    ``scenario`` is a :class:`~pymunkbed.scenario.Scenario`, a path, or None for the
    paper's. ``tolerance`` is the relative error every observable must stay within.
    With ``out``, writes tradeoff.csv, tradeoff.json, tradeoff.md and tradeoff.png.
    Returns ``{"rows", "references", "best", "best_unsafe", "tolerance", ...}``;
    ``best`` is the cheapest setting within the tolerance that stability.check accepts,
    ``best_unsafe`` the cheapest within the tolerance at all. ``on_cost(cost)`` is
    told, before anything runs, ``{"count", "seconds"}``: its settings, and the wall
    time the same tradeoff took on this machine before (:func:`pymunkbed.costs.took_before`:
    None where it never ran here).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    plan = plan or (QUICK if quick else FULL)
    settings = grid(scenario, plan)
    t_start = time.perf_counter()
    key = costs.job_key("tradeoff", digest=scenario.digest(), plan=dict(plan.__dict__), tolerance=tolerance)
    if on_cost is not None:
        on_cost({"count": len(settings), "seconds": costs.took_before(key)})
    warm_up(scenario, settings)
    reference = reference_setting(settings)
    raws = []
    for i, s in enumerate(settings):
        raws.append(measure(s, scenario, plan))
        if progress:
            progress(i + 1, len(settings))
    refs = references(scenario, reference, raws[settings.index(reference)], plan)
    t_c = build_scene(scenario, "none").contact_duration()
    rows = make_rows(settings, raws, refs, reference, t_c, tolerance)
    result = {
        "scenario": scenario.source,
        "quick": bool(plan is QUICK),
        "tolerance": tolerance,
        "plan": dict(plan.__dict__),
        "observables": [o for o in OBSERVABLES if o in refs],
        "references": {k: {kk: vv for kk, vv in v.items() if kk != "curve"} for k, v in refs.items()},
        "rows": rows,
        "best": cheapest(rows),
        "best_unsafe": cheapest(rows, include_refused=True),
        "total_wall_s": time.perf_counter() - t_start,
    }
    if out is not None:
        write(result, out)
    costs.took(key, time.perf_counter() - t_start)  # what the next one is told
    return result


def __getattr__(name: str):
    # The CSV header follows the registered engines' options, so it is made when asked for.
    if name == "COLUMNS":
        return columns(option_keys(s.options for s in grid(load_scenario(), QUICK)))
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "tradeoff",
    "COLUMNS",
    "OBSERVABLES",
    "Plan",
    "QUICK",
    "FULL",
    "Setting",
    "grid",
    "measure",
    "bounce_restitution",
    "floor_scene",
    "pair_scene",
    "bed_fluid",
    "references",
    "errors",
    "pareto_front",
    "cheapest",
    "near_ties",
    "table",
    "markdown",
    "notes",
    "choice",
    "write",
    "tradeoff_figure",
    "columns",
    "method_label",
    "BOUNCE_GAP",
    "RISE_FLOW",
    "RISE_SAMPLES",
    "NEAR_TIE",
    "ERROR_FLOOR",
]
