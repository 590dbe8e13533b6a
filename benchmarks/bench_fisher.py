"""Benchmark the autodiff Fisher matrix and the vmap survey sweep, in one process.

    python benchmarks/bench_fisher.py [--repeats 20] [--out benchmarks/results_fisher_cpu.json]

Warm medians (block_until_ready), ratios against baselines measured in the same run:
- Fisher of the dipole for (f_i, b_i), 8 parameters, cell model (the NumPy baseline's):
  jax.jacfwd through the jit-compiled pipeline from the tables (k-integrals, signal,
  covariance, Cholesky) against central finite differences of the vectorised NumPy
  forecast of bench_forecast.py (the same work per evaluation, 2 x 8 evaluations),
  and the two Fisher matrices compared element by element;
- S/N of 1000 survey configurations (area, sigma_kappa, nbar scale varied): one vmapped
  jit call against a Python loop over the jitted single-configuration forecast.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxdipole as jd
from jaxdipole.dipole.kernels import integrate_kernels, make_kernels
from jaxdipole.dipole.pipeline import forecast, forecast_from_integrals
from jaxdipole.dipole.quadrature import make_kgrid
from jaxdipole.fisher.matrix import (
    FisherSetup,
    clustering_integrals,
    fiducial_values,
    fisher_per_bin,
    parameter_names,
)
from jaxdipole.fisher.sweep import snr_sweep, stack_numbers
from jaxdipole.survey import load_preset

sys.path.insert(0, str(Path(__file__).parent))
from bench_forecast import median_time, numpy_forecast  # noqa: E402


def numpy_fd_fisher(numbers, kern, h=1e-4):
    """Central-difference Fisher of the NumPy dipole in (f_i, b_i), C at the fiducial."""
    _, cov, _ = numpy_forecast(numbers, kern)
    cinv = np.linalg.inv(cov)
    cols = []
    for field in ("f", "b"):
        base = np.asarray(getattr(numbers, field))
        for i in range(base.shape[0]):
            step = h * base[i]
            up, dn = base.copy(), base.copy()
            up[i] += step
            dn[i] -= step
            xu = numpy_forecast(dataclasses.replace(numbers, **{field: jnp.asarray(up)}), kern)[0]
            xd = numpy_forecast(dataclasses.replace(numbers, **{field: jnp.asarray(dn)}), kern)[0]
            cols.append((xu - xd) / (2 * step))
    jac = np.stack(cols, axis=-1)  # [n_bins, n_d, n_par]
    return np.einsum("bip,bij,bjq->bpq", jac, cinv, jac)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--n-configs", type=int, default=1000)
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_fisher_cpu.json")))
    args = ap.parse_args(argv)

    cosmo = jd.PLANCK18_PAPER
    survey = load_preset("desi-bgs-lsst-y1", cosmo)
    kg = make_kgrid()
    # the NumPy copy: paper shells, EH, flat sky (make_kernels' defaults)
    _fc = forecast(survey, cosmo, noise="cell", shells="paper", power="eh", sky="flat")
    _, numbers, integ = _fc.result, _fc.numbers, _fc.integ
    z, d = jnp.asarray(survey.z_edges), jnp.asarray(survey.separations_mpc_h)
    # no depth window, as the NumPy copy (bench_forecast.py)
    kern = jax.jit(functools.partial(make_kernels, depth="infinite"))(cosmo, z, d, kg)
    ci, jl = clustering_integrals(cosmo, survey.z_edges, survey.separations_mpc_h, kg)
    names = parameter_names(4, "f")
    theta = jnp.asarray(fiducial_values(names, cosmo, numbers, np.asarray(survey.z_mid)))
    setup = FisherSetup(names=names, probe="dipole", noise="cell")

    ad = jax.jit(
        lambda th, k: fisher_per_bin(th, setup, cosmo, numbers, z, integrate_kernels(k), ci)
    )
    t0 = time.perf_counter()
    f_ad = np.asarray(jax.block_until_ready(ad(theta, kern)))
    compile_ad = time.perf_counter() - t0
    t_ad = median_time(lambda: jax.block_until_ready(ad(theta, kern)), args.repeats)
    t_fd = median_time(lambda: numpy_fd_fisher(numbers, kern), max(3, args.repeats // 5))
    f_fd = numpy_fd_fisher(numbers, kern)
    tot_ad, tot_fd = f_ad.sum(0), f_fd.sum(0)  # per bin, other bins' parameters have zero rows
    scale = np.sqrt(np.diag(tot_fd))
    agree = float(np.max(np.abs(tot_ad - tot_fd) / np.outer(scale, scale)))

    n = args.n_configs
    rng = np.random.default_rng(0)
    batch = stack_numbers(
        numbers,
        n,
        area_deg2=rng.uniform(1000, 14000, n),
        sigma_kappa=rng.uniform(0.2, 0.6, n),
        nbar_h3_mpc3=np.asarray(numbers.nbar_h3_mpc3)[None, :] * rng.uniform(0.5, 2.0, (n, 1)),
    )
    jax.block_until_ready(snr_sweep(batch, integ))
    t_vmap = median_time(
        lambda: jax.block_until_ready(snr_sweep(batch, integ)), max(3, args.repeats // 4)
    )
    single = jax.jit(lambda nn: forecast_from_integrals(nn, integ).snr_all)
    configs = [jax.tree_util.tree_map(lambda x, i=i: x[i], batch) for i in range(n)]
    jax.block_until_ready(single(configs[0]))
    t_loop = median_time(lambda: [jax.block_until_ready(single(c)) for c in configs], 3)
    loop_vals = np.array([float(single(c)) for c in configs[:20]])
    vmap_vals = np.asarray(snr_sweep(batch, integ)[0][:20])

    res = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "fisher_params": list(names),
        "fisher_jacfwd_s": t_ad,
        "fisher_jacfwd_compile_s": compile_ad,
        "fisher_numpy_fd_s": t_fd,
        "fisher_fd_over_jacfwd": t_fd / t_ad,
        "fisher_max_diff_in_sqrt_FiiFjj": agree,
        "n_configs": n,
        "sweep_vmap_s": t_vmap,
        "sweep_loop_s": t_loop,
        "sweep_loop_over_vmap": t_loop / t_vmap,
        "sweep_configs_per_s_vmap": n / t_vmap,
        "sweep_max_rel_diff": float(np.max(np.abs(vmap_vals / loop_vals - 1))),
    }
    print(json.dumps(res, indent=1))
    Path(args.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
