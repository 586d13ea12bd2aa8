"""The documentation as users read it: its code examples run, its scenario examples
load and pass the stability check, the scenario reference covers every key the
schema has, and the README's links lead to pages that exist.

The site itself is built by ``.ci/run`` (``sphinx-build -W``: a warning fails CI)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pymunkbed.preparation import prepare
from pymunkbed.scenario import load_scenario, reference
from pymunkbed.scenario.schema import full_schema

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
FENCE = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


def _blocks(language: str):
    for page in PAGES:
        for m in FENCE.finditer(page.read_text()):
            if m.group(1) == language:
                line = page.read_text()[: m.start()].count("\n") + 1
                yield pytest.param(m.group(2), id=f"{page.name}:{line}")


@pytest.mark.parametrize("code", list(_blocks("python")))
def test_python_examples_run(code, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # an example that writes runs/ writes it here
    exec(compile(code, "<docs>", "exec"), {"__name__": "__docs__"})


@pytest.mark.parametrize("text", [b for b in _blocks("toml") if "[run]" in b.values[0]])
def test_scenario_examples_load_and_are_stable(text, tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    prep = prepare(load_scenario(path))  # refuses an unstable one
    assert prep.refused is None and prep.steps > 0


def test_the_scenario_reference_explains_every_key():
    helps = reference.section_help()
    for section, keys in full_schema().items():
        for key in keys:
            assert helps.get(section, {}).get(key), f"[{section}] {key} has no line in the reference"
    text = reference.markdown()
    for section in full_schema():
        assert f"## `[{section}]`" in text


def test_the_readme_links_lead_somewhere_and_it_stays_short():
    readme = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#]+)\)", readme)
    assert links
    for link in links:
        assert (ROOT / link).exists(), link
    assert len(readme.splitlines()) <= 160  # the manual lives in docs/


def test_every_docs_page_is_in_the_index():
    index = (ROOT / "docs" / "index.md").read_text()
    for page in (ROOT / "docs").glob("*.md"):
        if page.stem != "index":
            assert re.search(rf"^{re.escape(page.stem)}$", index, re.M), f"{page.name} is not in docs/index.md"
