"""The jackknife against the exact kappa-noise covariance (docs/analysis.md).

    python examples/jackknife_noise.py [--realisations 16]

Unclustered number counts and randoms on a 40 x 20 deg patch at z 0.1-0.2 and kappa_hat
pure noise (sigma 0.3) on 6,000 other positions: the noise covariance of xi is then exact
(measure --noise-errors, sky/noise.py), and the jackknife variance over it should be 1.
Printed per number of regions and per cross-pair rule (measure --jackknife-cross): the
mean ratio over the noise realisations and its standard error, at d = 20 and 40 Mpc/h.
Every draw is seeded; about 3 minutes on 2 cores.
"""

import argparse

import numpy as np

from jaxdipole import PLANCK18_PAPER
from jaxdipole.measure import JACKKNIFE_CROSS, MeasureConfig, measure_dipole
from jaxdipole.sky import SkyCatalogue, jackknife_covariance, uniform_box


def _patch(rng, n, ra, dec, kappa=None):
    return uniform_box(rng, n, 0.1, 0.2, ra, dec, PLANCK18_PAPER, kappa)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--realisations", type=int, default=16)
    args = p.parse_args()
    rng = np.random.default_rng(5)
    ra, dec = (150.0, 190.0), (0.0, 20.0)
    numbers, randoms = _patch(rng, 6000, ra=ra, dec=dec), _patch(rng, 24000, ra=ra, dec=dec)
    kpos = _patch(rng, 6000, ra=ra, dec=dec, kappa=np.zeros(6000))
    kappas = [
        SkyCatalogue(
            kpos.ra_deg, kpos.dec_deg, kpos.z, kpos.weight, rng.normal(scale=0.3, size=6000)
        )
        for _ in range(args.realisations)
    ]
    print(f"jackknife variance / exact noise variance, {args.realisations} noise realisations")
    print(f"{'rule':>18} {'regions':>7}   {'d = 20':>13}   {'d = 40':>13}")
    for rule in JACKKNIFE_CROSS:
        for n in (10, 40, 100):
            config = MeasureConfig(
                z_edges=(0.1, 0.2),
                d_mpc_h=(20.0, 40.0),
                width_mpc_h=20.0,
                method="pairs",
                jackknife=n,
                noise_errors=True,
                jackknife_cross=rule,
            )
            ratios = []
            for kap in kappas:
                res = measure_dipole(numbers, randoms, kap, PLANCK18_PAPER, config)[0]
                var = np.diag(jackknife_covariance(res["xi_jackknife"]))
                ratios.append(var / np.diag(res["noise_cov"]))
            r = np.asarray(ratios)
            m, e = r.mean(axis=0), r.std(axis=0, ddof=1) / np.sqrt(len(r))
            print(f"{rule:>18} {n:7d}   {m[0]:5.2f} +- {e[0]:4.2f}   {m[1]:5.2f} +- {e[1]:4.2f}")


if __name__ == "__main__":
    main()
