"""The split null test on light-cone mocks: a split by a column that carries nothing, and one
by a column along which the kappa response fails.

    python examples/null_splits.py [--mocks 4]

Each mock is the quick analysis's (examples/quick_analysis.py: DES x DECaLS, z 0.1-0.2,
kappa_hat = kappa_v + sigma_kappa noise, seeds 0, 1, ...), measured at 20-160 Mpc/h (width 20)
with its exact noise covariance, and given two columns per kappa object drawn uniform in
[0, 1) (seeded): ``mark``, which nothing depends on, and ``psf``, for which a second copy of
kappa_hat has no signal where psf >= its median (kappa_hat = noise alone there: a size
measurement that fails for half the galaxies). Each split (measure/nulls.split_null) fits
A_D to each half on that half's own template (the footprint expectation with the half's
kappa positions, b0 of the preset, smoothing R_eff as the quick analysis) and prints the
halves' amplitudes and z = (A_low - A_high) / sqrt(sigma_low^2 + sigma_high^2). With no
systematic z is a standard normal draw; with the failed half, z is about the amplitude over
its error, the signal of half the galaxies.
"""

import argparse
import dataclasses

import numpy as np

import jaxdipole as jd
from jaxdipole.measure import (
    MeasureConfig,
    b0_bias,
    footprint_expectation,
    split_null,
)
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.validation import LightconeConfig, lightcone_mock

R_EFF = float(np.hypot(12.0, 8.0 / np.sqrt(6.0)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mocks", type=int, default=4)
    args = ap.parse_args()
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    emu = load_power_emulator()
    power = lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))  # noqa: E731
    config = MeasureConfig(
        z_edges=(0.1, 0.2),
        d_mpc_h=tuple(np.arange(20.0, 161.0, 20.0)),
        width_mpc_h=20.0,
        noise_errors=True,
    )
    keep = np.ones(len(config.d_mpc_h), dtype=bool)
    bias = b0_bias(survey.bias_b0, cosmo)
    z = {"mark": [], "psf": []}
    print("split: A_D low half, A_D high half, z (exact noise covariance per half)")
    for seed in range(args.mocks):
        cfg = LightconeConfig(footprint="des-decals", z_min=0.1, z_max=0.2, seed=seed)
        numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power)
        rng = np.random.default_rng([seed, 7])
        mark, psf = rng.random(len(kappa.z)), rng.random(len(kappa.z))
        noise = kappa.kappa_hat - info["kappa_v"]
        failed = dataclasses.replace(
            kappa, kappa_hat=np.where(psf >= np.median(psf), noise, kappa.kappa_hat)
        )

        def template(half):
            return footprint_expectation(
                randoms, cosmo, config, bias, power, smoothing_mpc_h=R_EFF, kappa_positions=half
            )

        for name, cat, column in (("mark", kappa, mark), ("psf", failed, psf)):
            r = split_null(numbers, randoms, cat, column, cosmo, config, template, keep)
            lo, hi = r["halves"]["low"], r["halves"]["high"]
            z[name].append(r["z"])
            print(
                f"mock {seed}, split by {name:>4}: {lo['A_D']:.3f} +- {lo['A_D_error']:.3f}, "
                f"{hi['A_D']:.3f} +- {hi['A_D_error']:.3f}, z = {r['z']:+.2f}"
            )
    for name, what in (("mark", "nothing"), ("psf", "no signal where psf is high")):
        v = np.asarray(z[name])
        print(
            f"split by {name} ({what}): mean z {v.mean():+.2f}, rms z "
            f"{np.sqrt(np.mean(v**2)):.2f} over {len(v)} mocks"
        )


if __name__ == "__main__":
    main()
