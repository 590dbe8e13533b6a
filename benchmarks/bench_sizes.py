"""Cost per galaxy of the size measurers, and their agreement galaxy by galaxy.

    python benchmarks/bench_sizes.py [--n 24] [--galight-mode polished|paper] [--out benchmarks/results_sizes_cpu.json]

Galaxies with R log-uniform in 0.3-2 arcsec and m_r uniform in 16.5-19.5 (BGS-bright,
the range of the paper's stamps; a stand-in until the built-in mock catalogue exists),
LSST Y1 stamps as `jaxdipole sizes` makes them. Each is measured with the calibrated HSM
moments and with galight (both in this process, one galaxy at a time); reported: the
median wall time per galaxy of the stamp simulation and of each measurer, their ratio,
sigma_kappa,measured and the mean fractional bias of each, and the failures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from jaxdipole.imaging import make_imaging, simulate_stamp
from jaxdipole.measure import hsm_calibration, measure_galight, measure_hsm


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--galight-mode", default="polished", choices=("polished", "paper"))
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_sizes_cpu.json")))
    args = ap.parse_args(argv)

    imaging = make_imaging()
    t0 = time.perf_counter()
    calib = hsm_calibration(imaging)
    t_calib = time.perf_counter() - t0
    rng = np.random.default_rng(args.seed)
    r_true = np.exp(rng.uniform(np.log(0.3), np.log(2.0), args.n))
    mag = rng.uniform(16.5, 19.5, args.n)
    t_sim, t_hsm, t_gal, rows = [], [], [], []
    for i in range(args.n):
        t0 = time.perf_counter()
        st = simulate_stamp(r_true[i], mag[i], 1000 + i, imaging)
        t_sim.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        h = measure_hsm(st.image, imaging, calib)
        t_hsm.append(time.perf_counter() - t0)
        np.random.seed(1000 + i)
        t0 = time.perf_counter()
        g = measure_galight(st.image, st.rms, imaging, mode=args.galight_mode)
        t_gal.append(time.perf_counter() - t0)
        rows.append((r_true[i], h.r_half_arcsec, h.ok, g.r_half_arcsec, g.ok))
    a = np.array(rows, dtype=float)
    ok_h, ok_g = a[:, 2] > 0, a[:, 4] > 0
    fh = (a[ok_h, 1] - a[ok_h, 0]) / a[ok_h, 0]
    fg = (a[ok_g, 3] - a[ok_g, 0]) / a[ok_g, 0]
    both = ok_h & ok_g
    res = {
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "n_galaxies": args.n,
        "galight_mode": args.galight_mode,
        "hsm_calibration_s": t_calib,
        "simulate_s_per_galaxy": statistics.median(t_sim),
        "hsm_s_per_galaxy": statistics.median(t_hsm),
        "galight_s_per_galaxy": statistics.median(t_gal),
        "galight_over_hsm": statistics.median(t_gal) / statistics.median(t_hsm),
        "galight_over_simulate_plus_hsm": statistics.median(t_gal) / (statistics.median(t_sim) + statistics.median(t_hsm)),
        "hsm_failures": int((~ok_h).sum()),
        "galight_failures": int((~ok_g).sum()),
        "sigma_kappa_measured_hsm": float(np.sqrt(np.mean(fh**2))),
        "sigma_kappa_measured_galight": float(np.sqrt(np.mean(fg**2))),
        "mean_fractional_bias_hsm": float(fh.mean()),
        "mean_fractional_bias_galight": float(fg.mean()),
        "max_abs_hsm_minus_galight_over_true": float(np.max(np.abs(a[both, 1] - a[both, 3]) / a[both, 0])),
    }
    print(json.dumps(res, indent=1))
    Path(args.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
