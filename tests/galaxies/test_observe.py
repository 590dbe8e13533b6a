"""galaxies/observation.py: galaxies seen at rest and with a peculiar velocity.

The Doppler convergence is not written in the module; it must come out of the distances.
The tests take it from the paper's Eq. (kappa_v), kappa_v / v = 1/(r calH) - 1, computed
from the conformal Hubble rate (sizes/estimators/velocity.doppler_kappa_per_velocity), and
compare it with the observables' finite differences in v: two routes through the
cosmology (distances against the expansion rate) that agree only if the law is right.
"""

import dataclasses
import math

import numpy as np
import pytest

from jaxdipole.cosmology import PLANCK18_PAPER, comoving_distance_mpc_h
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.mock import load_mock_params
from jaxdipole.galaxies.observation import Intrinsic, observe, placed_at
from jaxdipole.sizes.estimators.velocity import doppler_kappa_per_velocity, redshift_lever

PARAMS = load_mock_params()
MODEL = sel.model_arrays(PARAMS)


@pytest.fixture(scope="module")
def intrinsic():
    """Galaxies over the mock's ranges of redshift, luminosity, colour and size (drawing
    the mock itself costs 8 s of its luminosity-function tables; the law is per galaxy)."""
    rng = np.random.default_rng(4)
    n = 3000
    return Intrinsic(
        z=rng.uniform(0.02, 0.6, n),
        m_abs=rng.uniform(-23.0, -17.0, n),
        colour=rng.uniform(0.1, 1.1, n),
        r_kpc=np.exp(rng.normal(1.0, 0.6, n)),
        rz_noise=rng.standard_normal(n),
        sigma_v_km_s=np.full(n, np.nan),
        source="galaxies over the mock's ranges",
    )


def _features(cat):
    """(ln(theta D_A(z_obs)) [kpc], r - DM(z_obs)) per galaxy: what an estimator computes."""
    chi = np.asarray(comoving_distance_mpc_h(PLANCK18_PAPER, cat.z))
    d_a_kpc = chi / (1 + cat.z) / PLANCK18_PAPER.h * 1e3
    ln_r = np.log(cat.r_half_arcsec * d_a_kpc / (180 / math.pi * 3600))
    return ln_r, cat.mag_r - np.asarray(sel.distance_modulus(PLANCK18_PAPER, cat.z))


def test_zero_velocity_is_the_catalogue_at_rest(intrinsic):
    """v = 0 given explicitly takes the moving branch and gives the rest frame's values bit
    for bit (z + (1 + z) 0 and 10 log10(1) are exact): the mock with velocities is the same
    mock."""
    rest = observe(MODEL, PARAMS["r_z"], intrinsic, PLANCK18_PAPER)
    still = observe(MODEL, PARAMS["r_z"], intrinsic, PLANCK18_PAPER, np.zeros(len(intrinsic)))
    for c in ("z", "mag_g", "mag_r", "mag_z", "r_half_arcsec"):
        assert np.array_equal(getattr(rest, c), getattr(still, c)), c


def test_the_distances_give_the_papers_doppler_convergence(intrinsic):
    """d ln R_inferred / dv = 1/(r calH) - 1 and d(r - DM(z_obs) - K_r(z_obs)) / dv =
    -(5 / ln 10) (1/(r calH) - 1), by central differences at v = +-1e-6 (the second-order
    terms are 1e-6 of the first), to 1e-5 relative: the law of observe() carries the
    paper's Eq. (kappa_v) for sizes and fluxes alike, and z_obs - z = (1 + z) v."""
    v = 1e-6
    seen = [observe(MODEL, PARAMS["r_z"], intrinsic, PLANCK18_PAPER, s * v) for s in (1, -1)]
    (lr_p, m_p), (lr_m, m_m) = (_features(c) for c in seen)
    colour = intrinsic.colour
    k_p, k_m = (np.asarray(sel.k_correction(MODEL.k_correction["r"], c.z, colour)) for c in seen)
    kv = doppler_kappa_per_velocity(PLANCK18_PAPER, intrinsic.z)
    np.testing.assert_allclose((lr_p - lr_m) / (2 * v), kv, rtol=1e-5)
    np.testing.assert_allclose(
        ((m_p - k_p) - (m_m - k_m)) / (2 * v), -5 / math.log(10) * kv, rtol=1e-5
    )
    np.testing.assert_allclose((seen[0].z - seen[1].z) / (2 * v), 1 + intrinsic.z, rtol=1e-9)
    # the lever the forecast uses, (1 + z) / (kappa_v / v), as docs/sizes.md quotes it
    np.testing.assert_allclose(
        redshift_lever(PLANCK18_PAPER, [0.1, 0.15, 0.2, 0.25, 0.35]),
        [0.113, 0.180, 0.256, 0.340, 0.541],
        atol=5e-4,
    )
    # and how far the redshift steps move r through the distance modulus (docs/sizes.md)
    dm = lambda z, dz: float(  # noqa: E731
        sel.distance_modulus(PLANCK18_PAPER, z + dz) - sel.distance_modulus(PLANCK18_PAPER, z)
    )
    shifts = np.array([dm(0.15, 0.002), dm(0.15, 0.008), dm(0.35, 0.002), dm(0.35, 0.008)])
    assert np.all(np.abs(shifts - [0.03, 0.12, 0.014, 0.057]) <= [5e-3, 5e-3, 5e-4, 5e-4])


def test_a_catalogue_placed_at_another_redshift_is_its_galaxies_seen_from_there(intrinsic):
    """placed_at recovers each galaxy's rest-frame properties from the catalogue with the
    K-corrections (sel.rest_colour's inversion) and sees them from z + dz: against the
    mock's own intrinsic galaxies observed at z + dz, sizes to 1e-12 and magnitudes to 2e-3
    (the colour inversion's grid; 2e-4 for 99% of galaxies)."""
    rest = observe(MODEL, PARAMS["r_z"], intrinsic, PLANCK18_PAPER)
    same = placed_at(MODEL, rest, 0.0, PLANCK18_PAPER)
    np.testing.assert_allclose(same.r_half_arcsec, rest.r_half_arcsec, rtol=1e-12)
    np.testing.assert_allclose(same.mag_r, rest.mag_r, atol=1e-12)
    dz = 0.01
    moved = placed_at(MODEL, rest, dz, PLANCK18_PAPER)
    there = observe(
        MODEL, PARAMS["r_z"], dataclasses.replace(intrinsic, z=intrinsic.z + dz), PLANCK18_PAPER
    )
    np.testing.assert_allclose(moved.z, there.z, rtol=1e-15)
    np.testing.assert_allclose(moved.r_half_arcsec, there.r_half_arcsec, rtol=1e-12)
    for band in ("mag_r", "mag_g"):
        d = np.abs(getattr(moved, band) - getattr(there, band))
        assert d.max() < 2e-3 and np.percentile(d, 99) < 2e-4, band
    # fainter from further away: galaxies can only leave a flux-limited sample
    assert np.all(moved.mag_r > rest.mag_r)
