"""How far the full-sky dipole of the paper's estimator is from the flat-sky one.

    python examples/wide_angle.py

For the preset desi-bgs-lsst-y1 (its b, f from the cosmology, the default P(k), j1 at the bin centre, no
depth window): the end-point line-of-sight dipole (`--sky full`) over the flat-sky one, the
same pair correlation in COFFE's mean-distance coordinates over the flat-sky one, the (d/r)^2
coefficients a1, a2 of docs/physics.md section 1, and the default forecast's S/N with each sky.
"""

from __future__ import annotations

import numpy as np

import jaxdipole as jd
from jaxdipole.cosmology import comoving_distance_mpc_h
from jaxdipole.dipole import wide_angle as wa
from jaxdipole.dipole import xi_dipole

D_SHOW = (10.0, 50.0, 100.0, 200.0, 300.0)


def coffe_coordinates(cosmo, prep, i, z):
    """l = 1 of the pair correlation in COFFE's mean-distance coordinates."""
    j1, j3 = prep.integ.i_nu[i, 0], prep.integ.i_oct[i, 1] / 0.4
    b = float(prep.numbers.b[i])
    return np.asarray(wa.mean_distance_multipoles(cosmo, b, z, D_SHOW, j1, j3)[0])


def main() -> None:
    cosmo = jd.PLANCK18_PAPER
    survey = jd.load_preset("desi-bgs-lsst-y1").replace(separations_mpc_h=D_SHOW)
    z_mid = 0.5 * (np.asarray(survey.z_edges[1:]) + np.asarray(survey.z_edges[:-1]))
    out = {}
    for sky in ("flat", "full"):
        opts = jd.ForecastOptions(shells="paper", depth="infinite", sky=sky)
        prep = jd.prepare(survey, cosmo, opts)
        out[sky] = (prep, np.asarray(xi_dipole(prep.numbers, prep.integ)))
    prep, flat = out["flat"]
    full = out["full"][1]
    print("d [Mpc/h]:", "  ".join(f"{d:7.0f}" for d in D_SHOW))
    for i, z in enumerate(z_mid):
        r = float(comoving_distance_mpc_h(cosmo, z))
        mean = coffe_coordinates(cosmo, prep, i, z)
        eps2 = (np.asarray(D_SHOW) / r) ** 2
        print(f"z = {z:.2f} (r = {r:.0f} Mpc/h)")
        print("  end-point / flat - 1 :", "  ".join(f"{x:+7.4f}" for x in full[i] / flat[i] - 1))
        print("  mean-dist / flat - 1 :", "  ".join(f"{x:+7.4f}" for x in mean / flat[i] - 1))
        print(
            "  mean-dist (d/r)^2 coefficient at d = 10:",
            f"{(mean[0] / flat[i, 0] - 1) / eps2[0]:+.4f}",
        )
    for sky in ("flat", "full"):
        fc = jd.forecast(jd.load_preset("desi-bgs-lsst-y1"), cosmo, sky=sky)
        print(f"default forecast, sky {sky}: combined S/N = {fc.snr_all:.2f}")


if __name__ == "__main__":
    main()
