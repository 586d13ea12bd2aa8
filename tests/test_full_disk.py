"""A disk that fills during a run: a one-line error naming the file, exit status 1
(a failure, not bad input), summary.json saying "failed", what was written kept,
and ``--resume`` going on from the last checkpoint to the files of a run that
never stopped. The disk fills here by a per-file size limit (RLIMIT_FSIZE, whose
signal is ignored so that a write past it fails with EFBIG, as ENOSPC would)."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys

import pytest
from click.testing import CliRunner

from pymunkbed.cli import main

pytestmark = pytest.mark.skipif(not hasattr(resource, "RLIMIT_FSIZE"), reason="no file-size limit here")

RUN = ["run", "paper", "--engine", "spring-dashpot", "--t-end", "1"]


def _pymunkbed(args, limit=None):
    def room():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run(
        [sys.executable, "-m", "pymunkbed", *args],
        capture_output=True,
        text=True,
        env=env,
        preexec_fn=room if limit else None,
        timeout=300,
    )


def test_a_full_disk_names_the_file_and_the_run_resumes_to_the_same_files(tmp_path):
    args = [*RUN, "--dump", "0.05", "--checkpoint-every", "0.5"]
    p = _pymunkbed([*args, "--out", str(tmp_path / "full")], limit=100_000)  # full after the checkpoint at 0.5 s
    assert p.returncode == 1, p.stderr
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("Error")]
    assert errors == [f"Error: {tmp_path / 'full' / 'trajectory.extxyz'}: cannot write (File too large)"]
    assert "Traceback" not in p.stderr
    summary = json.loads((tmp_path / "full" / "summary.json").read_text())
    assert summary["status"] == "failed" and "trajectory.extxyz: cannot write" in summary["reason"]
    assert summary["t_reached"] >= 0.5  # the writer process reports its error at the next sync
    assert (tmp_path / "full" / "checkpoint.npz").exists()

    # In this process (no limit here): a resume, and the run that never stopped.
    assert CliRunner().invoke(main, ["run", "--resume", str(tmp_path / "full")]).exit_code == 0
    assert CliRunner().invoke(main, [*args, "--out", str(tmp_path / "whole")]).exit_code == 0
    for name in ("timeseries.csv", "trajectory.extxyz"):
        assert (tmp_path / "full" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name
    assert json.loads((tmp_path / "full" / "summary.json").read_text())["status"] == "ok"


def test_a_full_disk_in_the_timeseries_keeps_its_rows(tmp_path):
    p = _pymunkbed([*RUN, "--set", "run.sample_interval=0.001", "--out", str(tmp_path)], limit=20_000)
    assert p.returncode == 1, p.stderr
    assert p.stderr.splitlines()[-1] == f"Error: {tmp_path / 'timeseries.csv'}: cannot write (File too large)"
    rows = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert len(rows) > 10 and rows[0].startswith("t,")
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"


def test_a_full_disk_at_the_snapshot_names_it_and_keeps_the_rest(tmp_path):
    p = _pymunkbed([*RUN, "--set", "run.sample_interval=0.05", "--out", str(tmp_path)], limit=12_000)  # PNG: 30 kB
    assert p.returncode == 1, p.stderr
    assert p.stderr.splitlines()[-1] == f"Error: {tmp_path / 'snapshot.png'}: cannot write (File too large)"
    assert not list(tmp_path.glob("*.tmp*"))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["t_reached"] == pytest.approx(1.0)
