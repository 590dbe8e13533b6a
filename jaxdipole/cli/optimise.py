"""``jaxdipole optimise``: survey design by gradients at a fixed number of spectra."""

from __future__ import annotations

from jaxdipole.cli.common import (
    add_forecast_options,
    add_survey_arguments,
    cut_separations,
    load_survey,
    prepared_from_args,
)
from jaxdipole.design.optimise import OBJECTIVES, OptimiseConfig
from jaxdipole.design.report import format_summary
from jaxdipole.design.run import run_optimise
from jaxdipole.errors import ConfigError


def add_parser(sub) -> None:
    op = sub.add_parser(
        "optimise",
        help="survey design by gradients (optax): magnitude limit vs area at fixed spectra",
    )
    add_survey_arguments(op)
    add_forecast_options(op)
    op.add_argument(
        "--objective",
        default="snr",
        choices=OBJECTIVES,
        help="maximise the combined S/N (default), or minimise sigma(f)/f in --f-bin, or sigma(gamma)",
    )
    op.add_argument(
        "--f-bin", type=int, default=0, help="redshift bin of --objective sigma_f (default 0)"
    )
    op.add_argument(
        "--probe",
        default="dipole",
        choices=("dipole", "both"),
        help="for sigma_f/sigma_gamma: dipole (with --b-prior) or dipole+clustering",
    )
    op.add_argument(
        "--d-min-clustering",
        type=float,
        default=None,
        metavar="MPC_H",
        help="with --probe both: smallest separation of the clustering multipoles [Mpc/h]",
    )
    op.add_argument(
        "--b-prior",
        type=float,
        default=0.1,
        help="fractional Gaussian prior on each b (default 0.1)",
    )
    op.add_argument(
        "--free-lp",
        action="store_true",
        help="also optimise the cell size l_p (refused under --noise cell)",
    )
    op.add_argument(
        "--free-edges",
        action="store_true",
        help="also move the inner redshift bin edges (outer edges fixed)",
    )
    op.add_argument(
        "--min-width",
        type=float,
        default=0.02,
        help="narrowest redshift bin with --free-edges (default 0.02)",
    )
    op.add_argument(
        "--area-max",
        type=float,
        default=None,
        help="largest area allowed, deg^2 (default 18000, LSST's footprint; with --pairing the "
        "smaller of its sample's and its imaging's footprints)",
    )
    op.add_argument(
        "--m-max", type=float, default=21.0, help="faintest r limit allowed (default 21)"
    )
    op.add_argument(
        "--no-response-calibration",
        action="store_true",
        help="for sigma_f/sigma_gamma: take the kappa response as exact (default: an amplitude "
        "per bin with the prior the design's own area gives, where the survey has one)",
    )
    op.add_argument("--steps", type=int, default=150, help="optax Adam steps (default 150)")
    op.add_argument("--lr", type=float, default=0.1, help="Adam learning rate (default 0.1)")
    op.add_argument(
        "--grid", type=int, default=25, help="points of the vmap grid-scan check (default 25)"
    )
    op.add_argument("--out", default="optimise_out", help="output folder (default optimise_out)")
    op.add_argument("--no-figures", action="store_true", help="skip the convergence figure")


def run(args) -> int:
    if args.grid < 3:
        raise ConfigError(f"option '--grid' = {args.grid}: must be >= 3")
    extra = {} if args.area_max is None else {"area_max_deg2": args.area_max}
    if args.pairing:
        from jaxdipole.compare.pairings import load_pairing
        from jaxdipole.sizes.imaging.descriptions import load_imaging

        pairing = load_pairing(args.pairing)
        sample = pairing.sample
        if sample.r_max is None:
            raise ConfigError(
                f"option '--pairing' = {args.pairing!r}: sample {sample.name!r} is not described "
                "by the galaxy model the optimiser follows (its kappa noise is given per bin)"
            )
        extra["m_fiducial"] = sample.r_max  # the design starts at the sample's own flux limit
        if args.area_max is None:  # the surveys cannot overlap beyond either footprint
            footprints = [sample.footprint_area_deg2] + [
                load_imaging(r.imaging).imaging.footprint_area_deg2 for r in pairing.regions
            ]
            extra["area_max_deg2"] = min(footprints)
    config = OptimiseConfig(
        **extra,
        objective=args.objective,
        f_bin=args.f_bin,
        probe=args.probe,
        b_prior_frac=args.b_prior,
        response_calibration=not args.no_response_calibration,
        free_lp=args.free_lp,
        free_edges=args.free_edges,
        min_width=args.min_width,
        m_max=args.m_max,
        steps=args.steps,
        learning_rate=args.lr,
        d_min_dipole_mpc_h=args.d_min,
        d_min_clustering_mpc_h=args.d_min_clustering,
    )
    clustering = args.objective != "snr" and args.probe == "both"
    if args.d_min_clustering is not None:
        if not clustering:
            raise ConfigError(
                f"option '--d-min-clustering' = {args.d_min_clustering:g}: only with "
                "--probe both and --objective sigma_f or sigma_gamma (the clustering multipoles)"
            )
        cut_separations(load_survey(args)[0], args.d_min_clustering, "d_min_clustering_mpc_h", True)
    # the separations both probes need are kept; each Fisher probe masks its own cut
    prep = prepared_from_args(args, cut=not clustering)
    summary = run_optimise(prep, config, args.out, n_grid=args.grid, figures=not args.no_figures)
    print(format_summary(summary))
    print("wrote " + ", ".join(summary["paths"]))
    return 0
