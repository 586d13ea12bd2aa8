"""`pymunkbed animate`: a GIF of one run."""

from click.testing import CliRunner

from pymunkbed import load_scenario
from pymunkbed.animate import animate
from pymunkbed.cli import main


def test_animate_cli_writes_gif(tmp_path):
    out = tmp_path / "bed.gif"
    res = CliRunner().invoke(
        main, ["animate", "--fluid", "liquid", "--velocity", "60", "--t-end", "1", "--frames", "6", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert "6 frames" in res.output


def test_animate_api_frames_and_time(tmp_path):
    info = animate(load_scenario(), "gas", 10.0, t_end=0.5, frames=4, out=tmp_path / "g.gif")
    assert info == {"path": str(tmp_path / "g.gif"), "frames": 4, "t_reached": 0.5, "reason": None, "steady": False}
    from PIL import Image

    with Image.open(tmp_path / "g.gif") as im:
        assert im.n_frames == 4


def test_animate_bad_input(tmp_path):
    for args in (
        ["--out", str(tmp_path / "x.png")],
        ["--fluid", "water", "--out", str(tmp_path / "x.gif")],
        ["--t-end", "0", "--out", str(tmp_path / "x.gif")],
    ):
        res = CliRunner().invoke(main, ["animate", *args])
        assert res.exit_code == 2, res.output


def test_animate_makes_the_run_checks(tmp_path):
    gif = str(tmp_path / "a.gif")
    # An unstable scene is refused before any frame, as by `run`.
    res = CliRunner().invoke(main, ["animate", "--velocity", "1e5", "--t-end", "0.1", "--out", gif])
    assert res.exit_code == 2 and "largest safe dt" in res.output
    res = CliRunner().invoke(main, ["animate", "--velocity", "nan", "--t-end", "0.1", "--out", gif])
    assert res.exit_code == 2 and "--velocity" in res.output and "must be a finite number" in res.output
    # Forced with --unsafe, the particles tunnel out: the GIF keeps the frames, exit status 1.
    res = CliRunner().invoke(main, ["animate", "--velocity", "1e5", "--t-end", "0.1", "--unsafe", "--out", gif])
    assert res.exit_code == 1 and "FAILED" in res.output and "left the box" in res.output
    assert open(gif, "rb").read(6) in (b"GIF89a", b"GIF87a")


def test_a_large_beds_gif_draws_its_area_fraction_each_frame(tmp_path, monkeypatch):
    """From plotting.RASTER_FROM particles the bed is an image: each frame redraws it."""
    from matplotlib.image import AxesImage

    from pymunkbed import animate as animate_module
    from pymunkbed.plotting import RASTER_FROM, area_fraction, move_bed

    moved = []

    def recorded(bed, positions, radius, width, height):
        moved.append((type(bed), area_fraction(positions, radius, width, height).sum()))
        move_bed(bed, positions, radius, width, height)

    monkeypatch.setattr(animate_module, "move_bed", recorded)
    sc = load_scenario(overrides=[f"particles.count={RASTER_FROM}", "box.width=8.0", "box.height=2.0"])
    out = animate(sc, "liquid", 60.0, t_end=0.002, engine="spring-dashpot", frames=3, out=tmp_path / "big.gif")
    assert out["frames"] == 3 and out["reason"] is None and (tmp_path / "big.gif").stat().st_size > 0
    assert [kind for kind, _ in moved] == [AxesImage] * 3 and all(total > 0 for _, total in moved)


def test_a_gif_that_stops_steady_has_the_frames_asked_over_the_time_run(tmp_path):
    from PIL import Image, ImageSequence

    out = animate(load_scenario(), "liquid", 0.0, t_end=20.0, frames=12, out=tmp_path / "s.gif", until="steady")
    assert out["steady"] and out["t_reached"] < 2.0  # a bed at rest stops within its first seconds
    gif = Image.open(tmp_path / "s.gif")
    assert out["frames"] == 12 == sum(1 for _ in ImageSequence.Iterator(gif))
