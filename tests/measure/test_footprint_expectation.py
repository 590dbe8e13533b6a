"""The footprint expectation (measure/expectation.py) against the forecast's own window and
sub-shell model, for a full-sky shell."""

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.measure.estimator import MeasureConfig
from jaxdipole.measure.expectation import b0_bias, footprint_expectation
from jaxdipole.power import linear_power_z0, load_power_emulator
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.survey import ESTIMATOR_FIELDS

SURVEY = jd.load_preset("desi-bgs-lsst-y1")


def _power(k):
    return np.asarray(linear_power_z0(PLANCK18_PAPER, np.asarray(k), load_power_emulator()))


@pytest.mark.slow
def test_expectation_of_a_full_sky_shell_is_the_bin_averaged_forecast():
    """Randoms over the full sky with the preset's dN/dz in z = 0.1-0.2: the pair average of
    the full-sky correlation equals the forecast's bin average over 16 sub-shells (its
    depth window, its full-sky coefficients) at d = 20 Mpc/h (measured 1.003 with
    these pairs; 0.998 at 40 Mpc/h, and below the forecast beyond: docs/validation.md,
    "Light-cone mocks with a footprint"; 1%: three times the pair sample's noise; both carry the evolution across the bin, +11% over the bin centre,
    docs/physics.md section 7). An independent route: a Monte Carlo over pairs against
    the forecast's analytic window and pair weights. Slow (20 s in the suite: the forecast
    compiles for --z-nodes 16)."""
    rng = np.random.default_rng(0)
    n = 200_000
    z = rng.uniform(0.1, 0.2, n)  # dN/dz is constant in the 0.1-wide slice
    ra, dec = rng.uniform(0, 360, n), np.degrees(np.arcsin(rng.uniform(-1, 1, n)))
    randoms = SkyCatalogue(ra, dec, z, np.ones(n))
    d = (20.0,)
    mc = MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=d, width_mpc_h=20.0)
    bias = b0_bias(SURVEY.bias_b0, PLANCK18_PAPER)
    got = footprint_expectation(
        randoms, PLANCK18_PAPER, mc, bias, _power, n_numbers=20000, n_kappa=n
    )
    # what the estimator says per bin of the preset (one bin is kept); the estimator stays
    drop = tuple(f for f in ESTIMATOR_FIELDS if f != "kappa_estimator")
    one_bin = SURVEY.replace(
        z_edges=(0.1, 0.2),
        b=SURVEY.b[:1],
        nbar_h3_mpc3=SURVEY.nbar_h3_mpc3[:1],
        sigma_kappa=SURVEY.sigma_kappa[:1],
        separations_mpc_h=d,
        **{k: None for k in drop},
    )
    opts = jd.ForecastOptions(depth="slab", sky="full", shell_width_mpc_h=20.0, z_nodes=16)
    xi = np.asarray(jd.forecast(one_bin, options=opts).result.xi)[0]
    np.testing.assert_allclose(got[0], xi, rtol=1e-2)
