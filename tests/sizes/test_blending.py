"""Blended scenes (sizes/measurers/blending.py) and PSF-size leakage (sizes/measurers/psf_error.py): the counts
against their published anchors, the fit on a lone galaxy and on placed neighbours, sep's
mask, the leakage against the Gaussian analytic limit and the power against quadrature."""

import math

import numpy as np
import pytest

pytest.importorskip("galsim")
pytest.importorskip("sep")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxdipole.errors import ConfigError  # noqa: E402
from jaxdipole.sizes.imaging.stamps import ImagingDescription, make_imaging  # noqa: E402
from jaxdipole.sizes.measurers import blending as bl  # noqa: E402
from jaxdipole.sizes.measurers import psf_error as pe  # noqa: E402
from jaxdipole.sizes.measurers.methods import hsm_calibration  # noqa: E402

# a noiseless fit stops within ~1e-3 sigma of its minimum (sersicfit.DECREMENT_TOL); over
# a +-0.02 kappa (or +-0.01 dT/T) difference that is ~1e-4 of the response, and the
# symmetric difference's O(step^2) term is below that
RESPONSE_ALONE = 1e-3
LEAKAGE_VS_GAUSSIAN = 1e-3
R, MAG = 1.0, 18.5


@pytest.fixture(scope="module")
def setup():
    imaging = make_imaging(ImagingDescription(n_visits=18.4))
    return imaging, hsm_calibration(imaging), {}


def _one(dx, dy, r, mag):
    return bl.Neighbours(np.array([dx]), np.array([dy]), np.array([r]), np.array([mag]))


def test_counts_meet_their_anchors():
    c = bl.NeighbourCounts()
    assert c.cumulative_deg2(19.5) == pytest.approx(700.0, rel=1e-12)
    for m in (22.0, 24.0, 26.5):  # the LSST Science Book law, r = i + 0.4
        assert c.cumulative_deg2(m) == pytest.approx(
            3600 * 46 * 10 ** (0.31 * (m - 0.4 - 25)), rel=1e-12
        )
    for m in (19.5, c.r_join):  # continuous at both joins
        assert c.cumulative_deg2(m - 1e-9) == pytest.approx(c.cumulative_deg2(m + 1e-9), rel=1e-7)
    assert c.slope(18.0) == 0.6 and c.slope(25.0) == 0.31
    assert 0.31 < c.middle_slope < 0.8
    m = c.draw_magnitudes(200_000, np.random.default_rng(3))
    frac = np.mean(m < 22.0)
    expect = (c.cumulative_deg2(22.0) - c.cumulative_deg2(16.0)) / c.total_deg2()
    assert frac == pytest.approx(expect, abs=4 * math.sqrt(expect / 200_000))
    with pytest.raises(ConfigError, match="size_factor"):
        bl.NeighbourCounts(size_factor=0.0)


def test_lone_galaxy_has_response_one_and_a_far_neighbour_changes_nothing(setup):
    imaging, calib, tables = setup
    far = _one(60.0, 0.0, 1.0, 19.0)  # outside the stamp and its fitted cutout
    ls = bl.scene_log_sizes(R, MAG, far, imaging, calib, tables, 0.0, 0.02)
    assert ls[0, 0] == pytest.approx(math.log(R), abs=1e-4)
    resp = (ls[:, 1] - ls[:, 2]) / 0.04
    np.testing.assert_allclose(resp, 1.0, atol=RESPONSE_ALONE)
    # GalSim renders the shifted sum on a larger FFT grid (its folding threshold): ~3e-5
    np.testing.assert_allclose(ls[1:, 0], ls[0, 0], atol=1e-4)
    s = bl.summarise(ls[None], 0.02)
    assert s["none"]["fraction_moved_or_failed"] == 0.0 and s["isolated"][
        "response"
    ] == pytest.approx(1.0, abs=RESPONSE_ALONE)


def test_a_close_neighbour_moves_the_size_and_sep_masks_it(setup):
    imaging, calib, tables = setup
    near = _one(3.0, 0.0, 0.5, 20.0)
    img = bl.render_scene(R, MAG, near, imaging)
    rms = bl.scene_rms(img, imaging)
    mask = bl.neighbour_mask(img, rms)
    c = img.shape[0] // 2
    px = imaging.config.pixel_scale_arcsec
    assert mask[c, c + int(round(3.0 / px))] and not mask[c, c]  # numpy [y, x]
    ls = bl.scene_log_sizes(R, MAG, near, imaging, calib, tables, 0.0, 0.02)
    shift_none, shift_sep = ls[1, 0] - ls[0, 0], ls[2, 0] - ls[0, 0]
    assert shift_none > 0.01  # its light sits where the galaxy's wings are
    assert abs(shift_sep) < 0.5 * shift_none
    with pytest.raises(ConfigError, match="deblender"):
        bl.measure_scene(img, rms, imaging, calib, tables, "scarlet")


def test_leakage_is_the_gaussian_limit():
    """Gaussian galaxy (Sersic n = 0.5) through a Gaussian PSF: the fit with a PSF whose T is
    off by t returns T_gal + t T_psf, so d ln R / dt = T_psf / (2 T_gal) exactly."""
    im = make_imaging(
        ImagingDescription(
            psf_model="gaussian", optics="none", sersic_n=0.5, seeing_fwhm_arcsec=0.8
        )
    )
    calib, tables = hsm_calibration(im), {}
    s_psf = 0.8 / (2 * math.sqrt(2 * math.log(2)))
    for r in (0.6, 1.2):
        s_gal = r / math.sqrt(2 * math.log(2))  # a Gaussian's half-light radius is 1.1774 sigma
        expect = s_psf**2 / (2 * s_gal**2)
        assert pe.size_leakage(r, im, calib, tables) == pytest.approx(
            expect, rel=LEAKAGE_VS_GAUSSIAN
        )


def test_psf_power_is_the_integral_of_its_correlation():
    """C(ell = 0) = int xi d^2 theta, by a 2D quadrature of the Gaussian correlation; and the
    rms for a given ratio inverts it."""
    theta_c, t_rms = math.radians(1.0), 2e-3
    x = np.linspace(-8 * theta_c, 8 * theta_c, 801)
    xi = t_rms**2 * np.exp(-(x[:, None] ** 2 + x[None, :] ** 2) / (2 * theta_c**2))
    c0 = xi.sum() * (x[1] - x[0]) ** 2
    ratio = pe.psf_power_over_white(0.3, 0.5, 1e6, t_rms, 1.0)
    assert ratio == pytest.approx(0.3**2 * c0 * 1e6 / 0.5**2, rel=1e-6)
    t = pe.t_rms_for_ratio(0.3, 0.5, 1e6, 1.0, ratio=float(ratio))
    assert t == pytest.approx(t_rms, rel=1e-12)
    assert pe.psf_power_over_white(0.3, 0.5, 1e6, t_rms, 1.0, ell=200.0) < ratio
