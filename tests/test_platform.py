"""The platform: a third engine is one file, the Simulation loop, the per-particle fluid seam.

The engine below is defined here and nowhere else: it wraps spring-dashpot's kernels
under another name and its own scenario section, and it fuses nothing, so the
Simulation must re-linearise a bed drag law for it through ``set_drag``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import build_scene, engines, load_scenario, run
from pymunkbed.cli import main
from pymunkbed.drag import BedDrag
from pymunkbed.engines.base import Engine, Option
from pymunkbed.engines.spring_dashpot import SpringDashpotEngine, step_matrix
from pymunkbed.operations import DragRefresh, Operation
from pymunkbed.runner import choose_engine
from pymunkbed.simulation import Simulation
from pymunkbed.stability import Limits

NAME = "toy-dashpot"


class ToyDashpot(Engine):
    """Semi-implicit Euler spring-dashpot, dt = t_c / steps_per_contact, nothing fused."""

    section = "toy_dashpot"
    options = (Option("steps_per_contact", "pos", 40.0, "steps per pair contact duration", init=False),)

    @classmethod
    def default_dt(cls, scene, options, run_dt, t_end=None):
        return scene.contact_duration() / options["steps_per_contact"], "[toy_dashpot] steps_per_contact"

    @classmethod
    def stability_limits(cls, scene, options):
        return Limits(
            engine=cls.name,
            wall_thickness=0.0,
            wall_reach=float(scene.radius.min()),
            wall_label="wall plane",
            resolves_contacts=True,
            integrator="semi-implicit-euler",
            contact_step=lambda w, z, dt: step_matrix(w, z, dt, "semi-implicit-euler"),
        )

    def __init__(self, scene, dt):
        self.scene, self.dt = scene, dt
        self._inner = SpringDashpotEngine(scene, dt)
        drag = scene.drag
        if isinstance(drag, BedDrag):
            # Left alone, the inner engine re-linearises a bed law in its own kernel until the
            # first set_drag. This engine fuses nothing: it starts from the drag linearised at
            # the start (as LAMMPS does) and only the Simulation's DragRefresh moves it on.
            self._inner.set_drag(*drag.coefficients(scene.positions, scene.velocities))

    def advance(self, steps):
        reason = self._inner.advance(steps)
        self.steps_taken = self._inner.steps_taken
        return reason

    def positions(self):
        return self._inner.positions()

    def velocities(self):
        return self._inner.velocities()

    def set_drag(self, coefficient, fluid_velocity):
        self._inner.set_drag(coefficient, fluid_velocity)


@pytest.fixture()
def toy():
    engines.register(NAME, ToyDashpot)
    yield NAME
    engines.unregister(NAME)


def test_registered_engine_is_available_and_owns_its_section(toy):
    assert NAME in engines.available()
    sc = load_scenario(overrides=["toy_dashpot.steps_per_contact=20"])
    assert sc.engine_options(NAME) == {"steps_per_contact": 20.0}
    scene = build_scene(sc, "liquid", 0.0)
    assert choose_engine(sc, scene, NAME).dt == pytest.approx(scene.contact_duration() / 20)


def test_unknown_engine_and_option_are_refused(toy):
    sc = load_scenario()
    with pytest.raises(ValueError, match="unknown engine"):
        engines.get("no-such-engine")
    with pytest.raises(ValueError, match="has no option 'integrator'"):
        run(sc, "liquid", 0.0, t_end=0.01, engine=NAME, integrator="euler")


def test_third_engine_runs_through_the_cli(toy, tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(
        main, ["run", "--engine", NAME, "--fluid", "liquid", "--velocity", "30", "--t-end", "0.2", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"] == NAME and summary["status"] == "ok"
    res = CliRunner().invoke(main, ["check", "--engine", NAME])
    assert res.exit_code == 0, res.output
    assert NAME in res.output and "safe" in res.output
    # An engine's flag given to another engine is named as bad input.
    res = CliRunner().invoke(main, ["run", "--engine", NAME, "--integrator", "euler", "--t-end", "0.01"])
    assert res.exit_code == 2 and "--integrator" in res.output


def test_third_engine_agrees_with_spring_dashpot_on_a_resting_bed(toy):
    # Same kernels: under Stokes drag the resting liquid bed settles to the same height.
    sc = load_scenario()
    ours = run(sc, "liquid", 0.0, t_end=0.3, engine=NAME, snapshot=False)
    ref = run(sc, "liquid", 0.0, t_end=0.3, engine="spring-dashpot", snapshot=False)
    assert ours.ok and ref.ok
    assert ours.summary["mean_height"] == pytest.approx(ref.summary["mean_height"], rel=1e-3)


def test_simulation_refreshes_a_bed_law_for_an_engine_that_fuses_nothing(toy):
    # A Gidaspow liquid bed at 0.12 m/s, twice its Wen–Yu u_mf (0.060 m/s): the Simulation
    # must re-linearise the drag for the toy engine (every n steps, through set_drag); the
    # fused spring-dashpot does it in its kernel. Both expand the bed alike. A drag frozen at
    # the packed bed's K and u (no refresh) lifts it as a plug, far faster: below u_mf,
    # where the bed stays packed, a frozen drag would change nothing.
    sc = load_scenario(overrides=["flow.drag=gidaspow"])
    scene = build_scene(sc, "liquid", 0.12)
    choice = choose_engine(sc, scene, NAME)
    sim = Simulation(scene, choice.build(scene))
    assert any(isinstance(op, DragRefresh) for op in sim.operations)
    fused = Simulation(scene, choose_engine(sc, scene, "spring-dashpot", dt=choice.dt).build(scene))
    assert not any(isinstance(op, DragRefresh) for op in fused.operations)
    steps = int(0.3 / choice.dt)
    assert sim.run(steps) is None and fused.run(steps) is None
    assert fused.positions()[:, 1].mean() > 1.3 * scene.positions[:, 1].mean()  # fluidized: expanding
    assert sim.positions()[:, 1].mean() == pytest.approx(fused.positions()[:, 1].mean(), rel=1e-3)


@pytest.mark.parametrize("engine", ["pymunk", "spring-dashpot"])
def test_per_particle_drag_relaxes_each_particle_to_its_own_fluid_velocity(engine):
    # Two free particles (no gravity, no contact), each with its own K and u:
    # v_i(t) = u_i + (v_i(0) − u_i) e^(−K_i t / m), integrated exactly on both engines.
    sc = load_scenario("pair", ["particles.velocities=[[0.0, 0.0], [0.0, 0.0]]"])
    scene = build_scene(sc, "none")
    m = scene.mass
    k = np.array([2e-3, 5e-3])  # kg/s: τ = m/K = 0.52 and 0.21 s
    u = np.array([[0.0, 0.05], [-0.02, 0.0]])  # m/s
    dt = 1e-3
    sim = Simulation(scene, engines.make_engine(engine, scene, dt))
    sim.engine.set_drag(k, u)
    assert sim.run(300) is None
    t = sim.t
    expected = u * (1 - np.exp(-k * t / m))[:, None]
    assert np.abs(sim.velocities() - expected).max() <= 1e-9 * np.abs(u).max()


class _Counter(Operation):
    def __init__(self, every, stop_at=None):
        self.every, self.stop_at, self.at = every, stop_at, []

    def apply(self, sim):
        self.at.append(sim.taken)
        return self.stop_at is not None and sim.taken >= self.stop_at


def test_operations_run_every_n_engine_steps_and_can_stop_the_run():
    scene = build_scene(load_scenario(), "liquid", 0.0)
    every7, stopper = _Counter(7), _Counter(10, stop_at=60)
    sim = Simulation(scene, engines.make_engine("pymunk", scene, 1e-3), operations=[every7])
    assert sim.run(100) is None
    assert every7.at == list(range(0, 100, 7))
    sim = Simulation(scene, engines.make_engine("pymunk", scene, 1e-3), substeps=2, operations=[stopper])
    assert sim.run(100) is None
    assert stopper.at == list(range(0, 61, 10)) and sim.taken == 60 and sim.stopped_by is stopper


def test_engines_declare_their_limits_so_stability_names_none():
    # The wall a pymunk step may cross is its wall thickness; a spring-dashpot step, the radius.
    scene = build_scene(load_scenario(), "liquid", 0.0)
    pm = engines.get("pymunk").stability_limits(scene, {})
    sd = engines.get("spring-dashpot").stability_limits(scene, {"integrator": "euler"})
    assert pm.wall_reach == pytest.approx(2 * scene.diameter) and not pm.resolves_contacts
    assert sd.wall_reach == pytest.approx(scene.radius.min()) and sd.explicit_drag
    assert math.isclose(sd.contact_step(10.0, 0.1, 1e-3)[0, 1], 1e-3)


def test_an_installed_package_registers_its_engine_through_the_entry_point_group(tmp_path, monkeypatch):
    # A distribution on sys.path that declares [pymunkbed.engines] in its entry points.
    (tmp_path / "ep_engine_pkg.py").write_text(
        "from pymunkbed.engines.base import Engine\n\nclass EntryPointEngine(Engine):\n    section = 'ep_engine'\n"
    )
    info = tmp_path / "ep_engine_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: ep-engine-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pymunkbed.engines]\nep-engine = ep_engine_pkg:EntryPointEngine\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(engines, "_loaded", False)
    try:
        assert "ep-engine" in engines.available()
        assert engines.get("ep-engine").section == "ep_engine"
    finally:
        engines.unregister("ep-engine")


class _Ghost(Engine):
    section = "ghost_engine"


def test_an_engine_that_cannot_run_here_is_known_but_refused_in_one_line():
    why = "engine 'ghost' cannot run: no module named 'ghost'; install it with pip install ghost"
    engines.register("ghost", _Ghost, missing=why)
    try:
        assert "ghost" not in engines.available() and engines.unavailable()["ghost"] == why
        assert engines.sections()["ghost_engine"] is _Ghost  # a scenario that sets [ghost_engine] still loads
        with pytest.raises(engines.EngineUnavailable, match="pip install ghost"):
            engines.get("ghost")
        res = CliRunner().invoke(main, ["run", "--engine", "ghost", "--t-end", "0.01"])
        assert res.exit_code == 2 and res.output.count("\n") == 1 and "pip install ghost" in res.output
    finally:
        engines.unregister("ghost")
    assert "ghost" not in engines.unavailable()
