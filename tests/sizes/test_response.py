"""The paper estimator's response to magnification (jaxdipole/sizes/estimators/response.py): exact
limits of the galaxy-model derivative and of the injection, and the two against each other."""

import copy

import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.galaxies.mock import bgs_mock_past_limit, load_mock_params
from jaxdipole.sizes.estimators.response import injection_response, magnify, model_response

Z = (0.1, 0.2, 0.3, 0.4, 0.5)


def _model(alpha, no_k_correction=False):
    """The mock's galaxy model with one size relation for both populations, R ~ L^alpha
    (alpha = beta in the Zhang & Yang form), optionally without K-corrections (so that the
    rest-frame luminosity the sizes follow is the observed one, up to distance)."""
    p = copy.deepcopy(load_mock_params())
    size = {**p["sizes"]["disk"], "alpha": alpha, "beta": alpha}
    p["sizes"] = {"disk": dict(size), "bulge": dict(size)}
    if no_k_correction:
        for band in ("g", "r"):
            table = np.asarray(p["k_correction"][band], dtype=float)
            table[:, :5] = 0.0
            p["k_correction"][band] = table.tolist()
    return sel.model_arrays(p)


# slow: 16 s cold
@pytest.mark.slow
def test_model_limits():
    """Sizes independent of luminosity and no flux limit: kappa_hat = kappa, eta = 1 to
    rounding. R ~ L^alpha in observed luminosity with the BGS flux limit: eta = 1 - 2 alpha,
    0 for alpha = 1/2 (surface brightness conserved); the 2e-3 is the quadrature's
    convergence (n_m, n_u, n_obs doubled move eta by <= 2.3e-3 on the mock's model)."""
    cosmo = jd.PLANCK18_PAPER
    flat = model_response(_model(0.0), cosmo, Z, m_lim=25.0)
    np.testing.assert_allclose(flat.eta, 1.0, atol=1e-10)
    for alpha in (0.5, 0.3):
        r = model_response(_model(alpha, no_k_correction=True), cosmo, Z)
        np.testing.assert_allclose(r.eta, 1 - 2 * alpha, atol=2e-3)
    with pytest.raises(ConfigError, match="mag_cell = 0.02"):
        model_response(_model(0.5), cosmo, Z, mag_cell=0.02)


@pytest.mark.slow
def test_surface_brightness_conserving_sizes_give_zero_response():
    """R ~ L^(1/2) exactly, conditioned on observed magnitude: eta = 0 within 1e-3. With the
    paper's 0.1-mag cells the cells straddling the flux limit leave up to 1.5e-3 (the
    residual scales as mag_cell^2: 1.3e-4 to 2.7e-4 at 0.05 mag, quadrature doubled)."""
    r = model_response(
        _model(0.5, no_k_correction=True), jd.PLANCK18_PAPER, Z, mag_cell=0.05, n_m=1200, n_obs=1400
    )
    assert np.all(np.abs(r.eta) < 1e-3), r.eta


def _synthetic(n=40_000, seed=3, r_of_mag=lambda m: np.ones_like(m)):
    rng = np.random.default_rng(seed)
    m = rng.uniform(15.0, 20.0, n)
    return Catalogue(
        z=rng.uniform(0.1, 0.5, n),
        mag_g=m + 0.7,
        mag_r=m,
        mag_z=m - 0.4,
        r_half_arcsec=r_of_mag(m),
        source="synthetic",
    )


def test_injection_limits_and_magnify():
    cat = _synthetic()
    lensed = magnify(cat, 0.05)
    np.testing.assert_allclose(lensed.mag_r - cat.mag_r, -2.5 * np.log10(1.1), rtol=1e-12)
    np.testing.assert_allclose(lensed.mag_g - lensed.mag_r, cat.mag_g - cat.mag_r, rtol=1e-12)
    np.testing.assert_allclose(lensed.r_half_arcsec, 1.05 * cat.r_half_arcsec, rtol=1e-12)
    # constant sizes: every kappa_hat is exactly kappa, whatever enters at the flux limit
    r = injection_response(cat, Z, kappa=0.02, n_boot=3)
    np.testing.assert_allclose(r.eta, 1.0, rtol=1e-10)
    assert np.all(r.n_galaxies > 5000) and r.method == "injection"
    with pytest.raises(ConfigError, match="must reach past r_max"):
        injection_response(cat.take(cat.mag_r < 19.5), Z)
    with pytest.raises(ConfigError, match="kappa = 0.7"):
        magnify(cat, 0.7)


@pytest.mark.slow
def test_injection_on_the_mock_agrees_with_the_model_derivative():
    """The mock drawn to r < 19.8 (past the limit) and injected with kappa = +-0.02, against
    the autodiff response of the model it was drawn from: within 3 sigma of the injection's
    bootstrap error plus the model quadrature's 3e-3."""
    cat = bgs_mock_past_limit(seed=1)
    inj = injection_response(cat, Z, kappa=0.02, n_boot=40, seed=2)
    model = model_response(sel.model_arrays(load_mock_params()), jd.PLANCK18_PAPER, Z)
    assert np.all(np.abs(inj.eta - model.eta) < 3 * inj.eta_error + 3e-3), (
        inj.eta,
        inj.eta_error,
        model.eta,
    )
    # the paper's eta = 1 is far from both: the size-luminosity relation of the mock's
    # galaxies (R ~ L^0.3 disks, steeper bulges at the bright end) cancels most of the signal
    assert np.all(model.eta < 0.5)


# slow: Monte Carlo of the score (11 s)
@pytest.mark.slow
def test_optimal_information_is_converged_and_its_score_has_zero_mean():
    """<F> per bin, and the mean score, which must vanish (the score's normalisation term
    cancels the flux limit's): doubling the colour quadrature moves <F> by < 0.3%."""
    from jaxdipole.sizes.estimators.optimal import information_per_bin

    p = sel.model_arrays(load_mock_params())
    for with_sv, with_r, lo, hi in (
        (False, True, 0.4, 0.6),
        (True, True, 0.18, 0.26),
        (False, False, 0.45, 0.65),
    ):
        f, mean_s, counts = information_per_bin(
            p, jd.PLANCK18_PAPER, np.asarray(Z), 19.5, with_sigma_v=with_sv, with_sizes=with_r
        )
        f2, _, _ = information_per_bin(
            p,
            jd.PLANCK18_PAPER,
            np.asarray(Z),
            19.5,
            n_u=20,
            with_sigma_v=with_sv,
            with_sizes=with_r,
        )
        np.testing.assert_allclose(f, f2, rtol=3e-3)
        assert np.all(np.abs(np.asarray(mean_s)) < 5e-3 * np.sqrt(np.asarray(f)))
        # (ln R, m_r, c): sigma_eff = 1/sqrt(F) near the intrinsic log-normal widths
        # (0.35-0.46 in ln R), widened by the red/blue mixture at fixed magnitude and colour;
        # with sigma_v the early types (40-50%) add (1 / (ln 10 x 0.07 dex))^2 = 38.5 each
        assert np.all((1 / np.sqrt(f) > lo) & (1 / np.sqrt(f) < hi)), 1 / np.sqrt(f)


@pytest.mark.slow
def test_optimal_estimator_has_unit_response_and_the_information_scatter_by_injection():
    """kappa_hat = s / <F> on the mock (drawn from the same model, past the flux limit), with
    and without the early types' sigma_v, and of (m_r, colour) alone: response (<s>(+k) - <s>(-k)) / (2 k <F>) within 3
    bootstrap sigma of 1, and Var(s) on the unlensed sample within 3 bootstrap sigma plus 1%
    (the mock's tabulated draws) of <F>."""
    from jaxdipole.sizes.estimators.optimal import information_per_bin, injection_check

    cat = bgs_mock_past_limit(seed=1)
    p = sel.model_arrays(load_mock_params())
    cosmo, z = jd.PLANCK18_PAPER, np.asarray(Z)
    for with_sv, with_r in ((False, True), (True, True), (False, False)):
        f = np.asarray(
            information_per_bin(p, cosmo, z, 19.5, with_sigma_v=with_sv, with_sizes=with_r)[0]
        )
        resp, resp_err, var, var_err = injection_check(
            p, cosmo, cat, z, kappa=0.02, n_boot=30, use_sigma_v=with_sv, use_sizes=with_r
        )
        assert np.all(np.abs(resp / f - 1) < 3 * resp_err / f), (resp / f, resp_err / f)
        assert np.all(np.abs(var - f) < 3 * var_err + 0.01 * f), (var / f, var_err / f)


# slow: 41 s cold; the selection model gradients stay in the default run
@pytest.mark.slow
def test_optimal_sigma_gradient_in_the_magnitude_limit_matches_finite_differences():
    """d sigma_kappa,eff / d m_lim by autodiff against central differences (what an optimiser
    over the magnitude limit would use); a coarse quadrature, the same for both. The step is
    small against the flux limit's 0.01-mag logistic width: the central difference's error
    is ~ (h / 0.01)^2 = 4e-6."""
    import jax

    from jaxdipole.sizes.estimators.optimal import information_per_bin

    p = sel.model_arrays(load_mock_params())
    q = dict(n_per_bin=3, n_m=200, n_u=6, n_v=6)

    def sigma(m):
        return 1.0 / jax.numpy.sqrt(
            information_per_bin(p, jd.PLANCK18_PAPER, np.asarray(Z), m, **q)[0]
        )

    g = np.asarray(jax.jacfwd(sigma)(19.3))
    h = 2e-5
    fd = (np.asarray(sigma(19.3 + h)) - np.asarray(sigma(19.3 - h))) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=2e-5, atol=1e-8)
    assert np.all(np.isfinite(g)) and np.any(np.abs(g) > 1e-4)

    # and in an inner bin edge (the optimiser's free edges differentiate the score in z)
    def sigma_edges(z2):
        z = jax.numpy.asarray(Z).at[2].set(z2)
        return 1.0 / jax.numpy.sqrt(information_per_bin(p, jd.PLANCK18_PAPER, z, 19.5, **q)[0])

    g = np.asarray(jax.jacfwd(sigma_edges)(0.3))
    h = 1e-5
    fd = (np.asarray(sigma_edges(0.3 + h)) - np.asarray(sigma_edges(0.3 - h))) / (2 * h)
    assert np.all(np.isfinite(g)) and np.abs(g[1]) > 1e-3
    np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-7)
