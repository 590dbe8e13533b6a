"""``jaxdipole nulls``: null tests of a ``jaxdipole measure`` folder."""

from __future__ import annotations

import sys


def add_parser(sub) -> None:
    m = sub.add_parser(
        "nulls",
        help="null tests of a jaxdipole measure folder: shuffled redshifts, substitute marks "
        "(nulls.json)",
        description="Measurements that must vanish if the dipole is the Doppler signal: the "
        "number counts' redshifts shuffled among themselves, and columns of the kappa "
        "catalogue in place of kappa_hat (their regression coefficient on kappa_hat and the "
        "leak it bounds), each with chi^2 against zero on the exact kappa-noise covariance and "
        "its p-value; and splits of the kappa objects by a column, the two halves' amplitudes "
        "compared. Writes nulls.json into the measurement folder (docs/analysis.md).",
    )
    m.add_argument(
        "--measurement", required=True, help="folder of a finished jaxdipole measure run"
    )
    m.add_argument(
        "--shuffles", type=int, default=10, help="redshift shuffles (default 10; 0: none)"
    )
    m.add_argument("--seed", type=int, default=0, help="seed of the shuffles (default 0)")
    m.add_argument(
        "--mark",
        action="append",
        default=[],
        metavar="COLUMN",
        dest="marks",
        help="a column of the kappa catalogue's file to measure in place of kappa_hat (repeatable)",
    )
    m.add_argument(
        "--split",
        action="append",
        default=[],
        metavar="COLUMN",
        dest="splits",
        help="a column of the kappa catalogue's file that splits its objects in two (weighted "
        "median per bin, or its two values), each half fitted for A_D with the options of the "
        "measurement's fit.json (repeatable)",
    )
    m.add_argument(
        "--out", default=None, help="folder for nulls.json (default: the measurement folder)"
    )


def run(args) -> int:
    from jaxdipole.measure.nulls import NullConfig, run_nulls

    config = NullConfig(
        shuffles=args.shuffles, seed=args.seed, marks=tuple(args.marks), splits=tuple(args.splits)
    )
    result = run_nulls(
        args.measurement,
        config,
        out=args.out,
        note=lambda text: print(f"jaxdipole: {text}", file=sys.stderr),
    )
    print(_table(result))
    print(f"wrote {args.out or args.measurement}/nulls.json")
    return 0


def _table(result: dict) -> str:
    lines = ["null test (chi^2 against zero, exact kappa-noise covariance)"]
    if "shuffles" in result:
        sh = result["shuffles"]
        for r in sh["runs"]:
            lines.append(
                f"  shuffle {r['shuffle']:3d}: chi^2 {r['chi2']:7.1f} / {r['dof']}, "
                f"p = {r['p_value']:.3f}"
            )
        lines.append(
            f"  all {len(sh['runs'])} shuffles: chi^2 {sh['chi2_sum']:.1f} / {sh['dof_sum']}, "
            f"p = {sh['p_value']:.3f}"
        )
    for name, r in result["marks"].items():
        beta = ", ".join(f"{b:.3g}" for b in r["beta"])
        lines.append(
            f"  mark {name}: chi^2 {r['chi2']:.1f} / {r['dof']}, p = {r['p_value']:.3f}; "
            f"beta per bin {beta}"
        )
    for name, r in result.get("splits", {}).items():
        lo, hi = r["halves"]["low"], r["halves"]["high"]
        lines.append(
            f"  split {name}: A_D {lo['A_D']:.3f} +- {lo['A_D_error']:.3f} (low) against "
            f"{hi['A_D']:.3f} +- {hi['A_D_error']:.3f} (high), z = {r['z']:+.2f}, "
            f"p = {r['p_value']:.3f}"
        )
    return "\n".join(lines)
