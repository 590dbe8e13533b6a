"""``jaxdipole kappa``: per-galaxy kappa_hat of a catalogue, its estimator calibrated and its
response measured from the catalogue itself (sizes/kappa_run.py)."""

from __future__ import annotations

import sys

from jaxdipole.cli.common import add_field_flags, check_out_dir, comma_separated, progress_bars
from jaxdipole.cli.sizes import add_catalogue_arguments
from jaxdipole.sizes.estimators.calibration import DEFAULT_STEPS
from jaxdipole.sizes.estimators.velocity import DEFAULT_Z_STEPS
from jaxdipole.sizes.kappa_run import KappaConfig, format_kappa_table, run_kappa


def _floats(option: str, text: str) -> tuple[float, ...]:
    return comma_separated(option, text, float, "numbers")


def add_parser(sub) -> None:
    k = sub.add_parser(
        "kappa",
        help="per-galaxy kappa_hat of a catalogue, calibrated on the catalogue itself",
    )
    add_catalogue_arguments(k, default=None)
    add_field_flags(k, KappaConfig, {"estimator": "--estimator"})
    k.add_argument(
        "--z-edges",
        default="0.1,0.2,0.3,0.4,0.5",
        help="redshift bin edges (default 0.1,0.2,0.3,0.4,0.5)",
    )
    add_field_flags(k, KappaConfig, {"r_max": "--r-max"})
    k.add_argument(
        "--steps",
        default=",".join(f"{s:g}" for s in DEFAULT_STEPS),
        help="de-magnification steps of the response (default "
        + ",".join(f"{s:g}" for s in DEFAULT_STEPS)
        + ")",
    )
    k.add_argument(
        "--z-steps",
        default=",".join(f"{s:g}" for s in DEFAULT_Z_STEPS),
        help="redshift steps of the response to the observed redshift (default "
        + ",".join(f"{s:g}" for s in DEFAULT_Z_STEPS)
        + "; docs/sizes.md, 'The response to a peculiar velocity')",
    )
    add_field_flags(k, KappaConfig, {"degree": "--degree", "n_boot": "--n-boot", "seed": "--seed"})
    add_field_flags(
        k,
        KappaConfig,
        {"size_response": "--size-response", "size_response_error": "--size-response-error"},
    )
    k.add_argument(
        "--carry",
        default="",
        help="catalogue columns kappa.csv carries as they are, comma-separated (e.g. "
        "TARGETID,RA,DEC); ra_deg and dec_deg are carried whenever the catalogue has them",
    )
    k.add_argument(
        "--cut",
        action="append",
        default=None,
        metavar="CUT",
        dest="cuts",
        help="a cut of the survey's own beside r < r_max and the colour box, re-applied to "
        "every de-magnified catalogue (repeatable): 'Q < HI', 'Q > LO' or 'LO < Q < HI', Q one "
        "of mag_g, mag_r, mag_z, g-r, r-z, r_half_arcsec, mu_r (docs/sizes.md)",
    )
    k.add_argument("--out", default="kappa_out", help="output folder; rerunning resumes")
    k.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    check_out_dir(args.out)
    config = KappaConfig(
        catalogue=args.catalogue,
        columns=args.columns,
        estimator=args.estimator,
        z_edges=_floats("--z-edges", args.z_edges),
        r_max=args.r_max,
        steps=_floats("--steps", args.steps),
        z_steps=_floats("--z-steps", args.z_steps),
        degree=args.degree,
        n_boot=args.n_boot,
        seed=args.seed,
        carry=tuple(c.strip() for c in args.carry.split(",")) if args.carry.strip() else (),
        size_response=args.size_response,
        size_response_error=args.size_response_error,
        cuts=tuple(args.cuts or ()),
    )
    factory, bars = progress_bars(not args.no_progress, "galaxy")

    def note(text):
        if not args.no_progress:
            print(f"jaxdipole kappa: {text}", file=sys.stderr)

    try:
        summary = run_kappa(
            config, args.out, progress=lambda t, d: factory(t, d, "kappa_hat"), note=note
        )
    finally:
        for bar in bars:
            bar.close()
    print(format_kappa_table(summary, args.out))
    return 0
