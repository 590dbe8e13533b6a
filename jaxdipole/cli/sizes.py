"""``jaxdipole sizes``: sigma_kappa per redshift bin from a catalogue and the stamps of an
imaging description (``--imaging``, default lsst-y1)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from jaxdipole.cli.common import check_out_dir, progress_bars
from jaxdipole.errors import ConfigError
from jaxdipole.sizes.estimators.summary import RESPONSE_METHODS
from jaxdipole.sizes.imaging.descriptions import DEFAULT_IMAGING, IMAGING
from jaxdipole.sizes.measurers.methods import GALIGHT_MODES, MEASURERS

if TYPE_CHECKING:
    from jaxdipole.sizes.run import SizesConfig


def add_catalogue_arguments(p, default: str | None) -> None:
    """--catalogue (required when ``default`` is None) and --columns, as `sizes` and `kappa`
    read them."""
    p.add_argument(
        "--catalogue",
        default=default,
        required=default is None,
        help="galaxy catalogue (.csv, .fits, .h5, .parquet), or 'mock' for the built-in "
        "BGS-like mock" + (" (default)" if default == "mock" else ""),
    )
    p.add_argument(
        "--columns",
        default="identity",
        help="column mapping: identity (z, mag_g, mag_r, mag_z, r_half_arcsec) or cosmodc2",
    )


def add_parser(sub) -> None:
    sz = sub.add_parser(
        "sizes",
        help="size-noise stage: sigma_kappa per bin from a catalogue and simulated imaging stamps",
    )
    add_catalogue_arguments(sz, default="mock")
    sz.add_argument(
        "--n-galaxies", type=int, default=10_000, help="galaxies to image (default 10000)"
    )
    sz.add_argument(
        "--measurer",
        default="jaxfit",
        choices=MEASURERS,
        help="size measurer: jaxfit (default, Sersic fit in JAX), hsm (calibrated moments, fastest), galight",
    )
    sz.add_argument(
        "--galight-cutout",
        type=float,
        default=0.5,
        help="fraction of the stamp side galight fits (default 0.5, +-6 R; 1 = whole stamp, 2-4x slower)",
    )
    sz.add_argument(
        "--galight-mode",
        default="polished",
        choices=GALIGHT_MODES,
        help="polished (default): every pixel supersampled, PSO refined by a simplex; paper: galight as it comes",
    )
    sz.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: all cores)"
    )
    sz.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (tcp://host:8786): run the chunks on that cluster",
    )
    sz.add_argument("--chunk", type=int, default=50, help="galaxies per file written (default 50)")
    sz.add_argument(
        "--imaging",
        default=DEFAULT_IMAGING,
        help=f"imaging description the stamps are simulated with: one of {', '.join(IMAGING)} "
        f"(default {DEFAULT_IMAGING}), or a TOML file (docs/pairings.md)",
    )
    sz.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sz.add_argument(
        "--sersic-n",
        type=float,
        default=1.5,
        help="Sersic index of the stamps (default 1.5; the paper also tries 4)",
    )
    sz.add_argument("--no-stamps", action="store_true", help="do not keep the images and rms maps")
    sz.add_argument("--no-figures", action="store_true", help="skip the figures")
    sz.add_argument(
        "--mag-cell",
        type=float,
        default=0.1,
        help="m_r width of the intrinsic-scatter cells (default 0.1)",
    )
    sz.add_argument(
        "--z-cell",
        type=float,
        default=0.01,
        help="z width of the intrinsic-scatter cells (default 0.01)",
    )
    sz.add_argument(
        "--response",
        default="auto",
        choices=RESPONSE_METHODS,
        help="how each kappa estimator's response to magnification is measured: auto (default: the "
        "galaxy model for the mock, the data response for a catalogue), data (from the catalogue "
        "itself: de-magnified and re-selected), model, injection (a catalogue deeper than the "
        "flux limit), none",
    )
    sz.add_argument(
        "--out", default="sizes_out", help="output folder; rerunning resumes (default sizes_out)"
    )
    sz.add_argument("--no-progress", action="store_true", help="no progress bar")


def config_from_args(args) -> SizesConfig:
    """The stage's SizesConfig from the parsed options."""
    # the stage's modules (0.03 s) load when it runs, not at every CLI start
    from jaxdipole.sizes.run import SizesConfig

    return SizesConfig(
        catalogue=args.catalogue,
        columns=args.columns,
        n_galaxies=args.n_galaxies,
        measurer=args.measurer,
        seed=args.seed,
        chunk=args.chunk,
        sersic_n=args.sersic_n,
        keep_stamps=not args.no_stamps,
        mag_cell=args.mag_cell,
        z_cell=args.z_cell,
        galight_cutout=args.galight_cutout,
        galight_mode=args.galight_mode,
        response=args.response,
        imaging=args.imaging,
    )


def run(args) -> int:
    check_out_dir(args.out)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"option '--workers' = {args.workers}: must be >= 1")
    config = config_from_args(args)
    from jaxdipole.cli.sizes_table import format_sizes_table
    from jaxdipole.sizes.run import run_sizes

    factory, bars = progress_bars(not args.no_progress, "galaxy")
    try:
        summary = run_sizes(
            config,
            args.out,
            workers=args.workers,
            progress_factory=factory,
            scheduler=args.scheduler,
            figures=not args.no_figures,
        )
    finally:
        for bar in bars:
            bar.close()
    print(format_sizes_table(summary, args.out))
    return 0
