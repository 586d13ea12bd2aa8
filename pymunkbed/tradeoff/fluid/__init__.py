"""The fluid model as a fidelity axis: the imposed flow against the coupled fluid
(``[flow] coupling = "darcy"``), its coupling interval n and its cell size Δ.

:func:`fluid_tradeoff` is what ``pymunkbed tradeoff --fluid-model`` calls::

    from pymunkbed.tradeoff.fluid import fluid_tradeoff
    result = fluid_tradeoff(quick=True, out="runs/fluid_tradeoff")
    result["rows"][0]   # one setting: its CPU time and its bed statistics
    result["verdict"]   # when the coupled model is worth its cost

The bed is the bubbling scenario made small (1200 discs in a 0.045 × 0.3 m box),
with gas at 2 × the Wen–Yu u_mf, on spring-dashpot with one thread. The settings:

- ``imposed``: ``flow.coupling = "none"``, the bed law with one superficial velocity;
- ``cell 3d``, ``cell 4d`` (the default), ``cell 6d``: the coupled fluid at its
  default interval (n·dt ≤ τ_p/20, :meth:`~pymunkbed.fluid_grid.DarcyFluid.default_every`);
- ``every ×f``: 4 d at f times the default interval;
- ``picard 3``: 4 d, the default interval, 3 Picard solves per coupling;
- ``reference``: the finest, 3 d at a quarter of the default interval with 3 solves
  per coupling. It runs first, so that every later row's deviation is known as it is
  written.

Per setting: the process CPU time of the run (s; the machine is shared, and CPU
time is what this project reports), and over the run's second half the mean and
standard deviation of ``mean_height`` (m) and ``pressure_drop`` (Pa, the fluid force
over w·t: a column both models write), with the means of ``bubble_fraction`` and
``bed_surface`` (m) for coupled runs. Each statistic's relative deviation from the
reference's, and the cost relative to the imposed-flow run. ``noise`` is the
reference's own scatter: how far each statistic moves between the two halves of its
averaging window. Deviations below it are not resolved by runs this short.

Settings that :func:`pymunkbed.stability.check` refuses are run anyway (its bound on
the speed is a worst case from the initial state); their rows say so in ``refusal``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from ... import costs
from ...runner import run
from ...scenario import Scenario
from .analysis import AGREE, VERDICT_STATS, derive, verdict
from .figure import COLUMNS, FILES, figure, markdown, write
from .measure import (
    COUPLED_ONLY,
    FULL,
    QUICK,
    STATS,
    FluidSetting,
    Plan,
    _one_thread,
    bed,
    default_every,
    measure,
    setting_scenario,
    settings,
    window_stats,
)


def fluid_tradeoff(
    scenario: Scenario | str | Path | None = "bubbling",
    quick: bool = False,
    out: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    plan: Plan | None = None,
    on_cost: Callable[[dict], None] | None = None,
) -> dict:
    """Measure every setting of :data:`QUICK` or :data:`FULL` (or ``plan``) on the small
    bubbling bed made from ``scenario`` (a Scenario, a path or a name). With ``out``,
    writes fluid_tradeoff.json and .csv after each setting and the .md and .png at the
    end. Returns ``{"rows", "reference", "noise", "verdict", "plan", "bed", ...}``.
    ``on_cost`` is told its expected wall time first, as for :func:`pymunkbed.tradeoff.tradeoff`."""
    plan = plan or (QUICK if quick else FULL)
    base = bed(scenario, plan)
    t_start = time.perf_counter()
    plan_settings = settings(plan)
    key = costs.job_key("fluid-tradeoff", digest=base.digest(), plan=dict(plan.__dict__))
    if on_cost is not None:
        on_cost({"count": len(plan_settings), "seconds": costs.took_before(key)})
    # The interval factors' unit: the default interval at the base cell.
    default = default_every(setting_scenario(base, FluidSetting("base", plan.base_cell)))
    # Compile numba's kernels (or load them) before anything is timed.
    for s in plan_settings[:2]:
        run(
            setting_scenario(base, s),
            t_end=2 * base.sample_interval,
            unsafe=True,
            on_warning=lambda _: None,
            **_one_thread(base),
        )
    c, f, n = plan.reference
    result = {
        "scenario": base.source,
        "quick": plan is QUICK,
        "plan": dict(plan.__dict__),
        "bed": {
            "particles": base.particles.count,
            "box_m": [base.box.width, base.box.height],
            "diameter_m": base.particles.diameter,
            "velocity": base.default_velocity,
            "u_mf": base.default_velocity / plan.gas_factor,
            "t_end": base.t_end,
            "engine": base.engine,
        },
        "default_every_steps": default,
        "reference": f"the finest setting: cell {c:g} d, every {f:g} x the default interval, {n} solves per coupling",
        "rows": [],
        "noise": {},
        "verdict": "",
    }
    for i, s in enumerate(plan_settings):
        result["rows"].append(measure(base, s, default))
        result["noise"] = derive(result["rows"])
        result["total_wall_s"] = time.perf_counter() - t_start
        if out is not None:
            write(result, out, final=False)  # an interrupted run keeps what it measured
        if progress:
            progress(i + 1, len(plan_settings))
    result["verdict"] = verdict(result)
    result["total_wall_s"] = time.perf_counter() - t_start
    if out is not None:
        write(result, out)
    costs.took(key, time.perf_counter() - t_start)  # what the next one is told
    for r in result["rows"]:
        r.pop("_halves", None)
    return result


# The package's names, as the module had them: measure, analysis and figure, as in pymunkbed.tradeoff.
__all__ = [
    "fluid_tradeoff",
    "Plan",
    "FULL",
    "QUICK",
    "FluidSetting",
    "settings",
    "bed",
    "setting_scenario",
    "default_every",
    "window_stats",
    "measure",
    "derive",
    "verdict",
    "markdown",
    "figure",
    "write",
    "STATS",
    "COUPLED_ONLY",
    "VERDICT_STATS",
    "AGREE",
    "COLUMNS",
    "FILES",
]
