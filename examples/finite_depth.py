"""Finite depth and light-cone slabs: the forecast's depth window and bin average against
simulation boxes shaped like a redshift bin (docs/validation.md "Finite depth",
"Light-cone slabs").

    python examples/finite_depth.py                    # both checks, ~6 min on 2 cores
    python examples/finite_depth.py --realisations 200 # quicker, noisier

1. Finite depth. Gaussian boxes with the bin-0 numbers of the default preset (cell noise),
   cut to a slab of 256 Mpc/h (32 planes of 8 Mpc/h, the depth of the default bins), in a
   512 Mpc/h periodic box. Per separation: the measured variance of the counted estimator
   relative to the exact periodic-lattice covariance scaled to the slab's volume, against
   the forecast's window factor wbar(x)^-1 (depth.py) and against 1 (no window).
2. Light cone. The same box with b, f, D, the dipole prefactor and nbar evolving across the
   278 Mpc/h of bin 0 (z = 0.1-0.2; b = b0/D, nbar from the preset's dN/dz, pair weights
   nbar r); the ratio of its mean estimator to that of the bin-centre slab (same fields),
   against the forecast's bin-averaged / bin-centre signal ratio (--z-nodes 16).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import jaxdipole as jd
from jaxdipole.dipole import covariance_factor, effective_separation
from jaxdipole.survey import nbar_from_dndz
from jaxdipole.validation import (
    Box,
    case_params,
    constant_profile,
    lattice_covariance,
    lattice_spectra,
    lightcone_profile,
    make_lattice_power,
    make_separation_bins,
    plane_redshifts,
    run_slabs,
)

jax.config.update("jax_enable_x64", True)

L_P, N_SIDE, DEPTH_CELLS, D_STEP = 8.0, 64, 32, 16.0


def finite_depth(n_real: int, seed: int) -> dict:
    cosmo = jd.PLANCK18_PAPER
    survey = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    d = D_STEP * np.arange(1, 6)
    sv = survey.replace(separations_mpc_h=tuple(d))
    prep = jd.prepare(sv, cosmo, jd.ForecastOptions(depth="infinite"))
    params = case_params(sv, prep.numbers, prep.integ, 0)
    box = Box(n_side=N_SIDE, l_p_mpc_h=L_P)
    lp = make_lattice_power(cosmo, box, float(sv.z_mid[0]))
    bins = make_separation_bins(box, d, D_STEP)
    slab = constant_profile(box, params, DEPTH_CELLS)
    xi = run_slabs(seed, n_real, box, lp, [slab], bins)[:, 0]
    lam = float(params.nbar_h3_mpc3) * L_P**3
    s_dd, s_kk, g = lattice_spectra(box, lp, params, float(params.sigma_kappa) ** 2, 1.0 / lam)
    cov_periodic = lattice_covariance(box, bins, s_dd, s_kk, g)
    x = np.asarray(effective_separation(d, D_STEP, True)) / (DEPTH_CELLS * L_P)
    excess = np.diag(np.cov(xi.T)) / (np.diag(cov_periodic) * N_SIDE / DEPTH_CELLS)
    model = np.diag(np.asarray(covariance_factor(x)))
    return {
        "d": d,
        "x": x,
        "excess": excess,
        "excess_err": excess * np.sqrt(2.0 / (n_real - 1)),
        "model": model,
    }


def lightcone(n_real: int, seed: int, z_nodes: int = 16) -> dict:
    cosmo = jd.PLANCK18_PAPER
    survey = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    d = D_STEP * np.arange(1, 6)
    z_lo, z_hi = survey.z_edges[0], survey.z_edges[1]
    one = survey.bins(0, 1).replace(separations_mpc_h=tuple(d))
    box = Box(n_side=N_SIDE, l_p_mpc_h=L_P)
    z_planes, z_plane_edges = plane_redshifts(cosmo, box, z_lo, z_hi)
    z_c = 0.5 * (z_lo + z_hi)
    dz, _ = jd.growth(cosmo, np.asarray(z_planes))
    b_planes = one.bias_b0 / np.asarray(dz)
    nbar = nbar_from_dndz(cosmo, z_plane_edges, one.dndz_z_edges, one.dndz_per_deg2)
    evolving = lightcone_profile(cosmo, box, z_planes, b_planes, nbar, z_c)
    d_c, _ = jd.growth(cosmo, z_c)
    centre = lightcone_profile(
        cosmo,
        box,
        np.full(len(z_planes), z_c),
        np.full(len(z_planes), one.bias_b0 / float(d_c)),
        np.ones(len(z_planes)),
        z_c,
    )
    lp = make_lattice_power(cosmo, box, z_c)
    bins = make_separation_bins(box, d, D_STEP)
    xi = run_slabs(seed, n_real, box, lp, [evolving, centre], bins)
    ratio = xi[:, 0].mean(0) / xi[:, 1].mean(0)
    # error of the ratio of means from the paired realisations (delta method)
    u = xi[:, 0] / xi[:, 1].mean(0) - ratio * xi[:, 1] / xi[:, 1].mean(0)
    ratio_err = u.std(0) / np.sqrt(n_real)
    fc = jd.forecast(one, cosmo, z_nodes=z_nodes)
    model_avg = np.asarray(fc.result.xi[0] / fc.centre.xi[0])
    # one amplitude over the separations, weights from the paired differences
    w = 1.0 / ratio_err**2
    return {
        "d": d,
        "ratio": ratio,
        "ratio_err": ratio_err,
        "model_avg": model_avg,
        "amp": np.sum(w * ratio) / np.sum(w),
        "amp_err": 1.0 / np.sqrt(np.sum(w)),
        "model_amp": float(np.sum(w * model_avg) / np.sum(w)),
        "depth_mpc_h": len(z_planes) * L_P,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--realisations", type=int, default=1600)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args(argv)
    t0 = time.time()
    fd = finite_depth(a.realisations, a.seed)
    print(f"1. finite depth: slab of {DEPTH_CELLS * L_P:g} Mpc/h, {a.realisations} boxes")
    print("   d [Mpc/h]   x = d/L   variance excess (sim)   window model   no window")
    for i, dd in enumerate(fd["d"]):
        print(
            f"   {dd:8.0f}  {fd['x'][i]:8.3f}  {fd['excess'][i]:10.3f} +- {fd['excess_err'][i]:.3f}"
            f"  {fd['model'][i]:12.3f}  {1.0:10.3f}"
        )
    lc = lightcone(max(a.realisations // 4, 50), a.seed)
    print(
        f"2. light cone: bin 0 (z 0.1-0.2, {lc['depth_mpc_h']:g} Mpc/h), "
        f"{max(a.realisations // 4, 50)} boxes"
    )
    print("   d [Mpc/h]   mean ratio evolving/centre (sim)   bin-averaged model   bin-centre model")
    for i, dd in enumerate(lc["d"]):
        print(
            f"   {dd:8.0f}  {lc['ratio'][i]:14.4f} +- {lc['ratio_err'][i]:.4f}  "
            f"{lc['model_avg'][i]:18.4f}  {1.0:16.4f}"
        )
    print(
        f"   amplitude: simulation {lc['amp']:.4f} +- {lc['amp_err']:.4f}, bin-averaged model "
        f"{lc['model_amp']:.4f}, bin-centre model 1"
    )
    print(f"({time.time() - t0:.0f} s)")
    return fd, lc


if __name__ == "__main__":
    main()
