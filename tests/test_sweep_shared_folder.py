"""Sweeps that share a folder cooperate: each point is claimed once, computed once,
and read by the others; a claim whose owner is gone is taken over."""

from __future__ import annotations

import csv
import json
import os
import re
import socket
import subprocess
import sys

from pymunkbed import results
from pymunkbed.sweep import claims

SWEEP = ["sweep", "--fluid", "liquid", "--velocities", "40,50,60,70", "--t-end", "0.3", "--workers", "1"]


def _sweep(out, **kw):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.Popen(
        [sys.executable, "-m", "pymunkbed", *SWEEP, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        **kw,
    )


def _rows(path):
    with open(path) as f:
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in csv.DictReader(f)]


def test_two_sweeps_into_one_folder_compute_each_point_once(tmp_path):
    shared, alone = tmp_path / "shared", tmp_path / "alone"
    a, b = _sweep(shared), _sweep(shared)
    out_a, out_b = a.communicate(timeout=300)[0], b.communicate(timeout=300)[0]
    assert a.returncode == 0, out_a[-2000:]
    assert b.returncode == 0, out_b[-2000:]
    runs = [re.search(r"liquid: 4 points \((\d+) run, (\d+) reused\)", out) for out in (out_a, out_b)]
    assert all(runs), out_a[-1000:] + out_b[-1000:]
    assert sum(int(m.group(1)) for m in runs) == 4  # each point computed by one of the two
    assert all(int(m.group(1)) + int(m.group(2)) == 4 for m in runs)  # and read by both
    c = _sweep(alone)
    assert c.communicate(timeout=300)[0] and c.returncode == 0
    assert _rows(shared / "liquid" / "sweep.csv") == _rows(alone / "liquid" / "sweep.csv")
    points = list((shared / "liquid" / "points").iterdir())
    assert len(points) == 4 and not any((p / claims.CLAIM).exists() for p in points)
    assert not [p for p in shared.rglob("*") if results.is_temporary(p.name)]


def test_a_claim_of_a_live_sweep_holds_and_a_dead_ones_is_taken_over(tmp_path):
    point = tmp_path / "v60_abc"
    assert claims.take(point)
    assert claims.take(point)  # this process's own: a sweep of it that stopped left it
    # Another live process's claim holds.
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (point / claims.CLAIM).write_text(json.dumps({"host": socket.gethostname(), "pid": sleeper.pid}))
        assert not claims.take(point)
    finally:
        sleeper.kill()
        sleeper.wait()
    # Its owner gone, the claim is this process's to take.
    assert claims.take(point)
    assert json.loads((point / claims.CLAIM).read_text())["pid"] == os.getpid()
    claims.release(point)
    assert not (point / claims.CLAIM).exists()


def test_another_hosts_claim_is_stale_once_it_stops_being_refreshed(tmp_path):
    point = tmp_path / "v60_abc"
    point.mkdir()
    path = point / claims.CLAIM
    path.write_text(json.dumps({"host": "elsewhere.invalid", "pid": 1}))
    assert not claims.take(point)  # fresh: its owner may be running it
    old = path.stat().st_mtime - claims.STALE_S - 1
    os.utime(path, (old, old))
    assert claims.take(point)
