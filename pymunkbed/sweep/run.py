"""The sweep driver: each fluid's grid, then the ``--refine`` rounds, on a
pool of workers, every point written as it finishes."""

from __future__ import annotations

import os
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from pathlib import Path
from typing import Callable

from .. import __version__, engines, trajectory
from ..outputs import check_sweep_folder
from ..preparation import MAX_STEPS
from ..results import is_temporary
from ..scenario import Scenario, ScenarioError
from . import claims
from .analysis import REFINE_MAX_ROUNDS
from .estimate import sweep_cost
from .points import _Job, _write_point
from .pools import SchedulerError, _DaskPool, _LocalPool
from .report import SweepResult, _Fluid


def sweep(
    scenario: Scenario,
    fluids: list[str] | tuple[str, ...] | None = None,
    velocities: list[float] | tuple[float, ...] | None = None,
    *,
    t_end: float | None = None,
    dt: float | None = None,
    engine: str | None = None,
    substeps: int | str | None = None,
    unsafe: bool = False,
    workers: int | None = None,
    scheduler=None,
    out: str | Path = "runs/sweep",
    refine: bool = False,
    force: bool = False,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
    on_warning: Callable[[str], None] | None = None,
    until: str | None = None,
    dump: float | None = None,
    checkpoint_every: float | None = None,
    max_steps: float = MAX_STEPS,
    overwrite: bool = True,
    on_cost: Callable[[dict], None] | None = None,
) -> dict[str, SweepResult]:
    """Sweep every fluid over ``velocities`` (m/s; default ``[flow] velocities``)
    and return a :class:`SweepResult` per fluid. ``t_end`` and ``dt`` are in s.

    Points run in ``workers`` processes (default: every core) and are written
    as they finish. With ``scheduler`` (a Dask scheduler address such as
    ``"tcp://host:8786"``, or a ``distributed.Client``) they run on that cluster
    instead, and ``workers`` defaults to its thread count; the files written are
    the same. ``substeps`` and ``unsafe`` are passed to every
    :func:`pymunkbed.runner.run`: settings the stability check refuses raise
    :class:`ScenarioError` before any point runs, unless ``unsafe`` (then one
    :class:`~pymunkbed.runner.StabilityWarning` per fluid, or ``on_warning(message)``).
    ``refine`` then bisects each fluid's bracket, one round of ``workers``
    points at a time, until it is narrower than 0.1 % of u_mf. ``force``
    recomputes finished points. ``figures`` draws bed_height.png,
    snapshots.png and pressure_drop.png per fluid, and fluids.png in ``out``
    when there are several; sweep.json says which exist. ``progress(done,
    total)`` counts steps of dt over all points, and moves within a point as it
    runs on local workers (on Dask, as each point finishes).

    ``until`` (default ``[run] stop``): ``"t_end"``, or ``"steady"`` to stop each
    point once its bed is stationary (see :func:`pymunkbed.runner.run`).
    ``dump`` (s) writes each point's trajectory into its folder (see
    :func:`pymunkbed.runner.run`). ``checkpoint_every`` (s) checkpoints each point
    on local workers in its folder's ``partial/``, so that the same sweep run
    again resumes a killed point from its last checkpoint; points on a Dask
    cluster restart instead. A point of more than ``max_steps`` engine steps is
    refused before any runs. Raises :class:`SchedulerError` when the scheduler
    cannot be used.

    A fluid's folder that holds another sweep (other settings, see
    :mod:`pymunkbed.outputs`) has its sweep.csv, sweep.json and figures replaced,
    or, with ``overwrite=False`` (what ``pymunkbed sweep`` passes unless
    ``--overwrite``), raises :class:`ScenarioError` before any point runs. Its
    finished points are kept either way: each is reused only by the inputs it was
    run with. ``on_cost(cost)`` is told the expected wall time before any point runs
    (:func:`~pymunkbed.sweep.estimate.sweep_cost`: the grid's points, not the
    refine rounds, which depend on what the grid finds).
    """
    if until is not None and until != scenario.stop:
        # The point's run reads [run] stop, and the point's key hashes it.
        scenario = scenario.with_overrides(f"run.stop={until!r}".replace("'", '"'))
    names = _fluid_names(scenario, fluids)
    grid = tuple(sorted(set(float(v) for v in (velocities if velocities else scenario.velocities))))
    t_end = scenario.t_end if t_end is None else float(t_end)
    if not t_end > 0:
        raise ScenarioError(f"{scenario.source}: [run] t_end: must be positive, got {t_end!r}")
    if dump is not None:
        trajectory.require()
    engine = engine or scenario.engine
    root = Path(out)
    persist = scheduler is None  # local workers share this filesystem; Dask workers may not
    if not persist and checkpoint_every is not None:
        (on_warning or (lambda m: warnings.warn(m, stacklevel=3)))(
            "--checkpoint-every: points on a Dask cluster run in scratch folders on their workers, so a "
            "killed point restarts there instead of resuming"
        )
        checkpoint_every = None
    # Every fluid and grid point is checked (and finished points reused) before a pool starts.
    states = {
        name: _Fluid(
            scenario,
            name,
            t_end,
            dt,
            engine,
            root,
            substeps,
            unsafe,
            on_warning,
            dump,
            checkpoint_every,
            persist,
            max_steps,
        )
        for name in names
    }
    for st in states.values():
        if check_sweep_folder(st.folder, st.settings(list(grid)), overwrite):
            _drop_report(st.folder)
    jobs = [j for st in states.values() for v in grid if (j := st.job(v, "grid", force))]
    pool, workers = _pool(scheduler, workers, refine, len(jobs))
    at_once = min(workers, max(1, len(jobs)))  # the grid's points running together
    spare = _spare_threads(engine, pool, workers if refine else at_once, scenario)
    if on_cost is not None:
        on_cost(sweep_cost(jobs, states, at_once, spare))

    for st in states.values():
        st.points_dir.mkdir(parents=True, exist_ok=True)
    total = sum(st.steps for st in states.values()) * len(grid)
    count = _Progress(progress, total - sum(j.steps for j in jobs), total)
    queue = _Queue(pool, spare, states, count)
    try:
        for st in states.values():
            st.write_csv()
        queue.add(jobs)
        while queue.busy() or refine:
            if not queue.busy():
                new = _refine_round(states, workers, force)
                if not new:
                    break
                count.more(sum(j.steps for j in new))
                queue.add(new)
            queue.step()
    except BaseException as err:
        if _stopped(err):
            # What finished is on disk; say so in the report.
            for st in states.values():
                st.write_csv()
                st.write_report(refine, complete=False)
        queue.release()
        pool.stop()
        raise
    pool.close()

    results = {}
    # sweep.json says which figures exist at every moment, a kill included.
    status = {"status": "being drawn", "files": []} if figures else {"status": "not drawn (figures=False)", "files": []}
    for name, st in states.items():
        rep = st.write_report(refine, complete=True, figures=status)
        results[name] = SweepResult(name, st.folder, st.sorted_points(), rep, st.computed, st.reused, scenario)
    if figures:
        from .figures import write_figures  # matplotlib, only when drawing

        try:
            paths = write_figures(results, root)
        except KeyboardInterrupt:
            for st in states.values():
                drawn = sorted(p.name for p in st.folder.glob("*.png") if not is_temporary(p.name))
                st.write_report(
                    refine,
                    complete=True,
                    figures={"status": "interrupted while drawing: only these were written", "files": drawn},
                )
            raise
        for name, st in states.items():
            files = [p.name for p in paths if p.parent == st.folder]
            results[name].report = st.write_report(refine, complete=True, figures={"status": "drawn", "files": files})
    return results


def _drop_report(folder: Path) -> None:
    """Another sweep's sweep.csv, sweep.json and figures, removed before this one
    writes its own (its points stay: each is reused only by its own inputs)."""
    for path in folder.iterdir():
        if path.is_file() and (path.suffix == ".png" or path.name in ("sweep.csv", "sweep.json")):
            path.unlink()


def _fluid_names(scenario: Scenario, fluids) -> list[str]:
    """The fluids to sweep (default: every one in the scenario), each once."""
    names = list(fluids) if fluids else list(scenario.fluids)
    if not names:
        raise ScenarioError(f"{scenario.source}: [fluids]: no fluid defined, nothing to sweep")
    for name in names:
        if scenario.fluid(name) is None:
            raise ScenarioError(f"{scenario.source}: a sweep needs a fluid, got {name!r}")
    return list(dict.fromkeys(names))


def _pool(scheduler, workers: int | None, refine: bool, n_jobs: int):
    """``(pool, workers)``: the pool the points run on, and the points per refine round."""
    if scheduler is not None:
        pool = _DaskPool(scheduler)
        return pool, max(1, int(workers or pool.threads() or os.cpu_count() or 1))
    workers = max(1, int(workers or os.cpu_count() or 1))
    # Without --refine no point comes after the grid: start no more processes than it needs.
    return _LocalPool(workers if refine else min(workers, max(1, n_jobs))), workers


def _spare_threads(engine: str, pool, busy: int, scenario) -> tuple:
    """The engine option that gives each point the cores no other point uses: threads =
    cores // points running at once (at least 1, so that points never fight over
    cores), for an engine that has a ``threads`` option; 1 on a Dask cluster, whose
    workers already run a point per thread; none where the scenario sets its own
    count. Results do not depend on it, so it is not part of a point's key."""
    if not engines.get(engine).can(engines.THREADS):
        return ()
    if scenario.engine_options(engine).get("threads", 0):  # the scene's own count, not "auto" (0)
        return ()
    if not isinstance(pool, _LocalPool):
        return (("threads", 1),)
    return (("threads", max(1, (os.cpu_count() or 1) // max(1, busy))),)


def _refine_round(states: dict[str, _Fluid], workers: int, force: bool) -> list[_Job]:
    """The next refinement round: ``workers`` velocities inside each fluid's open
    bracket, for at most :data:`REFINE_MAX_ROUNDS` rounds. [] when none is left."""
    while True:
        known = _point_count(states)
        new = []
        for st in states.values():
            refined = sum(1 for p in st.points.values() if p["kind"] == "refine")
            if refined // workers >= REFINE_MAX_ROUNDS:
                continue
            new += [j for v in st.refine_targets(workers) if (j := st.job(v, "refine", force))]
        if new or _point_count(states) == known:
            return new
        # Finished points on disk were reused and moved a bracket: ask again.


def _point_count(states: dict[str, _Fluid]) -> int:
    return sum(len(st.points) for st in states.values())


def _finish(states: dict[str, _Fluid], job: _Job, fut) -> None:
    """Put a finished point's files in place and rewrite its fluid's sweep.csv."""
    point, files = fut.result()
    if point.get("pymunkbed_version") != __version__:
        raise SchedulerError(
            f"a worker runs pymunkbed {point.get('pymunkbed_version')}, "
            f"this is {__version__}: install the same version on every worker"
        )
    st = states[job.fluid]
    st.add(_write_point(Path(job.folder), point, files))
    st.write_csv()


class _Queue:
    """The points this sweep runs and those it waits for: each point is claimed
    (:mod:`.claims`) before it is submitted, and one that another sweep in the same
    folder has claimed is waited for and read from its point.json when it is
    finished (or run here, if that sweep stops without finishing it)."""

    def __init__(self, pool, spare: tuple, states: dict[str, _Fluid], count: _Progress):
        self.pool, self.spare, self.states, self.count = pool, spare, states, count
        self.pending: dict = {}  # future → job
        self.waiting: list[_Job] = []  # claimed by another sweep
        self.refreshed = time.monotonic()

    def busy(self) -> bool:
        return bool(self.pending or self.waiting)

    def add(self, jobs) -> None:
        """Claim each job's point and submit it, or read it where another sweep has
        finished it; a point another sweep still holds waits (see :meth:`step`)."""
        for job in jobs:
            if not claims.take(Path(job.folder)):
                self.waiting.append(job)
                continue
            st = self.states[job.fluid]
            if st.reuse_finished(job):  # finished by the sweep that held it, or since this one looked
                claims.release(Path(job.folder))
                st.write_csv()
                self.count.finished(job)
                continue
            self.pending[self.pool.submit(replace(job, options=self.spare))] = job

    def step(self) -> None:
        """Wait up to half a second for a point, pass on the running points' steps,
        and look again at the points other sweeps run."""
        if self.pending:
            finished, _ = wait(self.pending, timeout=0.5, return_when=FIRST_COMPLETED)
        else:
            finished = ()
            time.sleep(0.5)
        for key, done in self.pool.progress():
            self.count.running(key, done)
        for fut in finished:
            job = self.pending.pop(fut)
            try:
                _finish(self.states, job, fut)
            finally:
                claims.release(Path(job.folder))
            self.count.finished(job)
        waiting, self.waiting = self.waiting, []
        self.add(waiting)  # each read once its holder lets go of it, or run here if it left it unfinished
        if time.monotonic() - self.refreshed > claims.REFRESH_S:
            claims.refresh(job.folder for job in self.pending.values())
            self.refreshed = time.monotonic()

    def release(self) -> None:
        for job in self.pending.values():
            claims.release(Path(job.folder))


def _stopped(err: BaseException) -> bool:
    """Ctrl-C, or workers lost: the sweep stops part-way, with its finished points kept."""
    return isinstance(err, (KeyboardInterrupt, BrokenProcessPool)) or type(err).__name__ == "KilledWorker"


class _Progress:
    """Steps ``done`` of ``total`` over all points, finished points and running ones,
    told to ``callback(done, total)`` at every change."""

    def __init__(self, callback: Callable[[int, int], None] | None, done: int, total: int):
        self.callback, self.done, self.total = callback, done, total
        self._running: dict[str, int] = {}  # point key → its steps done so far
        self._tell()

    def more(self, steps: int) -> None:
        self.total += steps
        self._tell()

    def running(self, key: str, done: int) -> None:
        self._running[key] = done
        self._tell()

    def finished(self, job) -> None:
        self._running.pop(job.key, None)
        self.done += job.steps
        self._tell()

    def _tell(self) -> None:
        if self.callback:
            self.callback(self.done + sum(self._running.values()), self.total)
