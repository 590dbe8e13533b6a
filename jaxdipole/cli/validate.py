"""``jaxdipole validate``: Gaussian-box simulations against the analytic signal and covariance."""

from __future__ import annotations

from jaxdipole.cli.common import check_out_dir, comma_separated, progress_bars
from jaxdipole.errors import ConfigError
from jaxdipole.survey import PRESETS
from jaxdipole.validation.report import format_validation_table, write_validation_outputs
from jaxdipole.validation.run import ValidationConfig, run_validation


def add_parser(sub) -> None:
    v = sub.add_parser(
        "validate", help="Gaussian-box simulations against the analytic signal and covariance"
    )
    v.add_argument(
        "--preset",
        default=PRESETS[0],
        help=f"survey whose bins are simulated (default {PRESETS[0]})",
    )
    v.add_argument(
        "--bins",
        default=None,
        help="comma-separated redshift-bin indices (default 0,2: nbar l_p^3 ~ 1 and ~ 0.07)",
    )
    v.add_argument(
        "--n-side", type=int, default=None, help="cells per box side (default 128: a 512 Mpc/h box)"
    )
    v.add_argument("--realisations", type=int, default=None, help="boxes per bin (default 200)")
    v.add_argument(
        "--d-max",
        type=float,
        default=None,
        help="largest separation [Mpc/h] (default 250; < half the box)",
    )
    v.add_argument("--chunk", type=int, default=None, help="boxes per file written (default 10)")
    v.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    v.add_argument(
        "--counts",
        default="unclustered",
        choices=("unclustered", "clustered"),
        help="galaxy counts: Poisson about nbar (default) or about nbar (1 + Delta), clipped at 0",
    )
    v.add_argument(
        "--shells",
        default="contiguous",
        choices=("contiguous", "paper"),
        help="separation bins: contiguous (default, width 10 Mpc/h, as the forecast's default) "
        "or paper (width l_p)",
    )
    v.add_argument(
        "--quick", action="store_true", help="small try: 32^3 cells, d <= 50 Mpc/h, 50 boxes"
    )
    v.add_argument(
        "--magnified",
        action="store_true",
        help="the kappa estimators' response instead: galaxies with sizes and fluxes from the "
        "mock, magnified by the box's kappa, selected at r < 19.5 (default bin 0, 64^3 cells, "
        "d <= 100 Mpc/h, 200 boxes)",
    )
    v.add_argument(
        "--out",
        default="validate_out",
        help="output folder; rerunning resumes (default validate_out)",
    )
    v.add_argument("--no-figures", action="store_true", help="skip the figures")
    v.add_argument("--no-progress", action="store_true", help="no progress bar")


def _parse_bins(text):
    return comma_separated("--bins", text, int, "integers, e.g. 0,2")


def _config_fields(args) -> dict:
    """The box, separation and run fields given on the command line (over --quick's)."""
    base = dict(n_side=32, d_max_mpc_h=50.0, n_realisations=50) if args.quick else {}
    given = {
        "bins": None if args.bins is None else _parse_bins(args.bins),
        "n_side": args.n_side,
        "n_realisations": args.realisations,
        "d_max_mpc_h": args.d_max,
        "chunk": args.chunk,
        "shells": args.shells,
    }
    base.update({k: v for k, v in given.items() if v is not None})
    if args.preset not in PRESETS:
        raise ConfigError(
            f"option '--preset' = {args.preset!r}: must be one of {', '.join(PRESETS)}"
        )
    return base


def _with_progress(runner, config, args):
    factory, bars = progress_bars(not args.no_progress, "box")
    try:
        return runner(config, args.out, progress_factory=factory)
    finally:
        for bar in bars:
            bar.close()


def run(args) -> int:
    check_out_dir(args.out)
    if args.magnified:
        return _run_magnified(args)
    config = ValidationConfig(
        preset=args.preset, seed=args.seed, counts=args.counts, **_config_fields(args)
    )
    summary = _with_progress(run_validation, config, args)
    print(format_validation_table(summary))
    paths = write_validation_outputs(args.out, summary, figures=not args.no_figures)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _run_magnified(args) -> int:
    from jaxdipole.validation.magnified import MagnifiedConfig, format_magnified, run_magnified

    if args.counts != "unclustered":
        raise ConfigError(
            "option '--counts' with --magnified: the magnified check uses unclustered counts"
        )
    config = MagnifiedConfig(preset=args.preset, seed=args.seed, **_config_fields(args))
    summary = _with_progress(run_magnified, config, args)
    print(format_magnified(summary))
    print(f"wrote {args.out}/magnified.json")
    return 0
