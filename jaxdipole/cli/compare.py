"""``jaxdipole compare``: S/N and the dipole's Fisher errors for survey pairings."""

from __future__ import annotations

from pathlib import Path

from jaxdipole._options import group_from_flat, option_fields
from jaxdipole.cli.common import FORECAST_FLAGS, add_forecast_options, check_out_dir, flag_dest
from jaxdipole.compare.pairings import PAIRINGS, shipped_noise_table
from jaxdipole.compare.report import format_compare_table, plot_compare
from jaxdipole.compare.run import CompareConfig, run_compare
from jaxdipole.compare.samples import SAMPLE_ESTIMATORS
from jaxdipole.dipole.options import OWN, Footprint, ForecastOptions
from jaxdipole.errors import ConfigError


def add_parser(sub) -> None:
    co = sub.add_parser(
        "compare",
        help="S/N, sigma(f)/f and sigma(gamma) for survey pairings (default: all presets)",
    )
    co.add_argument(
        "pairings",
        nargs="*",
        help=f"pairing names or TOML files (default: all of {', '.join(PAIRINGS)})",
    )
    co.add_argument(
        "--estimator",
        default="optimal",
        choices=SAMPLE_ESTIMATORS,
        help="kappa estimator: optimal (sizes, magnitude, colour; default) or optimal-sigma-v",
    )
    add_forecast_options(co)
    for action in co._actions:  # compare's --footprint takes 'own' only
        if action.dest == "footprint":
            action.metavar = "own"
            action.help = (
                "'own': each pairing region through its own footprint where its file names "
                "one (desi-bgs-x-des: des-decals; the DESI x LSST pairings: the stand-in "
                "desi-lsst-proxy), with that footprint's area; the others keep the slab "
                "(default: none, every region a slab of its area)"
            )
    co.add_argument(
        "--b-prior", type=float, default=0.1, help="fractional prior on b (default 0.1)"
    )
    co.add_argument(
        "--run-sizes",
        action="store_true",
        help="recompute each imaging description's measurement noise with jaxdipole sizes "
        "(slow) instead of the shipped table",
    )
    co.add_argument(
        "--sizes-galaxies",
        type=int,
        default=1500,
        help="with --run-sizes: galaxies per description (default 1500, the shipped table's)",
    )
    co.add_argument("--out", default="compare_out", help="output folder (default compare_out)")
    co.add_argument("--no-figures", action="store_true", help="skip the figure")


def run(args) -> int:
    check_out_dir(args.out)
    # compare's --footprint: 'own' (each region's own footprint), not one for every pairing,
    # with its windows, which CompareConfig hands to the regions that have a footprint
    values = {key: getattr(args, flag_dest(flag)) for key, flag, _ in FORECAST_FLAGS}
    own = {k: values.pop(k) for k, _ in option_fields(Footprint)}
    footprint = own["footprint"]
    options = ForecastOptions.from_flat(values)
    options.refuse_forecast_only("compare (it runs the Fisher matrices)")
    if footprint is not None and footprint != OWN:
        raise ConfigError(
            f"compare --footprint {footprint}: one footprint for every pairing is not "
            "theirs; `compare --footprint own` sees each pairing region through its own "
            "footprint (where its file names one): use `jaxdipole forecast --footprint` for "
            "one survey"
        )
    names = tuple(args.pairings) or PAIRINGS
    if len(set(names)) != len(names):
        raise ConfigError(f"pairings {list(names)}: a pairing is named twice")
    if args.run_sizes:
        from jaxdipole.compare.pairings import load_pairing
        from jaxdipole.data.make_imaging_noise import measure_table

        imaging = sorted({r.imaging for n in names for r in load_pairing(n).regions})
        table = measure_table(imaging, args.sizes_galaxies, Path(args.out) / "sizes")
    else:
        table = shipped_noise_table()
    config = CompareConfig(
        pairings=names,
        estimator=args.estimator,
        d_min_mpc_h=args.d_min,
        b_prior_frac=args.b_prior,
        options=options,
        footprint=group_from_flat(Footprint, own, own, "compare option", OWN),
    )

    def progress(res):
        print(
            f"  {res['pairing']}: S/N {res['snr_total']:.2f}, sigma(gamma) {res['sigma_gamma']:.2f}"
        )

    summary = run_compare(config, args.out, table, progress=progress)
    out = Path(args.out)
    print(format_compare_table(summary))
    written = [out / "compare.json", out / "compare.md"]
    if not args.no_figures:
        written.append(plot_compare(summary, out / "compare.png"))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
