"""``jaxdipole forecast``: signal, covariance and S/N for a survey."""

from __future__ import annotations

import sys

import numpy as np

from jaxdipole.cli.common import add_forecast_options, add_survey_arguments, prepared_from_args
from jaxdipole.cli.forecast_table import format_table, kappa_shot_note
from jaxdipole.dipole.pipeline import run_prepared
from jaxdipole.dipole.report import summary_rows, velocity_response_ratio, write_outputs


def add_parser(sub) -> None:
    f = sub.add_parser("forecast", help="signal, covariance and S/N for a survey")
    add_survey_arguments(f)
    add_forecast_options(f)
    f.add_argument("--out", default="forecast_out", help="output folder (default: forecast_out)")
    f.add_argument("--no-figures", action="store_true", help="skip the figures")


def run(args) -> int:
    fc = run_prepared(prepared_from_args(args))
    rows = summary_rows(fc)
    print(format_table(rows, fc.snr_all, fc.prepared.options, fc.prepared.survey.kappa_estimator))
    if fc.prepared.options.doppler_response == "velocity":
        ratio = velocity_response_ratio(fc.prepared)
        eps = fc.prepared.survey.redshift_response
        print(
            "kappa_hat's response to kappa_v / its response to a magnification, at the bins' "
            "centres: " + ", ".join(f"{r:.3f}" for r in ratio) + " (the survey's "
            "redshift_response " + ", ".join(f"{e:+.3f}" for e in eps) + ")"
        )
    note = kappa_shot_note(fc)
    if note:
        print(f"jaxdipole: note: {note}", file=sys.stderr)
    paths = write_outputs(args.out, fc, rows)
    if not args.no_figures:
        from jaxdipole.dipole.plots import write_forecast_figures

        paths += write_forecast_figures(
            args.out, np.asarray(fc.integ.d_mpc_h), fc.result, fc.prepared.survey.z_edges
        )
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
