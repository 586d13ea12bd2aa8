"""Results kept: a run or sweep does not silently replace another's in its folder.

``pymunkbed run`` and ``pymunkbed sweep`` refuse, with one line, a folder that
already holds other results, unless ``--overwrite`` is given. A sweep's folder
that holds the *same* sweep (the same scenario, fluids' grid, engine, t_end, dt,
substeps, stop and version) is not another's: running it again reuses its
finished points and resumes its unfinished ones, as it always has. A run's folder
is refused whenever it holds a summary, because a run records too little of its
request (the engine's command-line options) to tell it is the same one.
"""

from __future__ import annotations

import json
from pathlib import Path

from .errors import ScenarioError

OVERWRITE = "give another --out, or --overwrite to replace them"


def check_run_folder(out: str | Path | None) -> None:
    """Raise a one-line :class:`ScenarioError` when ``out`` holds a run's results
    (its summary.json); a run interrupted with a checkpoint is pointed at --resume."""
    if out is None:
        return
    summary = Path(out) / "summary.json"
    if not summary.exists():
        return
    what = "an earlier run's results (summary.json)"
    try:
        status = json.loads(summary.read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        status = None
    if status in ("interrupted", "failed") and (Path(out) / "checkpoint.npz").exists():
        what = f"a {status} run with a checkpoint (pymunkbed run --resume {out} continues it)"
    raise ScenarioError(f"{out}: holds {what}; {OVERWRITE}")


#: The settings of a sweep.json that make it another sweep (its scenario path may move).
SWEEP_IDENTITY = ("digest", "engine", "t_end", "dt", "substeps", "unsafe", "stop", "pymunkbed_version", "velocities")


def other_sweep(folder: str | Path, settings: dict) -> str | None:
    """Why ``folder``'s sweep.json is another sweep than one with ``settings``
    (the first setting that differs, as ``key X there, Y here``); None where the
    folder holds no sweep, or this one."""
    path = Path(folder) / "sweep.json"
    if not path.exists():
        return None
    try:
        report = json.loads(path.read_text())
        there = report.get("settings", {})
    except (OSError, ValueError, AttributeError):
        return "an unreadable sweep.json"
    for key in SWEEP_IDENTITY:
        old, new = there.get(key), settings.get(key)
        if key == "velocities":
            old, new = sorted(old or []), sorted(new or [])
            if not report.get("complete", True) and set(old) <= set(new):
                continue  # a stopped sweep lists the points it finished: this one resumes it
        if old != new:
            return f"{key} {_short(old)} there, {_short(new)} here"
    return None


def check_sweep_folder(folder: str | Path, settings: dict, overwrite: bool = False) -> bool:
    """Whether ``folder`` holds another sweep, which ``overwrite`` lets this one
    replace; without it, such a folder raises a one-line :class:`ScenarioError`."""
    why = other_sweep(folder, settings)
    if why and not overwrite:
        raise ScenarioError(f"{folder}: holds another sweep's results ({why}); {OVERWRITE}")
    return why is not None


def _short(value) -> str:
    """A setting as the error shows it: a velocity list by its ends and count."""
    if isinstance(value, list) and len(value) > 3:
        return f"[{value[0]:g} … {value[-1]:g}, {len(value)} points]"
    if isinstance(value, list):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return repr(value)
