"""Figures of a coupled fluid: the snapshot's voidage and arrows, the pressure-drop
spectrum, the voidage panels and the GIF's voidage; a scene without one unchanged."""

import csv
import math

import numpy as np
import pytest
from PIL import Image

from pymunkbed import load_scenario, run
from pymunkbed.animate import animate
from pymunkbed.fluid_figures import fields_figure, pressure_figure, pressure_spectrum
from pymunkbed.plotting import bed_top, draw_fluid, plt, snapshot_figure, view_top
from pymunkbed.runner import prepare

PNG = b"\x89PNG\r\n\x1a\n"
#: The bubbling bed, small: 400 discs in a 0.12 m box for 0.05 s (about 1 s of wall time).
SMALL = ["particles.count=400", "box.height=0.12", "run.sample_interval=0.005"]


def is_png(path):
    data = path.read_bytes()
    return len(data) > 1000 and data[:8] == PNG


@pytest.fixture(scope="module")
def coupled(tmp_path_factory):
    out = tmp_path_factory.mktemp("bubbling")
    return run(load_scenario("bubbling", overrides=SMALL), t_end=0.05, out=out), out


def test_snapshot_of_a_coupled_run_shows_voidage_and_arrows(coupled, tmp_path):
    res, out = coupled
    assert is_png(out / "snapshot.png")  # the runner's, through snapshot_figure
    model = res.scene.fluid_model
    assert model.columns  # a fluid of its own
    fig, ax = plt.subplots()
    _, f = model.state_fields(None, res.positions, res.velocities)
    draw_fluid(fig, ax, model.fluid, f)
    kinds = {type(c).__name__ for c in ax.collections}
    assert {"QuadMesh", "Quiver"} <= kinds
    mesh = next(c for c in ax.collections if type(c).__name__ == "QuadMesh")
    assert mesh.get_zorder() < 1 < next(c for c in ax.collections if type(c).__name__ == "Quiver").get_zorder()
    assert any(a.get_ylabel() == "voidage ε" for a in fig.axes)
    plt.close(fig)
    snapshot_figure(res.summary, res.scene, res.positions, tmp_path / "s.png", res.velocities)
    assert is_png(tmp_path / "s.png")


def test_snapshot_is_cropped_to_the_bed_with_the_box_beside(tmp_path):
    """A bed in the lowest part of the box is shown up to a little above its top, at
    least 480 px tall, with the whole box drawn beside it; a bed that fills most of
    the box is shown whole. The imposed flow draws nothing behind the bed."""
    scene = prepare(load_scenario(), "liquid", 60.0, t_end=0.1).scene
    assert not scene.fluid_model.columns and scene.fluid_model.figure_width == 0.0  # the flow imposed
    d = 2 * scene.radius.max()
    top = bed_top(scene.positions, scene.radius)
    assert top == pytest.approx(scene.positions[:, 1].max() + scene.radius.max())
    shown = view_top(top, scene.height, d)
    assert shown is not None and top < shown < 0.5 * scene.height
    assert view_top(0.9 * scene.height, scene.height, d) is None
    summary = {"fluid": "liquid", "fluid_velocity": 60.0, "t_reached": 0.1, "engine": "pymunk"}
    drawn = []
    real = plt.Figure.savefig

    def keep(fig, *args, **kwargs):
        drawn.append(fig)
        return real(fig, *args, **kwargs)

    plt.Figure.savefig = keep
    try:
        snapshot_figure(summary, scene, scene.positions, tmp_path / "low.png")
        lifted = scene.positions + [0.0, 0.85 * scene.height - top]
        snapshot_figure(summary, scene, lifted, tmp_path / "high.png")
    finally:
        plt.Figure.savefig = real
    low, high = drawn
    assert low.axes[0].get_ylim()[1] == pytest.approx(shown + 0.02 * scene.height)
    assert len(low.axes[0].child_axes) == 1  # the box beside the bed
    assert high.axes[0].get_ylim()[1] == pytest.approx(1.02 * scene.height) and not high.axes[0].child_axes
    assert not any(type(c).__name__ == "QuadMesh" for c in low.axes[0].collections)
    for name in ("low.png", "high.png"):
        with Image.open(tmp_path / name) as im:
            assert im.size[1] >= 480, (name, im.size)


def test_pressure_figure_of_a_run(coupled, tmp_path):
    _, out = coupled
    stats = pressure_figure({"small bed": out}, tmp_path / "p.png", skip=0.0)
    assert is_png(tmp_path / "p.png")
    assert set(stats) == {"small bed"}
    s = stats["small bed"]
    assert set(s) == {"mean_pressure_drop", "std", "dominant_frequency_hz"}
    assert all(math.isfinite(v) for v in s.values())
    assert s["mean_pressure_drop"] > 0 and s["dominant_frequency_hz"] > 0


def write_sine(folder, freq=3.0, dt=0.01, t_end=5.0):
    """A timeseries.csv whose pressure_drop_grid is 500 Pa + a 30 Pa sine at ``freq`` Hz, with noise."""
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, t_end + dt / 2, dt)
    rng = np.random.default_rng(0)
    dp = 500 + 30 * np.sin(2 * np.pi * freq * t) + rng.normal(0, 3, len(t))
    with open(folder / "timeseries.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "mean_height", "pressure_drop_grid", "bed_surface", "bubble_count", "bubble_fraction"])
        for ti, p in zip(t, dp):
            w.writerow([ti, 0.05, p, 0.1, 0, 0.0])
    return folder


def test_pressure_figure_finds_a_known_frequency(tmp_path):
    runs = {"3 Hz": write_sine(tmp_path / "a"), "7 Hz": write_sine(tmp_path / "b", freq=7.0, dt=0.005)}
    stats = pressure_figure(runs, tmp_path / "p.png")
    assert is_png(tmp_path / "p.png")
    assert stats["3 Hz"]["dominant_frequency_hz"] == pytest.approx(3.0, rel=0.1)
    assert stats["7 Hz"]["dominant_frequency_hz"] == pytest.approx(7.0, rel=0.1)
    assert stats["3 Hz"]["mean_pressure_drop"] == pytest.approx(500, abs=2)
    assert stats["3 Hz"]["std"] == pytest.approx(30 / math.sqrt(2), rel=0.05)


def test_pressure_spectrum_needs_samples():
    f, psd, peak = pressure_spectrum(np.arange(5.0), np.ones(5), skip=0.0)
    assert len(f) == len(psd) == 0 and math.isnan(peak)


def test_fields_figure(coupled, tmp_path):
    _, out = coupled
    times = fields_figure(out, tmp_path / "f.png")
    assert is_png(tmp_path / "f.png")
    assert len(times) == 6 and times[0] == 0.0 and times[-1] == pytest.approx(0.05, rel=0.01)
    # The nearest samples (every 0.005 s).
    assert fields_figure(out, tmp_path / "g.png", times=[0.0121, 0.04]) == pytest.approx([0.01, 0.04], abs=1e-3)
    assert is_png(tmp_path / "g.png")


def test_animate_a_coupled_scene_shows_voidage(tmp_path):
    info = animate(load_scenario("bubbling", overrides=SMALL), t_end=0.02, frames=3, out=tmp_path / "b.gif")
    assert info["frames"] == 3 and info["reason"] is None
    with Image.open(tmp_path / "b.gif") as im:
        assert im.n_frames == 3
        assert im.size[1] == 500 and im.size[0] > 1.5 * 180  # cropped to the bed, with the voidage colorbar
