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
from pymunkbed.plotting import draw_bed, draw_fluid, plt, snapshot_figure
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


def test_snapshot_without_a_coupled_fluid_draws_as_before(tmp_path):
    scene = prepare(load_scenario(), "liquid", 60.0, t_end=0.1).scene
    assert not scene.fluid_model.columns and scene.fluid_model.figure_width == 0.0  # the flow imposed
    summary = {"fluid": "liquid", "fluid_velocity": 60.0, "t_reached": 0.1, "engine": "pymunk"}
    snapshot_figure(summary, scene, scene.positions, tmp_path / "new.png")
    # The drawing as it was before the coupled fluid, pixel for pixel.
    fig, ax = plt.subplots(figsize=(2.4, 5.2))
    draw_bed(
        ax,
        scene.positions,
        scene.radius,
        scene.width,
        scene.height,
        "liquid, v_f = 60 m/s\nt = 0.1 s (pymunk)",
        scene.species,
        scene.species_names,
    )
    fig.tight_layout()
    fig.savefig(tmp_path / "old.png", dpi=110)
    plt.close(fig)
    with Image.open(tmp_path / "new.png") as new, Image.open(tmp_path / "old.png") as old:
        assert new.size == old.size == (264, 572)
        assert np.array_equal(np.asarray(new), np.asarray(old))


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
        assert im.size == (180, 300)  # the wider figure, with the voidage colorbar
