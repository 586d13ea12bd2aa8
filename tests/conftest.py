import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture
def scenario_dir():
    return SCENARIOS


@pytest.fixture(autouse=True, scope="session")
def _warm_kernels():
    """numba's kernels compiled on the other core while the first tests run (warm_kernels.py);
    stopped at the session's end if still at it."""
    cache = tempfile.mkdtemp(prefix="pymunkbed-warm-")  # a poured bed's, not the user's
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("warm_kernels.py"))],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=dict(os.environ, PYMUNKBED_CACHE=cache),
    )
    yield
    proc.kill()
    proc.wait()
    shutil.rmtree(cache, ignore_errors=True)


@pytest.fixture(autouse=True, scope="session")
def _poured_bed_cache(tmp_path_factory):
    """Poured beds go to a folder of this session's, not the user's cache."""
    old = os.environ.get("PYMUNKBED_CACHE")
    os.environ["PYMUNKBED_CACHE"] = str(tmp_path_factory.mktemp("pymunkbed-cache"))
    yield
    if old is None:
        os.environ.pop("PYMUNKBED_CACHE", None)
    else:
        os.environ["PYMUNKBED_CACHE"] = old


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
