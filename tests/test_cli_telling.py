"""No wait without a word: the pour says what it does, bench states its cost, a
Ctrl-C says what was interrupted and how to go on, and under MPI only rank 0 speaks."""

import pytest
from click.testing import CliRunner

from pymunkbed import sweep as sweep_module
from pymunkbed.cli import main
from pymunkbed.cli import sweep as sweep_cli

POURED = ["--set", 'particles.packing="poured"', "--set", "particles.count=20"]


def invoke(*args, env=None):
    return CliRunner().invoke(main, [str(a) for a in args], env=env)


def test_a_pour_says_it_starts_and_ends_then_is_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    res = invoke("check", *POURED)
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert lines[0].startswith("pouring the bed: 20 particles") and str(tmp_path / "poured") in lines[0]
    assert any(ln.startswith("poured: settled at t = ") for ln in lines)
    again = invoke("check", *POURED)  # poured once: the cached bed says nothing
    assert "pouring" not in again.output


def test_a_pour_interrupted_says_so_and_how_to_go_on(tmp_path, monkeypatch):
    monkeypatch.setenv("PYMUNKBED_CACHE", str(tmp_path))
    from pymunkbed.simulation import Simulation

    real = Simulation.run

    def interrupted(self, steps):
        self.reason = "interrupted"
        return "interrupted"

    monkeypatch.setattr(Simulation, "run", interrupted)
    res = invoke("check", *POURED)
    monkeypatch.setattr(Simulation, "run", real)
    assert res.exit_code == 130
    assert res.output.strip().splitlines()[-1] == (
        "Interrupted while pouring the bed: nothing was kept, and the same command pours it again"
    )
    assert not list((tmp_path / "poured").glob("*.npy"))


def test_a_sweep_interrupted_says_the_same_command_resumes(tmp_path, monkeypatch):
    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_cli, "sweep", stopped)
    res = invoke("sweep", "--out", tmp_path)
    assert res.exit_code == 130
    last = res.output.strip().splitlines()[-1]
    assert last.startswith(f"Interrupted while sweeping: the finished points are in {tmp_path}")
    assert "the same command resumes" in last
    assert sweep_module.sweep is not stopped


def test_bench_states_its_cost_first(tmp_path):
    res = invoke("bench", "--engine", "pymunk", "--n", 90, "--bed", "resting", "--seconds", 0.05, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    assert res.output.splitlines()[0].startswith("bench: 1 measurement of 0.05 s each, so at least 0.05 s")


@pytest.mark.parametrize("variable", ["OMPI_COMM_WORLD_RANK", "PMI_RANK", "SLURM_PROCID"])
def test_only_rank_0_states_the_cost(tmp_path, variable):
    args = ["run", "--set", "particles.count=4", "--t-end", 0.05]
    quiet = invoke(*args, "--out", tmp_path / "r1", env={variable: "1"})
    assert quiet.exit_code == 0, quiet.output
    assert "of wall time" not in quiet.output
    loud = invoke(*args, "--out", tmp_path / "r0", env={variable: "0"})
    assert "of wall time" in loud.output
