"""The estimators of sizes/estimators/calibrated.py: exact limits, the score identity for their
response, the Cramer-Rao bound, and the mock's velocity dispersions."""

import copy

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.galaxies.mock import bgs_mock, bgs_mock_past_limit, load_mock_params
from jaxdipole.sizes.estimators.calibrated import ESTIMATORS, early_type, paper_estimator
from jaxdipole.sizes.estimators.response import injection_response, selected_mask

Z = (0.1, 0.2, 0.3, 0.4, 0.5)


def _synthetic(n=30_000, seed=5, constant=False):
    rng = np.random.default_rng(seed)
    m = rng.uniform(15.0, 20.0, n)
    r = np.full(n, 0.9) if constant else 10 ** (-0.12 * (m - 18.0) + 0.1 * rng.standard_normal(n))
    early = rng.uniform(size=n) < 0.4
    return Catalogue(
        z=rng.uniform(0.1, 0.5, n),
        mag_g=m + rng.uniform(0.5, 1.2, n),
        mag_r=m,
        mag_z=m - 0.4,
        r_half_arcsec=r,
        sigma_v_km_s=np.where(early, 10 ** rng.normal(2.2, 0.1, n), np.nan),
        source="synthetic",
    )


def test_one_magnitude_cell_is_the_redshift_estimator():
    cat = _synthetic()
    one = paper_estimator(mag_cell=100.0)
    zonly = ESTIMATORS["redshift"]
    base = cat.take(selected_mask(cat, Z))
    np.testing.assert_array_equal(
        one.kappa_hat(base, one.calibrate(base, Z)), zonly.kappa_hat(base, zonly.calibrate(base, Z))
    )
    a = injection_response(cat, Z, estimator=one, n_boot=2)
    b = injection_response(cat, Z, estimator=zonly, n_boot=2)
    np.testing.assert_array_equal(a.eta, b.eta)
    np.testing.assert_array_equal(a.scatter, b.scatter)


@pytest.mark.parametrize("name", list(ESTIMATORS))
def test_constant_sizes_give_unit_response_for_every_estimator(name):
    """Every galaxy the same size: each kappa_hat is kappa (the ratio estimators) or
    ln(1 + kappa) (the log ones, whose symmetric difference is 1 + kappa^2/3), whatever the
    flux limit lets in; and the scatter is zero. The regression estimators calibrate every
    galaxy; magnitude cells drop the magnified galaxies that leave the catalogue's sharp
    bright end (r = 15) for a cell that was empty."""
    est = ESTIMATORS[name]
    r = injection_response(_synthetic(constant=True), Z, estimator=est, n_boot=2)
    np.testing.assert_allclose(r.eta, 1.0, rtol=2e-4)
    assert np.all(r.scatter < 1e-8)
    assert r.n_dropped == 0 or "mag_r" in getattr(est, "coordinates", ())


@pytest.mark.slow
def test_mock_velocity_dispersions_and_the_plane_zero_point():
    """Early types (the red sequence) carry sigma_v, blue galaxies none; an L* early type has
    150-250 km/s (SDSS: ~200 km/s); moving the plane's zero point c changes every sigma_v by
    one factor and the fundamental-plane estimator not at all (it fits its plane)."""
    cat = bgs_mock(seed=3, area_deg2=20.0)
    early = early_type(cat)
    assert 0.3 < early.mean() < 0.6
    sv = cat.sigma_v_km_s[early]
    assert 150 < np.median(sv) < 250 and np.all(sv > 0)
    params = copy.deepcopy(load_mock_params())
    params["velocity_dispersion"]["c"] += 0.1
    moved = bgs_mock(seed=3, area_deg2=20.0, params=params)
    np.testing.assert_allclose(moved.sigma_v_km_s[early] / sv, 10 ** (-0.1 / 1.49), rtol=1e-10)
    fp = ESTIMATORS["fundamental-plane"]
    base, base2 = (c.take(selected_mask(c, Z)) for c in (cat, moved))
    np.testing.assert_allclose(
        fp.kappa_hat(base2, fp.calibrate(base2, Z)),
        fp.kappa_hat(base, fp.calibrate(base, Z)),
        atol=1e-9,
    )


@pytest.mark.slow
def test_injection_response_is_the_score_covariance_and_obeys_cramer_rao():
    """d<T>/d kappa = E[T s] for the model's score s: the injected response of each estimator
    against its covariance with the score on the unlensed mock (3 sigma of the two errors
    combined); and no estimator beats the likelihood one's 1/sqrt(<F>) (Cramer-Rao), by more
    than the injection's error: the photometric score and information for the estimators of
    (R, m_r, colour), the ones with sigma_v for the fundamental plane."""
    from jaxdipole.sizes.estimators.optimal import galaxy_scores, information_per_bin

    cosmo, z = jd.PLANCK18_PAPER, np.asarray(Z)
    p = sel.model_arrays(load_mock_params())
    cat = bgs_mock_past_limit(seed=1)
    base = cat.take(selected_mask(cat, z))
    ib = np.digitize(base.z, z) - 1
    for name in ("paper", "invariant", "fundamental-plane"):
        with_sv = name == "fundamental-plane"
        s = galaxy_scores(p, cosmo, base, use_sigma_v=with_sv)
        f = np.asarray(information_per_bin(p, cosmo, z, 19.5, with_sigma_v=with_sv)[0])
        est = ESTIMATORS[name]
        k = est.kappa_hat(base, est.calibrate(base, z))
        r = injection_response(cat, z, estimator=est, n_boot=20, seed=2)
        for i in range(4):
            m = (ib == i) & np.isfinite(k)
            ts = k[m] * s[m]
            err = np.hypot(ts.std() / np.sqrt(m.sum()), r.eta_error[i])
            assert abs(ts.mean() - r.eta[i]) < 3 * err, (name, i, ts.mean(), r.eta[i], err)
            eff, eff_err = (
                r.scatter[i] / abs(r.eta[i]),
                r.scatter[i] * r.eta_error[i] / r.eta[i] ** 2,
            )
            assert eff > 1 / np.sqrt(f[i]) - 3 * eff_err, (name, i, eff, 1 / np.sqrt(f[i]))
