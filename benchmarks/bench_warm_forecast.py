"""The warm full forecast from the cosmology, where its time goes, and the previous release's.

    python benchmarks/bench_warm_forecast.py [--repeats 30] [--baseline 21e01e2]

The default preset and options. "Full forecast from the cosmology" is the public
``jd.forecast_from_cosmology`` under ``jax.jit``, a new cosmology each call in a Fisher or
MCMC loop: spectra, growth, distances, the full-sky coefficients, the k-integrals, the
covariance and the S/N. Each tree gives it what it can: this one the Bessel tables as an
input (``Separations``, as ``jd.prepare`` does); the previous release (a git worktree of
``--baseline``, the last commit before the speed work, run in a process of its own in the
same run) only the separations, so it builds its tables inside. Each piece is compiled
once, then timed: medians of ``--repeats`` calls, milliseconds, on the machine that runs it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np

import jaxdipole as jd

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "21e01e2"


def median_ms(fn, repeats: int) -> float:
    jax.block_until_ready(fn())  # compile
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def measure(repeats: int, parts: bool) -> dict:
    from jaxdipole.dipole import prepare as prepare_mod

    survey = jd.load_preset("desi-bgs-lsst-y1")
    prep = jd.prepare(survey)
    tables, cosmo, numbers = prep.tables, prep.cosmo, prep.numbers
    z = np.asarray(survey.z_edges, dtype=float)
    d = np.asarray(survey.separations_mpc_h, dtype=float)
    seps = prepare_mod.separations(tables, d) if hasattr(prepare_mod, "separations") else d
    full = jax.jit(lambda c: jd.forecast_from_cosmology(c, numbers, z, seps, tables))
    out = {
        "full_ms": median_ms(lambda: full(cosmo), repeats),
        "snr": float(full(cosmo).snr_all),
        "k_nodes": int(tables.kgrid.k_h_mpc.shape[0]),
        "file": jd.__file__,
    }
    if parts:
        from jaxdipole.dipole import kernels as kernels_mod

        kern = jax.jit(lambda c: prepare_mod.kernels(c, z, seps, tables))
        integrate = jax.jit(kernels_mod.integrate_kernels)
        k0 = kern(cosmo)
        fixed = jax.jit(lambda n: jd.forecast_from_integrals(n, prep.integ))
        out.update(
            kernels_ms=median_ms(lambda: kern(cosmo), repeats),
            integrals_ms=median_ms(lambda: integrate(k0), repeats),
            numbers_ms=median_ms(lambda: fixed(numbers), repeats),
            smooth_nodes=int(tables.kgrid.k_smooth_h_mpc.shape[0]),
        )
    return out


def baseline(rev: str, repeats: int) -> dict:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_startup import baseline_tree

    tree = baseline_tree(rev)
    env = dict(os.environ, PYTHONPATH=str(tree), JAXDIPOLE_NO_CACHE="1")
    proc = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--json", "--repeats", str(repeats)],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    if not Path(res["file"]).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"the baseline process imported {res['file']}, not {tree}")
    return res


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--baseline", default=BASELINE)
    ap.add_argument("--json", action="store_true", help="this tree's full forecast only, as JSON")
    args = ap.parse_args(argv)
    if args.json:
        print(json.dumps(measure(args.repeats, parts=False)))
        return
    prev = baseline(args.baseline, args.repeats)
    this = measure(args.repeats, parts=True)
    print(f"medians of {args.repeats} calls; previous release = {args.baseline}")
    print(
        f"full forecast from the cosmology   {this['full_ms']:7.2f} ms   previous "
        f"{prev['full_ms']:7.2f} ms   {prev['full_ms'] / this['full_ms']:5.1f}x"
    )
    print(f"  S/N                              {this['snr']:.6f}      previous {prev['snr']:.6f}")
    print(f"  kernels (spectra, sky, tables)   {this['kernels_ms']:7.2f} ms")
    print(
        f"  k-integrals on {this['smooth_nodes']} smooth nodes {this['integrals_ms']:7.2f} ms "
        f"({this['k_nodes']} quadrature nodes)"
    )
    print(f"new survey numbers, fixed cosmology {this['numbers_ms']:6.2f} ms")


if __name__ == "__main__":
    main()
