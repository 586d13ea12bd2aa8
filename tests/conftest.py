import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture
def scenario_dir():
    return SCENARIOS


@pytest.fixture(autouse=True, scope="session")
def _poured_bed_cache(tmp_path_factory):
    """Poured beds go to a folder of this session's, not the user's cache."""
    old = os.environ.get("PYMUNKBED_CACHE")
    folder = str(tmp_path_factory.mktemp("pymunkbed-cache"))
    os.environ["PYMUNKBED_CACHE"] = folder
    yield folder
    if old is None:
        os.environ.pop("PYMUNKBED_CACHE", None)
    else:
        os.environ["PYMUNKBED_CACHE"] = old


@pytest.fixture(autouse=True, scope="session")
def _warm_kernels(_poured_bed_cache):
    """numba's kernels compiled, and the bundled scenes' poured beds poured, on the other
    core while the first tests run (warm_kernels.py); stopped at the session's end if
    still at it. Its beds go to this session's cache, where the tests find them (a test
    that gets there first pours its own, as it would without this)."""
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("warm_kernels.py"))],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=dict(os.environ, PYMUNKBED_CACHE=_poured_bed_cache),
    )
    yield
    proc.kill()
    proc.wait()


@pytest.fixture
def ctrl_c_halfway(monkeypatch):
    """`pymunkbed run`'s progress bar raises KeyboardInterrupt past half the run, as Ctrl-C
    would there (``monkeypatch.undo()`` lets the next run go on)."""

    def interrupting(label, length=1000, unit="steps"):
        def update(done, total):
            if done > total / 2:
                raise KeyboardInterrupt

        return update, (lambda: None)

    monkeypatch.setattr("pymunkbed.cli.run.progress_bar", interrupting)
