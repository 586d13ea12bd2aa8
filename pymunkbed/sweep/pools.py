"""Where the points run: local worker processes, or a Dask distributed cluster.
Both take a :class:`~pymunkbed.sweep.points._Job` and return a future of
:func:`~pymunkbed.sweep.points.run_point`'s result."""

from __future__ import annotations

import multiprocessing
import os
import queue
import signal
from concurrent.futures import ProcessPoolExecutor

from .. import __version__, costs
from . import points
from .points import _Job, run_point

#: What ``pip install`` line makes ``--scheduler`` work.
DASK_EXTRA = "pip install 'pymunkbed[dask]'"


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be used: distributed is not installed, the
    scheduler does not answer, or its workers cannot run this pymunkbed."""


def _init_worker(progress, cache: str) -> None:
    # Workers leave Ctrl-C to the parent, which stops them; a point is either
    # finished (point.json written) or not, never half-written.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    points.PROGRESS_QUEUE = progress
    # The parent's cache (poured beds, costs), not the fork server's: a server started
    # earlier in this process may have seen another PYMUNKBED_CACHE.
    os.environ["PYMUNKBED_CACHE"] = cache


def _worker_version() -> str:
    """This pymunkbed's version, asked of every Dask worker before a sweep."""
    return __version__


def _start_method():
    """Workers are forked from this process (fast), unless it has started numba's
    threads: GNU OpenMP cannot fork, so they then come from a fork server, which
    imports the run code once."""
    import numba

    try:
        numba.threading_layer()
    except ValueError:  # no parallel kernel has run here
        return multiprocessing.get_context("fork")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["pymunkbed.sweep.points"])
    return context


class _LocalPool:
    """Points in local worker processes, which tell their steps to a queue as they go."""

    persist = True  # points run in their own folders: the workers share this filesystem

    def __init__(self, workers: int):
        context = _start_method()
        self.queue = context.Queue()
        self.executor = ProcessPoolExecutor(
            max_workers=workers,
            initializer=_init_worker,
            initargs=(self.queue, str(costs.cache_root())),
            mp_context=context,
        )

    def submit(self, job: _Job):
        return self.executor.submit(run_point, job)

    def progress(self) -> list[tuple[str, int]]:
        """(point key, steps done) told by the running points since the last call."""
        out = []
        while True:
            try:
                out.append(self.queue.get_nowait())
            except (queue.Empty, OSError, ValueError):
                return out

    def close(self) -> None:
        self.executor.shutdown()

    def stop(self) -> None:
        """Cancel what has not started and stop the workers now (their points are
        lost, the finished ones are on disk)."""
        processes = list(getattr(self.executor, "_processes", {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            if proc.is_alive():
                proc.terminate()
        for proc in processes:
            proc.join(timeout=5)


class _DaskPool:
    """Points on a Dask distributed cluster: ``scheduler`` is its address, or a
    ``distributed.Client`` (left open at the end). ``timeout`` (s) bounds the connection.
    A point there runs in a scratch folder on its worker (no shared filesystem is
    assumed): it cannot resume from a checkpoint, and tells its progress only when
    it finishes."""

    persist = False

    def __init__(self, scheduler, timeout: float = 10.0):
        try:
            import distributed
        except ImportError:
            raise SchedulerError(f"Dask's distributed is not installed: {DASK_EXTRA}") from None
        if isinstance(scheduler, distributed.Client):
            self.client, self.own = scheduler, False
        else:
            self.client, self.own = self._connect(distributed, scheduler, timeout), True
        self._check_workers()
        self.executor = self.client.get_executor(pure=False)

    @staticmethod
    def _connect(distributed, scheduler, timeout: float):
        try:
            # A malformed address is refused before a Client exists (a half-made one
            # hangs on exit).
            distributed.comm.resolve_address(str(scheduler))
            return distributed.Client(str(scheduler), timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as err:
            raise SchedulerError(
                f"cannot connect to the Dask scheduler at {scheduler}: "
                f"{str(err).splitlines()[0] if str(err) else type(err).__name__}"
            ) from None

    def _check_workers(self) -> None:
        """Every worker must run this pymunkbed: its points would differ otherwise. A
        worker lost while it is asked (its connection closed: killed, or restarting) is
        left out: the scheduler gives its points to the others."""
        try:
            answers = self.client.run(_worker_version, on_error="return")
        except Exception as err:  # the scheduler itself could not ask them
            self.close()
            raise SchedulerError(
                f"cannot ask the cluster's workers their pymunkbed ({type(err).__name__}: {err})"
            ) from None
        lost = {addr for addr, v in answers.items() if isinstance(v, OSError)}
        failed = {addr: v for addr, v in answers.items() if isinstance(v, BaseException) and addr not in lost}
        if failed:  # a worker that cannot import pymunkbed fails to unpickle the call
            self.close()
            err = next(iter(failed.values()))
            raise SchedulerError(
                f"the cluster's workers cannot run pymunkbed ({type(err).__name__}: {err}): "
                f"install pymunkbed {__version__} on every worker"
            )
        versions = {addr: v for addr, v in answers.items() if addr not in lost}
        if answers and not versions:
            self.close()
            raise SchedulerError("every worker of the cluster was lost while it was asked its pymunkbed version")
        other = {addr: v for addr, v in versions.items() if v != __version__}
        if other:
            self.close()
            addr, v = next(iter(other.items()))
            raise SchedulerError(
                f"worker {addr} runs pymunkbed {v}, this is {__version__}: install the same version on every worker"
            )

    def threads(self) -> int:
        return sum(self.client.nthreads().values())

    def progress(self) -> list[tuple[str, int]]:
        return []

    def submit(self, job: _Job):
        return self.executor.submit(run_point, job)

    def close(self) -> None:
        if getattr(self, "executor", None) is not None:
            self.executor.shutdown(wait=True)
        if self.own:
            self.client.close()

    def stop(self) -> None:
        self.executor.shutdown(wait=False)  # cancels the points not finished
        if self.own:
            self.client.close()
