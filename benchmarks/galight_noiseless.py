"""How much of galight's size error is its optimiser's: fit noiseless versions of the
stamps of a finished `jaxdipole sizes --measurer galight` run and compare with HSM.

    python benchmarks/galight_noiseless.py galight200 [--n 12] [--mode polished|paper] [--supersampling 2]

For the first N galaxies of the run (by row): (R_fit - R_true)/R_true of galight and of
calibrated HSM on the noiseless stamp (same size, same PSF, galight given the run's rms
map and seed), and galight's error on the noisy stamp from the run. Prints each and the
rms of each column (docs/sizes.md quotes them: about 1.5 min for 12 galaxies).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from jaxdipole.sizes.imaging.stamps import make_imaging, noiseless_stamp, simulate_stamp
from jaxdipole.sizes.measurers.methods import (
    GALIGHT_MODES,
    hsm_calibration,
    measure_galight,
    measure_hsm,
)
from jaxdipole.sizes.run import galight_mode_of, load_results


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--n", type=int, default=12)
    ap.add_argument(
        "--supersampling", type=int, default=2, help="galight's model supersampling (its default 2)"
    )
    ap.add_argument(
        "--mode",
        default=None,
        choices=GALIGHT_MODES,
        help="measure_galight's mode (default: the run's)",
    )
    args = ap.parse_args(argv)
    res = load_results(Path(args.run))
    mode = args.mode or galight_mode_of(args.run)
    imaging = make_imaging()
    calib = hsm_calibration(imaging)
    rows = []
    for i in np.argsort(res["row"])[: args.n]:
        r, m, seed = float(res["r_true_arcsec"][i]), float(res["mag_r"][i]), int(res["seed"][i])
        stamp = simulate_stamp(r, m, seed, imaging)
        clean = noiseless_stamp(r, m, imaging, n_px=stamp.image.shape[0])
        np.random.seed(seed % 2**32)  # as the run seeds galight's PSO
        g = measure_galight(
            clean, stamp.rms, imaging, mode=mode, supersampling=args.supersampling
        ).r_half_arcsec
        h = measure_hsm(clean, imaging, calib).r_half_arcsec
        rows.append(((g - r) / r, (h - r) / r, (float(res["r_meas_arcsec"][i]) - r) / r))
    err = np.array(rows)
    print(
        f"(R - R_true)/R_true x 1e3: galight noiseless (mode {mode!r}), HSM noiseless, galight noisy (the run, "
        f"mode {galight_mode_of(args.run)!r})"
    )
    for e in err:
        print("  " + "  ".join(f"{x * 1e3:7.2f}" for x in e))
    print("rms x 1e3:  " + "  ".join(f"{x:7.3f}" for x in np.sqrt((err**2).mean(axis=0)) * 1e3))


if __name__ == "__main__":
    main()
