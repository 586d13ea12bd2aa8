"""The code's own rules, run with the suite so that CI fails on a break: the
layers contract (import-linter, pyproject.toml's [tool.importlinter]: no import
cycles, no layer importing one above it), ruff's lint and ruff's format
(pyproject.toml's [tool.ruff]: ``ruff format`` puts a file right)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _tool(name: str) -> str:
    # The venv's own, beside this Python, before any on PATH.
    here = Path(sys.executable).parent / name
    found = str(here) if here.exists() else shutil.which(name)
    if found is None:
        pytest.fail(f"{name} is not installed: pip install '.[test]'")
    return found


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)


def test_layers_contract_is_kept():
    p = _run(_tool("lint-imports"), "--no-cache")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]


def test_ruff_lint_is_clean():
    p = _run(_tool("ruff"), "check", "--no-cache", "pymunkbed", "tests", "benchmarks")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]


def test_ruff_format_is_kept():
    p = _run(_tool("ruff"), "format", "--check", "--no-cache", "pymunkbed", "tests", "benchmarks")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]


def test_every_subpackage_is_installed():
    """pyproject.toml lists its packages: one left out is missing from a real (not
    editable) install, which CI's editable one would not show."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "pymunkbed").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert found <= listed, sorted(found - listed)


def test_every_module_is_in_a_layer():
    """A top-level module or package the layers contract does not name escapes it:
    import-linter checks only the modules it is told of."""
    import tomllib

    contract = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]
    named = {m.strip() for layer in contract["layers"] for m in layer.split("|")}
    top = {
        f"pymunkbed.{p.stem if p.is_file() else p.name}"
        for p in (ROOT / "pymunkbed").iterdir()
        if (p.suffix == ".py" and p.stem != "__init__") or (p.is_dir() and (p / "__init__.py").exists())
    }
    assert top <= named, sorted(top - named)
