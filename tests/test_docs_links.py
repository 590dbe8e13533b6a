"""Every relative link of the README and the docs pages points at a file that exists (the
README is a front door to docs/: a moved or renamed page must not leave it pointing at
nothing)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [
    ROOT / "README.md",
    ROOT / "benchmarks" / "README.md",
    *sorted((ROOT / "docs").glob("*.md")),
]
# [text](target): a target with a file suffix or a folder, not a formula such as (d, d')
LINK = re.compile(r"\]\(([\w./-]+\.\w+|[\w./-]+/)(?:#[\w-]*)?\)")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    missing = [t for t in LINK.findall(page.read_text()) if not (page.parent / t).exists()]
    assert not missing, f"{page.relative_to(ROOT)} links to {missing}"


def test_the_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert "pip install -e . && jaxdipole forecast" in text
    assert "pip install -e '.[test]' && python -m pytest -q" in text
    for page in ("usage", "results", "physics", "checks", "speed", "layout", "cli"):
        assert f"(docs/{page}.md)" in text
