"""The footprint's Xi_3 against the exact kappa-noise covariance of a catalogue estimator.

Unclustered number counts (uniform Poisson points of density nbar in a footprint x one
redshift bin, randoms 1/alpha times denser) and kappa at the same galaxies with noise
sigma: the estimator's kappa-noise variance given these positions is exact
(jaxdipole/sky/noise.py), and its mean over Poisson positions is (1 + alpha) Xi_3 (the
randoms' own shot noise adds alpha), with the footprint's pair-count window. Printed per
separation, divided by (1 + alpha): the variance's mean over positions (its i = i' terms:
the catalogue's mu^2-weighted pair counts) over the forecast's Xi_3 with ``--footprint``
(should be 1) and with the slab window (the default, no footprint), and the realised
variance (which scatters about the mean: the noise field F is correlated over the shells).

    python examples/footprint_noise_check.py [--footprint des-decals] [--nbar 3e-3] [--seeds 4]

docs/physics.md section 13 quotes its output.
"""

from __future__ import annotations

import argparse

import numpy as np

import jaxdipole as jd
from jaxdipole.sky import (
    N_DEC,
    footprint_mask,
    footprint_mask_area_deg2,
    noise_covariance,
    pixel_index,
)


def uniform_points(rng, n_mean, pixels, r_lo, r_hi, area_deg2):
    """Poisson(n_mean) points uniform in the footprint x [r_lo, r_hi): (x [n, 3], n [n, 3])."""
    f_sky = area_deg2 / jd.constants.FULL_SKY_DEG2
    n_draw = rng.poisson(n_mean / f_sky)
    u = rng.uniform(-1, 1, n_draw)
    phi = rng.uniform(0, 2 * np.pi, n_draw)
    los = np.stack([np.sqrt(1 - u**2) * np.cos(phi), np.sqrt(1 - u**2) * np.sin(phi), u], 1)
    dec, ra = np.degrees(np.arcsin(u)), np.degrees(phi) % 360
    los = los[pixels[pixel_index(ra, dec, N_DEC)]]
    r = np.cbrt(rng.uniform(r_lo**3, r_hi**3, len(los)))
    return r[:, None] * los, los


def run(footprint="des-decals", nbar=3e-3, sigma=0.3, alpha=1 / 3, z=(0.1, 0.2), seed=1):
    cosmo = jd.PLANCK18_PAPER
    d = np.arange(20.0, 161.0, 20.0)
    width, cell = 20.0, 4.0
    r_lo, r_hi = (float(x) for x in np.asarray(jd.comoving_distance_mpc_h(cosmo, np.array(z))))
    pixels, area = footprint_mask(footprint), footprint_mask_area_deg2(footprint)
    vol = area / jd.constants.FULL_SKY_DEG2 * 4 * np.pi / 3 * (r_hi**3 - r_lo**3)
    rng = np.random.default_rng(seed)
    xd, nd = uniform_points(rng, nbar * vol, pixels, r_lo, r_hi, area)
    xr, nr = uniform_points(rng, nbar * vol / alpha, pixels, r_lo, r_hi, area)
    a = len(xd) / len(xr)
    from jaxdipole.sky import grid_pair_sums

    norm = a * grid_pair_sums(xr, nr, np.ones(len(xr)), xd, np.ones(len(xd)), d, width, 2, cell)
    x_dr, n_dr = np.concatenate([xd, xr]), np.concatenate([nd, nr])
    w_dr = np.concatenate([np.ones(len(xd)), -a * np.ones(len(xr))])
    cov = noise_covariance(x_dr, n_dr, w_dr, xd, np.full(len(xd), sigma**2), norm, d, width, cell)
    var = np.diag(cov) / (1 + a)
    # its mean over the positions: only the i = i' terms of sum_j F_j^2 survive, the
    # mu^2-weighted pair counts (the realised variance also holds the i != i' terms, zero
    # on average, which scatter as the field F is correlated over the shells: large d)
    ones_d = np.ones(len(xd))
    s2_dk = grid_pair_sums(xd, nd, ones_d, xd, ones_d, d, width, 2, cell)
    mean_var = sigma**2 * (s2_dk + a**2 * norm / a) / norm**2 / (1 + a)

    preset = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    survey = jd.survey_from_dict(
        {
            "name": "uniform",
            "z_edges": list(z),
            "bias": [1.0],
            "sigma_kappa": [sigma],
            "nbar_h3_mpc3": [nbar],
            "area_deg2": area,
            "l_p_mpc_h": preset.l_p_mpc_h,
            "separations_mpc_h": list(d),
        }
    )
    xi3 = {}
    for name, fp in (("footprint", footprint), ("slab", None)):
        fc = jd.forecast(survey, cosmo, footprint=fp, power="eh")
        xi3[name] = np.asarray(fc.result.terms.xi3)[0].diagonal()
    return (
        d,
        var,
        mean_var,
        xi3,
        dict(n_numbers=len(xd), n_randoms=len(xr), alpha=a, area_deg2=area),
    )


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--footprint", default="des-decals")
    p.add_argument("--nbar", type=float, default=3e-3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--seeds", type=int, default=4, help="Poisson catalogues averaged (default 4)")
    args = p.parse_args()
    runs = [run(args.footprint, args.nbar, seed=args.seed + k) for k in range(args.seeds)]
    d, _, _, xi3, info = runs[0]
    var = np.mean([r[1] for r in runs], axis=0)
    mean_var = np.mean([r[2] for r in runs], axis=0)
    print(
        f"{args.footprint}: {info['n_numbers']} galaxies, {info['n_randoms']} randoms "
        f"(alpha {info['alpha']:.4f}), {info['area_deg2']:.1f} deg^2, z 0.1-0.2"
    )
    print(
        f"per catalogue; realised variance and its mean over positions, averaged over {args.seeds}"
    )
    print(
        f"{'d':>6} {'mean / Xi3 footprint':>21} {'/ Xi3 slab':>11} {'realised / Xi3 footprint':>25}"
    )
    for i, di in enumerate(d):
        fp, sl = xi3["footprint"][i], xi3["slab"][i]
        print(f"{di:6.0f} {mean_var[i] / fp:21.4f} {mean_var[i] / sl:11.4f} {var[i] / fp:25.4f}")


if __name__ == "__main__":
    main()
