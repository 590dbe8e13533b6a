"""Is galight's extra scatter its optimiser's? Refit the galaxies of a finished
`jaxdipole sizes --measurer galight` run with PSO 'deep' (100 particles x 150 iterations
against 'shallow' 50 x 50) and compare both with calibrated HSM, galaxy by galaxy.

    python benchmarks/galight_depth.py galight200 --z 0.2 0.3 --n 30

For the first N galaxies (by row) with z in [z_lo, z_hi): sigma_kappa,measured of HSM,
galight shallow (from the run) and galight deep on the same noisy stamps (same seeds), and
the rms of (R_a - R_b)/R_true between them. If deep moves galight towards HSM, the
shallow fit's extra scatter is convergence, not pixel noise (docs/sizes.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from jaxdipole.sizes.imaging.stamps import make_imaging, simulate_stamp
from jaxdipole.sizes.measurers.methods import hsm_calibration, measure_galight, measure_hsm
from jaxdipole.sizes.run import galight_mode_of, load_results


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--z", type=float, nargs=2, default=(0.2, 0.3))
    ap.add_argument("--n", type=int, default=30)
    args = ap.parse_args(argv)
    res = load_results(Path(args.run))
    mode = galight_mode_of(args.run)  # deep and the run's shallow fits differ in nothing else
    imaging = make_imaging()
    calib = hsm_calibration(imaging)
    sel = [i for i in np.argsort(res["row"]) if args.z[0] <= res["z"][i] < args.z[1]][: args.n]
    out = []
    for k, i in enumerate(sel):
        r, m, seed = float(res["r_true_arcsec"][i]), float(res["mag_r"][i]), int(res["seed"][i])
        stamp = simulate_stamp(r, m, seed, imaging)
        np.random.seed(seed % 2**32)  # as the run seeds galight's PSO
        deep = measure_galight(
            stamp.image, stamp.rms, imaging, mode=mode, level="deep"
        ).r_half_arcsec
        hsm = measure_hsm(stamp.image, imaging, calib).r_half_arcsec
        out.append(((hsm - r) / r, (float(res["r_meas_arcsec"][i]) - r) / r, (deep - r) / r))
        print(f"{k + 1}/{len(sel)}", flush=True)
    e = np.array(out)
    sig = np.sqrt((e**2).mean(axis=0))
    print(f"{len(e)} galaxies, z in [{args.z[0]}, {args.z[1]}), galight mode {mode!r}")
    print(
        f"sigma_kappa,measured: HSM {sig[0]:.5f}  galight shallow {sig[1]:.5f}  galight deep {sig[2]:.5f}"
    )
    print(f"HSM / shallow {sig[0] / sig[1]:.3f}   HSM / deep {sig[0] / sig[2]:.3f}")
    for a, b, name in ((0, 1, "HSM - shallow"), (0, 2, "HSM - deep"), (1, 2, "shallow - deep")):
        print(f"rms {name}: {np.sqrt(((e[:, a] - e[:, b]) ** 2).mean()):.5f}")


if __name__ == "__main__":
    main()
