"""The JAX Sersic fit (sersicfit.py) against GalSim's renders, finite differences, the
Cramer-Rao bound, and the measurer wrapper."""

import math

import numpy as np
import pytest

pytest.importorskip("galsim")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from jaxdipole.sizes.imaging.stamps import (  # noqa: E402
    galaxy_flux_adu,
    make_imaging,
    noiseless_stamp,
    simulate_stamp,
    stamp_size_px,
)
from jaxdipole.sizes.measurers.methods import hsm_calibration, measure_jaxfit  # noqa: E402
from jaxdipole.sizes.measurers.sersicfit import (  # noqa: E402
    fit_sersic,
    fit_side_px,
    fit_stamp,
    fit_tables,
    model_image,
)

# GalSim draws these stamps with its own k-space accuracy (kvalue_accuracy 1e-5 of the flux):
# the model must match to a few times that, relative to the peak pixel
MODEL_VS_GALSIM = 3e-5
# noiseless R: the model's residual mismatch moves the fit by ~5e-5 at R = 0.3 arcsec
NOISELESS_R = 2e-4


@pytest.fixture(scope="module")
def imaging():
    return make_imaging()


def _setup(r, imaging):
    n = stamp_size_px(r, imaging.config)
    side = fit_side_px(n)
    t = fit_tables(side, imaging)
    return n, side, t, t.arrays


@pytest.mark.parametrize("r", [0.3, 1.0])
def test_model_matches_galsim_render_and_noiseless_fit_recovers_r(imaging, r):
    n, side, t, tab = _setup(r, imaging)
    clean = noiseless_stamp(r, 18.5, imaging)
    lo = n // 2 - side // 2
    theta = jnp.array([math.log(galaxy_flux_adu(18.5, imaging.config)), math.log(r), 0.0, 0.0])
    model = np.asarray(model_image(theta, tab, side, t.pad_px, imaging.config.pixel_scale_arcsec))
    data = clean[lo : lo + side, lo : lo + side]
    assert np.abs(model - data).max() / data.max() < MODEL_VS_GALSIM
    rms = simulate_stamp(r, 18.5, 1, imaging).rms
    r_fit, _, iters, ok = fit_stamp(clean, rms, 1.05 * r, t, imaging.config.pixel_scale_arcsec)
    assert ok and iters < 10 and abs(r_fit / r - 1) < NOISELESS_R


def test_model_derivatives_match_finite_differences(imaging):
    """jacfwd of the model (what the fit uses) against central differences in every
    parameter, including a sub-pixel centre offset: within 1e-6 of the largest pixel."""
    _, side, t, tab = _setup(0.6, imaging)
    p = imaging.config.pixel_scale_arcsec
    theta = jnp.array([math.log(1e4), math.log(0.6), 0.03, -0.05])

    def f(th):
        return model_image(th, tab, side, t.pad_px, p)

    jac = np.asarray(jax.jacfwd(f)(theta))
    scale = float(jnp.abs(f(theta)).max())
    for i, h in enumerate((1e-5, 1e-5, 1e-5, 1e-5)):
        e = np.zeros(4)
        e[i] = h
        fd = (np.asarray(f(theta + e)) - np.asarray(f(theta - e))) / (2 * h)
        assert np.abs(jac[..., i] - fd).max() < 1e-6 * scale, (
            i,
            np.abs(jac[..., i] - fd).max() / scale,
        )


@pytest.mark.slow
def test_noise_scatter_is_the_cramer_rao_bound(imaging):
    """40 noise realisations of one galaxy: the rms of the fitted ln R equals the
    Cramer-Rao bound sqrt[(J^T J)^-1]_RR of the pixel likelihood within 30% (the sample
    rms of 40 draws has ~11% error), and the mean R is unbiased within 4 standard errors."""
    r, m = 0.7, 19.3
    _, side, t, tab = _setup(r, imaging)
    p = imaging.config.pixel_scale_arcsec
    fits = []
    for seed in range(40):
        st = simulate_stamp(r, m, 100 + seed, imaging)
        r_fit, _, _, ok = fit_stamp(st.image, st.rms, r, t, p)
        assert ok
        fits.append(math.log(r_fit / r))
    st = simulate_stamp(r, m, 100, imaging)
    lo = st.image.shape[0] // 2 - side // 2
    w = 1 / st.rms[lo : lo + side, lo : lo + side].ravel()
    theta = jnp.array([math.log(galaxy_flux_adu(m, imaging.config)), math.log(r), 0.0, 0.0])
    jac = (
        np.asarray(jax.jacfwd(lambda th: model_image(th, tab, side, t.pad_px, p).ravel())(theta))
        * w[:, None]
    )
    crb = math.sqrt(np.linalg.inv(jac.T @ jac)[1, 1])
    fits = np.array(fits)
    assert abs(np.sqrt(np.mean(fits**2)) / crb - 1) < 0.3
    assert abs(fits.mean()) < 4 * fits.std(ddof=1) / math.sqrt(len(fits))


def test_fit_traces_once_per_side_and_measurer_reports_failure(imaging):
    calib = hsm_calibration(imaging)
    tables = {}
    before = fit_sersic._cache_size()
    for seed, r in (
        (1, 0.8),
        (2, 0.801),
        (3, 0.802),
    ):  # one stamp side (101 px), so one fitted side
        st = simulate_stamp(r, 18.0, seed, imaging)
        res = measure_jaxfit(st.image, st.rms, imaging, calib, tables)
        assert res.ok and abs(res.r_half_arcsec / r - 1) < 0.01
    assert len(tables) == 1 and fit_sersic._cache_size() - before <= 1
    blank = simulate_stamp(0.8, 18.0, 4, imaging)
    res = measure_jaxfit(np.zeros_like(blank.image), blank.rms, imaging, calib, tables)
    assert not res.ok and res.reason.startswith("jaxfit:") and math.isnan(res.r_half_arcsec)


# slow: 8 s cold
@pytest.mark.slow
def test_galaxies_larger_than_the_capped_stamp_get_a_grid_they_do_not_wrap_on(imaging):
    """R = 16 arcsec: the stamp is capped at 401 px (5 R across), the fitted side at 201.
    On a grid of twice the side the profile's wings wrap onto the cutout and the noiseless
    fit comes out 2% small; fit_pad_px's grid (10 R past the side) recovers R within
    NOISELESS_R. Typical galaxies keep the twice-the-side grid."""
    from jaxdipole.sizes.measurers.sersicfit import fit_pad_px

    r, p = 16.0, imaging.config.pixel_scale_arcsec
    clean = noiseless_stamp(r, 15.8, imaging)
    rms = simulate_stamp(r, 15.8, 1, imaging).rms
    side = fit_side_px(clean.shape[0])
    pad = fit_pad_px(side, r, p)
    assert side == 201 and pad == 1024 and fit_pad_px(81, 1.2, p) == 164
    wrapped = fit_stamp(clean, rms, r, fit_tables(side, imaging), p)[0]
    padded = fit_stamp(clean, rms, r, fit_tables(side, imaging, pad_px=pad), p)[0]
    assert wrapped / r - 1 < -0.01
    assert abs(padded / r - 1) < NOISELESS_R
    with pytest.raises(ValueError, match="pad_px = 201"):
        fit_tables(side, imaging, pad_px=201)


@pytest.mark.slow
def test_de_vaucouleurs_option_gets_its_wide_grid():
    """--sersic-n 4: the n = 4 wings wrap from far out; with fit_pad_px's 50 R margin the
    noiseless fit recovers R within 1e-4 (on a twice-the-side grid it is 0.1-0.2% small)."""
    from jaxdipole.sizes.imaging.stamps import ImagingDescription
    from jaxdipole.sizes.measurers.sersicfit import fit_pad_px

    imaging4 = make_imaging(ImagingDescription(sersic_n=4.0))
    p = imaging4.config.pixel_scale_arcsec
    for r in (0.5, 1.5):
        st = simulate_stamp(r, 18.5, 1, imaging4)
        clean = noiseless_stamp(r, 18.5, imaging4)
        side = fit_side_px(clean.shape[0])
        pad = fit_pad_px(side, r, p, sersic_n=4.0)
        assert pad > 2 * side + 2
        r_fit = fit_stamp(clean, st.rms, 1.02 * r, fit_tables(side, imaging4, pad_px=pad), p)[0]
        assert abs(r_fit / r - 1) < 1e-4, (r, r_fit / r - 1)
