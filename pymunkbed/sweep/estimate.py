"""A sweep's cost before it starts: each point to run, learned from the scene's
earlier runs on this machine (:mod:`pymunkbed.costs`) or timed as its bed starts,
then the points laid onto the workers, longest first, as the pool takes them."""

from __future__ import annotations

import heapq

from .. import costs
from ..preparation import estimate, learned_cost, timed_cost

#: What a sweep spends besides its points (s): the workers starting and importing,
#: the figures (benchmarks/bench_estimates.py measures how well the total holds).
OVERHEAD_S = 4.0

#: Each point is timed this long as its bed starts, where nothing was learned (s).
TIMING_S = 0.1


def point_cost(state, velocity: float, options: tuple = ()) -> tuple[float, str]:
    """``(wall seconds, basis)`` of one point of the fluid ``state`` (a sweep's
    :class:`~pymunkbed.sweep.report._Fluid`) at ``velocity`` (m/s), with the engine
    ``options`` its worker gets (its threads)."""
    prep = state._prepare(velocity, **dict(options))
    found = learned_cost(prep)
    if found:
        return found
    if dict(options).get("threads", 1) != 1:
        # Timed on one thread: a parallel kernel here would start OpenMP in the parent,
        # and a worker forked from it then fails. So a point on several threads is timed high.
        prep = state._prepare(velocity, **{**dict(options), "threads": 1})
    per_step, timed = estimate(prep, seconds=TIMING_S)
    return (timed_cost(prep, per_step) if timed else 0.0), "timed"


def makespan(seconds: list[float], workers: int) -> float:
    """The wall time of ``seconds``-long tasks on ``workers`` taken longest first, each
    by the first worker free: what a pool does with them, near enough."""
    free = [0.0] * max(1, min(workers, len(seconds) or 1))
    for s in sorted(seconds, reverse=True):
        heapq.heapreplace(free, free[0] + s)
    return max(free)


def sweep_cost(jobs, states: dict, workers: int, options: tuple = ()) -> dict:
    """The sweep's expected wall time: ``{"points", "workers", "seconds",
    "uncertainty", "bases"}`` (``bases``: how many points each basis gave), for the
    ``jobs`` about to run on ``workers``. The uncertainty is the largest of its points'."""
    found = [point_cost(states[j.fluid], j.velocity, options) for j in jobs]
    bases: dict[str, int] = {}
    for _, basis in found:
        bases[basis] = bases.get(basis, 0) + 1
    seconds = makespan([s for s, _ in found], workers) + (OVERHEAD_S if jobs else 0.0)
    worst = max((costs.UNCERTAINTY[b] for b in bases), default=0.0)
    return {"points": len(jobs), "workers": workers, "seconds": seconds, "uncertainty": worst, "bases": bases}
