"""The warm full forecast from the cosmology, and where its time goes, in one process.

    python benchmarks/bench_warm_forecast.py [--repeats 15]

The default preset and options; the Bessel tables passed in (``Separations``, as
``jd.prepare`` does). Each piece is jit-compiled once, then timed: medians of
``--repeats`` calls, milliseconds, on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import numpy as np

import jaxdipole as jd
from jaxdipole.dipole import kernels as kernels_mod
from jaxdipole.dipole import prepare as prepare_mod


def median_ms(fn, repeats: int) -> float:
    jax.block_until_ready(fn())  # compile
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args(argv)
    survey = jd.load_preset("desi-bgs-lsst-y1")
    prep = jd.prepare(survey)
    tables, cosmo, numbers = prep.tables, prep.cosmo, prep.numbers
    z = np.asarray(survey.z_edges, dtype=float)
    seps = prepare_mod.separations(tables, survey.separations_mpc_h)
    kern = jax.jit(lambda c: prepare_mod.kernels(c, z, seps, tables))
    full = jax.jit(
        lambda c: jd.forecast_from_integrals(numbers, prepare_mod.integrals(c, z, seps, tables))
    )
    integrate = jax.jit(kernels_mod.integrate_kernels)
    k0 = kern(cosmo)
    print(
        f"k nodes {tables.kgrid.k_h_mpc.shape[0]} (+{tables.kgrid.k_tail_h_mpc.shape[0]} tail), "
        f"{len(survey.separations_mpc_h)} separations, {survey.n_bins} bins; "
        f"medians of {args.repeats}"
    )
    print(
        f"full forecast from the cosmology  {median_ms(lambda: full(cosmo), args.repeats):7.2f} ms"
    )
    print(
        f"  kernels (spectra, sky, tables)  {median_ms(lambda: kern(cosmo), args.repeats):7.2f} ms"
    )
    print(
        f"  k-integrals (integrate_kernels) {median_ms(lambda: integrate(k0), args.repeats):7.2f} ms"
    )
    fixed = jax.jit(lambda n: jd.forecast_from_integrals(n, prep.integ))
    print(
        f"new survey numbers, fixed cosmology {median_ms(lambda: fixed(numbers), args.repeats):5.2f} ms"
    )


if __name__ == "__main__":
    main()
