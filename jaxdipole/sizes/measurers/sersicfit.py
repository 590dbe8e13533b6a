"""A fast maximum-likelihood size measurer: a round Sersic fit in JAX ('jaxfit').

The model of a stamp is the PSF-convolved, pixel-integrated Sersic profile of fixed n,
computed in Fourier space on an N x N grid of the stamp's pixels (N twice the fitted side,
more for galaxies larger than the capped stamps, so that the profile's wings do not wrap:
:func:`fit_pad_px`): the flux in pixel j is

    m_j = (1/N^2) sum_k flux T(|k| R) P(k) sinc(k_x p / 2pi) sinc(k_y p / 2pi) exp(i k.(x_j - x_0)),

with T the Fourier transform of the unit-flux Sersic of half-light radius 1 (a table from
GalSim's ``kValue``), P the PSF's transform (GalSim's ``drawKImage`` of the same PSF object
the stamps are drawn with), p the pixel scale and the sum over the grid's DFT frequencies.
Power beyond the Nyquist frequency, which sampling would alias, is left out: the model
matches GalSim's renders, which include it, to ~6e-6 of the peak pixel
(tests/sizes/test_sersicfit.py).

Parameters (log flux, log R, x_0, y_0) are fitted by Levenberg-Marquardt on
chi^2 = sum((d - m)/rms)^2 with the Jacobian from ``jax.jacfwd``, started from the
calibrated HSM size, the stamp's sum and its centre. The galaxy is fitted as round: the
stamps are round, and for a round profile the ellipticity is uncorrelated with R at first
order, so leaving it out changes R's error only at second order.

As galight, the fit sees a centred cutout, of the smallest side in :data:`FIT_SIDES_PX`
that covers half the stamp (at least 41 px, at most the stamp): one compiled function per
(side, grid), its tables explicit inputs built once per pair (:func:`fit_tables`).
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole.sizes.imaging.stamps import Imaging, require_galsim

FIT_SIDES_PX = (41, 51, 61, 81, 101, 121, 151, 201)
MAX_ITER = 40
DECREMENT_TOL = 1e-6  # in chi^2
# wrap margins in R (n <= 2, n > 2): noiseless R within 2e-4 at n = 1.5 (R = 16 arcsec)
# and 1e-4 at n = 4 (R = 0.5, 1.5 arcsec), tests/sizes/test_sersicfit.py; grids beyond MAX_PAD_PX cost
# too much for the few n = 4 galaxies above ~8 arcsec that would want them
WRAP_MARGIN_R = (10.0, 50.0)
MAX_PAD_PX = 2048
# T(q) on a uniform grid in log q (|k| R): the lookup is an index, not a search
LOG_Q_MIN, LOG_Q_MAX, N_Q = math.log(1e-3), math.log(2e3), 3000


@dataclasses.dataclass(frozen=True)
class FitTables:
    """Per fitted side and grid: the padded grid's half-plane of frequencies (``rfft`` layout),
    the PSF x pixel transform on it, log |k|, and T on its log-q grid. The arrays are JAX
    arrays, made once here rather than copied to the device for every galaxy."""

    side_px: int
    pad_px: int
    kx: jax.Array  # (pad/2 + 1,) rad/arcsec, non-negative
    ky: jax.Array  # (pad,) rad/arcsec, FFT order
    log_k: jax.Array  # (pad, pad/2 + 1) log |k| (|k| = 0 set to a tiny value)
    psf_pix_k: jax.Array  # (pad, pad/2 + 1) complex: P(k) x pixel sinc
    t_q: jax.Array  # T at exp(linspace(LOG_Q_MIN, LOG_Q_MAX, N_Q))

    @property
    def arrays(self) -> dict:
        """The arrays :func:`model_image` and :func:`fit_sersic` take as ``tab``."""
        return {k: getattr(self, k) for k in ("kx", "ky", "log_k", "psf_pix_k", "t_q")}


def fit_side_px(stamp_px: int) -> int:
    """The fitted side for a stamp: the smallest of FIT_SIDES_PX covering half of it."""
    target = max(41, 0.5 * stamp_px)
    for s in FIT_SIDES_PX:
        if s >= target:
            return min(s, stamp_px)
    return min(FIT_SIDES_PX[-1], stamp_px)


def fit_pad_px(side_px: int, r_arcsec: float, pixel_arcsec: float, sersic_n: float = 1.5) -> int:
    """The padded grid for a fitted side and a (starting) R: twice the side, or more where
    the profile would wrap onto the cutout from within ``WRAP_MARGIN_R`` R (10 R for
    n <= 2: galaxies larger than the capped stamps, R > ~5 arcsec; 50 R for the long
    wings of n > 2), rounded up to a multiple of 128 px so that few grids (and
    compilations) serve them, and at most ``MAX_PAD_PX``."""
    pad = 2 * side_px + 2
    margin = WRAP_MARGIN_R[0] if sersic_n <= 2 else WRAP_MARGIN_R[1]
    need = side_px + margin * r_arcsec / pixel_arcsec
    return pad if pad >= need else min(MAX_PAD_PX, int(128 * math.ceil(need / 128)))


def fit_tables(side_px: int, imaging: Imaging, pad_px: int | None = None) -> FitTables:
    """The inputs :func:`fit_sersic` needs for one fitted side and padded grid (default
    twice the side; :func:`fit_pad_px`), made with GalSim outside JAX."""
    galsim = require_galsim()
    cfg = imaging.config
    pad = fit_pad_px(side_px, 0.0, cfg.pixel_scale_arcsec) if pad_px is None else int(pad_px)
    if pad < side_px or pad % 2:
        raise ValueError(
            f"fit grid pad_px = {pad_px!r}: must be even and at least the fitted side {side_px}"
        )
    p = cfg.pixel_scale_arcsec
    dk = 2 * math.pi / (pad * p)
    kimg = np.fft.ifftshift(
        imaging.psf.drawKImage(nx=pad, ny=pad, scale=dk).array
    )  # [ky, kx], FFT order
    ky = 2 * math.pi * np.fft.fftfreq(pad, d=p)
    kx = 2 * math.pi * np.fft.rfftfreq(pad, d=p)
    # the rfft half-plane's last column is k_x = +pi/p, the FFT-order PSF column there -pi/p:
    # irfft2 keeps only the Hermitian part of that Nyquist column, which is the same for both
    psf_k = kimg[:, : len(kx)]
    pix = np.sinc(kx * p / (2 * math.pi))[None, :] * np.sinc(ky * p / (2 * math.pi))[:, None]
    kk = np.hypot(kx[None, :], ky[:, None])
    unit = galsim.Sersic(n=cfg.sersic_n, half_light_radius=1.0)
    t_q = np.array(
        [unit.kValue(q, 0.0).real for q in np.exp(np.linspace(LOG_Q_MIN, LOG_Q_MAX, N_Q))]
    )
    return FitTables(
        side_px=side_px,
        pad_px=pad,
        kx=jnp.asarray(kx),
        ky=jnp.asarray(ky),
        log_k=jnp.asarray(np.log(np.maximum(kk, 1e-300))),
        psf_pix_k=jnp.asarray(psf_k * pix),
        t_q=jnp.asarray(t_q),
    )


def _sersic_t(t_q, log_q):
    """T(q), linear in log q between table nodes; T = 1 - O(q^2) below the first node."""
    u = (jnp.maximum(log_q, LOG_Q_MIN) - LOG_Q_MIN) * ((N_Q - 1) / (LOG_Q_MAX - LOG_Q_MIN))
    i = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, N_Q - 2)
    w = jnp.clip(u - i, 0.0, 1.0)
    return t_q[i] * (1 - w) + t_q[i + 1] * w


def model_image(theta, tab: dict, side_px: int, pad_px: int, pixel_arcsec: float):
    """Pixel values (flux per pixel) of the model on the fitted side; theta = (log flux,
    log R_arcsec, x_0, y_0) with the centre offset from the central pixel in arcsec;
    ``tab`` is :attr:`FitTables.arrays`."""
    log_f, log_r, x0, y0 = theta
    # the fitted side is grid indices 0..side-1: put the profile on its central pixel plus the offset
    c = (side_px // 2) * pixel_arcsec
    phase = (
        jnp.exp(-1j * tab["kx"] * (c + x0))[None, :] * jnp.exp(-1j * tab["ky"] * (c + y0))[:, None]
    )
    f = jnp.exp(log_f) * _sersic_t(tab["t_q"], tab["log_k"] + log_r) * tab["psf_pix_k"] * phase
    return jnp.fft.irfft2(f, s=(pad_px, pad_px))[:side_px, :side_px]


@partial(jax.jit, static_argnames=("side_px", "pad_px", "pixel_arcsec"))
def fit_sersic(data, rms, theta0, tab: dict, side_px: int, pad_px: int, pixel_arcsec: float):
    """Levenberg-Marquardt fit (module docstring). It stops when the undamped Gauss-Newton
    step would lower chi^2 by less than ``DECREMENT_TOL`` (the parameters are then within
    ~1e-3 sigma of the minimum) or after ``MAX_ITER`` iterations; returns (theta, chi2,
    iterations, converged)."""
    w = 1.0 / rms.ravel()
    d = data.ravel()

    def resid(th):
        return (d - model_image(th, tab, side_px, pad_px, pixel_arcsec).ravel()) * w

    def cond(carry):
        _, _, _, it, dec = carry
        return (it < MAX_ITER) & (dec > DECREMENT_TOL)

    def step(carry):
        th, lam, chi2, it, _ = carry
        r = resid(th)
        jac = jax.jacfwd(resid)(th)
        a, g = jac.T @ jac, jac.T @ r
        dec = g @ jnp.linalg.solve(a, g)  # what a full Gauss-Newton step would gain
        delta = -jnp.linalg.solve(a + lam * jnp.diag(jnp.diag(a)), g)
        chi2_new = jnp.sum(resid(th + delta) ** 2)
        better = chi2_new < chi2
        return (
            jnp.where(better, th + delta, th),
            jnp.where(better, lam * 0.3, lam * 10.0),
            jnp.where(better, chi2_new, chi2),
            it + 1,
            dec,
        )

    chi0 = jnp.sum(resid(theta0) ** 2)
    theta, _, chi2, it, dec = jax.lax.while_loop(
        cond, step, (theta0, jnp.asarray(1e-3), chi0, 0, jnp.asarray(jnp.inf))
    )
    return theta, chi2, it, dec <= DECREMENT_TOL


def fit_stamp(
    image: np.ndarray, rms: np.ndarray, r0_arcsec: float, tables: FitTables, pixel_arcsec: float
):
    """Fit the central ``tables.side_px`` of a stamp from the start R = ``r0_arcsec``:
    (R_arcsec, chi2, iterations, converged)."""
    n, s = image.shape[0], tables.side_px
    lo = n // 2 - s // 2
    data, sig = image[lo : lo + s, lo : lo + s], rms[lo : lo + s, lo : lo + s]
    theta0 = jnp.array([math.log(max(float(data.sum()), 1e-30)), math.log(r0_arcsec), 0.0, 0.0])
    theta, chi2, it, ok = fit_sersic(
        jnp.asarray(data),
        jnp.asarray(sig),
        theta0,
        tables.arrays,
        side_px=s,
        pad_px=tables.pad_px,
        pixel_arcsec=pixel_arcsec,
    )
    return float(jnp.exp(theta[1])), float(chi2), int(it), bool(ok)
