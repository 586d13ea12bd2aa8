"""Memory before and during a run: the estimate printed beside the wall time, a bed
too large for the memory available refused in one line (``--unsafe`` goes on), and
running out of memory mid-run ending as a failure with its summary kept."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from pymunkbed import engines, load_scenario, memory, reporters, trajectory
from pymunkbed.cli import main
from pymunkbed.preparation import peak_memory, prepare
from pymunkbed.scenario import ScenarioError

BIG = ["particles.count=2000000", "box.width=20.0", "box.height=20.0"]


def test_the_estimate_is_the_base_and_the_engines_bytes_a_particle():
    sc = load_scenario(overrides=BIG)
    for name in ("pymunk", "spring-dashpot"):
        per = engines.get(name).bytes_per_particle
        assert per > 0
        assert peak_memory(sc, name) == pytest.approx(memory.BASE_BYTES + 2_000_000 * per)


def test_check_prints_the_peak_memory_beside_the_wall_time():
    res = CliRunner().invoke(main, ["check", "paper"])
    assert res.exit_code == 0, res.output
    line = next(ln for ln in res.output.splitlines() if "of wall time" in ln)
    assert line.endswith(f"peak memory about {memory.size(peak_memory(load_scenario()))}")


def test_a_bed_too_large_for_the_memory_available_is_refused_before_it_is_built(monkeypatch, tmp_path):
    monkeypatch.setattr(memory, "available", lambda: (1e9, "available memory"))
    sc = load_scenario(overrides=BIG)
    with pytest.raises(ScenarioError, match=r"\[particles\] count: 2,000,000 particles on spring-dashpot need about"):
        prepare(sc, engine="spring-dashpot")

    class Warned(Exception):
        pass

    def warned(message):
        raise Warned(message)  # stop here: the scene itself would take the memory

    with pytest.raises(Warned, match="unsafe run: .*more than available memory \\(1 GB\\)"):
        prepare(sc, engine="spring-dashpot", unsafe=True, on_warning=warned)
    res = CliRunner().invoke(
        main, ["run", *[a for o in BIG for a in ("--set", o)], "--engine", "spring-dashpot", "--out", str(tmp_path)]
    )
    assert res.exit_code == 2
    assert res.output.count("\n") == 1 and res.output.startswith("Error: ") and "Traceback" not in res.output


def test_out_of_memory_mid_run_fails_with_its_summary(monkeypatch, tmp_path):
    take, calls = reporters.Timeseries.take, [0]

    def take_then_run_out(self, *args, **kw):
        calls[0] += 1
        if calls[0] == 5:
            raise MemoryError("Unable to allocate 4.66 GiB for an array")
        return take(self, *args, **kw)

    monkeypatch.setattr(reporters.Timeseries, "take", take_then_run_out)
    res = CliRunner().invoke(main, ["run", "paper", "--t-end", "1", "--out", str(tmp_path)])
    assert res.exit_code == 1
    assert res.output.splitlines()[-1].startswith("Error: out of memory (Unable to allocate 4.66 GiB")
    assert "Traceback" not in res.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["reason"].startswith("out of memory at t = ")
    assert len((tmp_path / "timeseries.csv").read_text().splitlines()) == 1 + 4  # the rows before it, kept


def test_a_dump_is_counted_in_the_estimate_and_the_refusal(monkeypatch):
    sc = load_scenario(overrides=BIG)
    plain, dumped = peak_memory(sc, "spring-dashpot"), peak_memory(sc, "spring-dashpot", dump=True)
    assert dumped == pytest.approx(plain + trajectory.BATCH_BYTES + 2_000_000 * trajectory.BYTES_PER_PARTICLE)
    monkeypatch.setattr(memory, "available", lambda: ((plain + dumped) / 2, "available memory"))
    with pytest.raises(ScenarioError, match="2,000,000 particles on spring-dashpot with --dump need about"):
        prepare(sc, engine="spring-dashpot", dump=0.01)
