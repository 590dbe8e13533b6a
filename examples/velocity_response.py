"""kappa_hat's response to a peculiar velocity on both mock families: what the catalogue
at rest predicts against what galaxies observed with a velocity show.

    python examples/velocity_response.py [--area 300] [--seed 21] [--estimator learned]

For each family (the built-in mock, and the independent mock, which the package's
estimators were not built from), the galaxies are drawn to r < 19.8 at their background
redshift and observed (galaxies/observation.py) at rest and with a uniform line-of-sight
velocity v = +-0.002 c (600 km/s): redshifts z + (1 + z) v, sizes and fluxes at their true
distance, K-corrections at the redshift the photons carry. No Doppler convergence is put in
by hand: it comes from the distances. The estimator is calibrated on the sample at rest
(r < 19.5), as a survey calibrates its own, and held fixed.

Per redshift bin it prints, in units of kappa_hat per v:
- measured: (<kappa_hat>(+v) - <kappa_hat>(-v)) / 2v, the same galaxies both ways;
- predicted: eta <kappa_v / v> + eta_z <1 + z>, with eta and eta_z measured from the sample
  at rest alone (sizes/estimators/velocity.py): what the forecast's doppler_response
  'velocity' uses;
- magnification only: eta <kappa_v / v>, the response a velocity was taken to have before;
- measured / predicted, and the pull (measured - predicted) / its paired bootstrap error;
- epsilon_z = eta_z / eta with its error.

docs/sizes.md ("The response to a peculiar velocity") quotes its output.
"""

import argparse

import numpy as np

from jaxdipole.galaxies import VARIANTS, bgs_mock, independent_mock, load_mock_params
from jaxdipole.sizes import ESTIMATORS, velocity_check, velocity_response

Z_EDGES = (0.1, 0.2, 0.3, 0.4, 0.5)
DEEP = 19.8


def builtin(seed, area):
    """The built-in mock to r < 19.8, observed with velocity v (the same galaxies each call)."""
    params = load_mock_params()
    params["sample"] = {**params["sample"], "r_max": DEEP}
    return lambda v: bgs_mock(seed=seed, params=params, area_deg2=area, v_over_c=v)


def independent(seed, area):
    return lambda v: independent_mock(VARIANTS[0], seed, DEEP, area_deg2=area, v_over_c=v)


def estimator_of(name):
    if name == "learned":
        from jaxdipole.sizes import learned_estimator

        return learned_estimator()
    return ESTIMATORS[name]


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--area", type=float, default=300.0, help="deg^2 per family")
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--estimator", default="learned")
    a = ap.parse_args()
    est = estimator_of(a.estimator)
    print(f"estimator {a.estimator}, {a.area:g} deg^2 per family, seed {a.seed}, v = +-0.002 c")
    for family, make in (("built-in mock", builtin), ("independent mock", independent)):
        observed_with = make(a.seed, a.area)
        rest = observed_with(None)
        base = rest.take((rest.mag_r < 19.5) & (rest.z >= Z_EDGES[0]) & (rest.z < Z_EDGES[-1]))
        calib = est.calibrate(base, np.asarray(Z_EDGES))
        chk = velocity_check(observed_with, Z_EDGES, est, calib)
        vr = velocity_response(rest, Z_EDGES, est, calib, n_boot=100, seed=1)
        print(f"{family}: {len(base)} galaxies at rest in 0.1 <= z < 0.5")
        print(
            "  z bin      measured         predicted  magnification-only  "
            "measured/predicted  pull   epsilon_z"
        )
        for i in range(len(Z_EDGES) - 1):
            print(
                f"  {Z_EDGES[i]:.1f}-{Z_EDGES[i + 1]:.1f}  {chk.measured[i]:+6.3f} +- "
                f"{chk.measured_error[i]:.3f}  {chk.predicted[i]:+6.3f}     "
                f"{chk.magnification_only[i]:+6.3f}              "
                f"{chk.measured[i] / chk.predicted[i]:6.3f}            {chk.pull[i]:+5.2f}  "
                f"{vr.epsilon_z[i]:+.2f} +- {vr.epsilon_z_error[i]:.2f}"
            )
