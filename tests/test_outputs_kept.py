"""A run or sweep into a folder that holds another's results is refused (one line,
exit 2) unless --overwrite; the same sweep run again reuses its points; a sweep's
--dump trajectories are named in its "wrote" line."""

import json

from click.testing import CliRunner

from pymunkbed.cli import main
from pymunkbed.outputs import other_sweep

SMALL = ["--set", "particles.count=4", "--t-end", "0.05"]


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_a_second_run_into_the_folder_is_refused_and_overwrite_replaces(tmp_path):
    out = tmp_path / "run"
    assert invoke("run", *SMALL, "--out", out).exit_code == 0
    first = (out / "summary.json").read_text()
    res = invoke("run", *SMALL, "--velocity", 10, "--out", out)
    assert res.exit_code == 2
    line = res.output.strip()
    assert "\n" not in line and "Traceback" not in res.output
    assert str(out) in line and "--overwrite" in line and "summary.json" in line
    assert (out / "summary.json").read_text() == first  # the earlier run's results untouched
    res = invoke("run", *SMALL, "--velocity", 10, "--out", out, "--overwrite")
    assert res.exit_code == 0, res.output
    assert json.loads((out / "summary.json").read_text())["fluid_velocity"] == 10.0


def test_an_interrupted_run_with_a_checkpoint_is_pointed_at_resume(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"status": "interrupted"}')
    (out / "checkpoint.npz").write_bytes(b"")
    res = invoke("run", *SMALL, "--out", out)
    assert res.exit_code == 2
    assert f"pymunkbed run --resume {out}" in res.output


def sweep(out, velocities, *more):
    return invoke("sweep", *SMALL, "--fluid", "liquid", "--workers", 1, "--velocities", velocities, "--out", out, *more)


def test_another_sweep_is_refused_the_same_resumes_and_overwrite_replaces(tmp_path):
    res = sweep(tmp_path, "0,60", "--dump", 0.025)
    assert res.exit_code == 0, res.output
    folder = tmp_path / "liquid"
    report = (folder / "sweep.json").read_text()
    # --dump: the "wrote" line names each point's trajectory, in its hashed folder.
    names = {p.relative_to(folder).as_posix() for p in folder.glob("points/*/trajectory.*")}
    assert len(names) == 6
    wrote = [line for line in res.output.splitlines() if line.startswith("wrote") and "trajectory" in line][0]
    assert all(n in wrote for n in names)

    res = sweep(tmp_path, "0,30", "--dump", 0.025)
    assert res.exit_code == 2
    assert "another sweep" in res.output and "velocities [0, 60] there, [0, 30] here" in res.output
    assert "--overwrite" in res.output and "Traceback" not in res.output
    assert (folder / "sweep.json").read_text() == report

    res = sweep(tmp_path, "0,60", "--dump", 0.025)  # the same sweep: its points are reused
    assert res.exit_code == 0, res.output
    assert json.loads((folder / "sweep.json").read_text())["points"] == json.loads(report)["points"]

    (folder / "old_figure.png").write_bytes(b"")  # a figure only the other sweep drew
    res = sweep(tmp_path, "0,30", "--dump", 0.025, "--overwrite")
    assert res.exit_code == 0, res.output
    rep = json.loads((folder / "sweep.json").read_text())
    assert rep["settings"]["velocities"] == [0.0, 30.0]
    assert not (folder / "old_figure.png").exists()
    assert len(list(folder.glob("points/v60_*/point.json"))) == 1  # finished points are kept


def test_a_stopped_sweep_is_the_same_sweep_when_it_listed_fewer_points(tmp_path):
    settings = {"digest": "d", "velocities": [0.0, 10.0, 20.0]}
    (tmp_path / "sweep.json").write_text(
        json.dumps({"complete": False, "settings": {"digest": "d", "velocities": [10.0]}})
    )
    assert other_sweep(tmp_path, settings) is None
    (tmp_path / "sweep.json").write_text(
        json.dumps({"complete": True, "settings": {"digest": "d", "velocities": [10.0]}})
    )
    assert "velocities" in other_sweep(tmp_path, settings)
