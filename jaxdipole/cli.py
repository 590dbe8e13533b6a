"""Command line: ``jaxdipole forecast``."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .covariance import NOISE_MODELS
from .survey import PRESETS, ConfigError


def _parser():
    p = argparse.ArgumentParser(prog="jaxdipole", description="Doppler magnification dipole forecasts")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("forecast", help="signal, covariance and S/N for a survey")
    src = f.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None, help=f"built-in survey (default {PRESETS[0]}; one of {', '.join(PRESETS)})")
    src.add_argument("--config", default=None, help="TOML survey file (keys in docs/conventions.md)")
    f.add_argument("--noise", default="cell", choices=NOISE_MODELS, help="kappa noise power model (default: cell, the paper's)")
    f.add_argument("--kappa-shot", action="store_true", help="add the kappa-signal x shot-noise term the paper drops")
    f.add_argument("--power", default="eh", choices=("eh", "camb"), help="linear P(k): Eisenstein-Hu or CAMB (needs the camb extra)")
    f.add_argument("--shell-width", type=float, default=None, help="average j1 over separation shells of this width [Mpc/h]; default: paper convention")
    f.add_argument("--out", default="forecast_out", help="output folder (default: forecast_out)")
    f.add_argument("--no-figures", action="store_true", help="skip the figures")
    return p


def _forecast(args):
    from .cosmology import PLANCK18_PAPER
    from .forecast import forecast
    from .report import format_table, summary_rows, write_outputs
    from .survey import load_config, load_preset

    if args.shell_width is not None and not args.shell_width > 0:
        raise ConfigError(f"option '--shell-width' = {args.shell_width!r}: must be > 0")
    if args.config:
        survey, cosmo = load_config(args.config)
    else:
        cosmo = PLANCK18_PAPER
        survey = load_preset(args.preset or PRESETS[0], cosmo)
    table = None
    if args.power == "camb":
        try:
            from .power import camb_power_table

            table = camb_power_table(cosmo)
        except ImportError as exc:
            raise ConfigError(f"option '--power camb': {exc}") from None
    result, numbers, integ = forecast(
        survey, cosmo, noise=args.noise, kappa_shot=args.kappa_shot, power_table=table, shell_width_mpc_h=args.shell_width
    )
    rows = summary_rows(survey, numbers, integ, result)
    print(format_table(rows, float(result.snr_all), args.noise))
    paths = write_outputs(args.out, survey, cosmo, args.noise, rows, result, integ)
    if not args.no_figures:
        from .plots import write_forecast_figures

        paths += write_forecast_figures(args.out, np.asarray(integ.d_mpc_h), result, survey.z_edges)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "forecast":
            return _forecast(args)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"jaxdipole: error: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
