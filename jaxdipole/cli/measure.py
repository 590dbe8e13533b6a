"""``jaxdipole measure``: the dipole estimator on sky catalogues with randoms."""

from __future__ import annotations

import sys

from jaxdipole.cli.common import (
    check_out_dir,
    comma_separated,
    load_survey,
    progress_bars,
)
from jaxdipole.errors import ConfigError
from jaxdipole.survey import PRESETS

KINDS = ("numbers", "randoms", "kappa")


def add_parser(sub) -> None:
    m = sub.add_parser(
        "measure",
        help="xi_dip(d) per redshift bin from number-count, random and kappa catalogues",
        description="The paper's dipole estimator on sky catalogues, normalised by random "
        "pairs, with the end-point line of sight at the number-count galaxy "
        "(docs/physics.md section 12). Catalogues: CSV, FITS, HDF5 or Parquet with columns "
        "ra_deg, dec_deg, z, [weight] (numbers, randoms) and ra_deg, dec_deg, z, kappa_hat, "
        "[weight] (kappa). Redshift bins, separations, bin width and cosmology come from the "
        "survey (--preset / --config) unless given.",
    )
    m.add_argument("--numbers", required=True, help="number-count catalogue (RA, Dec, z, weight)")
    m.add_argument("--randoms", required=True, help="randoms of the number-count catalogue")
    m.add_argument("--kappa", required=True, help="kappa catalogue (RA, Dec, z, kappa_hat, weight)")
    for kind in KINDS:
        m.add_argument(
            f"--{kind}-columns",
            default=None,
            help=f"the {kind} file's column names, ours=theirs, e.g. ra_deg=RA,dec_deg=DEC",
        )
    src = m.add_mutually_exclusive_group()
    src.add_argument(
        "--preset",
        default=None,
        help=f"built-in survey whose bins, separations, l_p and cosmology are used (default "
        f"{PRESETS[0]})",
    )
    src.add_argument("--config", default=None, help="TOML survey file (docs/conventions.md)")
    m.add_argument("--z-edges", default=None, help="comma-separated redshift-bin edges")
    m.add_argument(
        "--separations", default=None, help="comma-separated separation-bin centres [Mpc/h]"
    )
    m.add_argument(
        "--width", type=float, default=None, help="separation-bin width [Mpc/h] (default l_p)"
    )
    m.add_argument(
        "--method",
        default="hybrid",
        choices=("hybrid", "grid", "pairs"),
        help="hybrid: exact pairs for the separation bins below --exact-below, FFT on the "
        "grid of --cell above (default); grid: FFT for every bin; pairs: exact pair count for "
        "every bin (small catalogues)",
    )
    m.add_argument(
        "--exact-below",
        type=float,
        default=25.0,
        help="hybrid: separation bins with d + width/2 at most this [Mpc/h] by exact pairs "
        "(default 25)",
    )
    m.add_argument("--cell", type=float, default=4.0, help="grid cell [Mpc/h] (default 4)")
    m.add_argument(
        "--noise-errors",
        action="store_true",
        help="also the exact kappa-noise covariance of xi per bin (xi_noise_err; the noise "
        "variance per object from kappa_hat's scatter; docs/physics.md section 13)",
    )
    m.add_argument(
        "--jackknife",
        type=int,
        default=0,
        metavar="N",
        help="N equal-area jackknife regions from the randoms (0: none; 100 or more for a "
        "covariance): xi with each region left out and the jackknife covariance per bin "
        "(xi_jackknife_err); docs/analysis.md",
    )
    m.add_argument(
        "--jackknife-cross",
        default="mohammad-percival",
        choices=("mohammad-percival", "delete-one"),
        help="weight of the pairs with one end in the region left out: mohammad-percival "
        "(n / (2 + sqrt(2) (n - 1)) for n regions; default) or delete-one (1)",
    )
    m.add_argument("--out", default="measure_out", help="output folder; rerunning resumes")
    m.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from jaxdipole.measure.estimator import MeasureConfig
    from jaxdipole.measure.run import run_measure
    from jaxdipole.sky.catalogues import parse_mapping

    check_out_dir(args.out)
    survey, cosmo = load_survey(args)
    z_edges = (
        survey.z_edges
        if args.z_edges is None
        else comma_separated("--z-edges", args.z_edges, float, "numbers")
    )
    d = (
        survey.separations_mpc_h
        if args.separations is None
        else comma_separated("--separations", args.separations, float, "numbers [Mpc/h]")
    )
    config = MeasureConfig(
        z_edges=z_edges,
        d_mpc_h=d,
        width_mpc_h=survey.l_p_mpc_h if args.width is None else args.width,
        method=args.method,
        exact_below_mpc_h=args.exact_below,
        cell_mpc_h=args.cell,
        noise_errors=args.noise_errors,
        jackknife=args.jackknife,
        jackknife_cross=args.jackknife_cross,
    )
    mappings = {}
    for kind in KINDS:
        try:
            mappings[kind] = parse_mapping(getattr(args, f"{kind}_columns"))
        except ConfigError as exc:
            raise ConfigError(f"option '--{kind}-columns': {exc}") from None
    paths = {kind: getattr(args, kind) for kind in KINDS}
    factory, bars = progress_bars(not args.no_progress, "z bin")
    update = factory(config.n_bins, 0, "measure")
    try:
        summary = run_measure(
            paths,
            mappings,
            cosmo,
            config,
            args.out,
            on_bin=None if update is None else (lambda i, path: update(1)),
        )
    finally:
        for bar in bars:
            bar.close()
    for kind, skipped in summary["rows_skipped"].items():
        for why, n in skipped.items():
            print(f"jaxdipole: note: {kind} catalogue: {n} rows skipped, {why}", file=sys.stderr)
    print(_table(summary))
    print(f"wrote {args.out}/measure.json, {args.out}/measure.csv")
    return 0


def _table(summary) -> str:
    d = summary["config"]["d_mpc_h"]
    lines = [
        f"xi_dip(d) per redshift bin (end-point line of sight; footprint "
        f"{summary['footprint_area_deg2']:.0f} deg^2 from the randoms)",
        f"{'z range':>11} {'N_D':>9} {'N_R':>9} {'N_K':>9}  "
        + " ".join(f"d={d[j]:g}" for j in _shown(d)),
    ]
    for b in summary["bins"]:
        lines.append(
            f"{b['z_lo']:5.2f}-{b['z_hi']:<5.2f} {b['n_numbers']:9d} {b['n_randoms']:9d} "
            f"{b['n_kappa']:9d}  " + " ".join(f"{b['xi'][j]:+.3e}" for j in _shown(d))
        )
    return "\n".join(lines)


def _shown(d) -> list[int]:
    """At most five separations for the printed table (all are in the files)."""
    n = len(d)
    return sorted({0, n // 4, n // 2, (3 * n) // 4, n - 1}) if n > 5 else list(range(n))
