"""The footprint expectation (measure/expectation.py) for a full-sky shell against the
forecast's window and sub-shell model (docs/validation.md, "Light-cone mocks with a
footprint").

    python examples/footprint_vs_forecast.py                                  # z 0.1-0.2
    python examples/footprint_vs_forecast.py --z 0.15,0.16 --d 5,10,...,60 --width 5 --z-nodes 1

Randoms uniform over the sky and uniform in z inside the shell (the preset's dN/dz is
constant in 0.1-wide slices), b = b0 / D(z); prints the pair average over the forecast's
`--depth slab --sky full` signal for each --z-nodes, per separation (about 30 s).
"""

from __future__ import annotations

import argparse

import numpy as np

import jaxdipole as jd
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure import MeasureConfig, b0_bias, footprint_expectation
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.sky import SkyCatalogue
from jaxdipole.survey import ESTIMATOR_FIELDS

# what the estimator says per bin of the preset (one bin is kept); the estimator stays
DROP = tuple(f for f in ESTIMATOR_FIELDS if f != "kappa_estimator")


def _numbers(text):
    if "..." in text:  # a,b,...,c: an arithmetic sequence
        a, b, _, c = (float(v) for v in text.replace("...", "nan").split(",") if v)
        return tuple(np.arange(a, c + 0.5 * (b - a), b - a))
    return tuple(float(v) for v in text.split(","))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--z", default="0.1,0.2", help="the shell's redshift range")
    ap.add_argument("--d", default="20,40,...,160", help="separations, Mpc/h")
    ap.add_argument("--width", type=float, default=20.0)
    ap.add_argument("--z-nodes", default="16,1")
    ap.add_argument("--randoms", type=int, default=400_000)
    args = ap.parse_args(argv)
    z_lo, z_hi = _numbers(args.z)
    d = _numbers(args.d)
    survey = jd.load_preset("desi-bgs-lsst-y1")
    emu = load_power_emulator()

    def power(k):
        return np.asarray(linear_power_z0(PLANCK18_PAPER, np.asarray(k), emu))

    rng = np.random.default_rng(0)
    n = args.randoms
    z = rng.uniform(z_lo, z_hi, n)
    ra, dec = rng.uniform(0, 360, n), np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    randoms = SkyCatalogue(ra, dec, z, np.ones(n))
    mc = MeasureConfig(z_edges=(z_lo, z_hi), d_mpc_h=d, width_mpc_h=args.width)
    bias = b0_bias(survey.bias_b0, PLANCK18_PAPER)
    got = footprint_expectation(
        randoms, PLANCK18_PAPER, mc, bias, power, n_numbers=3000, n_kappa=60000
    )[0]
    one_bin = survey.replace(
        z_edges=(z_lo, z_hi),
        b=survey.b[:1],
        nbar_h3_mpc3=survey.nbar_h3_mpc3[:1],
        sigma_kappa=survey.sigma_kappa[:1],
        separations_mpc_h=d,
        **{k: None for k in DROP},
    )
    print("d [Mpc/h]:      " + " ".join(f"{v:6.0f}" for v in d))
    out = {}
    for zn in (int(v) for v in args.z_nodes.split(",")):
        opts = jd.ForecastOptions(
            depth="slab", sky="full", shell_width_mpc_h=args.width, z_nodes=zn
        )
        xi = np.asarray(jd.forecast(one_bin, options=opts).result.xi)[0]
        out[zn] = got / xi
        print(f"--z-nodes {zn:2d}:   " + " ".join(f"{v:6.3f}" for v in out[zn]))
    return out


if __name__ == "__main__":
    main()
