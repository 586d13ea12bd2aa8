"""Velocity sweeps: one :func:`pymunkbed.runner.run` per point, in parallel,
cached on disk, and the minimum fluidization velocity u_mf found from them.

From Python::

    from pymunkbed import load_scenario
    from pymunkbed.sweep import sweep
    res = sweep(load_scenario(), ["liquid"], t_end=20, refine=True, out="runs/sweep")
    res["liquid"].u_mf                  # m/s, or None when the bed never fluidized
    res["liquid"].report["u_mf_pressure"]   # m/s, from the pressure-drop curve

The same points run on a Dask cluster with ``scheduler="tcp://host:8786"`` (or a
``distributed.Client``); the results on disk are the same.

Layout of ``out`` (one folder per fluid)::

    out/FLUID/points/v<velocity>_<key>/   summary.json, timeseries.csv, positions.npy, point.json
    out/FLUID/sweep.csv                    one row per velocity, rewritten as points finish
    out/FLUID/sweep.json                   u_mf, its bracket, the criterion and the references

A point is finished when its ``point.json`` exists. Its ``key`` hashes every
input that changes its result (the resolved scenario except ``[flow]`` and the
other engines' sections, the fluid, velocity, t_end, dt, engine, substeps,
unsafe and the pymunkbed version), so a rerun reuses finished points, and
points from other inputs are never mixed in. A point runs in a scratch folder
on its worker and sends its files back; the parent writes them, so a cluster
needs no shared filesystem.

The modules: :mod:`.analysis` (u_mf from the points, pure functions),
:mod:`.points` (one point: key, run, files), :mod:`.pools` (local processes or
Dask), :mod:`.report` (a fluid's bookkeeping, sweep.csv, sweep.json and the
printed table), :mod:`.run` (the driver) and :mod:`.figures` (matplotlib).
"""

from ..drag import archimedes_number, wen_yu_u_mf  # one implementation, in drag.py
from .analysis import (
    OFF_LINE,
    PAPER,
    PLATEAU_BAND,
    REFINE_MAX_ROUNDS,
    REFINE_TOLERANCE,
    RISING_FRACTION,
    PressureFit,
    bracket,
    criterion_text,
    ergun_fit,
    fluidized_threshold,
    parse_velocities,
    pressure_fit,
    pressure_u_mf,
)
from .points import point_key, run_point
from .pools import DASK_EXTRA, SchedulerError
from .report import CSV_COLUMNS, SweepResult, load_sweep
from .run import sweep
from .text import comparison_text, table, u_mf_line

__all__ = [
    "sweep",
    "SweepResult",
    "load_sweep",
    "table",
    "u_mf_line",
    "comparison_text",
    "parse_velocities",
    "SchedulerError",
    "DASK_EXTRA",
    "pressure_fit",
    "pressure_u_mf",
    "ergun_fit",
    "PressureFit",
    "bracket",
    "point_key",
    "run_point",
    "fluidized_threshold",
    "criterion_text",
    "PAPER",
    "REFINE_TOLERANCE",
    "REFINE_MAX_ROUNDS",
    "RISING_FRACTION",
    "PLATEAU_BAND",
    "OFF_LINE",
    "CSV_COLUMNS",
    "wen_yu_u_mf",
    "archimedes_number",
]
