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
    """The command line's forecast options are ForecastOptions' flat keys (the groups'
    fields included), one flag each, with its defaults, choices and help from the fields
    themselves (dipole/options.py through cli/common.FORECAST_FLAGS): a new option cannot be
    left off the CLI, and a flag's value reaches its field."""
    import argparse

    import jaxdipole as jd
    from jaxdipole.cli.common import FORECAST_FLAGS, add_forecast_options, forecast_options_of

    keys = list(jd.ForecastOptions().as_dict())
    assert [k for k, _, _ in FORECAST_FLAGS] == keys
    assert all(kw["help"] for _, _, kw in FORECAST_FLAGS)
    p = argparse.ArgumentParser()
    add_forecast_options(p)
    assert forecast_options_of(p.parse_args([])) == jd.ForecastOptions()
    args = p.parse_args(
        ["--footprint", "des", "--footprint-xi1-window", "aligned-pair", "--fog-sigma-v", "2"]
        + ["--spectra", "bel2019", "--shell-width", "10", "--z-nodes", "1", "--kappa-shot"]
    )
    got = forecast_options_of(args)
    assert got.footprint == jd.Footprint("des", xi1_window="aligned-pair")
    assert got.nonlinear == jd.Nonlinear("bel2019", fog_sigma_v_mpc_h=2.0)
    assert (got.shell_width_mpc_h, got.kappa_shot) == (10.0, True)


def test_every_command_default_is_its_configuration_default():
    """Where a command's flag sets a field of the configuration it builds (under the field's
    name or cli/flags.FIELD_DESTS's), the flag's default is the field's: the two cannot drift
    (a None default means the command derives the value, e.g. --width from l_p)."""
    import dataclasses

    from jaxdipole.cli import _parser
    from jaxdipole.cli.flags import FIELD_DESTS
    from jaxdipole.design.optimise import OptimiseConfig
    from jaxdipole.measure.estimator import MeasureConfig
    from jaxdipole.sizes.kappa_run import KappaConfig
    from jaxdipole.sizes.run import SizesConfig
    from jaxdipole.validation.run import ValidationConfig

    commands = _parser().commands
    checked = 0
    for command, cls in (
        ("sizes", SizesConfig),
        ("kappa", KappaConfig),
        ("optimise", OptimiseConfig),
        ("validate", ValidationConfig),
        ("measure", MeasureConfig),
    ):
        defaults = {a.dest: a.default for a in commands[command]._actions}
        for f in dataclasses.fields(cls):
            dest = FIELD_DESTS.get(f.name, f.name)
            if f.default is dataclasses.MISSING or defaults.get(dest) is None:
                continue
            given = defaults[dest]
            if isinstance(given, str) and isinstance(f.default, tuple):  # comma-separated
                given = tuple(float(v) for v in given.split(",")) if given else ()
            assert given == f.default, (command, f.name, given, f.default)
            checked += 1
    assert checked >= 25, checked
