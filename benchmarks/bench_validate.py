"""Benchmark the simulation check: boxes per second, and the FFT estimator against the pair sum.

    python benchmarks/bench_validate.py [--repeats 5] [--out benchmarks/results_validate_cpu.json]

All in one process, warm medians (block_until_ready):
- one realisation of `jaxdipole validate` (128^3 cells of 4 Mpc/h, 25 separation bins): a
  Gaussian field, the cell-noise and Poisson-galaxy data, seven estimator calls;
- its parts: the Gaussian fields alone and one FFT estimator call;
- the FFT estimator against the direct pair sum (estimator.dipole_pair_sum, a NumPy loop
  over cells) on boxes small enough for the pair sum (n_side 8-16, the same bins rule).
  The pair sum costs ~n_cells^2; its time at 128^3 is extrapolated from the largest box
  measured with that scaling, and said to be an extrapolation.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxdipole as jd
from jaxdipole.survey import load_preset
from jaxdipole.validation.estimator import dipole_estimator, dipole_pair_sum, make_separation_bins
from jaxdipole.validation.run import ValidationConfig, _measure_chunk, case_key, case_params
from jaxdipole.validation.simulate import Box, cell_noise, gaussian_fields, make_lattice_power

sys.path.insert(0, str(Path(__file__).parent))
from bench_forecast import median_time  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_validate_cpu.json")))
    args = ap.parse_args(argv)

    cosmo = jd.PLANCK18_PAPER
    cfg = ValidationConfig()
    survey = load_preset(cfg.preset, cosmo)
    from jaxdipole.dipole.pipeline import forecast

    sv = survey.replace(separations_mpc_h=tuple(float(x) for x in cfg.separations_mpc_h))
    _fc = forecast(sv, cosmo, power="eh", sky="flat")  # what the boxes are drawn from
    _, numbers, integ = _fc.result, _fc.numbers, _fc.integ
    params = case_params(survey, numbers, integ, 0)
    box = cfg.box
    lp = make_lattice_power(cosmo, box, float(survey.z_mid[0]))
    bins = cfg.bins_of_box()

    chunk = 4
    keys = jax.vmap(lambda i: case_key(0, 0, i))(jnp.arange(chunk))
    jax.block_until_ready(_measure_chunk(keys, box, lp, params, bins, cfg.counts))
    t_chunk = median_time(
        lambda: jax.block_until_ready(_measure_chunk(keys + 1, box, lp, params, bins, cfg.counts)),
        args.repeats,
    )
    fields = jax.jit(lambda k: gaussian_fields(k, box, lp, params))
    jax.block_until_ready(fields(keys[0]))
    t_fields = median_time(lambda: jax.block_until_ready(fields(keys[1])), args.repeats)
    delta, kappa = fields(keys[0])
    est = jax.jit(lambda a, b: dipole_estimator(a, b, bins))
    jax.block_until_ready(est(delta, kappa))
    t_est = median_time(lambda: jax.block_until_ready(est(delta, kappa)), 3 * args.repeats)

    pair_rows = []
    for n in (8, 12, 16):
        small = Box(n_side=n, l_p_mpc_h=4.0)
        lps = make_lattice_power(cosmo, small, 0.15)
        d = np.arange(10.0, 2.0 * n - 2.0 + 1e-9, 10.0)
        sb = make_separation_bins(small, d)
        a, b = gaussian_fields(keys[0], small, lps, params)
        a, b, _ = cell_noise(keys[1], small, params, a, b)
        e = jax.jit(lambda x, y, sb=sb: dipole_estimator(x, y, sb))
        jax.block_until_ready(e(a, b))
        t_fft = median_time(lambda: jax.block_until_ready(e(a, b)), 20)
        t_pair = median_time(lambda: dipole_pair_sum(a, b, small, d), max(1, args.repeats // 2))
        agree = float(np.max(np.abs(np.asarray(e(a, b)) / dipole_pair_sum(a, b, small, d) - 1)))
        pair_rows.append(
            {
                "n_side": n,
                "n_bins": len(d),
                "fft_s": t_fft,
                "pair_s": t_pair,
                "speedup": t_pair / t_fft,
                "max_rel_diff": agree,
            }
        )
    last = pair_rows[-1]
    pair_128_est = last["pair_s"] * (box.n_cells / last["n_side"] ** 3) ** 2

    res = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "box": {
            "n_side": box.n_side,
            "l_p_mpc_h": box.l_p_mpc_h,
            "n_bins": len(cfg.separations_mpc_h),
        },
        "realisation_s": t_chunk / chunk,
        "realisations_per_s": chunk / t_chunk,
        "fields_s": t_fields,
        "estimator_s": t_est,
        "pair_sum_vs_fft": pair_rows,
        "pair_sum_128_estimated_s": pair_128_est,
        "fft_vs_pair_128_estimated_speedup": pair_128_est / t_est,
    }
    print(json.dumps(res, indent=1))
    Path(args.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
