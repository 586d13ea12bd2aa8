"""What runs cost on this machine: each finished run's wall time per step, kept
per scene, so that the next estimate of that scene is learned, not guessed.

A run's first estimate times the scene as it starts
(:func:`pymunkbed.preparation.estimate`). A bed at rest costs less a step than the
same bed lifted and colliding: the paper's default run took 1.8 times its start
timing (benchmarks/RESULTS.md, *Estimates that hold*). So every run that finishes records its scene's key (scenario digest,
engine, fluid, dt, substeps, engine options, stop), its velocity (m/s), t_end (s),
steps and wall time (s) in ``$PYMUNKBED_CACHE/costs.json`` (default
``~/.cache/pymunkbed``), at most :data:`KEEP` records a scene and :data:`SCENES`
scenes (the least recently run dropped first). The next estimate of
that scene takes, in this order:

1. ``measured``: the median cost a step of the earlier runs at the same velocity
   and t_end;
2. ``interpolated``: the cost a step interpolated in velocity between the nearest
   earlier runs below and above (or the nearest one) with the same t_end;
3. ``timed``: the start timing alone, which a bed that lifts may exceed two-fold.

The records are a cache: deleting the file loses nothing but the learning, and a
file that cannot be read or written is ignored.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import statistics
import tempfile
from contextlib import contextmanager
from pathlib import Path

#: Records kept per scene (the oldest dropped first), and scenes kept (the least recently run
#: dropped first): each run rewrites the file, so it must not grow with every scene ever run.
KEEP = 24
SCENES = 500

#: The relative uncertainty an estimate states, by its basis ("timed": the start
#: timing, which a lifting bed may exceed two-fold). How well they hold on this
#: machine: benchmarks/bench_estimates.py, tabled in benchmarks/RESULTS.md.
UNCERTAINTY = {"measured": 0.15, "interpolated": 0.3, "timed": 1.0}

#: What a run costs besides its steps (s): the engine built, the snapshot drawn and the
#: files closed, which a start timing does not see. Measured here as a learned run's
#: cost less its start timing on the bundled pair and drop scenes (0.10 and 0.14 s).
FIXED_S = 0.1


def cache_root() -> Path:
    """pymunkbed's cache (poured beds, costs): ``$PYMUNKBED_CACHE``, else ``~/.cache/pymunkbed``."""
    return Path(
        os.environ.get("PYMUNKBED_CACHE")
        or os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "pymunkbed")
    )


def history_path() -> Path:
    return cache_root() / "costs.json"


def scene_key(digest: str, engine: str, fluid, dt: float, substeps: int, options: dict, until: str) -> str:
    """A short hash of what makes a step of a scene cost what it does, velocity and t_end aside."""
    text = json.dumps([digest, engine, fluid, float(dt), int(substeps), options, until], sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _read() -> dict:
    try:
        data = json.loads(history_path().read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


@contextmanager
def _locked(path: Path):
    """The history to itself while it is read and rewritten: a sweep's points finish
    in several processes at once, and each must add its record to the others'."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def record(key: str, velocity: float, t_end: float, steps: int, wall: float) -> None:
    """Keep a finished run's cost (``wall`` s over ``steps`` steps of dt)."""
    if steps <= 0 or not wall > 0:
        return
    path = history_path()
    try:
        with _locked(path):
            data = _read()
            runs = data.pop(key, [])  # put back last: the most recently run
            runs.append({"velocity": float(velocity), "t_end": float(t_end), "per_step": wall / steps, "steps": steps})
            data[key] = runs[-KEEP:]
            for old in list(data)[: max(0, len(data) - SCENES)]:
                del data[old]
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".costs-", suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                json.dump(data, f)
            os.replace(tmp, path)  # whole or not at all: a reader never meets half a file
    except OSError:  # a cache: a run that cannot keep its cost loses only the learning
        pass


def learned(key: str, velocity: float, t_end: float) -> tuple[float, str, int | None] | None:
    """``(seconds a step, basis, steps)`` from this scene's earlier runs at this t_end,
    or None; ``steps`` is the median steps those runs took where ``measured`` (a run
    that stops once steady takes fewer than its t_end's), else None."""
    runs = [r for r in _read().get(key, []) if isinstance(r, dict) and r.get("t_end") == float(t_end)]
    by_velocity: dict[float, list[float]] = {}
    for r in runs:
        by_velocity.setdefault(r["velocity"], []).append(r["per_step"])
    cost = {v: statistics.median(c) for v, c in by_velocity.items()}  # each velocity's runs, one number
    if float(velocity) in cost:
        steps = [r["steps"] for r in runs if r["velocity"] == float(velocity) and "steps" in r]
        return cost[float(velocity)], "measured", (int(statistics.median(steps)) if steps else None)
    if not cost:
        return None
    below = [v for v in cost if v < velocity]
    above = [v for v in cost if v > velocity]
    if below and above:
        lo, hi = max(below), min(above)
        w = (velocity - lo) / (hi - lo)
        return (1 - w) * cost[lo] + w * cost[hi], "interpolated", None
    return cost[min(cost, key=lambda v: abs(v - velocity))], "interpolated", None


def job_key(job: str, **what) -> str:
    """The key of a whole command's cost (a tradeoff, a validation): ``job`` and
    what changes its time (its grid, its scenario's digest, ``quick``)."""
    return scene_key(job, job, None, 0.0, 0, what, "")


def took_before(key: str) -> float | None:
    """The wall time (s) the command of ``key`` (:func:`job_key`) took here, the median of
    its last runs; None where it never ran here."""
    found = learned(key, 0.0, 0.0)
    return found[0] if found else None


def took(key: str, seconds: float) -> None:
    """Keep the wall time (s) the command of ``key`` took, for :func:`took_before`."""
    record(key, 0.0, 0.0, 1, seconds)
