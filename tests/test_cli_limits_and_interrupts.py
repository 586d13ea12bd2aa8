"""The CLI at its limits: bad input and runs too large refused in one line, Ctrl-C
at every stage, progress a log can see, and the cost stated before a run."""

import importlib.abc
import json
import sys
import warnings

import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario
from pymunkbed.cli import main
from pymunkbed.cli import options as cli_options

PAPER = load_scenario().source


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line_error(res, *words):
    """Exit 2, one line, no traceback, and every word in it."""
    lines = res.output.strip().splitlines()
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and lines[-1].startswith("Error: "), res.output
    assert len([line for line in lines if not line.startswith("Warning: ")]) == 1, res.output
    for w in words:
        assert w in lines[-1], (w, lines[-1])
    return lines[-1]


def scenario_with(tmp_path, old, new):
    text = open(PAPER).read()
    assert old in text
    path = tmp_path / "s.toml"
    path.write_text(text.replace(old, new))
    return path


# --- tracebacks instead of one-line errors ---------------------------------------------


@pytest.mark.parametrize("cmd", ["run", "check"])
@pytest.mark.parametrize("key", ["particles.diameter=1e-300", "particles.density=1e-320"])
def test_a_mass_that_underflows_is_one_line(tmp_path, cmd, key):
    one_line_error(cli(cmd, "--set", key, *(["--out", tmp_path] if cmd == "run" else [])), "[particles]")


@pytest.mark.parametrize("n", [2**31, 2**40])
def test_iterations_past_32_bits_are_one_line(tmp_path, n):
    one_line_error(
        cli("run", "--set", f"pymunk.iterations={n}", "--out", tmp_path), "[pymunk] iterations", "at most 10000"
    )


def test_toml_nested_500_deep_is_one_line(tmp_path):
    deep = "[" * 500 + "]" * 500
    path = tmp_path / "deep.toml"
    path.write_text(f"[box]\nheight = {deep}\n")
    one_line_error(cli("check", path), "nested too deeply")
    one_line_error(cli("check", "--set", f"box.height={deep}"), "nested too deeply")


def test_ctrl_c_while_the_libraries_load_is_one_line(monkeypatch, capsys):
    import pymunkbed.__main__ as entry

    class Interrupted(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "pymunkbed.cli":
                raise KeyboardInterrupt

    monkeypatch.delitem(sys.modules, "pymunkbed.cli")
    monkeypatch.setattr(sys, "meta_path", [Interrupted(), *sys.meta_path])
    with pytest.raises(SystemExit) as exit_:
        entry.main()
    assert exit_.value.code == 130
    assert capsys.readouterr().err == "Interrupted.\n"


def test_ctrl_c_while_stepping_exits_130_and_says_so(tmp_path, ctrl_c_halfway):
    res = cli("run", "--t-end", "0.5", "--out", tmp_path)
    assert res.exit_code == 130 and "INTERRUPTED: interrupted at step" in res.output
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "interrupted" and "snapshot.png not drawn" in s["reason"]
    assert not (tmp_path / "snapshot.png").exists()


# --- hangs that check called safe -------------------------------------------------------


@pytest.mark.parametrize(
    "args, key",
    [
        (["--set", "run.dt=1e-300"], "[run] dt"),
        (["--dt", "1e-300"], "--dt"),
        (["--engine", "spring-dashpot", "--set", "contact.stiffness=1e12"], "[spring_dashpot] steps_per_contact"),
        (
            ["--engine", "spring-dashpot", "--set", "spring_dashpot.steps_per_contact=1e9"],
            "[spring_dashpot] steps_per_contact",
        ),
        (["--engine", "spring-dashpot", "--set", "spring_dashpot.dt=1e-9"], "[spring_dashpot] dt"),
    ],
)
@pytest.mark.parametrize("cmd", ["check", "run"])
def test_runs_past_max_steps_are_refused_naming_dt_and_its_key(tmp_path, cmd, args, key):
    line = one_line_error(cli(cmd, *args, *(["--out", tmp_path] if cmd == "run" else [])), key, "--max-steps")
    assert "engine steps to t_end" in line


def test_a_billion_chipmunk_iterations_are_refused():
    one_line_error(cli("check", "--set", "pymunk.iterations=1000000000"), "[pymunk] iterations", "at most 10000")


def test_max_steps_can_be_lowered_and_raised(tmp_path):
    one_line_error(
        cli("run", "--max-steps", "1e3", "--out", tmp_path),
        "[run] dt: 0.001 s gives 1e+05 engine steps",
        "more than --max-steps 1e+03",
    )
    assert cli("run", "--t-end", "0.05", "--max-steps", "50", "--out", tmp_path).exit_code == 0
    one_line_error(cli("run", "--max-steps", "0", "--out", tmp_path), "--max-steps")


# --- invalid JSON ---------------------------------------------------------------------------


def test_an_infinite_contact_duration_is_null_and_says_why(tmp_path):
    path = scenario_with(tmp_path, "restitution = 0.9 ", "damping = 1e300 ")
    res = cli("run", path, "--t-end", "0.05", "--out", tmp_path / "o")
    assert res.exit_code == 0, res.output
    assert "Warning: " in res.output and "[contact] damping" in res.output and "over-damps" in res.output
    text = (tmp_path / "o" / "summary.json").read_text()
    s = json.loads(text, parse_constant=lambda c: pytest.fail(f"invalid JSON constant {c}"))
    assert s["contact_duration"] is None and s["steps_per_contact"] is None
    assert "over-damped" in s["nulls"]["contact_duration"]


# --- absurd values ----------------------------------------------------------------------------


def test_fifty_diameters_of_slop_are_refused():
    one_line_error(cli("check", "--set", "pymunk.slop=50"), "[pymunk] slop", "at most 1 d")


@pytest.mark.parametrize(
    "key, value",
    [
        ("box.thickness", "1e300"),
        ("gravity.acceleration", "1e-300"),
        ("fluids.liquid.density", "1e-300"),
        ("fluids.liquid.viscosity", "1e-300"),
    ],
)
def test_values_outside_their_physical_range_warn_naming_the_key(key, value):
    res = cli("check", "--set", f"{key}={value}")
    section, name = key.rsplit(".", 1)
    warning = [line for line in res.output.splitlines() if line.startswith("Warning: ")]
    assert len(warning) == 1 and f"[{section}] {name}: {float(value):g}" in warning[0]
    assert "outside its physical range" in warning[0]


def test_a_box_thinner_than_a_particle_is_refused():
    one_line_error(cli("check", "--set", "box.thickness=1e-300"), "[box] thickness", "thinner than a particle")


def test_the_bundled_scenarios_are_in_range():
    from pymunkbed.scenario import ScenarioWarning, bundled_scenarios

    with warnings.catch_warnings():
        warnings.simplefilter("error", ScenarioWarning)
        for path in bundled_scenarios().values():
            load_scenario(path)


# --- the wrong option named -------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, named",
    [
        (["--dt", "10", "--t-end", "5"], "--dt"),
        (["rise", "--dt", "10"], "--dt"),
        (["--dt", "200"], "--dt"),
        (
            ["--engine", "spring-dashpot", "--set", "spring_dashpot.steps_per_contact=1e-3", "--t-end", "1"],
            "[spring_dashpot] steps_per_contact",
        ),
        (["rise", "--engine", "spring-dashpot", "--set", "contact.stiffness=1e-6"], "[contact] stiffness"),
    ],
)
def test_the_option_at_fault_is_named(tmp_path, args, named):
    line = one_line_error(cli("run", *args, "--out", tmp_path))
    assert line.split(": ", 2)[2].startswith(named), line
    assert "--t-end:" not in line and "[run] dt:" not in line


def test_dt_past_t_end_names_dt_and_where_t_end_came_from(tmp_path):
    line = one_line_error(cli("run", "rise", "--dt", "0.5", "--t-end", "0.4", "--substeps", "auto", "--out", tmp_path))
    assert "--dt: dt (0.5 s) must be less than t_end (0.4 s, --t-end)" in line


# --- interruptions say what exists -------------------------------------------------------------


def test_ctrl_c_while_the_snapshot_is_drawn(tmp_path, monkeypatch):
    def drawing(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("pymunkbed.plotting.snapshot_figure", drawing)
    res = cli("run", "--t-end", "0.05", "--out", tmp_path)
    assert res.exit_code == 130
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "interrupted" and "snapshot.png, which was not written" in s["reason"]
    assert not list(tmp_path.glob("snapshot*"))


def test_a_sweep_stopped_while_drawing_says_which_figures_exist(tmp_path, monkeypatch):
    from pymunkbed.sweep import figures

    seen = {}
    real = figures.bed_height_figure

    def drawing(results, out):
        res = next(iter(results.values()))
        seen["during"] = json.loads((res.folder / "sweep.json").read_text())["figures"]
        real(res, res.folder / "bed_height.png")
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "write_figures", drawing)
    res = cli(
        "sweep", "--fluid", "liquid", "--velocities", "10", "--t-end", "0.05", "--workers", "1", "--out", tmp_path
    )
    assert res.exit_code == 130
    assert seen["during"] == {"status": "being drawn", "files": []}
    rep = json.loads((tmp_path / "liquid" / "sweep.json").read_text())
    assert rep["figures"]["status"].startswith("interrupted") and rep["figures"]["files"] == ["bed_height.png"]
    monkeypatch.undo()
    res = cli(
        "sweep", "--fluid", "liquid", "--velocities", "10", "--t-end", "0.05", "--workers", "1", "--out", tmp_path
    )
    assert json.loads((tmp_path / "liquid" / "sweep.json").read_text())["figures"] == {
        "status": "drawn",
        "files": ["bed_height.png", "snapshots.png", "pressure_drop.png"],
    }


# --- the smaller ones --------------------------------------------------------------------------


def test_out_empty_names_the_files_it_wrote(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = cli("run", "--t-end", "0.05", "--out", "")
    assert res.exit_code == 0, res.output
    assert "wrote summary.json, timeseries.csv, snapshot.png" in res.output and "/summary.json" not in res.output
    assert (tmp_path / "summary.json").exists()


def test_a_huge_velocity_range_says_its_size_in_three_digits():
    line = one_line_error(cli("sweep", "--velocities", "0:100:1e-300"), "1e+302 points")
    assert len(line) < 200
    one_line_error(cli("sweep", "--velocities", "0:100:1e-320"), "inf points")


def test_velocities_whose_squares_underflow_print_no_numpy_warnings(tmp_path):
    res = cli(
        "sweep",
        "--fluid",
        "liquid",
        "--velocities",
        "0:1e-300:1e-301",
        "--t-end",
        "0.02",
        "--workers",
        "1",
        "--out",
        tmp_path,
    )
    assert res.exit_code == 0, res.output
    assert "Warning" not in res.output and "divide" not in res.output


# --- progress that a log can see --------------------------------------------------------------


def test_progress_lines_when_not_on_a_terminal(tmp_path, monkeypatch):
    monkeypatch.setattr(cli_options, "PROGRESS_EVERY", 0.0)
    res = cli("run", "--fluid", "none", "--t-end", "0.5", "--out", tmp_path)
    assert res.exit_code == 0, res.output
    lines = [line for line in res.output.splitlines() if line.startswith("no fluid: ")]
    assert lines and "None" not in res.output
    assert "% (" in lines[-1] and "/500 steps), " in lines[-1] and " steps/s, " in lines[-1]
    assert lines[-1].endswith(", done") if "100% (" in lines[-1] else ", ETA " in lines[-1]


def test_progress_never_passes_100_percent_nor_shows_a_rate_of_zero(monkeypatch):
    """A first report that comes late (a large bed's first sample) has its rate from the
    start; a total that fell short is never shown past 100 %, nor a negative ETA."""
    clock = [100.0]
    monkeypatch.setattr(cli_options.time, "monotonic", lambda: clock[0])
    monkeypatch.setattr(cli_options, "PROGRESS_EVERY", 1.0)
    echoed = []
    monkeypatch.setattr(cli_options.click, "echo", lambda text, err=False: echoed.append(text))
    update = cli_options._progress_lines("bed", "steps")
    clock[0] = 110.0
    update(140, 140)  # the first report, at the end, 10 s after the start
    assert echoed[-1] == "bed: 100% (140/140 steps), 14 steps/s, done"
    clock[0] = 120.0
    update(1_153_600, 1_100_000)  # more steps than the estimate said
    assert echoed[-1].startswith("bed: 100% (1,100,000/1,100,000 steps), ") and echoed[-1].endswith(", done")


def test_sweep_progress_moves_within_a_point(tmp_path, monkeypatch):
    from pymunkbed.sweep import points, sweep

    monkeypatch.setattr(points, "PROGRESS_EVERY", 0.0)  # the workers fork after this
    seen = []
    sweep(
        load_scenario(),
        ["liquid"],
        [60.0],
        t_end=2.0,
        workers=1,
        out=tmp_path,
        figures=False,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert seen[-1] == (2000, 2000)
    assert any(0 < done < 2000 for done, _ in seen), seen


# --- the cost before running ------------------------------------------------------------------


def test_check_and_run_state_steps_and_estimated_wall_time(tmp_path):
    res = cli("check")
    assert res.exit_code == 0
    line = [line for line in res.output.splitlines() if " steps of dt" in line][0]
    assert line.startswith("100,000 steps of dt = 0.001 s ([run] dt) to t_end = 100 s: about ")
    assert "of wall time" in line and "timed steps" in line
    res = cli("run", "--t-end", "0.2", "--out", tmp_path)
    assert "200 steps of dt = 0.001 s ([run] dt) to t_end = 0.2 s: about " in res.output
