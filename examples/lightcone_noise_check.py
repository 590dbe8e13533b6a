"""The footprint covariance's kappa-noise terms (Xi_2 + Xi_3) against light-cone mocks.

For each light-cone mock of the footprint (validation/lightcone.py, as
examples/lightcone_check.py draws them: clustered number counts, kappa_hat at the
galaxies with the preset's sigma_kappa), the estimator's kappa-noise covariance given the
mock's positions is exact (jaxdipole/measure/noise.py); its mean over the mocks is the
noise part of the covariance, Xi_2 (kappa noise x Delta's clustering) + (1 + alpha) Xi_3
(kappa noise x shot noise, alpha the randoms' share). Printed per bin and separation: that
mean over the forecast's Xi_2 + (1 + alpha) Xi_3 with ``--footprint`` and with the slab
window at the footprint's area, the forecast taking the mocks' Delta: P(k) exp(-k^2 R_eff^2)
(R_eff^2 = R^2 + c^2/12: the smoothing, squared in an auto-power, and each galaxy's jitter
within its mock cell at both ends) and the preset's per-bin nbar, b, f and
sigma_kappa (the mocks' nbar falls as 1/r^2 within each bin; the forecast's is constant).
About 50 s per mock on 2 cores.

    python examples/lightcone_noise_check.py [--mocks 8] [--footprint des-decals]

docs/physics.md section 13 quotes its output.
"""

from __future__ import annotations

import argparse

import numpy as np

import jaxdipole as jd
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure.geometry import distance_table, positions_mpc_h
from jaxdipole.measure.grid import grid_pair_sums
from jaxdipole.measure.noise import noise_covariance
from jaxdipole.power import linear_power_z0, load_power_emulator, make_power_table
from jaxdipole.validation.lightcone import LightconeConfig, lightcone_mock

D_MPC_H = np.arange(20.0, 161.0, 20.0)
WIDTH, Z_EDGES = 20.0, (0.1, 0.2, 0.3)


def mock_noise_variances(seed, footprint, cell, smoothing, mock_cell):
    """[n_bins, n_d] exact kappa-noise variance of one mock's estimator, and alpha per bin."""
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), PLANCK18_PAPER
    emu = load_power_emulator()
    cfg = LightconeConfig(
        footprint=footprint,
        z_min=Z_EDGES[0],
        z_max=Z_EDGES[-1],
        cell_mpc_h=mock_cell,
        smoothing_mpc_h=smoothing,
        seed=seed,
    )
    numbers, randoms, kappa, _ = lightcone_mock(
        survey, cosmo, cfg, lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))
    )
    table = distance_table(cosmo, Z_EDGES[-1] + 0.01)
    out, alphas = [], []
    for i, (lo, hi) in enumerate(zip(Z_EDGES[:-1], Z_EDGES[1:])):
        d_c, r_c, k_c = (c.take((c.z >= lo) & (c.z < hi)) for c in (numbers, randoms, kappa))
        (xd, nd), (xr, nr), (xk, _) = (positions_mpc_h(c, table) for c in (d_c, r_c, k_c))
        a = len(xd) / len(xr)
        ones_r, ones_k = np.ones(len(xr)), np.ones(len(xk))
        norm = a * grid_pair_sums(xr, nr, ones_r, xk, ones_k, D_MPC_H, WIDTH, 2, cell)
        x_dr, n_dr = np.concatenate([xd, xr]), np.concatenate([nd, nr])
        w_dr = np.concatenate([np.ones(len(xd)), -a * ones_r])
        sigma2 = np.full(len(xk), float(survey.sigma_kappa[i]) ** 2)
        cov = noise_covariance(x_dr, n_dr, w_dr, xk, sigma2, norm, D_MPC_H, WIDTH, cell)
        out.append(np.diag(cov))
        alphas.append(a)
    return np.asarray(out), np.asarray(alphas)


def forecast_terms(footprint, smoothing, mock_cell):
    """{'footprint' | 'slab': (Xi_2, Xi_3) diagonals [n_bins, n_d]} for the mocks' Delta."""
    cosmo = PLANCK18_PAPER
    emu = load_power_emulator()
    k = np.geomspace(1e-5, 50.0, 4000)
    # Delta's auto-power: the smoothing's W^2 = exp(-k^2 R^2), and each end's uniform jitter
    # in its mock cell (their difference has variance c^2/6 per axis): exp(-k^2 c^2/12)
    r_eff2 = smoothing**2 + mock_cell**2 / 12.0
    p = np.asarray(linear_power_z0(cosmo, k, emu)) * np.exp(-(k**2) * r_eff2)
    table = make_power_table(k, np.maximum(p, 1e-300))
    survey = jd.load_preset("desi-bgs-lsst-y1", cosmo).replace(separations_mpc_h=tuple(D_MPC_H))
    from jaxdipole.measure.window import footprint_mask_area_deg2

    out = {}
    for name, fp in (("footprint", footprint), ("slab", None)):
        # the slab at the footprint's area: the two differ in the window only
        sv = survey.replace(area_deg2=footprint_mask_area_deg2(footprint))
        fc = jd.forecast(sv, cosmo, footprint=fp, power_table=table)
        t = fc.result.terms
        out[name] = tuple(np.einsum("bii->bi", np.asarray(x))[:2] for x in (t.xi2, t.xi3))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--footprint", default="des-decals")
    p.add_argument("--mocks", type=int, default=4)
    p.add_argument("--cell", type=float, default=8.0, help="the noise covariance's grid cell")
    p.add_argument("--smoothing", type=float, default=12.0)
    p.add_argument("--mock-cell", type=float, default=8.0)
    args = p.parse_args()
    runs = [
        mock_noise_variances(s, args.footprint, args.cell, args.smoothing, args.mock_cell)
        for s in range(args.mocks)
    ]
    var = np.array([r[0] for r in runs])
    alpha = np.mean([r[1] for r in runs], axis=0)
    mean, err = var.mean(0), var.std(0, ddof=1) / np.sqrt(len(var)) if len(var) > 1 else 0 * var[0]
    terms = forecast_terms(args.footprint, args.smoothing, args.mock_cell)
    print(f"{args.mocks} mocks of {args.footprint}: kappa-noise variance, mocks / forecast")
    for i in range(2):
        print(f"z {Z_EDGES[i]}-{Z_EDGES[i + 1]} (alpha {alpha[i]:.3f})")
        print(f"{'d':>6} {'footprint':>10} {'+-':>6} {'slab':>7} {'+-':>6}")
        for j, d in enumerate(D_MPC_H):
            model = {n: x2[i, j] + (1 + alpha[i]) * x3[i, j] for n, (x2, x3) in terms.items()}
            fp, sl = model["footprint"], model["slab"]
            print(
                f"{d:6.0f} {mean[i, j] / fp:10.4f} {err[i, j] / fp:6.4f} "
                f"{mean[i, j] / sl:7.4f} {err[i, j] / sl:6.4f}"
            )


if __name__ == "__main__":
    main()
