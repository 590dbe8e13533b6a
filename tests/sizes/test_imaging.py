"""Size-noise stage: GalSim LSST Y1 stamps and the size measurers."""

import math

import numpy as np
import pytest

galsim = pytest.importorskip("galsim")

from jaxdipole.sizes.imaging.stamps import (  # noqa: E402
    ImagingDescription,
    galaxy_flux_adu,
    make_imaging,
    noiseless_stamp,
    simulate_stamp,
    stamp_size_px,
)
from jaxdipole.sizes.measurers.methods import hsm_calibration, measure_galight, measure_hsm  # noqa: E402


@pytest.fixture(scope="module")
def imaging():
    return make_imaging()


@pytest.fixture(scope="module")
def calib(imaging):
    return hsm_calibration(imaging)


def test_flux_equation_and_stamp_rules(imaging):
    cfg = imaging.config
    # paper Eq. (galaxy_flux): at m = Z one second gives 1/gain ADU
    assert galaxy_flux_adu(cfg.zero_point_mag, cfg) == pytest.approx(
        cfg.t_exp_s / cfg.gain_e_per_adu, rel=1e-14
    )
    assert galaxy_flux_adu(cfg.zero_point_mag + 2.5, cfg) == pytest.approx(
        0.1 * cfg.t_exp_s / cfg.gain_e_per_adu, rel=1e-14
    )
    assert stamp_size_px(1.0, cfg) == 125 and stamp_size_px(0.8, cfg) == 101
    assert (
        stamp_size_px(0.01, cfg) == cfg.min_stamp_px
        and stamp_size_px(10.0, cfg) == cfg.max_stamp_px
    )
    assert all(stamp_size_px(r, cfg) % 2 == 1 for r in np.geomspace(0.01, 10, 50))
    for r in (0.02, 0.1, 0.5, 2.0, 3.2):  # the stamp holds the flux (docstring: > 99.5%)
        assert noiseless_stamp(r, 19.0, imaging).sum() / galaxy_flux_adu(19.0, cfg) > 0.995
    assert imaging.psf_image.sum() == pytest.approx(1.0, rel=1e-12)
    with pytest.raises(ValueError, match="imaging sersic_n = 9"):
        ImagingDescription(sersic_n=9.0)
    # an under-sampled PSF (HSM's moments of the smallest galaxies collapse) is refused
    with pytest.raises(ValueError, match="the PSF must span at least 1.5 pixels"):
        ImagingDescription(pixel_scale_arcsec=0.6)
    with pytest.raises(ValueError, match="half-light radius -1"):
        noiseless_stamp(-1.0, 19.0, imaging)


def test_noise_is_seeded_and_matches_the_rms_map(imaging, monkeypatch):
    # the PSF is built once: simulating must not build another optical PSF
    monkeypatch.setattr(
        galsim, "OpticalPSF", lambda *a, **k: (_ for _ in ()).throw(AssertionError("PSF rebuilt"))
    )
    a, b, c = (simulate_stamp(0.3, 19.0, s, imaging) for s in (5, 5, 6))
    np.testing.assert_array_equal(a.image, b.image)
    assert not np.array_equal(a.image, c.image)
    stamps = np.stack([simulate_stamp(0.3, 19.0, s, imaging).image for s in range(300)])
    ratio = stamps.var(axis=0, ddof=1) / a.rms**2
    # 300 draws per pixel: each ratio has rms sqrt(2/299) = 8%; the mean over 1681 pixels ~0.2%
    assert abs(ratio.mean() - 1.0) < 0.01
    assert abs(np.mean(stamps.mean(axis=0) - a.model) / np.mean(a.rms)) < 0.01
    cfg = imaging.config
    sky = cfg.sky_adu_per_arcsec2 * cfg.pixel_scale_arcsec**2
    corner = math.sqrt(
        (sky / cfg.gain_e_per_adu + (cfg.read_noise_e / cfg.gain_e_per_adu) ** 2) / cfg.n_visits
    )
    assert a.rms[0, 0] == pytest.approx(corner, rel=1e-3)  # sky-dominated corner: the coadd formula


def test_hsm_calibration_recovers_noiseless_sizes(imaging, calib):
    """Between the table's nodes, noiseless sizes come back to 1e-3 (log interpolation of a
    smooth monotonic sigma(R) on 140 nodes), truncated large stamps included."""
    for r in (0.07, 0.23, 0.61, 1.37, 2.9, 9.3):
        m = measure_hsm(noiseless_stamp(r, 19.0, imaging), imaging, calib)
        assert m.ok and m.r_half_arcsec == pytest.approx(r, rel=1e-3)


def test_hsm_on_noisy_stamps_and_failures(imaging, calib):
    r_true = 0.5
    rs = np.array(
        [
            measure_hsm(
                simulate_stamp(r_true, 19.4, s, imaging).image, imaging, calib
            ).r_half_arcsec
            for s in range(60)
        ]
    )
    assert np.all(np.isfinite(rs))
    assert abs(rs.mean() - r_true) < 4 * rs.std(ddof=1) / np.sqrt(len(rs)) + 1e-3 * r_true
    res = measure_hsm(-np.ones((41, 41)), imaging, calib)  # no positive flux: the moments fail
    assert not res.ok and res.reason.startswith("hsm:") and math.isnan(res.r_half_arcsec)
    y, x = np.mgrid[:41, :41] - 20.0
    narrow = np.exp(-(x**2 + y**2) / (2 * 0.8**2))  # narrower than the PSF: below the table
    res = measure_hsm(narrow, imaging, calib)
    assert not res.ok and "outside the calibration table" in res.reason


@pytest.mark.slow
def test_galight_measures_a_galaxy_and_reports_failure(imaging):
    pytest.importorskip("galight")
    st = simulate_stamp(0.8, 18.5, 1, imaging)
    m = measure_galight(st.image, st.rms, imaging)
    assert m.ok and m.r_half_arcsec == pytest.approx(0.8, rel=0.02)
    blank = simulate_stamp(0.8, 40.0, 2, imaging)
    bad = measure_galight(blank.image, blank.rms, imaging)
    assert not bad.ok and bad.reason.startswith("galight:")


@pytest.mark.slow
def test_galight_polished_recovers_noiseless_sizes_where_paper_mode_is_biased(imaging):
    """On a noiseless R = 0.5 arcsec stamp (given the noisy stamp's rms map) mode 'polished'
    recovers R within 5e-4 (measured 1e-5; its noiseless errors are 0.025% rms over 12
    mock galaxies, docs/sizes.md). galight as it comes ('paper') samples the model at pixel
    centres outside the central fifth of the cutout: R comes out +0.3% high here, a
    bias that grows as R approaches the PSF (0.7 arcsec FWHM)."""
    pytest.importorskip("galight")
    r = 0.5
    rms = simulate_stamp(r, 18.5, 1, imaging).rms
    clean = noiseless_stamp(r, 18.5, imaging)
    np.random.seed(3)
    polished = measure_galight(clean, rms, imaging, mode="polished")
    np.random.seed(3)
    paper = measure_galight(clean, rms, imaging, mode="paper")
    assert abs(polished.r_half_arcsec / r - 1) < 5e-4
    assert paper.r_half_arcsec / r - 1 > 1.5e-3
    with pytest.raises(ValueError, match="galight mode 'fast'"):
        measure_galight(clean, rms, imaging, mode="fast")
