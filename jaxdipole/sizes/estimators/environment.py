"""The environment bias of a kappa estimator on a catalogue (docs/physics.md section 10).

Galaxies of properties x cluster with bias b(x), so a region of matter overdensity delta_m
holds the population reweighted by 1 + b(x) delta_m, and the mean kappa_hat there moves
by b_kappa delta_m with

    b_kappa / b = Cov(kappa_hat, b(x) / b)    (over the selected galaxies of a z slice),

b the sample's mean bias. b(x) here is

    b(x) / b* = (0.85 + 0.15 L/L*) [1 + (r_rb - 1) P_red(x)] exp(beta_R u_R),

- the luminosity term of Norberg et al. (2001, MNRAS 328, 64; 2dFGRS);
- a colour factor r_rb = ``red_over_blue``, the bias of the red sequence over the blue
  cloud's, default 1.24 +- 0.05: Law-Smith & Eisenstein (2017, ApJ 837, 94,
  arXiv:1702.03933), the ratio of the cross-correlation amplitudes of red and blue
  massive BOSS galaxies with one photometric sample at 2-4 Mpc (z = 0.6-0.65), which is the
  ratio of their biases; it is measured at fixed stellar mass, not luminosity, and the
  docs show the sensitivity (P_red: the red-sequence probability under the galaxy model's
  two-Gaussian colour model);
- a size term at fixed luminosity and colour, u_R = the galaxy's ln R less the mean ln R of
  its z slice at its M and colour (a straight-line fit in each slice), with
  beta_R = ``size_slope``, default 0: on linear scales no size dependence is measured
  (Li et al. 2006, MNRAS 368, 21: at fixed stellar mass the clustering's dependence on
  concentration and surface density is confined to scales below ~1 Mpc/h, unlike colour's;
  Abdullah et al. 2025, arXiv:2507.04212: the size-mass relation of SDSS galaxies does not
  depend on environment from voids to clusters); Hearin et al. (2017, arXiv:1711.10500)
  find small galaxies far more clustered at fixed mass on small scales, which is what an
  option beta_R < 0 would model.

L/L* and M come from each galaxy's m_r and observed g - r through the built-in galaxy
model's K-corrections and L*(z) (galaxies/selection.py): the conversion a survey would
replace with its own.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.sizes.estimators.response import bin_means

SLICES_PER_BIN = 5  # z slices per bin for the mean and for the slope
RED_OVER_BLUE = 1.24  # Law-Smith & Eisenstein 2017 (module docstring)
SIZE_SLOPE = 0.0  # Li et al. 2006, Abdullah et al. 2025 (module docstring)
SIZE_SLICE_DZ = 0.01  # the z slices in which u_R's straight line in (M, colour) is fitted
BIAS_MODEL = (
    "b/b* = (0.85 + 0.15 L/L*) [1 + (red_over_blue - 1) P_red] exp(size_slope u_R): "
    "Norberg et al. 2001 luminosity term, red/blue bias ratio from Law-Smith & Eisenstein "
    "2017, size term at fixed M and colour (0: Li et al. 2006); L/L* from m_r and g - r with "
    "the built-in galaxy model's K-corrections and L*(z) (docs/physics.md section 10)"
)


CHUNK = 65536  # galaxies per evaluation: the rest-colour inversion holds [n, 400] arrays


def bias_weights(
    cat: Catalogue,
    red_over_blue: float = RED_OVER_BLUE,
    size_slope: float = SIZE_SLOPE,
    params=None,
    cosmo=None,
):
    """b(x) / b* per galaxy (module docstring), in chunks of CHUNK galaxies."""
    from jaxdipole.galaxies.mock import load_mock_params

    if not (np.isfinite(red_over_blue) and red_over_blue > 0):
        raise ConfigError(f"environment red_over_blue = {red_over_blue!r}: must be > 0")
    if not np.isfinite(size_slope):
        raise ConfigError(f"environment size_slope = {size_slope!r}: must be a finite number")
    p = sel.model_arrays(load_mock_params() if params is None else params)
    cosmo = PLANCK18_PAPER if cosmo is None else cosmo
    parts = [
        _weights(cat.take(np.arange(i, min(i + CHUNK, len(cat)))), red_over_blue, p, cosmo)
        for i in range(0, len(cat), CHUNK)
    ]
    if not parts:
        return np.zeros(0)
    w, m_abs, colour = (np.concatenate(x) for x in zip(*parts))
    if size_slope == 0.0:
        return w
    return w * np.exp(size_slope * size_residual(cat, m_abs, colour))


def size_residual(cat: Catalogue, m_abs, colour) -> np.ndarray:
    """u_R: ln R less its straight-line fit in (M, colour) within z slices of SIZE_SLICE_DZ
    (0 in a slice of fewer than 10 galaxies)."""
    ln_r = np.log(cat.r_half_arcsec)
    s = np.floor(cat.z / SIZE_SLICE_DZ).astype(int)
    out = np.zeros(len(cat))
    for j in np.unique(s):
        i = np.flatnonzero(s == j)
        if len(i) < 10:
            continue
        a = np.column_stack([np.ones(len(i)), m_abs[i], colour[i]])
        coef = np.linalg.lstsq(a, ln_r[i], rcond=None)[0]
        out[i] = ln_r[i] - a @ coef
    return out


def _weights(cat: Catalogue, red_over_blue, p, cosmo):
    """(b / b* without the size term, M, rest colour) of one chunk."""
    terms = _model_terms(p, cosmo, cat.z, cat.mag_g - cat.mag_r, cat.mag_r)
    colour, m_abs, lum = (np.asarray(a) for a in terms[:3])
    w = np.asarray(p.bias["a"] + p.bias["b"] * lum)
    if red_over_blue != 1.0:
        gaussians = (np.asarray(a) for a in terms[3])
        w = w * (1.0 + (red_over_blue - 1.0) * _red_fraction(colour, *gaussians))
    return w, m_abs, colour


@jax.jit
def _model_terms(p, cosmo, z, g_minus_r, mag_r):
    """Rest colour, M, L/L* and the two colour Gaussians' parameters per galaxy, compiled in
    one piece (called op by op, its ~200 small XLA programs cost seconds per run)."""
    from jaxdipole.galaxies.selection import rest_colour

    colour = rest_colour(p, z, g_minus_r)
    m_abs = (
        mag_r - sel.distance_modulus(cosmo, z) - sel.k_correction(p.k_correction["r"], z, colour)
    )
    lum = sel.l_over_lstar(p.luminosity_function, m_abs, z)
    return colour, m_abs, lum, _colour_gaussians(p, m_abs, z)


def _colour_gaussians(p, m_abs, z):
    mean_r, rms_r = sel.red_sequence(p.colours, m_abs, z)
    mean_b, rms_b = sel.blue_cloud(p.colours, m_abs, z)
    fb = jnp.clip(sel.fraction_blue(p.colours, m_abs, z), 1e-12, 1 - 1e-12)
    return mean_r, rms_r, mean_b, rms_b, fb


def _red_fraction(colour, mean_r, rms_r, mean_b, rms_b, fb):
    from scipy.stats import norm

    red = (1 - fb) * norm.pdf(colour, mean_r, rms_r)
    blue = fb * norm.pdf(colour, mean_b, rms_b)
    return red / np.maximum(red + blue, 1e-300)


def environment_bias(kappa_hat, weights, z, z_edges):
    """(b_kappa / b, its error, d(b_kappa / b) / dz, the slope's error) per bin: the
    covariance of kappa_hat with b(x)/<b> in z slices (SLICES_PER_BIN per bin, each
    slice's own means removed), averaged over the bin's slices with the galaxies as
    weights; the slope from a straight line through the slices' values, weighted by their
    errors, and its error from that fit. NaN for a bin with a slice of fewer than two
    galaxies (a bin whose kappa_hat is undefined)."""
    kappa_hat, weights, z = (np.asarray(a, dtype=float) for a in (kappa_hat, weights, z))
    ok = np.isfinite(kappa_hat) & np.isfinite(weights)
    kappa_hat, weights, z = kappa_hat[ok], weights[ok], z[ok]
    z_edges = np.asarray(z_edges, dtype=float)
    out = []
    for lo, hi in zip(z_edges[:-1], z_edges[1:]):
        edges = np.linspace(lo, hi, SLICES_PER_BIN + 1)
        t_mean, n, _ = bin_means(kappa_hat, z, edges)
        w_mean, _, _ = bin_means(weights, z, edges)
        i = np.clip(np.digitize(z, edges) - 1, 0, SLICES_PER_BIN - 1)
        inside = (z >= lo) & (z < hi)
        prod = (kappa_hat - t_mean[i]) * (weights / w_mean[i] - 1.0)
        cov, _, _ = bin_means(prod[inside], z[inside], edges)
        sq, _, _ = bin_means(prod[inside] ** 2, z[inside], edges)
        if np.any(n < 2):  # a bin without kappa_hat (not informative) or too sparse
            out.append((np.nan, np.nan, np.nan, np.nan))
            continue
        err = np.sqrt(np.maximum(sq - cov**2, 0.0) / np.maximum(n, 1))
        value = float(np.sum(n * cov) / np.sum(n))
        error = float(np.sqrt(np.sum((n * err) ** 2)) / np.sum(n))
        zc = 0.5 * (edges[1:] + edges[:-1])
        coef, cov_fit = np.polyfit(zc, cov, 1, w=1.0 / np.maximum(err, 1e-12), cov="unscaled")
        out.append((value, error, float(coef[0]), float(np.sqrt(cov_fit[0, 0]))))
    return tuple(np.array(x) for x in zip(*out))


class BiasWeightEstimator:
    """b(x)/<b(x)>_slice - 1 as an estimator (the calibration protocol of
    sizes/estimators/calibration.py), so that its response to magnification is measured from the
    data like any kappa_hat's: brighter galaxies are more biased, and a magnified sample
    looks brighter."""

    name = "bias weight"

    def __init__(self, red_over_blue: float = RED_OVER_BLUE):
        self.red_over_blue = red_over_blue

    def calibrate(self, base: Catalogue, z_edges):
        edges = _slices(z_edges)
        mean, _, _ = bin_means(bias_weights(base, self.red_over_blue), base.z, edges)
        return edges, mean

    def kappa_hat(self, cat: Catalogue, calib):
        edges, mean = calib
        i = np.clip(np.digitize(cat.z, edges) - 1, 0, len(edges) - 2)
        return bias_weights(cat, self.red_over_blue) / mean[i] - 1.0


def _slices(z_edges):
    z = np.asarray(z_edges, dtype=float)
    return np.concatenate(
        [np.linspace(lo, hi, SLICES_PER_BIN + 1)[:-1] for lo, hi in zip(z[:-1], z[1:])] + [z[-1:]]
    )


def projected(
    kappa_hat, base: Catalogue, z_edges, red_over_blue: float = RED_OVER_BLUE, n_boot=20, seed=0
):
    """The estimator with the environment direction projected out, per bin:
    kappa_hat' = (kappa_hat - c u) / (1 - c eta_u), u = b(x)/<b>_slice - 1 and
    c = Cov(kappa_hat, u) / Var(u), so that Cov(kappa_hat', u) = 0 (b_kappa' = 0) and its
    response is 1 again (eta_u, u's response to magnification, from the data:
    sizes/estimators/calibration.py). ``kappa_hat`` is a calibrated estimator's (response 1) on the
    selected sample ``base``. Returns per bin c, eta_u, the scatter before and after and
    the effective noise after (scatter / |1 - c eta_u|)."""
    from jaxdipole.sizes.estimators.calibration import data_response

    est = BiasWeightEstimator(red_over_blue)
    calib = est.calibrate(base, z_edges)
    u = est.kappa_hat(base, calib)
    eta_u = data_response(base, z_edges, est, calib=calib, n_boot=n_boot, seed=seed).eta
    z_edges = np.asarray(z_edges, dtype=float)
    ok = np.isfinite(kappa_hat)
    z = base.z[ok]
    t, uu = (_centred(x[ok], z, z_edges) for x in (kappa_hat, u))
    cov, _, _ = bin_means(t * uu, z, z_edges)
    var_u, _, _ = bin_means(uu**2, z, z_edges)
    var_t, _, _ = bin_means(t**2, z, z_edges)
    c = cov / var_u
    after = np.sqrt(np.maximum(var_t - c**2 * var_u, 0.0))
    return {
        "c": c,
        "eta_u": eta_u,
        "scatter_before": np.sqrt(var_t),
        "scatter_after": after,
        "sigma_effective_after": after / np.abs(1 - c * eta_u),
    }


def _centred(values, z, z_edges):
    """``values`` less their mean in each redshift bin."""
    from jaxdipole.sizes.estimators.calibration import _lookup

    mean, _, _ = bin_means(values, z, z_edges)
    return values - _lookup(mean, z, z_edges)
