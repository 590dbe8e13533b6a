"""``jaxdipole fit``: the dipole's amplitude A_D from a ``jaxdipole measure`` folder."""

from __future__ import annotations

import sys

from jaxdipole.cli.common import comma_separated, load_survey
from jaxdipole.survey import PRESETS


def add_parser(sub) -> None:
    from jaxdipole.measure.fit import COVARIANCES, DOPPLER_RESPONSES, POWERS

    m = sub.add_parser(
        "fit",
        help="A_D per redshift bin and combined from a jaxdipole measure folder (fit.json)",
        description="Generalised least squares of the measured xi_dip(d) on the linear-theory "
        "template for the measurement's own footprint, n(z) and kappa positions, with kappa_hat's "
        "response to a Doppler convergence, and the measurement's jackknife (or exact noise) "
        "covariance with the Hartlap factor. Writes fit.json into the measurement folder "
        "(docs/analysis.md).",
    )
    m.add_argument(
        "--measurement", required=True, help="folder of a finished jaxdipole measure run"
    )
    src = m.add_mutually_exclusive_group()
    src.add_argument(
        "--preset",
        default=None,
        help=f"built-in survey whose bias b0 is the template's (default {PRESETS[0]})",
    )
    src.add_argument("--config", default=None, help="TOML survey file (docs/conventions.md)")
    m.add_argument(
        "--bias-b0",
        type=float,
        default=None,
        metavar="B0",
        help="number-count bias b(z) = b0 / D(z) (default: the survey's)",
    )
    m.add_argument(
        "--redshift-response",
        default=None,
        help="epsilon_z per redshift bin, comma-separated (default: the kappa.json beside the "
        "measurement's kappa catalogue)",
    )
    m.add_argument(
        "--doppler-response",
        default="velocity",
        choices=DOPPLER_RESPONSES,
        help="velocity: kappa_hat's response to a Doppler convergence, with epsilon_z "
        "(default); magnification: kappa_hat = kappa_v",
    )
    m.add_argument(
        "--covariance",
        default="jackknife",
        choices=COVARIANCES,
        help="jackknife: measure --jackknife's (default); noise: the exact kappa-noise part "
        "alone (measure --noise-errors; a lower bound on the error); file: --covariance-file's",
    )
    m.add_argument(
        "--covariance-file",
        default=None,
        metavar="PATH",
        help="with --covariance file: a .npy covariance of xi, [n_bins, n_d, n_d] or joint "
        "[n_bins n_d, n_bins n_d], e.g. the mean over mocks of the survey (docs/analysis.md)",
    )
    m.add_argument(
        "--covariance-samples",
        type=int,
        default=0,
        metavar="N",
        help="the number of mocks --covariance-file comes from, for the Hartlap factor "
        "(default 0: exact, no factor)",
    )
    m.add_argument(
        "--power", default="camb-emu", choices=POWERS, help="linear P(k) of the template"
    )
    m.add_argument(
        "--smoothing",
        type=float,
        default=0.0,
        metavar="R",
        help="Gaussian smoothing R of the number counts in the template [Mpc/h] (default 0, "
        "for data; a mock's own where its density is smoothed)",
    )
    m.add_argument(
        "--d-min",
        type=float,
        default=None,
        help="smallest separation fitted [Mpc/h] (default: all)",
    )
    m.add_argument(
        "--n-numbers",
        type=int,
        default=2000,
        metavar="N",
        help="number-count positions per bin of the template's pair Monte Carlo (default 2000)",
    )
    m.add_argument(
        "--n-kappa",
        type=int,
        default=20000,
        metavar="N",
        help="kappa positions per bin of the template's pair Monte Carlo (default 20000)",
    )
    m.add_argument("--seed", type=int, default=0, help="seed of the template's subsamples")
    m.add_argument(
        "--out", default=None, help="folder for fit.json (default: the measurement folder)"
    )


def run(args) -> int:
    from jaxdipole.measure.fit import FitConfig
    from jaxdipole.measure.fit_run import (
        read_measurement_summary,
        redshift_response_of,
        run_fit,
    )

    survey, _ = load_survey(args)
    summary = read_measurement_summary(args.measurement)
    eps, source = None, "not used"
    if args.doppler_response == "velocity":
        if args.redshift_response is not None:
            eps = comma_separated("--redshift-response", args.redshift_response, float, "numbers")
            source = "--redshift-response"
        else:
            eps, source = redshift_response_of(summary)
            if eps is None:
                print(f"jaxdipole: note: redshift response: {source}", file=sys.stderr)
    config = FitConfig(
        bias_b0=survey.bias_b0 if args.bias_b0 is None else args.bias_b0,
        redshift_response=eps,
        doppler_response=args.doppler_response,
        covariance=args.covariance,
        covariance_file=args.covariance_file,
        covariance_samples=args.covariance_samples,
        power=args.power,
        smoothing_mpc_h=args.smoothing,
        d_min_mpc_h=args.d_min,
        n_numbers=args.n_numbers,
        n_kappa=args.n_kappa,
        seed=args.seed,
    )
    result = run_fit(
        args.measurement,
        config,
        out=args.out,
        note=lambda text: print(f"jaxdipole: {text}", file=sys.stderr),
        summary=summary,
    )
    print(_table(result, source))
    print(f"wrote {args.out or args.measurement}/fit.json")
    return 0


def _table(result: dict, source: str) -> str:
    fit, cov = result["fit"], result["covariance"]
    eps = result["template"]["redshift_response"]
    lines = [
        f"A_D (template x A_D; {cov['kind']} covariance"
        + (f", {cov['n_regions']} regions, Hartlap factor" if "n_regions" in cov else "")
        + f"; Doppler response {result['fit_options']['doppler_response']}, epsilon_z from "
        f"{source})",
        f"{'z bin':>11}  {'epsilon_z':>9}  {'A_D':>7}  {'error':>6}  {'chi2/dof':>9}  {'S/N':>5}",
    ]
    for row, e in zip(fit["bins"], eps):
        lines.append(
            f"{row['z_lo']:.2f}-{row['z_hi']:.2f}  {e:9.3f}  {row['A_D']:7.3f}  "
            f"{row['A_D_error']:6.3f}  {row['chi2']:5.1f}/{row['dof']:<3d}  "
            f"{abs(row['A_D']) / row['A_D_error']:5.2f}"
        )
    c = fit["combined"]
    lines.append(
        f"{'combined':>11}  {'':9}  {c['A_D']:7.3f}  {c['A_D_error']:6.3f}  "
        f"{c['chi2']:5.1f}/{c['dof']:<3d}  {abs(c['A_D']) / c['A_D_error']:5.2f}"
    )
    return "\n".join(lines)
