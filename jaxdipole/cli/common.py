"""Command-line pieces several commands share: where the survey comes from, the forecast
options, and turning them into one :class:`~jaxdipole.dipole.prepare.Prepared`."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from jaxdipole._options import key_of, option_fields
from jaxdipole.dipole.options import ForecastOptions
from jaxdipole.dipole.prepare import Prepared, prepare
from jaxdipole.errors import ConfigError
from jaxdipole.survey import PRESETS, cut_separations


def add_survey_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--preset",
        default=None,
        help=f"built-in survey (default {PRESETS[0]}; one of {', '.join(PRESETS)})",
    )
    src.add_argument(
        "--config", default=None, help="TOML survey file (keys in docs/conventions.md)"
    )
    src.add_argument(
        "--pairing",
        default=None,
        help="a one-region survey pairing (jaxdipole compare's presets, or a TOML file): its "
        "sample, imaging noise and overlap area (docs/pairings.md)",
    )
    p.add_argument(
        "--sigma-kappa",
        default=None,
        help="sigma_kappa.json from jaxdipole sizes: its estimator's sigma_kappa_effective per bin "
        "(total / abs(response))",
    )
    p.add_argument(
        "--estimator",
        default=None,
        help="with --sigma-kappa: which kappa estimator's values (paper, optimal; default: the "
        "file's); with --pairing: optimal (default) or optimal-sigma-v",
    )


# The forecast options every command that prepares a survey takes, built from
# ForecastOptions' own fields (their kinds, defaults and help: dipole/options.py), so the
# flags cannot drift from the options; --d-min, a cut of the survey, is added after them.
# A flag is its key with dashes, but for these (the units stay in the field's name):
FLAG_OF_KEY = {"shell_width_mpc_h": "--shell-width", "fog_sigma_v_mpc_h": "--fog-sigma-v"}
# what the command line offers narrower than the library: a P(k) table is a library input
CLI_CHOICES = {"power": ("camb-emu", "eh", "camb")}


def _argument(key: str, field) -> dict:
    """add_argument's keywords for the option of flat key ``key``."""
    m = field.metadata
    kw = {"help": m["help"].replace("%", "%%")}
    if m["kind"] == "switch":
        return {**kw, "action": "store_true"}
    kw["default"] = field.default
    if m["kind"] == "choice":
        kw["choices"] = CLI_CHOICES.get(key, m["choices"])
    else:
        kw["metavar"] = m["metavar"]
        kw["type"] = {"integer": int, "number": float, "text": str}[m["kind"]]
    return kw


FORECAST_FLAGS = tuple(
    (key, FLAG_OF_KEY.get(key, "--" + key.replace("_", "-")), _argument(key, field))
    for key, field in option_fields(ForecastOptions)
)


def add_field_flags(p: argparse.ArgumentParser, cls, flags: dict) -> None:
    """A flag for each field of options class ``cls`` named in ``flags`` (field -> flag),
    its default, choices or type and help taken from the field (jaxdipole/_options.py)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name, flag in flags.items():
        p.add_argument(flag, **_argument(key_of(fields[name]), fields[name]))


def add_forecast_options(p: argparse.ArgumentParser) -> None:
    for _, flag, keywords in FORECAST_FLAGS:
        p.add_argument(flag, **keywords)
    p.add_argument(
        "--d-min",
        type=float,
        default=None,
        metavar="MPC_H",
        help="smallest dipole separation used [Mpc/h] (default: the survey's first)",
    )


def comma_separated(option: str, text: str, convert, what: str) -> tuple:
    """``text`` split at commas and each part converted, or a one-line error naming the
    option, the value and ``what`` it must be."""
    try:
        return tuple(convert(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"option '{option}' = {text!r}: must be comma-separated {what}") from None


def check_out_dir(path) -> None:
    """Refuse an output folder that exists as something else, before any work is done."""
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"option '--out' = {str(path)!r}: exists and is not a folder")


def load_survey(args):
    """(survey, cosmology) of the command's survey arguments (jaxdipole/resolve.py), its
    notes printed."""
    from jaxdipole.resolve import resolve_survey

    res = resolve_survey(
        preset=getattr(args, "preset", None),
        config=getattr(args, "config", None),
        pairing=getattr(args, "pairing", None),
        sigma_kappa=getattr(args, "sigma_kappa", None),
        estimator=getattr(args, "estimator", None),
    )
    for note in res.notes:
        print(f"jaxdipole: note: {note}", file=sys.stderr)
    return res.survey, res.cosmo


def flag_dest(flag: str) -> str:
    """argparse's dest of a long flag ("--shell-width" -> "shell_width")."""
    return flag[2:].replace("-", "_")


def forecast_options_of(args) -> ForecastOptions:
    """The ForecastOptions of a command's FORECAST_FLAGS."""
    return ForecastOptions.from_flat(
        {key: getattr(args, flag_dest(flag)) for key, flag, _ in FORECAST_FLAGS}
    )


def prepared_from_args(args, cut: bool = True) -> Prepared:
    """The one preparation step for a command's survey and forecast options; ``cut``:
    drop the separations below --d-min (the Fisher command masks them instead)."""
    check_out_dir(args.out)
    survey, cosmo = load_survey(args)
    options = forecast_options_of(args)
    survey = cut_separations(survey, getattr(args, "d_min", None), keep_below=not cut)
    return prepare(survey, cosmo, options)


def progress_bars(enabled: bool, unit: str):
    """(factory, bars): factory(total, done, label) opens a tqdm bar and returns its update."""
    bars = []

    def factory(total, done, label=None):
        if not enabled:
            return None
        from tqdm import tqdm

        bars.append(
            tqdm(total=total, initial=done, unit=unit, desc=label or unit, dynamic_ncols=True)
        )
        return bars[-1].update

    return factory, bars
