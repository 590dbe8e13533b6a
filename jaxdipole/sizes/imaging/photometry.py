"""Point-source depth of an imaging description, from its own numbers (runs outside JAX).

A source of C electrons in a coadd of N visits of t seconds (zero point Z: the AB magnitude
giving 1 e-/s, so C = N t 10^(-0.4 (m - Z))) is measured over a footprint of n pixels,
each with sky B = N t 10^(-0.4 (mu_sky - Z)) p^2 electrons (p the pixel side in arcsec) and
read noise N n_exp RN^2 (n_exp reads per visit):

    S/N = f C / sqrt(f C + n (B + N n_exp RN^2))                     (LSST SMTN-002, LSE-40)

- PSF photometry (``photometry = "psf"``): the PSF-weighted flux, f = 1 and
  n = n_eff = 1 / sum_i psf_i^2 for the pixel-integrated PSF of unit sum. For a Gaussian
  this is 2.266 (FWHM / p)^2, SMTN-002's n_eff; here it is computed from the description's
  own PSF (Kolmogorov wings included), so FWHM_eff is not a separate input.
- Galaxy depth (``photometry = "galaxy"``, the Legacy Surveys' definition): the same
  n_eff for the PSF convolved with a round exponential of half-light radius
  ``galaxy_r_half_arcsec`` (model-weighted flux of that galaxy).
- Aperture photometry (``photometry = "aperture"``, a circle of diameter D): f the PSF's
  flux within it, n = pi D^2 / (4 p^2).

The limiting magnitude at S/N = k solves that quadratic: f C = (k^2 / 2) (1 + sqrt(1 +
4 n (B + sigma^2) / k^2)). Gain does not enter (electrons throughout).
"""

from __future__ import annotations

import math

import numpy as np

from jaxdipole.sizes.imaging.stamps import ImagingDescription, make_psf

PHOTOMETRY = ("psf", "aperture", "galaxy")


def _psf_grid(desc: ImagingDescription, oversample: int, half_width_fwhm: float = 12.0):
    """The pixel-integrated PSF on a grid of pitch p / oversample (unit sum)."""
    scale = desc.pixel_scale_arcsec / oversample
    n = int(math.ceil(2 * half_width_fwhm * desc.seeing_fwhm_arcsec / scale)) | 1
    img = make_psf(desc).drawImage(nx=n, ny=n, scale=scale, method="no_pixel").array
    return img / img.sum(), scale


def n_eff_pixels(desc: ImagingDescription, galaxy_r_half_arcsec: float | None = None) -> float:
    """1 / sum p_i^2 of the profile integrated over the description's pixels (module doc):
    the PSF, or an exponential galaxy of ``galaxy_r_half_arcsec`` seen through it."""
    import galsim

    psf = make_psf(desc)
    width = desc.seeing_fwhm_arcsec
    if galaxy_r_half_arcsec is not None:
        psf = galsim.Convolve(psf, galsim.Exponential(half_light_radius=galaxy_r_half_arcsec))
        width += 4 * galaxy_r_half_arcsec
    n = int(math.ceil(24 * width / desc.pixel_scale_arcsec)) | 1
    img = psf.drawImage(nx=n, ny=n, scale=desc.pixel_scale_arcsec, dtype=np.float64).array
    img = img / img.sum()
    return float(1.0 / np.sum(img**2))


def aperture_fraction(desc: ImagingDescription, diameter_arcsec: float) -> float:
    """The PSF's flux inside a circle of ``diameter_arcsec`` (sub-pixel grid, 1e-3)."""
    img, scale = _psf_grid(desc, oversample=8)
    n = img.shape[0]
    x = (np.arange(n) - (n - 1) / 2) * scale
    r2 = x[:, None] ** 2 + x[None, :] ** 2
    return float(img[r2 <= (diameter_arcsec / 2) ** 2].sum())


def limiting_magnitude(
    desc: ImagingDescription,
    n_sigma: float = 5.0,
    n_visits: float | None = None,
    photometry: str = "psf",
    aperture_diameter_arcsec: float | None = None,
    galaxy_r_half_arcsec: float | None = None,
) -> float:
    """The AB magnitude of a point source detected at S/N = ``n_sigma`` in a coadd of
    ``n_visits`` visits (default: the description's coadd) with PSF or aperture photometry."""
    if photometry not in PHOTOMETRY:
        raise ValueError(f"photometry {photometry!r}: one of {', '.join(PHOTOMETRY)}")
    n_vis = desc.n_visits if n_visits is None else n_visits
    t_total = n_vis * desc.t_exp_s
    sky_e_arcsec2 = desc.sky_adu_per_arcsec2 * desc.gain_e_per_adu * n_vis
    per_pixel = sky_e_arcsec2 * desc.pixel_scale_arcsec**2 + n_vis * desc.read_noise_per_visit_e**2
    if photometry == "psf":
        frac, n_pix = 1.0, n_eff_pixels(desc)
    elif photometry == "galaxy":
        if galaxy_r_half_arcsec is None or galaxy_r_half_arcsec <= 0:
            raise ValueError("galaxy depth needs galaxy_r_half_arcsec > 0")
        frac, n_pix = 1.0, n_eff_pixels(desc, galaxy_r_half_arcsec)
    else:
        if aperture_diameter_arcsec is None or aperture_diameter_arcsec <= 0:
            raise ValueError("aperture photometry needs aperture_diameter_arcsec > 0")
        frac = aperture_fraction(desc, aperture_diameter_arcsec)
        n_pix = math.pi * aperture_diameter_arcsec**2 / (4 * desc.pixel_scale_arcsec**2)
    k2 = n_sigma**2
    counts = 0.5 * k2 * (1.0 + math.sqrt(1.0 + 4.0 * n_pix * per_pixel / k2)) / frac
    return desc.zero_point_mag - 2.5 * math.log10(counts / t_total)
