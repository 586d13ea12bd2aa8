"""The step loop (pymunkbed.simulation.Simulation) on an engine defined here, whose
particles fly ballistically: x(t) = x0 + v t exactly, so every count and every
time the loop reports can be checked against the clock it keeps."""

from __future__ import annotations

import numpy as np
import pytest

from pymunkbed.engines.base import Engine
from pymunkbed.operations import Operation, Reporter
from pymunkbed.scene import Scene
from pymunkbed.simulation import Simulation


class Ballistic(Engine):
    """No forces: each step moves x by v dt. ``stop_at``: the step at which a
    particle is said to leave the box (the engine's own failure)."""

    section = "ballistic-test"

    def __init__(self, scene, dt, stop_at=None):
        self.scene, self.dt, self.stop_at = scene, dt, stop_at
        self.x, self.v, self.total = scene.positions.copy(), scene.velocities.copy(), 0
        self.fused = ()

    def advance(self, steps):
        if self.stop_at is not None and self.total + steps > self.stop_at:
            self.steps_taken = self.stop_at - self.total
            self.x += self.v * self.dt * self.steps_taken
            self.total = self.stop_at
            return "particle 0 left the box"
        self.x += self.v * self.dt * steps
        self.total += steps
        return None

    def positions(self):
        return self.x.copy()

    def velocities(self):
        return self.v.copy()

    def fuse(self, operation):
        return isinstance(operation, self.fused)

    def state(self):
        return {"x": self.x.copy(), "total": np.array(self.total)}

    def restore(self, state):
        self.x, self.total = state["x"].copy(), int(state["total"])


class Count(Operation):
    """Records the engine step it was applied at; stops the run at ``stop``."""

    def __init__(self, every, stop=None):
        self.every, self.stop, self.at = every, stop, []

    def apply(self, sim):
        self.at.append(sim.taken)
        return self.stop is not None and sim.taken >= self.stop


class Log(Reporter):
    def __init__(self, every):
        self.every, self.done, self.t, self.finished = every, [], [], 0

    def report(self, sim):
        self.done.append(sim.done)
        self.t.append(sim.t)

    def finish(self, sim):
        self.finished += 1


def scene(n=3):
    pos = np.column_stack((np.linspace(0.1, 0.3, n), np.full(n, 0.5)))
    vel = np.tile([0.0, 0.01], (n, 1))
    return Scene(
        width=1.0, height=1.0, thickness=0.01, radius=np.full(n, 0.01), mass=np.ones(n), positions=pos, velocities=vel
    )


def test_an_engine_without_its_stepping_methods_cannot_be_built():
    class NoVelocities(Engine):
        section = "no-velocities-test"

        def advance(self, steps):
            return None

        def positions(self):
            return np.zeros((0, 2))

    with pytest.raises(TypeError, match="velocities"):
        NoVelocities()


def test_operations_at_step_zero_and_every_n_engine_steps_of_the_substeps():
    s = scene()
    op = Count(every=3)
    sim = Simulation(s, Ballistic(s, 0.01), substeps=2, operations=[op])
    assert sim.run(5) is None
    assert sim.done == 5 and sim.taken == 10  # steps of dt, engine steps of dt/2
    # Due every 3 engine steps, applied at the first step of dt at or past it.
    assert op.at == [0, 4, 6, 10]
    assert np.allclose(sim.positions(), s.positions + s.velocities * 0.01 * 10, rtol=0, atol=1e-15)
    assert sim.t == pytest.approx(0.1)


def test_reporters_at_zero_every_n_and_the_last_step_then_finish_once():
    s = scene()
    log = Log(every=4)
    sim = Simulation(s, Ballistic(s, 0.5), reporters=[log])
    sim.run(10)
    sim.finish()
    assert log.done == [0, 4, 8, 10] and log.t == [0.0, 2.0, 4.0, 5.0] and log.finished == 1


def test_an_operation_that_asks_to_stop_ends_the_run_there_and_is_named():
    s = scene()
    stop, log = Count(every=2, stop=6), Log(every=100)
    sim = Simulation(s, Ballistic(s, 0.1), operations=[stop], reporters=[log])
    assert sim.run(50) is None
    assert sim.stopped_by is stop and sim.done == 6 and log.done == [0, 6]


def test_an_engine_failure_stops_where_the_engine_stopped_and_is_reported():
    s = scene()
    log = Log(every=10)
    sim = Simulation(s, Ballistic(s, 0.1, stop_at=13), reporters=[log])
    assert sim.run(40) == "particle 0 left the box"
    assert sim.taken == 13 and sim.done == 13 and log.done == [0, 10, 13]


def test_an_operation_the_engine_fuses_is_not_called_by_the_loop():
    s = scene()
    engine = Ballistic(s, 0.1)
    engine.fused = (Count,)
    op = Count(every=1)
    sim = Simulation(s, engine, operations=[op])
    sim.run(5)
    assert op.at == [] and op not in sim.operations


def test_state_then_restore_continues_as_if_never_stopped():
    s = scene()
    whole_op, whole_log = Count(every=3), Log(every=2)
    whole = Simulation(s, Ballistic(s, 0.1), operations=[whole_op], reporters=[whole_log])
    whole.run(20)
    first_op, first_log = Count(every=3), Log(every=2)
    first = Simulation(s, Ballistic(s, 0.1), operations=[first_op], reporters=[first_log])
    first.run(10)  # a checkpoint falls on a sample: each run also reports at its own last step
    saved = first.state()
    later_op, later_log = Count(every=3), Log(every=2)
    later = Simulation(s, Ballistic(s, 0.1), operations=[later_op], reporters=[later_log])
    later.restore(saved)
    later.run(10)
    assert later.done == whole.done == 20
    assert np.array_equal(later.positions(), whole.positions())
    assert first_op.at + later_op.at == whole_op.at  # not applied again at the restart
    assert first_log.done + later_log.done == whole_log.done  # step 0 not reported twice


def test_a_checkpoint_of_other_operations_is_refused():
    s = scene()
    a = Simulation(s, Ballistic(s, 0.1), operations=[Count(every=1)])
    a.run(2)
    with pytest.raises(ValueError, match="other operations or reporters"):
        Simulation(s, Ballistic(s, 0.1)).restore(a.state())


def test_the_fluid_model_adds_its_own_operations_first():
    class Marker(Count):
        pass

    class Model:
        columns, steady = (), ()

        def operations(self, scene, dt):
            return [Marker(every=5)]

        def drag(self, sim):
            return None

    s = scene()
    object.__setattr__(s, "fluid_model", Model())
    mine = Count(every=1)
    sim = Simulation(s, Ballistic(s, 0.1), operations=[mine])
    assert isinstance(sim.operations[0], Marker) and sim.operations[1] is mine
    sim.run(10)
    assert sim.operations[0].at == [0, 5, 10]
