"""The default measurement (method hybrid) against the exact pair sum on a light-cone mock:
how far from the exact xi_dip(d) the grid alone and the hybrid are, per separation.

    python examples/exact_where_it_matters.py [--fraction F] [--d-max D] [--seed S]

A light-cone mock of the DES x DECaLS footprint at z 0.1-0.2 (validation/lightcone.py; the
package's preset survey), its kappa catalogue noise-free (kappa_hat = kappa_v, so that the
comparison is of the signal, not of the size noise), measured at the preset's separations
(10, 20, ... Mpc/h, width l_p = 4 Mpc/h) up to --d-max, by `grid` (4 Mpc/h cells), by
`hybrid` (the default: exact pairs for the bins below 25 Mpc/h) and by `pairs` (exact, the
reference). Each difference is printed as a fraction of the largest |xi| of the exact
measurement, the scale on which issue 44 asks for 1%. --fraction keeps a random part of
the number-count objects and randoms (all kappa objects kept): the pair count's cost falls
with it, the grid's error (pairs moved across bins' edges) does not fall with density.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import jaxdipole as jd
from jaxdipole.measure import MeasureConfig, measure_dipole
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.sky import SkyCatalogue
from jaxdipole.validation import LightconeConfig, lightcone_mock


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fraction", type=float, default=1.0)
    ap.add_argument("--d-max", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    survey, cosmo = jd.load_preset("desi-bgs-lsst-y1"), jd.PLANCK18_PAPER
    emu = load_power_emulator()
    power = lambda k: np.asarray(linear_power_z0(cosmo, np.asarray(k), emu))  # noqa: E731
    cfg = LightconeConfig(footprint="des-decals", z_min=0.1, z_max=0.2, seed=args.seed)
    numbers, randoms, kappa, info = lightcone_mock(survey, cosmo, cfg, power)
    kappa = SkyCatalogue(
        kappa.ra_deg, kappa.dec_deg, kappa.z, kappa.weight, info["kappa_v"], name="kappa_v"
    )
    rng = np.random.default_rng(0)
    if args.fraction < 1:
        numbers = numbers.take(rng.random(len(numbers.z)) < args.fraction)
        randoms = randoms.take(rng.random(len(randoms.z)) < args.fraction)
    d = tuple(v for v in survey.separations_mpc_h if v <= args.d_max)
    print(
        f"light-cone mock (des-decals, z 0.1-0.2, seed {args.seed}): {len(numbers.z)} "
        f"numbers, {len(randoms.z)} randoms, {len(kappa.z)} kappa objects (kappa_v, no noise)"
    )
    xi, took = {}, {}
    for method in ("pairs", "grid", "hybrid"):
        config = MeasureConfig(
            z_edges=(0.1, 0.2), d_mpc_h=d, width_mpc_h=survey.l_p_mpc_h, method=method
        )
        t0 = time.perf_counter()
        xi[method] = measure_dipole(numbers, randoms, kappa, cosmo, config)[0]["xi"]
        took[method] = time.perf_counter() - t0
    scale = np.max(np.abs(xi["pairs"]))
    print("time: " + ", ".join(f"{m} {t:.0f} s" for m, t in took.items()))
    print(f"{'d':>5} {'exact xi':>11} {'grid - exact':>13} {'hybrid - exact':>15}  (/ max|xi|)")
    for j, dj in enumerate(d):
        g = (xi["grid"][j] - xi["pairs"][j]) / scale
        h = (xi["hybrid"][j] - xi["pairs"][j]) / scale
        print(f"{dj:5.0f} {xi['pairs'][j]:+11.4e} {g:+13.4f} {h:+15.4f}")
    for m in ("grid", "hybrid"):
        worst = np.max(np.abs(xi[m] - xi["pairs"])) / scale
        print(f"largest |{m} - exact| / max|xi|: {worst:.4f}")


if __name__ == "__main__":
    main()
