"""`pymunkbed sweep --scheduler`: the same points on a Dask cluster give the same
result files, and resume the same way, as a local sweep. The `test` extra brings
Dask, so these always run with the README's test line."""

import csv
import json

import distributed
import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed.cli import main

ARGS = ("--fluid", "liquid", "--velocities", "50,60", "--t-end", 2)
SAME = (
    "fluid_velocity",
    "mean_height",
    "max_height",
    "pressure_drop",
    "status",
    "n_in_box",
    "max_overlap",
    "digest",
    "substeps",
    "key",
    "folder",
)


def invoke(*args):
    return CliRunner().invoke(main, ["sweep", *map(str, args)])


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None, worker_dashboard_address=None
    ) as c:
        yield c


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    res = invoke(*ARGS, "--workers", 2, "--out", out)
    assert res.exit_code == 0, res.output
    return out


def points(out):
    return {p.parent.name: p for p in (out / "liquid" / "points").glob("*/point.json")}


def test_cluster_results_equal_local(cluster, local, tmp_path):
    res = invoke(*ARGS, "--scheduler", cluster.scheduler_address, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    assert "(2 run, 0 reused)" in res.output
    assert "liquid: u_mf = 60 m/s, bracket [50, 60]" in res.output

    here, there = points(tmp_path), points(local)
    assert sorted(here) == sorted(there) and len(here) == 2  # same folders: same keys
    for name in here:
        a, b = json.loads(here[name].read_text()), json.loads(there[name].read_text())
        assert {k: a[k] for k in SAME} == {k: b[k] for k in SAME}
        folder_a, folder_b = here[name].parent, there[name].parent
        assert np.array_equal(np.load(folder_a / "positions.npy"), np.load(folder_b / "positions.npy"))
        assert (folder_a / "timeseries.csv").read_bytes() == (folder_b / "timeseries.csv").read_bytes()
        assert (folder_a / "summary.json").exists()

    def rows(out):
        return [
            {k: v for k, v in r.items() if k != "wall_time_s"}
            for r in csv.DictReader((out / "liquid" / "sweep.csv").open())
        ]

    assert rows(tmp_path) == rows(local)
    ra, rb = (json.loads((o / "liquid" / "sweep.json").read_text()) for o in (tmp_path, local))
    for key in ("u_mf", "u_mf_bracket", "u_mf_pressure", "pressure_plateau_measured", "monotonic", "complete"):
        assert ra[key] == rb[key], key
    for name in ("bed_height.png", "snapshots.png", "pressure_drop.png"):
        assert (tmp_path / "liquid" / name).read_bytes()[:4] == b"\x89PNG"


def test_cluster_resumes_like_local(cluster, local, tmp_path):
    res = invoke(*ARGS, "--scheduler", cluster.scheduler_address, "--out", tmp_path)
    assert "(2 run, 0 reused)" in res.output, res.output
    marks = points(tmp_path)
    stamps = {n: p.stat().st_mtime_ns for n, p in marks.items()}

    # A second cluster run reuses every finished point and rewrites none.
    res = invoke(*ARGS, "--scheduler", cluster.scheduler_address, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    assert "(0 run, 2 reused)" in res.output
    assert {n: p.stat().st_mtime_ns for n, p in marks.items()} == stamps

    # An unfinished point (no point.json) runs again on the cluster.
    next(iter(marks.values())).unlink()
    res = invoke(*ARGS, "--scheduler", cluster.scheduler_address, "--out", tmp_path)
    assert "(1 run, 1 reused)" in res.output, res.output

    # Local and cluster points are interchangeable.
    res = invoke(*ARGS, "--scheduler", cluster.scheduler_address, "--out", local)
    assert "(0 run, 2 reused)" in res.output, res.output


def test_cluster_refine_equals_local(cluster, tmp_path):
    args = ("--fluid", "liquid", "--velocities", "50,60", "--t-end", 1, "--refine", "--workers", 2)
    res = invoke(*args, "--scheduler", cluster.scheduler_address, "--out", tmp_path / "cluster")
    assert res.exit_code == 0, res.output
    res = invoke(*args, "--out", tmp_path / "local")
    assert res.exit_code == 0, res.output
    a, b = (json.loads((tmp_path / o / "liquid" / "sweep.json").read_text()) for o in ("cluster", "local"))
    assert a["refined"] and a["u_mf_bracket"] == b["u_mf_bracket"]
    assert [p["fluid_velocity"] for p in a["points"]] == [p["fluid_velocity"] for p in b["points"]]


def test_python_api_takes_a_client(cluster, local, tmp_path):
    from pymunkbed import load_scenario
    from pymunkbed.sweep import sweep

    with distributed.Client(cluster.scheduler_address) as client:
        res = sweep(load_scenario(), ["liquid"], [50, 60], t_end=2, scheduler=client, out=local, figures=False)
        assert res["liquid"].reused == 2
        assert client.status == "running"  # a Client passed in is left open


def test_unreachable_scheduler_is_one_line_exit_2(tmp_path):
    res = invoke(*ARGS, "--scheduler", "notanaddress", "--out", tmp_path)
    assert res.exit_code == 2, res.output
    assert res.output.strip().startswith("Error: --scheduler notanaddress: cannot connect")
    assert len(res.output.strip().splitlines()) == 1


# The worker the nanny restarts serves its own status page, and says so when the port is taken.
@pytest.mark.filterwarnings("ignore:Port .* is already in use:UserWarning")
def test_a_worker_killed_mid_point_reruns_it_and_the_results_are_the_local_sweeps(tmp_path):
    """A Dask worker killed (SIGKILL) while it runs a point: the point runs again on a
    worker (the cluster's nanny restarts the dead one) and the sweep ends as a local
    sweep of the same points does. Its own cluster: the kill must not reach the others'."""
    import os
    import signal
    import threading
    import time

    args = ("--fluid", "liquid", "--velocities", "50,60", "--t-end", 10)  # about 1 s a point
    with distributed.LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None, worker_dashboard_address=None
    ) as c:
        with distributed.Client(c) as client:
            pids = list(client.run(os.getpid).values())
        killed = []

        def kill_when_busy():
            time.sleep(1.0)  # both points started (about 0.6 s in), neither finished
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

        killer = threading.Thread(target=kill_when_busy)
        killer.start()
        res = invoke(*args, "--scheduler", c.scheduler_address, "--out", tmp_path / "cluster")
        killer.join()
    assert killed and res.exit_code == 0, res.output
    assert "(2 run, 0 reused)" in res.output
    ref = invoke(*args, "--workers", 2, "--out", tmp_path / "local")
    assert ref.exit_code == 0, ref.output
    here, there = points(tmp_path / "cluster"), points(tmp_path / "local")
    assert sorted(here) == sorted(there)
    for name in here:
        a, b = json.loads(here[name].read_text()), json.loads(there[name].read_text())
        assert {k: a[k] for k in SAME} == {k: b[k] for k in SAME}
        assert (here[name].parent / "timeseries.csv").read_bytes() == (
            there[name].parent / "timeseries.csv"
        ).read_bytes()
