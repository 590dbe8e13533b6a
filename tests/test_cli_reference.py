"""docs/cli.md is what the parsers print (jaxdipole/_cli_reference.py): a new or changed
option fails here until the page is made again."""

from pathlib import Path

from jaxdipole.cli.reference import cli_reference

ROOT = Path(__file__).resolve().parents[1]


def test_the_cli_reference_page_is_current():
    page = (ROOT / "docs" / "cli.md").read_text()
    assert page == cli_reference(), (
        "docs/cli.md is stale: python -m jaxdipole.cli.reference > docs/cli.md"
    )
    for command in ("forecast", "compare", "fisher", "optimise", "sizes", "validate", "kappa"):
        assert f"## `jaxdipole {command}`" in page
    assert "--no-cache" in page and "--version" in page
