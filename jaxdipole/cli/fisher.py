"""``jaxdipole fisher``: errors on f per bin and on gamma for the dipole, clustering, both."""

from __future__ import annotations

from pathlib import Path

from jaxdipole.cli.common import (
    add_forecast_options,
    add_survey_arguments,
    cut_separations,
    prepared_from_args,
)
from jaxdipole.fisher.report import format_fisher_table, plot_ellipses, write_fisher_outputs
from jaxdipole.fisher.run import check_b_prior, run_fisher


def add_parser(sub) -> None:
    fi = sub.add_parser(
        "fisher", help="Fisher errors on f per bin and on gamma: dipole, clustering, both"
    )
    add_survey_arguments(fi)
    add_forecast_options(fi)
    fi.add_argument(
        "--b-prior",
        type=float,
        default=0.1,
        help="fractional Gaussian prior on b for the dipole alone (default 0.1)",
    )
    fi.add_argument(
        "--d-min-clustering",
        type=float,
        default=None,
        metavar="MPC_H",
        help="smallest separation of the clustering multipoles [Mpc/h] (default: the survey's first)",
    )
    fi.add_argument(
        "--no-cross", action="store_true", help="drop the clustering-dipole cross-covariance"
    )
    fi.add_argument(
        "--cov-term", action="store_true", help="add (1/2) Tr(C^-1 dC C^-1 dC) (see docs/fisher.md)"
    )
    fi.add_argument(
        "--no-response-calibration",
        action="store_true",
        help="take the kappa response as exact (default: its measured error, where the survey "
        "or --sigma-kappa file gives one, is a nuisance amplitude per bin)",
    )
    fi.add_argument("--out", default="fisher_out", help="output folder (default fisher_out)")
    fi.add_argument("--no-figures", action="store_true", help="skip the ellipse figure")


def run(args) -> int:
    check_b_prior(args.b_prior)  # before the preparation, which is the slow part
    prep = prepared_from_args(args, cut=False)  # each probe masks its own cut
    cut_separations(prep.survey, args.d_min_clustering, "d_min_clustering_mpc_h", keep_below=True)
    res = run_fisher(
        prep,
        b_prior_frac=args.b_prior,
        cross=not args.no_cross,
        cov_term=args.cov_term,
        d_min_dipole_mpc_h=args.d_min,
        d_min_clustering_mpc_h=args.d_min_clustering,
        response_calibration=not args.no_response_calibration,
    )
    print(format_fisher_table(res, prep.survey))
    paths = write_fisher_outputs(args.out, res)
    if not args.no_figures:
        paths.append(Path(args.out) / "fisher_ellipses.png")
        plot_ellipses(res, paths[-1])
    print(
        "wrote "
        + ", ".join(str(p) for p in paths[:2])
        + f" and {len(paths) - 2} more in {args.out}"
    )
    return 0
