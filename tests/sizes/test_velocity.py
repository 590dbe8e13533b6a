"""sizes/estimators/velocity.py: kappa_hat's response to a peculiar velocity.

Default: a population whose answer is known in closed form. Sizes evolve as
ln R = a - e ln(1 + z) + scatter, independent of flux, and every galaxy is far brighter
than the limit, so no galaxy leaves the sample; the estimator is ln R_inferred less a
quadratic in z fitted to the sample at rest. Its response to a magnification is 1 and its
response to the observed redshift is eta_z = -poly'(z): the size evolution the issue says
a size-only estimator carries. The galaxies observed with +-v (galaxies/observation.py, no
Doppler convergence written in) must then respond as eta <kappa_v / v> + eta_z <1 + z>.

Slow: the learned estimator on both mock families (examples/velocity_response.py in small).
"""

import dataclasses

import numpy as np
import pytest

from jaxdipole.cosmology import PLANCK18_PAPER, comoving_distance_mpc_h
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import load_mock_params
from jaxdipole.galaxies.observation import Intrinsic, observe
from jaxdipole.sizes.estimators.velocity import (
    doppler_kappa_per_velocity,
    velocity_check,
    velocity_response,
)

PARAMS = load_mock_params()
MODEL = sel.model_arrays(PARAMS)
Z_EDGES = (0.1, 0.2, 0.3)
EVOLUTION = 1.5  # ln R falls by 1.5 ln(1 + z)


def _ln_r_kpc(cat):
    chi = np.asarray(comoving_distance_mpc_h(PLANCK18_PAPER, cat.z))
    return np.log(cat.r_half_arcsec * chi / (1 + cat.z) / PLANCK18_PAPER.h * 1e3 / 206264.806)


@dataclasses.dataclass(frozen=True)
class SizeMinusTrend:
    """kappa_hat = ln R_inferred - poly(z), the quadratic fitted to the calibration sample."""

    name: str = "size-minus-trend"

    def calibrate(self, base, z_edges):
        return np.polyfit(base.z, _ln_r_kpc(base), 2)

    def kappa_hat(self, cat, calib):
        return _ln_r_kpc(cat) - np.polyval(calib, cat.z)


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(3)
    n = 8_000
    z = rng.uniform(0.09, 0.31, n)
    intr = Intrinsic(
        z=z,
        m_abs=rng.uniform(-24.0, -23.0, n),  # r < 17 at z < 0.31: the 19.5 limit never binds
        colour=np.full(n, 0.8),
        r_kpc=np.exp(1.0 - EVOLUTION * np.log1p(z) + 0.1 * rng.standard_normal(n)),
        rz_noise=np.zeros(n),
        sigma_v_km_s=np.full(n, np.nan),
        source="evolving sizes",
    )
    return lambda v: observe(MODEL, PARAMS["r_z"], intr, PLANCK18_PAPER, v)


def test_the_redshift_response_is_the_size_evolution(toy):
    """From the sample at rest alone: eta = 1 (to 1e-3: the one-sided steps' O(k^2)
    residual), eta_z = -poly'(z) averaged over each bin (to 1e-6: the quadratic's
    difference in dz is linear, which the extrapolation removes exactly), close to the
    evolution's e / (1 + z) (to 5%: the fitted quadratic against the true law)."""
    est = SizeMinusTrend()
    rest = toy(None)
    calib = est.calibrate(rest.take((rest.z >= 0.1) & (rest.z < 0.3)), Z_EDGES)
    vr = velocity_response(rest, Z_EDGES, est, calib, n_boot=4)
    np.testing.assert_allclose(vr.eta, 1.0, atol=1e-3)
    ib = np.digitize(rest.z, Z_EDGES) - 1
    slope = -np.polyval(np.polyder(calib), rest.z)
    expected = [slope[ib == i].mean() for i in range(2)]
    np.testing.assert_allclose(vr.eta_z, expected, rtol=1e-6)
    evolution = [(EVOLUTION / (1 + rest.z))[ib == i].mean() for i in range(2)]
    np.testing.assert_allclose(vr.eta_z, evolution, rtol=0.05)
    np.testing.assert_allclose(vr.epsilon_z, vr.eta_z / vr.eta)


def test_galaxies_seen_moving_respond_as_predicted(toy):
    """The same galaxies observed with v = +-0.002 c: measured (<T>(+v) - <T>(-v)) / 2v
    against eta <kappa_v / v> + eta_z <1 + z> from the sample at rest, to 1% (the product of
    bin means against the mean of the product over a bin 0.1 wide: ~2e-3), while the
    magnification-only prediction misses by more than 10%: the check fails if eta_z is left
    out."""
    est = SizeMinusTrend()
    chk = velocity_check(toy, Z_EDGES, est, n_boot=4)
    np.testing.assert_allclose(chk.measured, chk.predicted, rtol=0.01)
    assert np.all(np.abs(chk.magnification_only / chk.measured - 1) > 0.1)
    rest = toy(None)
    kv = doppler_kappa_per_velocity(PLANCK18_PAPER, rest.z)
    assert np.all(kv[(rest.z > 0.1) & (rest.z < 0.3)] > 0)  # low z: a receding galaxy magnified


@pytest.mark.slow
@pytest.mark.parametrize("family", ["built-in", "independent"])
def test_the_learned_estimators_velocity_response_on_both_mock_families(family):
    """The learned estimator (its population fitted to the sample at rest) on 120 deg^2 of
    each mock family, drawn to r < 19.8 and observed with +-0.002 c: in z 0.1-0.3, where
    the velocity response is measured to 3-6%, measured against predicted within 3 paired
    bootstrap errors; the magnification-only prediction is more than 3 errors too high in
    both bins (measured 0.81, 0.57 of it on the built-in mock, docs/sizes.md)."""
    from jaxdipole.galaxies.independent import VARIANTS, independent_mock
    from jaxdipole.galaxies.mock import bgs_mock
    from jaxdipole.sizes.estimators.learned import learned_estimator

    deep = {**PARAMS, "sample": {**PARAMS["sample"], "r_max": 19.8}}
    if family == "built-in":
        seen = lambda v: bgs_mock(seed=31, params=deep, area_deg2=120.0, v_over_c=v)  # noqa: E731
    else:
        seen = lambda v: independent_mock(VARIANTS[0], 31, 19.8, area_deg2=120.0, v_over_c=v)  # noqa: E731
    edges = (0.1, 0.2, 0.3, 0.4, 0.5)
    chk = velocity_check(seen, edges, learned_estimator(), n_boot=60)
    low = slice(0, 2)
    assert np.all(np.abs(chk.pull[low]) < 3), chk
    assert np.all(
        (chk.magnification_only[low] - chk.measured[low]) > 3 * chk.measured_error[low]
    ), chk
