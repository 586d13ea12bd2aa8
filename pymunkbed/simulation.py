"""One simulation: a scene on an engine, with operations and reporters. This is
the only step loop; ``run``, ``animate``, ``validate``, ``tradeoff`` and ``bench``
all drive their engines through it.

::

    sim = Simulation(scene, engine, substeps=1, operations=[...], reporters=[...])
    reason = sim.run(steps)          # steps of dt = substeps engine steps each

What ``run`` does (HOOMD-blue's ``Simulation.run``, OpenMM's reporters, LAMMPS's
fixes every N steps)::

    at step 0: apply every operation, report to every reporter
    until the last step:
        advance the engine, in one call, to the next step at which an operation
        or a reporter is due (or to the end)
        if the engine stopped (a particle non-finite or out of the box): report, stop
        apply each operation that is due; one may ask to stop
        report to each reporter that is due
    finish every reporter

An operation the engine fuses (``engine.fuse(op)``) runs inside the engine's own
loop instead. The scene's fluid model adds its own operations here (a bed drag
law's :class:`~pymunkbed.operations.DragRefresh`, a coupled fluid's coupling), so
an engine that only offers ``set_drag`` still sees the drag re-linearised.
"""

from __future__ import annotations

import time

from .operations import Reporter

__all__ = ["Reporter", "Simulation"]  # Reporter lives with Operation, below the fluid models


class Simulation:
    """``scene`` (:class:`~pymunkbed.scene.Scene`) on a built ``engine`` whose step
    is dt/``substeps``; ``operations`` every N engine steps and ``reporters`` every N
    steps of dt. After :meth:`run`: ``done`` steps of dt, ``taken`` engine steps,
    ``t`` (s), ``reason`` (None, a failure, or ``"interrupted"``), ``stopped_by``
    (the operation that stopped the run, if one did) and ``wall`` (s spent inside
    the engine's ``advance``)."""

    def __init__(self, scene, engine, *, substeps: int = 1, operations=(), reporters=()):
        self.scene, self.engine, self.substeps = scene, engine, max(1, int(substeps))
        self.operations = [op for op in operations if not engine.fuse(op)]
        # The fluid model's own (a drag refresh, a coupling), first, new for each simulation.
        own = [op for op in scene.fluid_model.operations(scene, engine.dt) if not engine.fuse(op)]
        self.operations[:0] = own
        self.reporters = list(reporters)
        self._due = {id(op): 0 for op in self.operations}  # the engine step each is next due at
        self.taken = self.done = 0
        self.wall = 0.0
        self.reason: str | None = None
        self.stopped_by = None
        self._started = False

    @property
    def t(self) -> float:
        """Simulated time reached, s."""
        return self.taken * self.engine.dt

    @property
    def drag(self):
        """The scene's drag F = K (u − v) as this run has it (a coupled fluid's, with
        its lagged state): anything with ``coefficients(positions, velocities)``."""
        return self.scene.fluid_model.drag(self)

    def positions(self):
        return self.engine.positions()

    def velocities(self):
        return self.engine.velocities()

    def run(self, steps: int) -> str | None:
        """Take ``steps`` more steps of dt. Returns None, or why the run stopped
        early (the engine's reason, or ``"interrupted"`` on Ctrl-C)."""
        n_sub, total = self.substeps, self.done + int(steps)
        try:
            if not self._started:
                self._started = True
                if self._apply(due_all=True):
                    return self._end()
                self._report(self.reporters)
            while self.done < total:
                target = self._next_stop(total)
                t0 = time.perf_counter()
                reason = self.engine.advance((target - self.done) * n_sub)
                self.wall += time.perf_counter() - t0
                # A failed chunk stops where the engine stopped, not at the chunk's end.
                self.taken += self.engine.steps_taken if reason else (target - self.done) * n_sub
                self.done = self.taken // n_sub
                if reason:
                    self.reason = reason
                    self._report(self.reporters)
                    break
                if self._apply():
                    self._report(self.reporters)
                    break
                self._report(
                    [r for r in self.reporters if self.done == total or r.next_step(self.done - 1, total) == self.done]
                )
        except KeyboardInterrupt:
            self.reason = "interrupted"
        return self.reason

    def state(self) -> dict:
        """Where the run is (steps, wall time, when each operation is next due), the
        engine's state and each reporter's: all a checkpoint needs to continue it."""
        return {
            "taken": self.taken,
            "done": self.done,
            "wall": self.wall,
            "due": [self._due[id(op)] for op in self.operations],
            "operations": [op.state() if hasattr(op, "state") else {} for op in self.operations],
            "engine": self.engine.state(),
            "reporters": [r.state() for r in self.reporters],
        }

    def restore(self, state: dict) -> None:
        """Continue from ``state`` (of a simulation built the same way): the next
        :meth:`run` goes on from there, without reporting step 0 again."""
        if len(state["due"]) != len(self.operations) or len(state["reporters"]) != len(self.reporters):
            raise ValueError("the checkpoint was taken with other operations or reporters")
        self.engine.restore(state["engine"])
        self.taken, self.done, self.wall = int(state["taken"]), int(state["done"]), float(state["wall"])
        for op, due in zip(self.operations, state["due"]):
            self._due[id(op)] = int(due)
        for op, st in zip(self.operations, state.get("operations", ())):
            if hasattr(op, "restore"):
                op.restore(st)
        for r, st in zip(self.reporters, state["reporters"]):
            r.restore(st)
        self._started = True

    def finish(self) -> None:
        """Call every reporter's ``finish`` (once, after the last :meth:`run`)."""
        for r in self.reporters:
            r.finish(self)

    def _next_stop(self, total: int) -> int:
        stop = min((r.next_step(self.done, total) for r in self.reporters), default=total)
        for op in self.operations:
            # Operations count engine steps: stop at the first dt step at or past the due one.
            stop = min(stop, -(-self._due[id(op)] // self.substeps))
        return max(self.done + 1, min(stop, total))

    def _apply(self, due_all: bool = False) -> bool:
        """Apply the operations that are due; True if one asks to stop."""
        for op in self.operations:
            if due_all or self.taken >= self._due[id(op)]:
                self._due[id(op)] = (self.taken // op.every + 1) * op.every
                if op.apply(self):
                    self.stopped_by = op
                    return True
        return False

    def _report(self, reporters) -> None:
        for r in reporters:
            r.report(self)

    def _end(self) -> str | None:
        self._report(self.reporters)
        return self.reason
