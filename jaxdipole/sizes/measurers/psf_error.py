"""PSF-model size errors as kappa noise (docs/sizes.md, "Blending and PSF-model errors").

A PSF model whose size T = 2 sigma^2 is too small by a fraction t = (T_true - T_model) /
T_true makes every galaxy it deconvolves look larger, by

    delta ln R_meas = alpha(R) t,     alpha = d ln R_meas / d t,

measured here with the stage's own fit (sizes/measurers/sersicfit.py): a noiseless stamp drawn with
the PSF dilated to T (1 + t) and fitted with the nominal one, +-t, differenced. For a
Gaussian galaxy and a Gaussian PSF the fit is exact and alpha = T_psf / (2 T_gal) (the
observed width is T_gal + T_psf; tests/sizes/test_blending.py checks the fit against it).

An estimator's kappa_hat moves by its size weight w = d kappa_hat / d ln R (per galaxy,
over its response), so a PSF residual field t(theta) adds the kappa field <w alpha> t(theta)
per redshift bin, coherent over the residual's correlation length: uncorrelated with the
galaxies, it is an extra kappa-noise power beside the white N = sigma_eff^2 / n_sr of the
forecast. For a residual of rms ``t_rms`` with a Gaussian correlation of length theta_c,
C_t(ell) = 2 pi theta_c^2 t_rms^2 exp(-ell^2 theta_c^2 / 2) (flat sky), so

    C_psf(ell) / N = <w alpha>^2 2 pi theta_c^2 t_rms^2 n_sr exp(-ell^2 theta_c^2 / 2) / sigma_eff^2,

largest as ell -> 0. The magnitudes the estimators use are the spectroscopic survey's
(the Legacy Surveys' for DESI), which the imaging survey's PSF does not touch.
"""

from __future__ import annotations

import math

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.sizes.imaging.stamps import Imaging, coadd_rms, noiseless_stamp
from jaxdipole.sizes.measurers.methods import HsmCalibration, measure_jaxfit

DEFAULT_T_STEP = 0.01


def stamp_with_psf_error(
    r_half_arcsec: float, mag: float, imaging: Imaging, t: float
) -> np.ndarray:
    """A noiseless stamp drawn with the PSF's size T made T (1 + t) (flux unchanged)."""
    if not -0.5 < t < 0.5:
        raise ConfigError(f"PSF size error t = {t!r}: must be in (-0.5, 0.5)")
    return noiseless_stamp(r_half_arcsec, mag, imaging, psf=imaging.psf.dilate(math.sqrt(1.0 + t)))


def size_leakage(
    r_half_arcsec: float,
    imaging: Imaging,
    calib: HsmCalibration,
    tables: dict,
    mag: float = 18.0,
    t_step: float = DEFAULT_T_STEP,
) -> float:
    """alpha(R) = d ln R_meas / d t at t = 0 (module docstring), by symmetric difference;
    NaN where either fit fails. The weights are each stamp's own coadd rms."""
    out = []
    for t in (t_step, -t_step):
        img = stamp_with_psf_error(r_half_arcsec, mag, imaging, t)
        m = measure_jaxfit(img, coadd_rms(img, imaging), imaging, calib, tables)
        if not m.ok:
            return math.nan
        out.append(math.log(m.r_half_arcsec))
    return (out[0] - out[1]) / (2.0 * t_step)


def leakage_table(r_half_arcsec, imaging: Imaging, calib: HsmCalibration, tables: dict):
    """alpha on a grid of R (arcsec), for interpolation in ln R."""
    r = np.asarray(r_half_arcsec, dtype=float)
    return np.array([size_leakage(float(x), imaging, calib, tables) for x in r])


def psf_power_over_white(
    w_alpha, sigma_eff, n_per_sr, t_rms: float, theta_c_deg: float, ell: float = 0.0
):
    """C_psf(ell) / (sigma_eff^2 / n_sr) for a Gaussian-correlated residual (module
    docstring); ``w_alpha`` is the bin's <w alpha>."""
    theta = math.radians(theta_c_deg)
    c_t = 2.0 * math.pi * theta**2 * t_rms**2 * math.exp(-0.5 * (ell * theta) ** 2)
    return np.asarray(w_alpha) ** 2 * c_t * np.asarray(n_per_sr) / np.asarray(sigma_eff) ** 2


def t_rms_for_ratio(w_alpha, sigma_eff, n_per_sr, theta_c_deg: float, ratio: float = 0.1):
    """The residual rms at which C_psf(0) reaches ``ratio`` of the white kappa noise."""
    unit = psf_power_over_white(w_alpha, sigma_eff, n_per_sr, 1.0, theta_c_deg)
    return np.sqrt(ratio / unit)
