"""Checkpoints: engine state and restore, `--checkpoint-every`, `run --resume` after
Ctrl-C and after SIGKILL at chosen points (tests/kill_at.py kills the run from inside,
so every run of these tests kills at the same step), and a sweep resumed inside a point.

spring-dashpot resumes bit for bit. pymunk resumes from its pickled Chipmunk space
(cached contact impulses included) but not bit for bit (see PymunkEngine.state): its
resumed run has the uninterrupted run's rows up to the checkpoint, then its statistics,
within the spread between seeds.
"""

import json
import math
import random
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario, run
from pymunkbed.checkpoint import CHECKPOINT, interval
from pymunkbed.cli import main
from pymunkbed.runner import prepare, resume

try:
    import h5py  # the trajectory, resumed too, where pymunkbed[io] is installed
except ImportError:
    h5py = None


def numbers(summary: dict) -> dict:
    """A summary without what differs between a resumed run and an uninterrupted one."""
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "resumed_from")}


@pytest.mark.parametrize(
    "engine, options", [("spring-dashpot", {}), ("spring-dashpot", {"integrator": "velocity-verlet"}), ("pymunk", {})]
)
def test_engine_state_restores_bit_for_bit(engine, options):
    prep = prepare(load_scenario(), "liquid", 54.0, engine=engine, **options)
    a = prep.choice.build(prep.scene)
    a.advance(2000)
    state = a.state()
    if engine == "pymunk":
        a.restore(a.state())  # both then continue from a rebuilt spatial index
    b = prep.choice.build(prep.scene)
    b.restore(state)
    a.advance(3000)
    b.advance(3000)
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.velocities(), b.velocities())


def test_checkpoints_change_no_result_and_fall_on_samples(tmp_path):
    sc = load_scenario()
    assert interval(0.25, 1e-3, 100) == 300 and interval(1.0, 1e-3, 100) == 1000 and interval(1e-9, 1e-3, 100) == 100
    a = run(sc, t_end=1.0, out=tmp_path / "a", snapshot=False)
    b = run(sc, t_end=1.0, out=tmp_path / "b", snapshot=False, checkpoint_every=0.3)
    assert (tmp_path / "a" / "timeseries.csv").read_bytes() == (tmp_path / "b" / "timeseries.csv").read_bytes()
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not (tmp_path / "b" / CHECKPOINT).exists()  # finished: nothing to resume


@pytest.mark.parametrize("engine", ["spring-dashpot", "pymunk"])
def test_ctrl_c_keeps_the_checkpoint_and_resume_finishes_the_run(tmp_path, engine):
    sc = load_scenario()
    kw = dict(engine=engine, t_end=1.0, snapshot=False, dump=0.05 if h5py else None)
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    whole = run(sc, out=ref, **kw)

    def ctrl_c(done, total):
        if done >= 0.63 * total:
            raise KeyboardInterrupt

    first = run(sc, out=cut, checkpoint_every=0.2, progress=ctrl_c, **kw)
    s = first.summary
    assert s["status"] == "interrupted" and "checkpoint.npz is there" in s["reason"] and "--resume" in s["reason"]
    assert json.loads((cut / "summary.json").read_text())["status"] == "interrupted"
    again = resume(cut)
    assert again.summary["resumed_from"]["t"] == pytest.approx(0.6, abs=1e-3)  # the last checkpoint before 0.63
    assert not (cut / CHECKPOINT).exists()
    if engine == "spring-dashpot":  # bit for bit
        assert numbers(again.summary) == numbers(whole.summary)
        for name in ("timeseries.csv", "trajectory.extxyz") if h5py else ("timeseries.csv",):
            assert (cut / name).read_bytes() == (ref / name).read_bytes(), name
        np.testing.assert_array_equal(again.positions, whole.positions)
    else:  # identical up to the checkpoint, then within the rebuilt spatial index's rounding
        rows = (cut / "timeseries.csv").read_text().splitlines()
        assert rows[:8] == (ref / "timeseries.csv").read_text().splitlines()[:8]  # t = 0 … 0.6
        assert np.abs(again.positions - whole.positions).max() < 1e-9
    if h5py:
        count = [(d / "trajectory.extxyz").read_text().count("Lattice=") for d in (cut, ref)]
        assert count[0] == count[1] >= 21


KILL_AT = Path(__file__).with_name("kill_at.py")
#: The runs the kill tests kill: an engine, the scenario and its overrides, t_end (s).
#: pymunk's bed is placed at random, so that its runs from other seeds measure the
#: spread its resumed run is judged by (benchmarks/resume_spread.py).
CASES = {
    "spring-dashpot": ("spring-dashpot", None, [], 3.0),
    "friction": ("spring-dashpot", None, ["contact.friction=0.5"], 2.0),
    "mixture": ("spring-dashpot", "mixture", ["contact.friction=0.5"], 1.0),
    "pymunk": ("pymunk", None, ["particles.packing=random"], 10.0),
}
#: Between 10 seeds of that bed (liquid, 60 m/s, 10 s or 20 s; benchmarks/resume_spread.py):
#: the summary's mean height (its last fifth, the bed held at the roof) spreads by
#: sd = 3.2e-4 m. A resumed run must land within 4 sd of its uninterrupted one.
PYMUNK_MEAN_HEIGHT_SD = 3.2e-4


def _start(tmp_path, args, kill=None):
    """``pymunkbed ARGS`` in a session of its own from ``tmp_path`` (not the source
    tree, whose pymunkbed/ would shadow the installed package), its stderr kept in a
    file; ``kill=(when, at)`` kills it from inside at that point (tests/kill_at.py)."""
    err = open(tmp_path / "stderr.txt", "wb")
    cmd = (
        [sys.executable, str(KILL_AT), *map(str, kill), "--", *args]
        if kill
        else [sys.executable, "-m", "pymunkbed", *args]
    )
    return subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True)


def _killed(proc, tmp_path, what):
    rc = proc.wait(timeout=300)
    assert rc == -signal.SIGKILL, (
        f"{what}: the run was not killed (exit {rc}): " + (tmp_path / "stderr.txt").read_text()[-2000:]
    )


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """Each case's run, once, to compare the killed and resumed ones with."""
    done = {}

    def get(case):
        if case not in done:
            engine, name, overrides, t_end = CASES[case]
            out = tmp_path_factory.mktemp(f"whole-{case}")
            sc = load_scenario(name, overrides)
            done[case] = (run(sc, engine=engine, t_end=t_end, out=out, dump=0.05 if h5py else None), out, sc)
        return done[case]

    return get


#: Where each run is killed: seconds of bed time into it (0.61 just after the first
#: checkpoint), or during the N-th checkpoint write.
KILLS = [
    ("spring-dashpot", ("time", 0.61)),
    ("spring-dashpot", ("time", 2.2)),
    ("spring-dashpot", ("write", 3)),
    ("friction", ("time", 1.3)),
    ("mixture", ("write", 2)),
    ("pymunk", ("time", 4.3)),
    ("pymunk", ("write", 3)),
]
# And two writes cut at random points (a seeded draw: the same on every run): which
# write, and after what fraction of its bytes.
_draw = random.Random(20261220)
KILLS += [(case, ("write", f"{_draw.randint(2, 4)}:{_draw.random():.3f}")) for case in ("spring-dashpot", "pymunk")]


@pytest.mark.parametrize("case, kill", KILLS, ids=[f"{c}-{w}-{a}" for c, (w, a) in KILLS])
def test_sigkill_then_resume(tmp_path, case, kill, uninterrupted):
    engine, name, overrides, t_end = CASES[case]
    what = f"{case} killed at {'t = %g s' % kill[1] if kill[0] == 'time' else 'checkpoint write %s' % kill[1]}"
    every = 0.5 if t_end > 1 else 0.2  # s between checkpoints
    whole, ref, sc = uninterrupted(case)
    # The checkpoint it resumes from: the last before the kill, at the run's own steps.
    dt, sample = whole.summary["dt"], sc.sample_interval
    apart = interval(every, dt, max(1, round(sample / dt))) * dt
    if kill[0] == "time":
        last = math.floor(round(kill[1] / dt) * dt / apart) * apart
    else:  # the checkpoint before the N-th write ("N" or "N:fraction")
        last = (int(str(kill[1]).partition(":")[0]) - 1) * apart
    dump = ["--dump", "0.05"] if h5py else []
    cut = tmp_path / "cut"
    scene = ([name] if name else []) + [a for o in overrides for a in ("--set", o)]
    args = [
        "run",
        *scene,
        "--engine",
        engine,
        "--t-end",
        str(t_end),
        *dump,
        "--checkpoint-every",
        str(every),
        "--out",
        str(cut),
    ]
    _killed(_start(tmp_path, args, kill), tmp_path, what)
    assert not (cut / "summary.json").exists() or json.loads((cut / "summary.json").read_text())["status"] != "ok"
    again = resume(cut)
    assert again.summary["resumed_from"]["t"] == pytest.approx(last, rel=1e-9), what
    assert not list(cut.glob(CHECKPOINT + "*")), f"{what}: a finished run leaves no checkpoint, whole or half"
    done, want = (json.loads((d / "summary.json").read_text()) for d in (cut, ref))
    rows, want_rows = ((d / "timeseries.csv").read_text().splitlines() for d in (cut, ref))
    if engine == "spring-dashpot":  # bit for bit
        assert numbers(done) == numbers(want), what
        np.testing.assert_array_equal(again.positions, whole.positions, err_msg=what)
        # The final positions: the trajectory's last frame, and snapshot.png's bed.
        for name in ("timeseries.csv", "trajectory.extxyz") if h5py else ("timeseries.csv",):
            assert (cut / name).read_bytes() == (ref / name).read_bytes(), f"{what}: {name}"
    else:  # the same rows up to the checkpoint, then the same statistics
        upto = 1 + round(last / 0.1) + 1  # the header and the rows t = 0 … the checkpoint (0.1 s apart)
        assert rows[:upto] == want_rows[:upto], what
        assert len(rows) == len(want_rows) and done["status"] == "ok" and done["steps"] == want["steps"], what
        off = abs(done["mean_height"] - want["mean_height"])
        assert off < 4 * PYMUNK_MEAN_HEIGHT_SD, (
            f"{what}: mean height off by {off:.3g} m, {off / PYMUNK_MEAN_HEIGHT_SD:.1f} sd"
        )
    if h5py:
        with h5py.File(cut / "trajectory.h5") as a, h5py.File(ref / "trajectory.h5") as b:
            assert len(a["particles/position"]) == len(b["particles/position"]), what
            last = str(len(a["particles/position"]) - 1)
            if engine == "spring-dashpot":
                np.testing.assert_array_equal(
                    a[f"particles/position/{last}"][()], b[f"particles/position/{last}"][()], err_msg=what
                )


def test_cli_resume_after_ctrl_c(tmp_path, monkeypatch, ctrl_c_halfway):
    res = CliRunner().invoke(main, ["run", "--t-end", "1", "--checkpoint-every", "0.2", "--out", str(tmp_path)])
    assert res.exit_code == 130 and f"pymunkbed run --resume {tmp_path}" in res.output
    assert "checkpoint.npz" in res.output.splitlines()[-1]  # among the files it wrote
    monkeypatch.undo()
    res = CliRunner().invoke(main, ["run", "--resume", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "(resumed from t = 0.4 s)" in res.output and "wrote " in res.output


def test_resume_errors_are_one_line(tmp_path):
    res = CliRunner().invoke(main, ["run", "--resume", str(tmp_path)])
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1
    assert "no checkpoint.npz" in res.output and "--checkpoint-every" in res.output
    CliRunner().invoke(main, ["run", "--t-end", "0.05", "--out", str(tmp_path)])
    res = CliRunner().invoke(main, ["run", "--resume", str(tmp_path)])
    assert res.exit_code == 2 and "the run there ended: summary.json says status 'ok'" in res.output
    res = CliRunner().invoke(main, ["run", "--resume", str(tmp_path), "--velocity", "3"])
    assert res.exit_code == 2 and "drop --velocity" in res.output and len(res.output.strip().splitlines()) == 1
    (tmp_path / CHECKPOINT).write_bytes(b"not a checkpoint")
    res = CliRunner().invoke(main, ["run", "--resume", str(tmp_path)])
    assert res.exit_code == 2 and "cannot be read" in res.output and len(res.output.strip().splitlines()) == 1


def test_a_fresh_run_replaces_an_old_checkpoint(tmp_path):
    sc = load_scenario()
    run(
        sc,
        t_end=1.0,
        out=tmp_path,
        snapshot=False,
        checkpoint_every=0.2,
        progress=lambda d, t: (_ for _ in ()).throw(KeyboardInterrupt) if d > 0.5 * t else None,
    )
    assert (tmp_path / CHECKPOINT).exists()
    run(sc, t_end=0.05, out=tmp_path, snapshot=False)  # not the interrupted run: its checkpoint is gone
    assert not (tmp_path / CHECKPOINT).exists()


def test_sweep_resumes_inside_a_point_after_sigkill(tmp_path):
    args = [
        "sweep",
        "--fluid",
        "liquid",
        "--velocities",
        "60",
        "--t-end",
        "1",
        "--engine",
        "spring-dashpot",
        "--workers",
        "1",
        "--checkpoint-every",
        "0.2",
    ]
    ref = tmp_path / "ref"
    res = CliRunner().invoke(main, [*args, "--out", str(ref)])
    assert res.exit_code == 0, res.output
    cut = tmp_path / "cut"
    # The worker is killed at t = 0.7 s of its point, and with it the sweep (its process group).
    _killed(_start(tmp_path, [*args, "--out", str(cut)], ("time", 0.7)), tmp_path, "the sweep killed at t = 0.7 s")
    assert list(cut.glob("liquid/points/*/partial/checkpoint.npz")) and not list(cut.glob("liquid/points/*/point.json"))
    res = CliRunner().invoke(main, [*args, "--out", str(cut)])
    assert res.exit_code == 0, res.output
    [point] = cut.glob("liquid/points/*/")
    [same] = ref.glob("liquid/points/*/")
    assert json.loads((point / "summary.json").read_text())["resumed_from"]["t"] == pytest.approx(0.6, abs=1e-3)
    assert not (point / "partial").exists()
    assert (point / "timeseries.csv").read_bytes() == (same / "timeseries.csv").read_bytes()
    assert (point / "positions.npy").read_bytes() == (same / "positions.npy").read_bytes()


def test_an_engine_without_state_refuses_checkpoints_at_once(tmp_path):
    from pymunkbed import ScenarioError, engines
    from pymunkbed.engines.base import Engine
    from pymunkbed.engines.spring_dashpot import SpringDashpotEngine

    class Stateless(SpringDashpotEngine):
        section = "stateless"
        capabilities = SpringDashpotEngine.capabilities - {engines.CHECKPOINT}
        state, restore = Engine.state, Engine.restore

    engines.register("stateless", Stateless)
    try:
        with pytest.raises(ScenarioError, match="--checkpoint-every: engine 'stateless' cannot save its state"):
            run(load_scenario(), engine="stateless", t_end=0.05, out=tmp_path, checkpoint_every=0.01)
        assert not (tmp_path / "timeseries.csv").exists()
        assert run(load_scenario(), engine="stateless", t_end=0.05, out=tmp_path).ok  # runs without them
    finally:
        engines.unregister("stateless")
