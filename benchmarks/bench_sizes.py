"""Cost per galaxy of the size measurers, and their agreement galaxy by galaxy.

    python benchmarks/bench_sizes.py [--n 24] [--galight-mode polished|paper] [--out benchmarks/results_sizes_cpu.json]

The first N galaxies `jaxdipole sizes --n-galaxies N --seed S` would image from the
built-in mock (same selection, seeds and stamps; S is --seed here, default 1). Each is measured with calibrated HSM, the JAX Sersic
fit and galight, all in this process, one galaxy at a time; reported: the median wall time
per galaxy of the stamp simulation and of each measurer (jaxfit's compilation, once per
fitted grid, timed apart), their ratios, sigma_kappa,measured and the mean fractional
bias of each, and the failures.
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

from jaxdipole.sizes.imaging.stamps import make_imaging, simulate_stamp
from jaxdipole.sizes.measurers.methods import (
    GALIGHT_MODES,
    hsm_calibration,
    measure_galight,
    measure_hsm,
    measure_jaxfit,
)
from jaxdipole.sizes.run import SizesConfig, galaxy_seed, select


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=24)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--galight-mode", default="polished", choices=GALIGHT_MODES)
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_sizes_cpu.json")))
    args = ap.parse_args(argv)

    imaging = make_imaging()
    t0 = time.perf_counter()
    calib = hsm_calibration(imaging)
    t_calib = time.perf_counter() - t0
    sel, _, _, rows_sel, _ = select(SizesConfig(n_galaxies=args.n, seed=args.seed))
    t_sim, t_hsm, t_fit, t_first, t_gal, rows, tables = [], [], [], [], [], [], {}
    for row in rows_sel:
        r, m, seed = (
            float(sel.r_half_arcsec[row]),
            float(sel.mag_r[row]),
            galaxy_seed(args.seed, int(row)),
        )
        t0 = time.perf_counter()
        st = simulate_stamp(r, m, seed, imaging)
        t_sim.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        h = measure_hsm(st.image, imaging, calib)
        t_hsm.append(time.perf_counter() - t0)
        n_tables = len(tables)
        t0 = time.perf_counter()
        j = measure_jaxfit(st.image, st.rms, imaging, calib, tables)
        if len(tables) > n_tables:  # that call built and compiled a grid: time it apart, then warm
            t_first.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            j = measure_jaxfit(st.image, st.rms, imaging, calib, tables)
        t_fit.append(time.perf_counter() - t0)
        np.random.seed(seed % 2**32)  # as `jaxdipole sizes` seeds galight's PSO
        t0 = time.perf_counter()
        g = measure_galight(st.image, st.rms, imaging, mode=args.galight_mode)
        t_gal.append(time.perf_counter() - t0)
        rows.append((r, h.r_half_arcsec, h.ok, j.r_half_arcsec, j.ok, g.r_half_arcsec, g.ok))
    a = np.array(rows, dtype=float)
    ok = {name: a[:, col] > 0 for name, col in (("hsm", 2), ("jaxfit", 4), ("galight", 6))}
    frac = {
        name: (a[ok[name], col - 1] - a[ok[name], 0]) / a[ok[name], 0]
        for name, col in (("hsm", 2), ("jaxfit", 4), ("galight", 6))
    }
    med = {
        "hsm": statistics.median(t_hsm),
        "jaxfit": statistics.median(t_fit),
        "galight": statistics.median(t_gal),
    }
    res = {
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "n_galaxies": args.n,
        "galight_mode": args.galight_mode,
        "hsm_calibration_s": t_calib,
        "simulate_s_per_galaxy": statistics.median(t_sim),
        **{f"{k}_s_per_galaxy": v for k, v in med.items()},
        "jaxfit_first_call_per_grid_s": statistics.median(t_first),
        "jaxfit_grids_compiled": len(tables),
        "galight_over_jaxfit": med["galight"] / med["jaxfit"],
        "galight_over_hsm": med["galight"] / med["hsm"],
        "jaxfit_over_hsm": med["jaxfit"] / med["hsm"],
        **{f"{k}_failures": int((~v).sum()) for k, v in ok.items()},
        **{f"sigma_kappa_measured_{k}": float(np.sqrt(np.mean(v**2))) for k, v in frac.items()},
        **{f"mean_fractional_bias_{k}": float(v.mean()) for k, v in frac.items()},
        "rms_jaxfit_minus_galight_over_true": float(
            np.sqrt(np.nanmean(((a[:, 3] - a[:, 5]) / a[:, 0]) ** 2))
        ),
        "rms_hsm_minus_galight_over_true": float(
            np.sqrt(np.nanmean(((a[:, 1] - a[:, 5]) / a[:, 0]) ** 2))
        ),
    }
    print(json.dumps(res, indent=1))
    Path(args.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
