"""Checkpoints (issue 13): engine state and restore, `--checkpoint-every`, `run --resume`
after Ctrl-C and after SIGKILL at a random step, and a sweep resumed inside a point.

spring-dashpot resumes bit for bit. pymunk resumes from its pickled Chipmunk space
(cached contact impulses included) but rebuilds the spatial index, so its pairs are
solved in another order: a resumed run ends within rounding of an uninterrupted one
at first, the difference growing as the bed's chaos amplifies it.
"""

import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario, run
from pymunkbed.checkpoint import CHECKPOINT, interval
from pymunkbed.cli import main
from pymunkbed.runner import prepare, resume

SEED = int(os.environ.get("PYMUNKBED_KILL_SEED", random.SystemRandom().randrange(10**6)))
try:
    import h5py  # the trajectory, resumed too, where pymunkbed[io] is installed
except ImportError:
    h5py = None


def numbers(summary: dict) -> dict:
    """A summary without what differs between a resumed run and an uninterrupted one."""
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "resumed_from")}


@pytest.mark.parametrize("engine, options", [("spring-dashpot", {}), ("spring-dashpot", {"integrator": "velocity-verlet"}),
                                             ("pymunk", {})])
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


def _start(tmp_path, args, **kw):
    """``python -m pymunkbed ARGS`` from ``tmp_path`` (not the source tree, whose
    pymunkbed/ would shadow the installed package), its stderr kept in a file."""
    err = open(tmp_path / "stderr.txt", "wb")
    return subprocess.Popen([sys.executable, "-m", "pymunkbed", *args], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=err, **kw)


def _wait_for(paths, proc, tmp_path, timeout=120.0):
    """Until ``paths()`` finds a file, while ``proc`` runs."""
    t0 = time.monotonic()
    while not paths():
        if proc.poll() is not None:
            pytest.fail(f"the run ended ({proc.returncode}) before its checkpoint: "
                        + (tmp_path / "stderr.txt").read_text()[-2000:])
        assert time.monotonic() - t0 < timeout, f"no checkpoint after {timeout} s"
        time.sleep(0.02)


@pytest.mark.parametrize("engine", ["spring-dashpot", "pymunk"])
def test_sigkill_at_a_random_step_then_resume(tmp_path, engine):
    rng = random.Random(SEED)
    t_end = {"spring-dashpot": "6", "pymunk": "20"}[engine]
    dump = ["--dump", "0.05"] if h5py else []
    args = ["run", "--engine", engine, "--t-end", t_end, *dump]
    ref = tmp_path / "ref"
    whole = run(load_scenario(), engine=engine, t_end=float(t_end), out=ref, dump=0.05 if h5py else None)
    cut = tmp_path / "cut"
    proc = _start(tmp_path, [*args, "--checkpoint-every", "0.5", "--out", str(cut)])
    try:
        _wait_for((cut / CHECKPOINT).exists, proc, tmp_path)
        time.sleep(rng.uniform(0.0, 0.6))
        proc.send_signal(signal.SIGKILL)  # the run only: its trajectory writer sees it die
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, f"seed {SEED}: the run finished before the kill"
    again = resume(cut)
    assert "resumed_from" in again.summary
    done, want = (json.loads((d / "summary.json").read_text()) for d in (cut, ref))
    if engine == "spring-dashpot":
        assert numbers(done) == numbers(want), f"seed {SEED}"
        np.testing.assert_array_equal(again.positions, whole.positions)
        # The final positions: the trajectory's last frame, and snapshot.png's bed.
        for name in ("timeseries.csv", "trajectory.extxyz") if h5py else ("timeseries.csv",):
            assert (cut / name).read_bytes() == (ref / name).read_bytes(), f"seed {SEED}: {name}"
    else:
        assert done["status"] == "ok" and done["steps"] == want["steps"]
        assert abs(done["mean_height"] - want["mean_height"]) < 1e-3 * want["mean_height"], f"seed {SEED}"
    if h5py:
        with h5py.File(cut / "trajectory.h5") as a, h5py.File(ref / "trajectory.h5") as b:
            assert len(a["particles/position"]) == len(b["particles/position"])
            last = str(len(a["particles/position"]) - 1)
            if engine == "spring-dashpot":
                np.testing.assert_array_equal(a[f"particles/position/{last}"][()], b[f"particles/position/{last}"][()])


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
    run(sc, t_end=1.0, out=tmp_path, snapshot=False, checkpoint_every=0.2,
        progress=lambda d, t: (_ for _ in ()).throw(KeyboardInterrupt) if d > 0.5 * t else None)
    assert (tmp_path / CHECKPOINT).exists()
    run(sc, t_end=0.05, out=tmp_path, snapshot=False)  # not the interrupted run: its checkpoint is gone
    assert not (tmp_path / CHECKPOINT).exists()


def test_sweep_resumes_inside_a_point_after_sigkill(tmp_path):
    args = ["sweep", "--fluid", "liquid", "--velocities", "60", "--t-end", "6", "--engine", "spring-dashpot",
            "--workers", "1"]
    ref = tmp_path / "ref"
    res = CliRunner().invoke(main, [*args, "--out", str(ref)])
    assert res.exit_code == 0, res.output
    cut = tmp_path / "cut"
    proc = _start(tmp_path, [*args, "--checkpoint-every", "0.5", "--out", str(cut)], start_new_session=True)
    try:
        _wait_for(lambda: list(cut.glob("liquid/points/*/partial/checkpoint.npz")), proc, tmp_path)
        time.sleep(random.Random(SEED).uniform(0.0, 0.5))
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep, its worker and all
    finally:
        proc.wait()
    assert not list(cut.glob("liquid/points/*/point.json")), f"seed {SEED}: the point finished before the kill"
    res = CliRunner().invoke(main, [*args, "--checkpoint-every", "0.5", "--out", str(cut)])
    assert res.exit_code == 0, res.output
    [point] = cut.glob("liquid/points/*/")
    [same] = ref.glob("liquid/points/*/")
    assert "resumed_from" in json.loads((point / "summary.json").read_text())
    assert not (point / "partial").exists()
    assert (point / "timeseries.csv").read_bytes() == (same / "timeseries.csv").read_bytes()
    assert (point / "positions.npy").read_bytes() == (same / "positions.npy").read_bytes()


def test_an_engine_without_state_refuses_checkpoints_at_once(tmp_path):
    from pymunkbed import ScenarioError, engines
    from pymunkbed.engines.base import Engine
    from pymunkbed.engines.spring_dashpot import SpringDashpotEngine

    class Stateless(SpringDashpotEngine):
        section = "stateless"
        state, restore = Engine.state, Engine.restore

    engines.register("stateless", Stateless)
    try:
        with pytest.raises(ScenarioError, match="--checkpoint-every: engine 'stateless' cannot save its state"):
            run(load_scenario(), engine="stateless", t_end=0.05, out=tmp_path, checkpoint_every=0.01)
        assert not (tmp_path / "timeseries.csv").exists()
        assert run(load_scenario(), engine="stateless", t_end=0.05, out=tmp_path).ok  # runs without them
    finally:
        engines.unregister("stateless")
