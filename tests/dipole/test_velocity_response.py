"""The forecast with kappa_hat's response to a velocity (option doppler_response, the
survey's redshift_response; dipole/signal.doppler_prefactor).

Exact laws: the signal is linear in the Doppler prefactor A and the kappa cosmic variance
Xi_1 quadratic, the other terms do not hold it, so with A -> A - epsilon_z (1 + z) the
signal scales per bin by r = (A - epsilon_z (1 + z)) / A and Xi_1 by r^2, to rounding; and
the S/N's derivative in epsilon_z (through SurveyNumbers.doppler_z_term) against central
finite differences.
"""

import dataclasses

import jax
import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.cosmology import comoving_distance_mpc_h, conformal_hubble_h_mpc
from jaxdipole.dipole.pipeline import forecast_from_integrals
from jaxdipole.errors import ConfigError

EPS = (-1.0, -1.3, -1.1, 0.3)


@pytest.fixture(scope="module")
def pair():
    s = jd.load_preset("desi-bgs-lsst-y1").replace(redshift_response=EPS)
    return s, jd.forecast(s), jd.forecast(s, doppler_response="velocity")


def test_the_signal_scales_by_the_velocity_response_and_xi1_by_its_square(pair):
    s, mag, vel = pair
    cosmo = mag.prepared.cosmo
    z = np.asarray(s.z_mid)
    a = 1.0 - 1.0 / (
        np.asarray(conformal_hubble_h_mpc(cosmo, z)) * np.asarray(comoving_distance_mpc_h(cosmo, z))
    )
    r = (a - np.asarray(EPS) * (1 + z)) / a
    np.testing.assert_allclose(
        np.asarray(vel.result.xi), r[:, None] * np.asarray(mag.result.xi), rtol=1e-12
    )
    t0, t1 = mag.result.terms, vel.result.terms
    np.testing.assert_allclose(
        np.asarray(t1.xi1), r[:, None, None] ** 2 * np.asarray(t0.xi1), rtol=1e-12
    )
    for name in ("xi2", "xi3"):
        np.testing.assert_array_equal(np.asarray(getattr(t1, name)), np.asarray(getattr(t0, name)))
    # the magnification default ignores the field; the preset's own makes the S/N fall
    assert float(jd.forecast(s.replace(redshift_response=None)).snr_all) == float(mag.snr_all)
    assert float(vel.snr_all) < float(mag.snr_all)


def test_velocity_needs_the_field_and_names_it():
    s = jd.load_preset("ye2025")
    with pytest.raises(ConfigError, match="needs the survey field 'redshift_response'") as e:
        jd.forecast(s, doppler_response="velocity")
    assert e.value.fields == ("doppler_response",)


@pytest.mark.slow
def test_the_snr_gradient_in_the_redshift_response_matches_finite_differences(pair):
    """d S/N / d epsilon_z per bin, by autodiff through doppler_z_term = epsilon_z (1 + z),
    against central differences of step 1e-4 (1e-5 relative: the S/N is smooth in it)."""
    s, _, vel = pair
    prep = vel.prepared
    one_plus_z = 1.0 + np.asarray(s.z_mid)

    def snr(eps):
        nums = dataclasses.replace(prep.numbers, doppler_z_term=eps * one_plus_z)
        return forecast_from_integrals(nums, prep.integ, prep.options.noise).snr_all

    eps = np.asarray(EPS)
    grad = np.asarray(jax.grad(snr)(eps))
    h = 1e-4
    fd = np.array(
        [(float(snr(eps + h * e)) - float(snr(eps - h * e))) / (2 * h) for e in np.eye(4)]
    )
    np.testing.assert_allclose(grad, fd, rtol=1e-5)
    assert np.all(grad[:3] > 0)  # a response closer to the magnification one: more S/N
