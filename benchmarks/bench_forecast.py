"""Benchmark the jit-compiled four-bin forecast against NumPy and scipy quad, in one process.

    python benchmarks/bench_forecast.py [--repeats 30] [--out benchmarks/results_cpu.json]

Timings are medians of warm calls (block_until_ready). Reported as ratios against the
baselines measured in the same run:
- jit full forecast from the cosmology (EH P(k), growth ODE, distances, signal, covariance, S/N;
  the Bessel tables passed in, as ``jd.prepare`` does);
- jit forecast from the tables (k-grid, j1 table, P(k) table): the k-integrals, signal,
  covariance and S/N, i.e. the same work as the NumPy baseline;
- jit re-evaluation at fixed cosmology (k-integrals held as explicit inputs, new survey numbers);
- vectorised NumPy on the same k-grid and the same P(k) table;
- plain scipy.integrate.quad per signal element and per covariance element, on the same
  P(k) (spline of the same function), to the same k_max, epsrel 1e-6. Too slow to run in
  full: it is timed on a sample of elements of each integral and scaled by the number
  of elements in the four-bin forecast (stated in the output).
"""

from __future__ import annotations

import argparse
import functools
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from scipy import integrate, interpolate, special
from timing import median_time

import jaxdipole as jd
from jaxdipole.dipole.kernels import integrate_kernels, make_kernels
from jaxdipole.dipole.pipeline import forecast, forecast_from_cosmology, forecast_from_integrals
from jaxdipole.dipole.quadrature import make_kgrid, make_separations, on_grid
from jaxdipole.survey import load_preset


def numpy_forecast(numbers, kern):
    """The same signal, Xi_1..Xi_3 and S/N in vectorised NumPy (cell model)."""
    k, w = np.asarray(kern.kgrid.k_h_mpc), np.asarray(kern.kgrid.w)
    kt, wt = np.asarray(kern.kgrid.k_tail_h_mpc), np.asarray(kern.kgrid.w_tail)
    p = np.asarray(on_grid(kern.kgrid, kern.p_mpc3_h3))
    pt = np.asarray(kern.spectra_tail_mpc3_h3[:, 0])
    j1, d = np.asarray(kern.j1), np.asarray(kern.d_mpc_h)
    b, f, sk = (np.asarray(x) for x in (numbers.b, numbers.f, numbers.sigma_kappa))
    nbar, area, lp = (
        np.asarray(numbers.nbar_h3_mpc3),
        float(numbers.area_deg2),
        float(numbers.l_p_mpc_h),
    )
    calh, r = np.asarray(kern.calH_h_mpc), np.asarray(kern.r_mpc_h)
    vol = np.asarray(kern.vol_per_deg2_mpc3_h3) * area
    pref = 1 - 1 / (calh * r)
    xi = (pref * f * calh * (b + 0.6 * f))[:, None] * ((w * k * p) @ j1.T) / (2 * np.pi**2)

    def kk(g, gt):
        body = np.einsum("ik,bk,jk->bij", j1, w * g, j1, optimize=True)
        tail = (wt * gt / kt**2).sum(-1)
        return body + tail[:, None, None] * np.diag(0.5 / d**2)[None]

    amp2 = (pref * f * calh) ** 2
    nk = sk**2 * lp**3
    xi1 = (9 / vol * amp2 * (b**2 / 5 + 2 * b * f / 7 + f**2 / 9) / np.pi**2)[:, None, None] * kk(
        p**2, pt**2
    )
    xi2 = (9 / (2 * np.pi**2 * vol) * nk * (b**2 / 3 + 2 * b * f / 5 + f**2 / 7))[
        :, None, None
    ] * kk(k**2 * p, kt**2 * pt)
    xi3 = (nk / (vol * nbar))[:, None, None] * np.diag(3 / (4 * np.pi * lp * d**2))[None]
    cov = xi1 + xi2 + xi3
    chol = np.linalg.cholesky(cov)
    y = np.stack([np.linalg.solve(c, x) for c, x in zip(chol, xi)])
    snr_bins = np.sqrt((y * y).sum(-1))
    return xi, cov, snr_bins


def quad_costs(cosmo, z, d, k_max, n_sample, rng):
    """Seconds per plain-quad element for the signal and for the three covariance integrals."""
    lnk = np.linspace(np.log(1e-6), np.log(2e2), 6000)
    spline = interpolate.CubicSpline(
        lnk, np.log(np.asarray(jd.linear_power(cosmo, np.exp(lnk), z)))
    )
    pk = lambda k: np.exp(spline(np.log(k)))  # noqa: E731
    j1 = lambda x: special.spherical_jn(1, x)  # noqa: E731
    opts = dict(limit=2000, epsrel=1e-6, epsabs=0.0)
    signal_vals, t0 = [], time.perf_counter()
    for di in d:
        signal_vals.append(integrate.quad(lambda k: k * pk(k) * j1(k * di), 1e-5, k_max, **opts)[0])
    t_signal = (time.perf_counter() - t0) / len(d)
    pairs = [tuple(rng.choice(d, 2)) for _ in range(n_sample)]
    t0 = time.perf_counter()
    for da, db in pairs:
        for g in (lambda k: pk(k) ** 2, lambda k: k * k * pk(k), lambda k: pk(k)):
            integrate.quad(lambda k: g(k) * j1(k * da) * j1(k * db), 1e-5, k_max, **opts)
    t_pair = (time.perf_counter() - t0) / (3 * n_sample)
    return t_signal, t_pair, np.array(signal_vals)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--quad-sample", type=int, default=20)
    ap.add_argument("--out", default=str(Path(__file__).with_name("results_cpu.json")))
    args = ap.parse_args(argv)

    cosmo = jd.PLANCK18_PAPER
    survey = load_preset("desi-bgs-lsst-y1", cosmo)
    kg = make_kgrid()
    # the NumPy copy and the quad reference: paper shells, EH, flat sky (make_kernels' defaults)
    _fc = forecast(survey, cosmo, noise="cell", shells="paper", power="eh", sky="flat")
    _, numbers, integ = _fc.result, _fc.numbers, _fc.integ
    z, d = jnp.asarray(survey.z_edges), jnp.asarray(survey.separations_mpc_h)
    # no depth window, as the NumPy copy (the window is depth.py's, checked in tests/)
    kern = jax.jit(functools.partial(make_kernels, depth="infinite"))(cosmo, z, d, kg)
    # the Bessel tables passed in, as jd.prepare does
    seps = make_separations(kg, d, None, orders=(1, 3))

    full = jax.jit(lambda c, n: forecast_from_cosmology(c, n, z, seps, kg, noise="cell"))
    t0 = time.perf_counter()
    jax.block_until_ready(full(cosmo, numbers))
    compile_full = time.perf_counter() - t0
    t_full = median_time(lambda: jax.block_until_ready(full(cosmo, numbers)), args.repeats)

    tables = jax.jit(lambda n, k: forecast_from_integrals(n, integrate_kernels(k), noise="cell"))
    t0 = time.perf_counter()
    jax.block_until_ready(tables(numbers, kern))
    compile_tables = time.perf_counter() - t0
    t_tables = median_time(lambda: jax.block_until_ready(tables(numbers, kern)), args.repeats)

    reeval = jax.jit(lambda n, i: forecast_from_integrals(n, i, noise="cell"))
    t0 = time.perf_counter()
    jax.block_until_ready(reeval(numbers, integ))
    compile_reeval = time.perf_counter() - t0
    t_reeval = median_time(lambda: jax.block_until_ready(reeval(numbers, integ)), 10 * args.repeats)

    t_numpy = median_time(lambda: numpy_forecast(numbers, kern), max(5, args.repeats // 3))
    xi_np, cov_np, snr_np = numpy_forecast(numbers, kern)
    res = tables(numbers, kern)
    np_agree = float(np.max(np.abs(snr_np / np.asarray(res.snr_bins) - 1)))

    n_d = len(survey.separations_mpc_h)
    n_signal = survey.n_bins * n_d
    n_cov = survey.n_bins * 3 * n_d * (n_d + 1) // 2
    t_sig, t_pair, quad_signal = quad_costs(
        cosmo, 0.15, np.asarray(d), 10.0, args.quad_sample, np.random.default_rng(1)
    )
    i_nu = np.asarray(integ.i_nu[0, 0])  # the coefficient of b: I_nu in linear theory
    quad_agree = float(np.max(np.abs(quad_signal / i_nu - 1)))
    t_quad = n_signal * t_sig + n_cov * t_pair

    out = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "jax_backend": jax.default_backend(),
        "device": str(jax.devices()[0]),
        "n_k": int(kg.k_h_mpc.size),
        "n_bins": survey.n_bins,
        "n_d": n_d,
        "compile_full_s": compile_full,
        "compile_tables_s": compile_tables,
        "compile_reeval_s": compile_reeval,
        "median_full_s": t_full,
        "median_tables_s": t_tables,
        "median_reeval_s": t_reeval,
        "median_numpy_s": t_numpy,
        "quad_estimated_s": t_quad,
        "quad_per_signal_element_s": t_sig,
        "quad_per_cov_element_s": t_pair,
        "quad_elements": {"signal": n_signal, "covariance": n_cov},
        "numpy_vs_jit_snr_max_rel_diff": np_agree,
        "quad_vs_grid_signal_max_rel_diff": quad_agree,
        "ratio_numpy_over_jit_tables": t_numpy / t_tables,
        "ratio_numpy_over_jit_full": t_numpy / t_full,
        "ratio_quad_over_jit_full": t_quad / t_full,
        "ratio_full_over_reeval": t_full / t_reeval,
    }
    Path(args.out).write_text(json.dumps(out, indent=1))
    for key, val in out.items():
        print(f"{key:36s} {val}")
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
