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


def test_every_forecast_option_has_its_flag():
    """The command line's forecast options are ForecastOptions' fields, one flag each, with
    its defaults (cli/common.FORECAST_FLAGS): a new option cannot be left off the CLI."""
    import argparse
    import dataclasses

    import jaxdipole as jd
    from jaxdipole.cli.common import FORECAST_FLAGS, add_forecast_options, forecast_options_of

    fields = [f.name for f in dataclasses.fields(jd.ForecastOptions)]
    assert sorted(f for f, _, _ in FORECAST_FLAGS) == sorted(fields)
    p = argparse.ArgumentParser()
    add_forecast_options(p)
    assert forecast_options_of(p.parse_args([])) == jd.ForecastOptions()
