"""The redshift-shuffle null test on a light-cone mock, with and without the Doppler signal
in kappa: what the exact noise covariance does and does not hold.

    python examples/null_shuffles.py [--shuffles 4]

The quick analysis's mock (examples/quick_analysis.py: DES x DECaLS, z 0.1-0.2, seed 0,
kappa_hat = kappa_v + sigma_kappa noise), measured at its separations (20-160 Mpc/h, width
20) with the number counts' redshifts shuffled (measure/nulls.py, seed 0), twice: with
kappa_hat as the mock has it, and with its noise alone (kappa_hat - kappa_v). Printed: each
shuffle's chi^2 against zero on the exact kappa-noise covariance, and their sum over the
total degrees of freedom. With the noise alone the sum follows its chi^2 distribution; with
kappa_v in it the shuffled number counts still correlate by chance with kappa_v (the
cosmic variance of a null whose mean is zero), which the noise covariance leaves out.
"""

import argparse
import dataclasses

import numpy as np

import jaxdipole as jd
from jaxdipole.measure import MeasureConfig, NullConfig, shuffle_nulls
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.validation import LightconeConfig, lightcone_mock


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shuffles", type=int, default=4)
    args = ap.parse_args()
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    emu = load_power_emulator()
    power = lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))  # noqa: E731
    cfg = LightconeConfig(footprint="des-decals", z_min=0.1, z_max=0.2, seed=0)
    numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power)
    config = MeasureConfig(
        z_edges=(0.1, 0.2),
        d_mpc_h=tuple(np.arange(20.0, 161.0, 20.0)),
        width_mpc_h=20.0,
        noise_errors=True,
    )
    noise_only = dataclasses.replace(kappa, kappa_hat=kappa.kappa_hat - info["kappa_v"])
    print(f"{args.shuffles} redshift shuffles (seed 0); chi^2 against zero, noise covariance")
    for name, kap in (("kappa_hat as measured", kappa), ("its noise alone", noise_only)):
        runs = shuffle_nulls(
            numbers, randoms, kap, cosmo, config, NullConfig(shuffles=args.shuffles, seed=0)
        )
        total, dof = sum(r["chi2"] for r in runs), sum(r["dof"] for r in runs)
        each = ", ".join(f"{r['chi2']:.1f}" for r in runs)
        print(f"{name:>22}: {each}; sum {total:.1f} for {dof} dof")


if __name__ == "__main__":
    main()
