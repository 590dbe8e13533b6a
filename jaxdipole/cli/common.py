"""Command-line pieces several commands share: where the survey comes from, the forecast
options, and turning them into one :class:`~jaxdipole.dipole.prepare.Prepared`."""

from __future__ import annotations

import argparse
import sys

from jaxdipole.dipole.covariance import NOISE_MODELS
from jaxdipole.dipole.depth import DEPTHS
from jaxdipole.dipole.prepare import (
    FOOTPRINT_WINDOWS,
    FOOTPRINT_XI1_WINDOWS,
    SHELLS,
    ForecastOptions,
    Prepared,
    prepare,
)
from jaxdipole.dipole.wide_angle import SKIES
from jaxdipole.errors import ConfigError
from jaxdipole.fog import FOG_MODELS
from jaxdipole.spectra import SPECTRA
from jaxdipole.survey import PRESETS, cut_separations

NOISE_HELP = (
    "kappa noise power: galaxy (default, sigma^2/nbar, what Poisson-galaxy simulations show: "
    "jaxdipole validate) or cell (the paper's, sigma^2 l_p^3)"
)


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


# The forecast options every command that prepares a survey takes: (ForecastOptions' field,
# flag, add_argument's keywords). The defaults are ForecastOptions' own, so the two cannot
# drift; --d-min, a cut of the survey, is added after them.
FORECAST_FLAGS = (
    ("noise", "--noise", dict(choices=NOISE_MODELS, help=NOISE_HELP)),
    (
        "kappa_shot",
        "--kappa-shot",
        dict(
            action="store_true",
            help="add the kappa-signal x shot-noise term the paper drops (Xi_4)",
        ),
    ),
    (
        "power",
        "--power",
        dict(
            choices=("camb-emu", "eh", "camb"),
            help="linear P(k): camb-emu (default; Eisenstein-Hu times a CAMB correction fitted over "
            "the cosmology, within 0.5%% of CAMB), eh (Eisenstein-Hu) or camb (a CAMB table of the "
            "cosmology; needs the camb extra)",
        ),
    ),
    (
        "sky",
        "--sky",
        dict(
            choices=SKIES,
            help="full (default): the wide-angle geometry of the estimator's line of sight at the "
            "number-count galaxy (docs/physics.md section 1); flat: plane-parallel (the paper's)",
        ),
    ),
    (
        "shells",
        "--shells",
        dict(
            choices=SHELLS,
            help="separation shells: contiguous (default; they tile the separations, what an "
            "estimator counts) or paper (j1 at the bin centre, shells of width l_p in Xi_3)",
        ),
    ),
    (
        "depth",
        "--depth",
        dict(
            choices=DEPTHS,
            help="slab (default): the estimator loses the pairs that do not fit in a bin's "
            "radial extent (docs/physics.md section 9); infinite: no such loss (the paper's)",
        ),
    ),
    (
        "footprint",
        "--footprint",
        dict(
            metavar="NAME|FILE",
            help="the bins seen through a footprint: its pair-count window in the covariance, its "
            "area as the survey's (docs/physics.md section 13); NAME one of des, decals, des-decals, "
            "desi-lsst-proxy, or a file of RA Dec [polygon] rows in degrees (default: none, a "
            "footprint much wider than the separations)",
        ),
    ),
    (
        "footprint_window",
        "--footprint-window",
        dict(
            choices=FOOTPRINT_WINDOWS,
            help="with --footprint, its window of Xi_2: shells (default: from each kappa "
            "object's kept shell) or aligned-pair (the pair-count window, as the other terms: an "
            "upper bound, faster) (docs/physics.md section 13)",
        ),
    ),
    (
        "footprint_xi1_window",
        "--footprint-xi1-window",
        dict(
            choices=FOOTPRINT_XI1_WINDOWS,
            help="with --footprint, its window of Xi_1 (cosmic variance): volume (default: none "
            "beyond the footprint's volume) or aligned-pair (the pair-count window's factor, as "
            "the slab's) (docs/physics.md section 13)",
        ),
    ),
    (
        "shell_width_mpc_h",
        "--shell-width",
        dict(
            type=float,
            help="width of the contiguous shells [Mpc/h] (default: the separation spacing)",
        ),
    ),
    (
        "spectra",
        "--spectra",
        dict(
            choices=SPECTRA,
            help="matter and velocity spectra: linear (default), halofit (P_dd only), bel2019 or "
            "jennings2012 (halofit P_dd with fitted P_dt, P_tt; docs/physics.md section 6)",
        ),
    ),
    (
        "fog",
        "--fog",
        dict(
            choices=FOG_MODELS,
            help="fingers-of-god damping of Delta: gaussian (default) or lorentzian",
        ),
    ),
    (
        "fog_sigma_v_mpc_h",
        "--fog-sigma-v",
        dict(
            type=float,
            metavar="MPC_H",
            help="velocity dispersion of the fingers of god [Mpc/h] (default 0: none)",
        ),
    ),
    (
        "z_nodes",
        "--z-nodes",
        dict(
            type=int,
            metavar="N",
            help="forecast: average each redshift bin over N sub-shells with the estimator's pair "
            "weights (default 1: the bin centre; docs/physics.md section 7)",
        ),
    ),
    (
        "lensing",
        "--lensing",
        dict(
            action="store_true",
            help="forecast: add the lensing dipole (Delta in front of the kappa galaxy) to the signal",
        ),
    ),
)


def add_forecast_options(p: argparse.ArgumentParser) -> None:
    defaults = ForecastOptions()
    for field, flag, keywords in FORECAST_FLAGS:
        if keywords.get("action") != "store_true":
            keywords = {**keywords, "default": getattr(defaults, field)}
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
    return ForecastOptions(
        **{field: getattr(args, flag_dest(flag)) for field, flag, _ in FORECAST_FLAGS}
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
