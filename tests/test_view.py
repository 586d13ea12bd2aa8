"""``pymunkbed view``: the server's limits over plain HTTP, the live run's reload
and controls in Python, and the page itself in headless Chromium.

The browser tests need Playwright (the ``test`` extra) and a Chromium: Debian's
``chromium`` (``.ci/run`` installs it), or the one ``$PYMUNKBED_CHROMIUM`` names.
Without one they skip, saying so; with ``PYMUNKBED_REQUIRE_BROWSER=1`` (CI) they fail.
"""

from __future__ import annotations

import http.client
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from pymunkbed.cli import main
from pymunkbed.scenario import default_scenario_path
from pymunkbed.view import LiveRun, serve, shutdown

PAPER = default_scenario_path().read_text()


def _scenario(folder: Path, text: str = PAPER) -> Path:
    path = folder / "scene.toml"
    path.write_text(text)
    return path


def _save(path: Path, text: str) -> None:
    """Write ``text`` as an editor saves: a new file renamed over the old one."""
    tmp = path.with_suffix(".swp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _wait(predicate, timeout: float = 20.0, every: float = 0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = predicate()
        if got:
            return got
        time.sleep(every)
    raise AssertionError(f"not within {timeout} s")


@pytest.fixture
def served(tmp_path):
    path = _scenario(tmp_path)
    server, _ = serve(LiveRun(path, fluid="liquid", velocity=0.0), 0)
    yield server, path
    shutdown(server)


def _request(server, method, url, host=None, headers=None, body=None):
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=5)
    conn.putrequest(method, url, skip_host=True)
    conn.putheader("Host", host or f"127.0.0.1:{server.port}")
    for k, v in (headers or {}).items():
        conn.putheader(k, v)
    data = json.dumps(body).encode() if body is not None else b""
    if body is not None:
        conn.putheader("Content-Length", str(len(data)))
    conn.endheaders(data if body is not None else None)
    resp = conn.getresponse()
    out = resp.status, resp.read()
    conn.close()
    return out


def test_server_binds_the_loopback_and_checks_the_host(served):
    server, path = served
    assert server.server_address[0] == "127.0.0.1"
    assert _request(server, "GET", "/")[0] == 200
    assert _request(server, "GET", "/", host=f"localhost:{server.port}")[0] == 200
    # DNS rebinding: a page of evil.example resolved to 127.0.0.1 sends its own name.
    status, body = _request(server, "GET", "/", host=f"evil.example:{server.port}")
    assert status == 403 and b"Host" in body
    assert _request(server, "GET", "/", host="127.0.0.1:1")[0] == 403  # another port's name


def test_server_serves_only_its_own_files(served):
    server, path = served
    assert _request(server, "GET", "/scenario")[1] == path.read_bytes()
    for url in ("/../../etc/passwd", "/static/view.js", "/%2e%2e/__init__.py", "/live.py", "/scene.toml"):
        assert _request(server, "GET", url)[0] == 404, url


def test_controls_come_as_json_from_the_page_only(served):
    server, _ = served
    ok = {"Content-Type": "application/json"}
    assert _request(server, "POST", "/control", headers=ok, body={"action": "pause"})[0] == 200
    other = dict(ok, Origin="http://evil.example")
    assert _request(server, "POST", "/control", headers=other, body={"action": "resume"})[0] == 403
    form = {"Content-Type": "application/x-www-form-urlencoded"}
    assert _request(server, "POST", "/control", headers=form, body={"action": "resume"})[0] == 415
    assert _request(server, "POST", "/control", headers=ok, body={"action": "rm -rf"})[0] == 400
    assert _request(server, "POST", "/control", headers=ok, body={"action": "velocity", "value": "nan"})[0] == 400


def test_a_refused_save_shows_its_error_and_the_old_scene_runs_on(tmp_path):
    path = _scenario(tmp_path)
    live = LiveRun(path, fluid="liquid", velocity=0.0)
    live.start()
    try:
        _wait(lambda: live.frame["t"] > 0.05)
        _save(path, PAPER.replace("count = 90", "count = 40"))
        _wait(lambda: live.scene_info["n"] == 40 and live.frame["scene"] == live.scene_info["id"])
        _save(path, PAPER.replace("[box]", "[box"))  # not TOML
        _wait(lambda: live.frame["error"])
        assert "not valid TOML" in live.frame["error"] and str(path) in live.frame["error"]
        t = live.frame["t"]
        _wait(lambda: live.frame["t"] > t + 0.05)  # the last good scene steps on
        assert live.scene_info["n"] == 40
        _save(path, PAPER.replace("dt = 1e-3", "dt = 0.05"))  # the stability check refuses it
        _wait(lambda: live.frame["error"] and "not valid TOML" not in live.frame["error"])
        assert "[run] dt" in live.frame["error"] and live.scene_info["n"] == 40
        _save(path, PAPER)
        _wait(lambda: live.scene_info["n"] == 90 and not live.frame["error"])
    finally:
        live.stop()


def test_the_velocity_goes_on_from_where_the_bed_is(tmp_path):
    live = LiveRun(_scenario(tmp_path), fluid="liquid", velocity=0.0)
    live.start()
    try:
        _wait(lambda: live.frame["t"] > 0.2)
        rest = live.frame["mean_height"]
        live.command("velocity", 100.0)  # past u_mf = 54.4 m/s (Stokes)
        _wait(lambda: live.frame["controls"]["velocity"] == 100.0)
        t = live.frame["t"]
        assert t > 0.2  # bed time goes on
        _wait(lambda: live.frame["mean_height"] > 2 * rest)
        live.command("pause")
        _wait(lambda: live.frame["paused"])
        t = live.frame["t"]
        live.command("step")
        _wait(lambda: live.frame["t"] > t)
        assert live.frame["t"] == pytest.approx(t + live.scenario.sample_interval)
        live.command("reset")
        _wait(lambda: live.frame["t"] < t and not live.frame["paused"])
    finally:
        live.stop()


def test_view_stops_cleanly_on_ctrl_c(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "pymunkbed", "view", str(_scenario(tmp_path))],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stderr.readline()
        assert "http://127.0.0.1:" in line, line
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        assert proc.wait(timeout=15) == 0
        assert rest.strip() == "view stopped"  # no traceback
    finally:
        proc.kill()


def test_view_of_a_bad_scenario_is_one_line(tmp_path):
    bad = _scenario(tmp_path, PAPER.replace("count = 90", "count = -1"))
    got = CliRunner().invoke(main, ["view", str(bad)])
    assert got.exit_code == 2
    assert got.output.count("\n") == 1 and "[particles] count" in got.output and str(bad) in got.output


# --- in the browser ---------------------------------------------------------------


def _chromium() -> str | None:
    named = os.environ.get("PYMUNKBED_CHROMIUM")
    if named:
        return named
    return next(filter(None, map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))), None)


@pytest.fixture(scope="module")
def browser():
    why = None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        why = "Playwright is not installed (pip install '.[test]')"
    exe = _chromium()
    if why is None and exe is None:
        why = "no Chromium found (apt install chromium, or set PYMUNKBED_CHROMIUM)"
    if why:
        if os.environ.get("PYMUNKBED_REQUIRE_BROWSER") == "1":
            pytest.fail(f"browser tests required here, but {why}")
        pytest.skip(why)
    flags = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update"]
    flags += ["--disable-sync", "--no-first-run", "--disable-quic"]
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, headless=True, args=flags)
        yield b
        b.close()


def _number(page, element: str) -> float:
    text = page.locator(element).text_content()
    return float(text) if text not in ("", "–") else float("nan")


def test_the_page_draws_the_bed_and_follows_the_slider_and_the_file(browser, tmp_path):
    path = _scenario(tmp_path)
    server, _ = serve(LiveRun(path, fluid="liquid", velocity=0.0), 0)
    page = browser.new_page(viewport={"width": 1100, "height": 760})
    try:
        page.goto(server.url)
        page.wait_for_function("document.getElementById('bed').dataset.drawn === '90'", timeout=20_000)
        page.wait_for_function("Number(document.getElementById('bed').dataset.t) > 0.2", timeout=20_000)
        rest = _number(page, "#mean-height")
        assert 0 < rest < 0.05  # resting on the floor (the lattice's 8 rows of 1 cm discs)
        page.screenshot(path=str(tmp_path / "rest.png"))

        # The slider past u_mf = 54.4 m/s: the bed lifts.
        page.locator("#velocity").fill("100")
        page.wait_for_function(
            f"Number(document.getElementById('mean-height').textContent) > {2 * rest}", timeout=20_000
        )
        assert page.locator("#velocity-value").text_content().startswith("100")
        page.screenshot(path=str(tmp_path / "lifted.png"))

        # Saved with another count: the page draws the new bed.
        _save(path, PAPER.replace("count = 90", "count = 40"))
        page.wait_for_function("document.getElementById('bed').dataset.drawn === '40'", timeout=20_000)
        assert page.locator("#error").is_hidden()

        # Saved broken: the error in the page, the old scene still running.
        _save(path, PAPER.replace("[box]", "[box"))
        page.wait_for_selector("#error:not([hidden])", timeout=20_000)
        assert "not valid TOML" in page.locator("#error").text_content()
        t = float(page.locator("#bed").get_attribute("data-t"))
        page.wait_for_function(f"Number(document.getElementById('bed').dataset.t) > {t}", timeout=20_000)
        assert page.locator("#bed").get_attribute("data-drawn") == "40"
        page.screenshot(path=str(tmp_path / "error.png"))
    finally:
        page.close()
        shutdown(server)


def test_a_value_the_file_changes_wins_over_the_control(tmp_path):
    path = _scenario(tmp_path)
    live = LiveRun(path, fluid="liquid", velocity=0.0)
    live.start()
    try:
        live.command("velocity", 30.0)
        _wait(lambda: live.frame["controls"]["velocity"] == 30.0)
        _save(path, PAPER.replace("count = 90", "count = 41"))  # velocity untouched: the page's stays
        _wait(lambda: live.scene_info["n"] == 41)
        assert live.frame["controls"]["velocity"] == 30.0
        edited = re.sub(r"(?m)^velocity = \S+", "velocity = 12.5", PAPER, count=1)  # [flow] velocity
        assert edited != PAPER
        _save(path, edited)
        _wait(lambda: live.frame["controls"]["velocity"] == 12.5)
    finally:
        live.stop()
