"""Compare two `jaxdipole sizes` runs on the same galaxies (same catalogue, seed and
--n-galaxies, different --measurer), galaxy by galaxy and per redshift bin.

    jaxdipole sizes --n-galaxies 200 --measurer hsm --out sizes_hsm200
    jaxdipole sizes --n-galaxies 200 --measurer galight --out sizes_galight200
    python benchmarks/compare_measurers.py sizes_hsm200 sizes_galight200 [--out benchmarks/results_measurers.json]

Compares the galaxies both runs hold (a run still in progress covers a subset). Prints,
per bin: galaxies, failures of each, sigma_kappa,measured of each and their ratio
(the required check: within 20%); and over all galaxies measured by both, the rms and the
largest |R_a - R_b| / R_true.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from jaxdipole.sizes.estimators.scatter import measured_scatter
from jaxdipole.sizes.run import load_results


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("run_a")
    ap.add_argument("run_b")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    a, b = load_results(Path(args.run_a)), load_results(Path(args.run_b))
    # a run still in progress covers a subset: compare the galaxies both have
    common = np.intersect1d(a["row"], b["row"])
    a = {k: v[np.isin(a["row"], common)] for k, v in a.items()}
    b = {k: v[np.isin(b["row"], common)] for k, v in b.items()}
    if len(common) == 0 or not np.array_equal(a["seed"], b["seed"]):
        sys.exit(
            "the two runs share no galaxy with the same seed (same catalogue, seed and --n-galaxies needed)"
        )
    cfg = json.loads((Path(args.run_a) / "sizes_config.json").read_text())
    edges = cfg["z_edges"]
    ra = measured_scatter(
        a["z"], a["r_true_arcsec"], a["r_meas_arcsec"], a["ok"].astype(bool), edges
    )
    rb = measured_scatter(
        b["z"], b["r_true_arcsec"], b["r_meas_arcsec"], b["ok"].astype(bool), edges
    )
    both = a["ok"].astype(bool) & b["ok"].astype(bool)
    diff = (a["r_meas_arcsec"][both] - b["r_meas_arcsec"][both]) / a["r_true_arcsec"][both]
    bins = []
    print(
        f"{'z bin':>11} {'N':>5} {'fail a':>6} {'fail b':>6} {'sig a':>8} {'sig b':>8} {'a/b':>6}"
    )
    for i, (x, y) in enumerate(zip(ra, rb)):
        ratio = x[2] / y[2] if y[2] else float("nan")
        bins.append(
            {
                "z_lo": edges[i],
                "z_hi": edges[i + 1],
                "n": x[0],
                "failed_a": x[1],
                "failed_b": y[1],
                "sigma_a": x[2],
                "sigma_b": y[2],
                "ratio_a_over_b": ratio,
            }
        )
        print(
            f"{edges[i]:5.2f}-{edges[i + 1]:<5.2f} {x[0]:5d} {x[1]:6d} {y[1]:6d} {x[2]:8.4f} {y[2]:8.4f} {ratio:6.2f}"
        )
    res = {
        "run_a": args.run_a,
        "run_b": args.run_b,
        "n_both": int(both.sum()),
        "bins": bins,
        "rms_diff_over_true": float(np.sqrt(np.mean(diff**2))),
        "max_abs_diff_over_true": float(np.max(np.abs(diff))),
    }
    print(
        f"measured by both: {res['n_both']}; |R_a - R_b|/R_true rms {res['rms_diff_over_true']:.4f}, "
        f"max {res['max_abs_diff_over_true']:.4f}"
    )
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
