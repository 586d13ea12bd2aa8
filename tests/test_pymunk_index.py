"""pymunk's spatial index, ``[pymunk] spatial_hash``: "auto" (the default) keeps
Chipmunk's bounding-box tree while the bed is still, so a resting bed is bit for
bit the tree's, and takes the spatial hash once the bed moves; the switch falls on
the same engine step however the run is cut into chunks, and a checkpoint keeps it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from pymunkbed import load_scenario, run
from pymunkbed.cli import main
from pymunkbed.engines import pymunk_engine
from pymunkbed.preparation import prepare


def _engine(velocity: float, **options):
    prep = prepare(load_scenario(), "liquid", velocity, engine="pymunk", **options)
    return prep.choice.build(prep.scene)


def test_a_resting_bed_keeps_the_tree_bit_for_bit(tmp_path):
    # 30 m/s is below the liquid's v_t = 54.4 m/s: the bed settles and stays.
    auto = run(load_scenario(), "liquid", 30.0, t_end=2.0, out=tmp_path / "auto", snapshot=False)
    tree = run(load_scenario(), "liquid", 30.0, t_end=2.0, out=tmp_path / "tree", snapshot=False, spatial_hash=0.0)
    assert (tmp_path / "auto" / "timeseries.csv").read_bytes() == (tmp_path / "tree" / "timeseries.csv").read_bytes()
    np.testing.assert_array_equal(auto.positions, tree.positions)
    assert auto.summary["engine_info"]["spatial_index"] == "bounding-box tree"


def test_a_lifting_bed_takes_the_hash_once_it_has_moved():
    engine = _engine(60.0)  # above v_t: the plug lifts
    engine.advance(2000)
    assert engine.hash_from_step is not None and engine.spatial_hash == pymunk_engine.AUTO_CELL
    assert engine.hash_from_step % pymunk_engine.MOVE_CHECK_EVERY == 0
    assert "then spatial hash" in engine.info()["spatial_index"]
    # Not before the bed had moved: at the step before, fewer than 1 % were two diameters away.
    again = _engine(60.0)
    again.advance(engine.hash_from_step - 1)
    assert again.hash_from_step is None


def test_the_switch_does_not_depend_on_how_the_run_is_chunked():
    whole, chunked = _engine(60.0), _engine(60.0)
    whole.advance(1500)
    for n in (1, 99, 100, 250, 37, 613, 400):  # 1500 in all
        chunked.advance(n)
    assert whole.hash_from_step == chunked.hash_from_step is not None
    np.testing.assert_array_equal(whole.positions(), chunked.positions())


def test_a_checkpoint_keeps_the_switch():
    a = _engine(60.0)
    a.advance(1500)
    b = _engine(60.0)
    b.restore(a.state())
    assert b.hash_from_step == a.hash_from_step and b.spatial_hash == a.spatial_hash
    before = _engine(60.0)
    before.advance(50)  # still the tree
    c = _engine(60.0)
    c.restore(before.state())
    assert c.hash_from_step is None and c.spatial_hash == 0.0
    c.advance(1450)
    assert c.hash_from_step == a.hash_from_step  # it counts on from the checkpoint's step


@pytest.mark.parametrize("value", ["auto", "0", "2"])
def test_the_flag_takes_auto_zero_or_a_cell(value, tmp_path):
    res = CliRunner().invoke(main, ["run", "--t-end", "0.05", "--spatial-hash", value, "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    note = json.loads((tmp_path / "summary.json").read_text())["engine_info"]["spatial_index"]
    assert note == ("spatial hash, cell 2 d" if value == "2" else "bounding-box tree")


@pytest.mark.parametrize("value", ["-1", "tree", "nan"])
def test_a_bad_flag_is_one_line(value):
    res = CliRunner().invoke(main, ["run", "--t-end", "0.05", "--spatial-hash", value])
    assert res.exit_code == 2 and res.output.count("\n") == 1 and "--spatial-hash" in res.output, res.output


def test_a_bad_scenario_value_names_the_key():
    with pytest.raises(Exception, match=r"\[pymunk\] spatial_hash"):
        load_scenario(overrides=['pymunk.spatial_hash="tree"'])
