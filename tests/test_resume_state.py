"""What a checkpoint must carry beyond positions and velocities, so that a resumed run
is the uninterrupted one: spring-dashpot's spin, torque and tangential contact history
(friction, and the unequal-pair kernels of a mixture), pymunk's spin (in its pickled
space), and a coupled fluid's count of couplings and solves for the summary."""

import numpy as np
import pytest

from pymunkbed import load_scenario, run
from pymunkbed.runner import prepare, resume

FRICTION = ["contact.friction=0.5"]
INTEGRATORS = ["semi-implicit-euler", "velocity-verlet", "euler"]
#: What differs between a resumed run's summary and an uninterrupted one's: timings.
TIMINGS = ("wall_time_s", "resumed_from", "seconds", "seconds_per_coupling", "fraction_of_run")


def numbers(summary: dict) -> dict:
    """A summary without its timings, at any depth."""
    return {k: numbers(v) if isinstance(v, dict) else v for k, v in summary.items() if k not in TIMINGS}


def _restored_pair(prep, before: int, after: int):
    """An engine stepped ``before + after`` steps, and one restored from its state
    after ``before`` that took the other ``after``."""
    a = prep.choice.build(prep.scene)
    assert a.advance(before) is None
    b = prep.choice.build(prep.scene)
    b.restore(a.state())
    assert a.advance(after) is None and b.advance(after) is None
    return a, b


def _assert_same_engine(a, b):
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.velocities(), b.velocities())
    np.testing.assert_array_equal(a.angular_velocities(), b.angular_velocities())
    sa, sb = a.state(), b.state()
    assert sa.keys() == sb.keys()
    for key in sa:
        np.testing.assert_array_equal(sa[key], sb[key], err_msg=key)
    assert a.info() == b.info()


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_friction_state_restores_bit_for_bit(integrator):
    # The paper's bed fluidized in the liquid, μ = 0.5: before the spin and the
    # contact history were kept, the restored bed was 1.4e-5 m off after 3000 steps.
    prep = prepare(load_scenario(overrides=FRICTION), "liquid", 54.0, engine="spring-dashpot", integrator=integrator)
    a, b = _restored_pair(prep, 2000, 3000)
    _assert_same_engine(a, b)
    assert np.abs(a.angular_velocities()).max() > 1e-3  # it does turn
    state = a.state()
    assert (state["history_partner"] >= 0).any() and np.abs(state["history_slip"]).max() > 0  # contacts with slip


@pytest.mark.parametrize("friction", [FRICTION, []], ids=["friction", "frictionless"])
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_mixture_state_restores_bit_for_bit(integrator, friction):
    # Two sizes (the unequal-pair kernels, γ per pair): with friction, the history's
    # slots are sized for a small disc against a large one.
    prep = prepare(load_scenario("mixture", overrides=friction), engine="spring-dashpot", integrator=integrator)
    a, b = _restored_pair(prep, 1000, 2000)
    _assert_same_engine(a, b)
    if friction:
        assert np.abs(a.angular_velocities()).max() > 1e-3
    else:  # nothing turns and there is no history: a state without them is whole
        c = prep.choice.build(prep.scene)
        c.restore({k: v for k, v in b.state().items() if k not in ("spin", "torque", "history_partner")})
        assert b.advance(100) is None and c.advance(100) is None
        _assert_same_engine(b, c)


def test_a_state_without_the_history_is_refused_and_changes_nothing():
    prep = prepare(load_scenario(overrides=FRICTION), "liquid", 54.0, engine="spring-dashpot")
    a = prep.choice.build(prep.scene)
    assert a.advance(500) is None
    old = {k: v for k, v in a.state().items() if k not in ("spin", "history_slip")}
    b = prep.choice.build(prep.scene)
    before = b.state()
    with pytest.raises(ValueError, match="no spin"):
        b.restore(old)
    for key, value in b.state().items():
        np.testing.assert_array_equal(value, before[key], err_msg=key)
    bad = a.state()
    bad["history_partner"] = bad["history_partner"][:, :-1]
    with pytest.raises(ValueError, match="history_partner has shape"):
        b.restore(bad)


def test_pymunk_friction_spin_is_restored():
    # pymunk's state is its pickled Chipmunk space: bodies with their spin and moment,
    # shapes with their friction, the cached contacts. It is not bit for bit after the
    # restore (its spatial index is rebuilt), but at the checkpoint it is the same bed.
    prep = prepare(load_scenario("mixture", overrides=FRICTION), engine="pymunk")
    a = prep.choice.build(prep.scene)
    assert a.advance(2000) is None
    b = prep.choice.build(prep.scene)
    b.restore(a.state())
    assert np.abs(a.angular_velocities()).max() > 1e-3
    np.testing.assert_array_equal(a.angular_velocities(), b.angular_velocities())
    np.testing.assert_array_equal(a.positions(), b.positions())
    assert [x.moment for x in a.bodies] == [x.moment for x in b.bodies]
    assert [s.friction for x in a.bodies for s in x.shapes] == [s.friction for x in b.bodies for s in x.shapes]


def _ctrl_c(done, total):
    if done >= 0.63 * total:
        raise KeyboardInterrupt


def _interrupted_and_resumed(tmp_path, sc, **kw):
    """(uninterrupted, resumed) results of ``sc`` run into ``tmp_path``/ref and /cut."""
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    whole = run(sc, out=ref, snapshot=False, **kw)
    first = run(sc, out=cut, snapshot=False, checkpoint_every=0.2 * kw["t_end"], progress=_ctrl_c, **kw)
    assert first.summary["status"] == "interrupted"
    again = resume(cut)
    assert again.summary["resumed_from"]["t"] == pytest.approx(0.6 * kw["t_end"], rel=1e-3)
    assert (cut / "timeseries.csv").read_bytes() == (ref / "timeseries.csv").read_bytes()
    return whole, again


def test_friction_run_resumed_after_ctrl_c_is_the_uninterrupted_one(tmp_path):
    sc = load_scenario(overrides=FRICTION)
    whole, again = _interrupted_and_resumed(
        tmp_path, sc, fluid="liquid", velocity=54.0, engine="spring-dashpot", t_end=1.0
    )
    assert whole.summary["max_spin"] > 1e-3
    assert numbers(again.summary) == numbers(whole.summary)
    np.testing.assert_array_equal(again.positions, whole.positions)


def test_coupled_run_resumed_counts_every_coupling(tmp_path):
    # A darcy-coupled bed: the summary's couplings and solves are the whole run's
    # (the first coupling solves until converged, the others once each).
    sc = load_scenario("bubbling", overrides=["particles.count=200"])
    whole, again = _interrupted_and_resumed(tmp_path, sc, t_end=0.1)
    grid, resumed = whole.summary["fluid_grid"], again.summary["fluid_grid"]
    assert grid["couplings"] > 2 and grid["solves"] > grid["couplings"]
    assert (resumed["couplings"], resumed["solves"]) == (grid["couplings"], grid["solves"])
    assert numbers(again.summary) == numbers(whole.summary)
