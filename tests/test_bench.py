"""``pymunkbed bench``: both beds, and engine options only where an engine has them."""

from click.testing import CliRunner

from pymunkbed.bench import bench
from pymunkbed.cli import main


def test_bench_measures_a_resting_and_an_active_bed_on_every_engine(tmp_path):
    from pymunkbed import engines

    result = bench(ns=(90,), seconds=0.02, out=tmp_path, options={"spatial_hash": 2.0})
    beds = {(r["engine"], r["bed"]) for r in result["records"]}
    assert beds == {(e, b) for e in engines.available() for b in ("resting", "active")}
    for r in result["records"]:
        assert r["status"] == "ok" and r["particle_steps_per_s"] > 0
        # The spatial hash is pymunk's option: spring-dashpot runs without it.
        assert r["options"] == ({"spatial_hash": 2.0} if r["engine"] == "pymunk" else {})
    assert {"pymunk", "spring-dashpot"} <= {r["engine"] for r in result["records"]}
    assert (tmp_path / "bench.json").exists()


def test_bench_cli_takes_an_engines_flag(tmp_path):
    res = CliRunner().invoke(
        main,
        [
            "bench",
            "--engine",
            "pymunk",
            "--n",
            "90",
            "--bed",
            "active",
            "--spatial-hash",
            "2",
            "--seconds",
            "0.02",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "spatial_hash=2.0" in res.output


def test_bench_says_it_widened_the_box_itself_and_warns_nothing(tmp_path):
    import warnings

    from pymunkbed.bench import bed_scene, box_note

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a ScenarioWarning about bench's own box would raise here
        sc, _ = bed_scene(20_000)
    assert sc.box.width == 0.15 * 20_000 / 90 and box_note(sc) is None  # 33 m: inside the range
    sc, _ = bed_scene(90_000)
    assert box_note(sc).startswith("bench widened the box to 150 m for N = 90,000")


def test_bench_times_its_seconds_and_the_samples_share(tmp_path):
    """The timed window lasts at least --seconds (it stepped in chunks until then);
    with --sample, a timeseries row every that many steps, and the share of the time
    outside the engine's steps; every record has the process's peak memory."""
    res = bench(["pymunk"], [90], seconds=0.2, beds=("resting",), sample=50)
    (r,) = res["records"]
    assert r["wall_time_s"] >= 0.2
    assert r["sample_every"] == 50 and 0.0 < r["sampling_fraction"] < 1.0
    assert r["peak_rss_bytes"] > 50e6  # Python, numpy and pymunk at least
    plain = bench(["pymunk"], [90], seconds=0.2, beds=("resting",))["records"][0]
    assert "sampling_fraction" not in plain and plain["wall_time_s"] >= 0.2
