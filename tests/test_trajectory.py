"""Trajectories: `--dump EVERY` writes trajectory.extxyz and trajectory.xdmf
with trajectory.h5, read back with the field's readers (ASE, meshio), whose last
frame is the run's own final state; without h5py, --dump fails at once in one line."""

import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario, run, trajectory
from pymunkbed.cli import main


def readers():
    return pytest.importorskip("ase.io"), pytest.importorskip("meshio"), pytest.importorskip("h5py")


@pytest.mark.parametrize("engine, background", [("pymunk", True), ("spring-dashpot", True), ("pymunk", False)])
def test_dump_reads_back_with_ase_and_meshio_last_frame_is_final_state(tmp_path, monkeypatch, engine, background):
    ase_io, meshio, _ = readers()
    if not background:  # the writer in the run's own process, as where no process can start
        monkeypatch.setattr(trajectory._Remote, "start", classmethod(lambda cls, scene, folder: None))
    monkeypatch.setattr(trajectory, "BATCH", 3)  # several batches and HDF5 writes in a short run
    monkeypatch.setattr(trajectory, "H5_FRAMES", 4)
    res = run(load_scenario(), "liquid", 60.0, t_end=0.3, engine=engine, out=tmp_path, dump=0.02, snapshot=False)
    assert res.ok
    frames = ase_io.read(tmp_path / "trajectory.extxyz", index=":")
    assert len(frames) == 16  # t = 0, 0.02, …, 0.3
    last = frames[-1]
    assert last.info["Time"] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(last.positions[:, :2], res.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(last.arrays["velo"][:, :2], res.velocities, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(last.arrays["radius"], res.scene.radius)
    assert (last.positions[:, 2] == 0).all() and set(last.get_chemical_symbols()) == {"X"}
    np.testing.assert_allclose(np.diag(last.cell), [0.15, 0.4, 0.15])
    np.testing.assert_allclose(frames[0].positions[:, :2], res.scene.positions, rtol=0, atol=1e-12)

    with meshio.xdmf.TimeSeriesReader(tmp_path / "trajectory.xdmf") as r:
        points, cells = r.read_points_cells()
        assert r.num_steps == 16 and cells[0].type == "vertex" and len(cells[0].data) == 90
        t, data, _ = r.read_data(r.num_steps - 1)
        times = [r.read_data(k)[0] for k in range(r.num_steps)]
    assert t == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(times, [f.info["Time"] for f in frames], rtol=0, atol=1e-15)
    np.testing.assert_allclose(data["position"][:, :2], res.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["velocity"][:, :2], res.velocities, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(data["radius"], res.scene.radius)


def test_bed_drag_grid_fields_share_the_particles_time_axis(tmp_path):
    _, meshio, h5py = readers()
    res = run(
        load_scenario("experiment"), "gas", 0.05, t_end=0.02, out=tmp_path, dump=0.005, snapshot=False, substeps="auto"
    )
    root = ET.parse(tmp_path / "trajectory.xdmf").getroot()
    collections = {g.get("Name"): g for g in root.find("Domain")}
    assert list(collections) == ["fluid", "particles"]
    t_fluid = [float(g.find("Time").get("Value")) for g in collections["fluid"]]
    t_particles = [float(g.find("Time").get("Value")) for g in collections["particles"]]
    assert t_fluid == t_particles and len(t_fluid) == 5
    with h5py.File(tmp_path / "trajectory.h5") as f:
        eps = f["fluid/voidage/4"][()]
        u = f["fluid/fluid_velocity/4"][()]
    assert eps.shape[0] == 1 and u.shape == eps.shape + (3,)
    assert 0.26 <= eps.min() and eps.max() <= 1.0 and eps.min() < 0.6  # a packed bed at the floor, empty above
    np.testing.assert_allclose(u[..., 1], 0.05 / eps)  # the interstitial velocity U/ε
    with meshio.xdmf.TimeSeriesReader(tmp_path / "trajectory.xdmf") as r:  # the particles still read
        r.read_points_cells()
        np.testing.assert_allclose(r.read_data(r.num_steps - 1)[1]["position"][:, :2], res.positions, atol=1e-12)


def test_without_h5py_dump_fails_at_once_in_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "h5py", None)  # as if pymunkbed[io] were not installed
    for cmd in (["run"], ["sweep", "--velocities", "10"]):
        res = CliRunner().invoke(main, [*cmd, "--dump", "0.01", "--out", str(tmp_path / cmd[0])])
        assert res.exit_code == 2, res.output
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in res.output
        assert "--dump" in lines[0] and "h5py" in lines[0] and "pip install 'pymunkbed[io]'" in lines[0]
        assert not (tmp_path / cmd[0] / "timeseries.csv").exists()  # nothing ran


def test_dump_adds_no_change_to_the_run_results(tmp_path):
    pytest.importorskip("h5py")
    sc = load_scenario()
    a = run(sc, t_end=0.5, out=tmp_path / "a", snapshot=False)
    b = run(sc, t_end=0.5, out=tmp_path / "b", snapshot=False, dump=0.01)
    assert (tmp_path / "a" / "timeseries.csv").read_bytes() == (tmp_path / "b" / "timeseries.csv").read_bytes()
    np.testing.assert_array_equal(a.positions, b.positions)


def test_cli_dump_writes_the_three_files(tmp_path):
    pytest.importorskip("h5py")
    res = CliRunner().invoke(main, ["run", "--t-end", "0.1", "--dump", "0.05", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "trajectory.extxyz, trajectory.xdmf, trajectory.h5" in res.output
    assert (tmp_path / "trajectory.extxyz").read_text().count("Lattice=") == 3


def test_large_frames_go_to_the_writer_alone_and_the_files_are_the_same(tmp_path, monkeypatch):
    """A batch is cut where its frames would hold more than BATCH_BYTES (a million-disc
    frame is 32 MB; 64 of them buffered took gigabytes), and the writer's HDF5 flush at
    H5_BYTES: the files come out the same as with the whole batches."""
    sc = load_scenario(overrides=["particles.count=20", "run.sample_interval=0.01"])
    whole = tmp_path / "whole"
    run(sc, t_end=0.2, dump=0.01, out=whole)
    sent = []
    send = trajectory.Dump._send

    def counted(self):
        if self._times:
            sent.append(len(self._times))
        return send(self)

    monkeypatch.setattr(trajectory.Dump, "_send", counted)
    monkeypatch.setattr(trajectory, "BATCH_BYTES", 1)  # every frame over the limit
    monkeypatch.setattr(trajectory, "H5_BYTES", 1)
    alone = tmp_path / "alone"
    run(sc, t_end=0.2, dump=0.01, out=alone)
    assert sent and set(sent) == {1} and len(sent) == 21  # t = 0, 0.01, …, 0.2: one a send
    assert (alone / trajectory.EXTXYZ).read_bytes() == (whole / trajectory.EXTXYZ).read_bytes()
    import h5py

    with h5py.File(whole / trajectory.HDF5) as a, h5py.File(alone / trajectory.HDF5) as b:
        assert len(a["particles/position"]) == len(b["particles/position"]) == 21
        for k in a["particles/position"]:
            np.testing.assert_array_equal(a["particles/position"][k][()], b["particles/position"][k][()])
