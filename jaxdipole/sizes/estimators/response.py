"""The kappa estimator's response to magnification, eta = d<kappa_hat>/d kappa
(docs/physics.md section 5).

A convergence kappa scales a galaxy's size by (1 + kappa) and its flux by (1 + 2 kappa).
The paper's estimator compares a galaxy's size with the mean size of the (unlensed)
galaxies in its cell of *observed* magnitude and redshift,

    kappa_hat = R / Rbar(m_r cell, z cell) - 1,

and assumes eta = 1. A magnified galaxy also moves to a brighter cell, where galaxies are
larger, and the flux limit lets fainter galaxies in; for R ~ L^alpha the response is
1 - 2 alpha. The noise the forecast needs is sigma_kappa / |eta| per galaxy.

Two independent measurements of eta per redshift bin:

- :func:`injection_response` (a catalogue drawn past the flux limit): apply kappa = +-k to
  every galaxy (sizes x (1 + kappa), every band's magnitude - 2.5 log10(1 + 2 kappa)),
  reselect with the BGS Bright cuts, compute kappa_hat with the calibration of the unlensed
  sample, and take eta = (<kappa_hat>(+k) - <kappa_hat>(-k)) / (2 k); its error is the
  scatter of the same over bootstrap resamplings of the catalogue (calibration included).
- :func:`model_response` (the JAX galaxy model of ``galaxies/selection.py``): the same
  estimator's mean as a function of kappa, integrated over the model's (z, M, population,
  colour), differentiated at kappa = 0 by autodiff. The cell means become a Gaussian kernel
  average in observed magnitude whose variance is that of the cell (mag_cell^2 / 12); at
  fixed z the redshift cell plays no role (lensing does not move z). The model's absolute
  magnitude grid ends at the data file's m_faint; a flux limit fainter than that grid reaches
  (m_lim well past 21) acts as a cut in true luminosity, which magnification does not move,
  and biases eta by ~1% (seen with R ~ L^alpha at m_lim = 25); the BGS limit is inside it.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from jaxdipole.cosmology import Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import BGS_BRIGHT, Catalogue, bgs_bright
from jaxdipole.galaxies.selection import GalaxyModel
from jaxdipole.ranges import is_integer
from jaxdipole.sizes.estimators.calibrated import PAPER, scatter_per_bin


@dataclasses.dataclass(frozen=True)
class Response:
    """eta per redshift bin [n_bins], its 1-sigma error (NaN for the model), how many
    galaxies it was measured on (injection: selected galaxies; model: counts per deg^2),
    how (method 'injection' or 'model') and for which estimator (sizes/estimators/calibrated.py)."""

    z_edges: tuple[float, ...]
    eta: np.ndarray
    eta_error: np.ndarray
    n_galaxies: np.ndarray
    method: str
    estimator: str = "paper"
    kappa: float = float("nan")
    n_dropped: int = 0  # lensed galaxies landing in a cell with no calibration (left out)
    scatter: np.ndarray | None = None  # rms kappa_hat of the unlensed selection (injection)
    scatter_error: np.ndarray | None = None


def magnify(cat: Catalogue, kappa: float, size_response: float = 1.0) -> Catalogue:
    """The catalogue seen through a uniform convergence: R x (1 + kappa), every band's flux x
    (1 + 2 kappa) (weak-lensing magnification to first order), z unchanged. With a size
    measurer whose measured size responds to the true one as d ln R_meas / d ln R_true =
    ``size_response``, the measured R moves by 1 + size_response kappa (the fluxes as before)."""
    if not -0.5 < kappa < 0.5:
        raise ConfigError(f"kappa = {kappa!r}: must be in (-0.5, 0.5) (weak lensing)")
    if not (isinstance(size_response, (int, float)) and math.isfinite(size_response)):
        raise ConfigError(f"size_response = {size_response!r}: a finite number")
    dm = -2.5 * math.log10(1.0 + 2.0 * kappa)
    return Catalogue(
        z=cat.z,
        mag_g=cat.mag_g + dm,
        mag_r=cat.mag_r + dm,
        mag_z=cat.mag_z + dm,
        r_half_arcsec=cat.r_half_arcsec * (1.0 + size_response * kappa),
        sigma_v_km_s=cat.sigma_v_km_s,  # a spectrum's line widths are not lensed
        source=f"{cat.source} magnified by kappa = {kappa:g}",
    )


def selected_mask(
    cat: Catalogue, z_edges, r_max: float = BGS_BRIGHT["r_max"], cuts=()
) -> np.ndarray:
    """The BGS Bright selection within the redshift range of ``z_edges``, and the survey's
    own ``cuts`` (galaxies/cuts.py: Cut or text)."""
    z = np.asarray(z_edges)
    keep = bgs_bright(cat, r_max=r_max) & (cat.z >= z[0]) & (cat.z < z[-1])
    if cuts:
        from jaxdipole.galaxies.cuts import cuts_mask

        keep &= cuts_mask(cat, cuts)
    return keep


def bin_means(values, z, z_edges):
    """Per redshift bin, the mean of the finite ``values``.

    Parameters
    ----------
    values : array [n]
        One number per galaxy (NaN for a galaxy without one).
    z : array [n]
        The galaxies' redshifts.
    z_edges : array [n_bins + 1]
        Bin edges; galaxies outside them are left out.

    Returns
    -------
    mean : array [n_bins]
        NaN in a bin with no finite value.
    count : array of int [n_bins]
        Finite values per bin.
    n_non_finite : int
        Values that were not finite, over all galaxies.
    """
    ib = np.digitize(z, z_edges) - 1
    nb = len(z_edges) - 1
    ok = np.isfinite(values) & (ib >= 0) & (ib < nb)
    n = np.bincount(ib[ok], minlength=nb)
    s = np.bincount(ib[ok], weights=values[ok], minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        return s / n, n, int(np.sum(~np.isfinite(values)))


def _eta(cat, z_edges, kappa, r_max, estimator, edges):
    base = cat.take(selected_mask(cat, z_edges, r_max))
    calib = estimator.calibrate(base, z_edges, edges)
    means, dropped = [], 0
    for k in (kappa, -kappa):
        lensed = magnify(cat, k)
        lensed = lensed.take(selected_mask(lensed, z_edges, r_max))
        m, _, d = bin_means(estimator.kappa_hat(lensed, calib), lensed.z, z_edges)
        means.append(m)
        dropped += d
    scatter, n = scatter_per_bin(estimator, base, calib, z_edges)
    return (means[0] - means[1]) / (2 * kappa), n, dropped, scatter


def injection_response(
    cat: Catalogue,
    z_edges,
    kappa: float = 0.02,
    r_max: float = BGS_BRIGHT["r_max"],
    estimator=PAPER,
    n_boot: int = 100,
    seed: int = 0,
) -> Response:
    """eta of ``estimator`` (sizes/estimators/calibrated.py; default the paper's) per bin by injecting
    kappa = +-``kappa`` into ``cat`` (module docstring), and its scatter on the unlensed
    selection, each with a bootstrap error (the calibration redone on every resampling).
    ``cat`` must reach past the flux limit, by more than the magnification's shift
    2.5 log10(1 + 2 kappa), or galaxies that would enter are missing."""
    z_edges = np.asarray(z_edges, dtype=float)
    shift = 2.5 * math.log10(1 + 2 * abs(kappa))
    if not float(np.max(cat.mag_r)) > r_max + shift:
        raise ConfigError(
            f"injection: the catalogue stops at r = {float(np.max(cat.mag_r)):.3f}; it must reach "
            f"past r_max + {shift:.3f} = {r_max + shift:.3f} so that magnified galaxies can enter"
        )
    if not (is_integer(n_boot) and n_boot >= 2):
        raise ConfigError(f"injection n_boot = {n_boot!r}: must be an integer >= 2")
    n_boot = int(n_boot)
    base = cat.take(selected_mask(cat, z_edges, r_max))
    edges = estimator.calibrate(base, z_edges).edges if hasattr(estimator, "widths") else None
    eta, n, dropped, scatter = _eta(cat, z_edges, kappa, r_max, estimator, edges)
    rng = np.random.default_rng(seed)
    boot = [
        _eta(cat.take(rng.integers(0, len(cat), len(cat))), z_edges, kappa, r_max, estimator, edges)
        for _ in range(n_boot)
    ]
    return Response(
        z_edges=tuple(float(z) for z in z_edges),
        eta=eta,
        eta_error=np.std([b[0] for b in boot], axis=0, ddof=1),
        n_galaxies=n,
        method="injection",
        estimator=estimator.name,
        kappa=float(kappa),
        n_dropped=dropped,
        scatter=scatter,
        scatter_error=np.std([b[3] for b in boot], axis=0, ddof=1),
    )


# ------------------------------------------------------------------ the galaxy model, in JAX


def _points(p: GalaxyModel, cosmo: Cosmology, z, n_m: int, n_u: int):
    """Unlensed observed r, mean size (E[R] of the log-normal) and weight of every
    (M, population, colour node) at z, flattened."""
    pops = sel.population_nodes(p, cosmo, z, n_m, n_u)
    return (
        jnp.concatenate([r.ravel() for r, _, _, _, _ in pops]),
        jnp.concatenate([(med * jnp.exp(0.5 * s**2)).ravel() for _, _, med, s, _ in pops]),
        jnp.concatenate([w.ravel() for _, _, _, _, w in pops]),
    )


@partial(jax.jit, static_argnames=("n_per_bin", "n_m", "n_u", "n_obs"))
def model_estimator_mean(
    kappa,
    p: GalaxyModel,
    cosmo: Cosmology,
    z_edges,
    m_lim,
    mag_cell: float = 0.1,
    n_per_bin: int = 6,
    n_m: int = 600,
    n_u: int = 12,
    n_obs: int = 700,
):
    """<kappa_hat> of the paper estimator per bin [n_bins] at convergence ``kappa``, and the
    selected counts per deg^2 [n_bins] (both from the galaxy model; module docstring)."""
    width = mag_cell / math.sqrt(12.0)
    grid = jnp.linspace(m_lim - 12.0, m_lim + 0.5, n_obs)
    shift = -2.5 * jnp.log10(1.0 + 2.0 * kappa)

    def at_z(z):
        r0, rmean, w = _points(p, cosmo, z, n_m, n_u)
        s0 = jax.nn.sigmoid((m_lim - r0) / sel.STEP_MAG)
        ker = jnp.exp(-0.5 * ((grid[:, None] - r0[None, :]) / width) ** 2)
        den = ker @ (w * s0)
        rbar = jnp.where(
            den > 1e-300, (ker @ (w * s0 * rmean)) / jnp.where(den > 1e-300, den, 1.0), 1.0
        )
        rk = r0 + shift
        sk = jax.nn.sigmoid((m_lim - rk) / sel.STEP_MAG)
        khat = (1.0 + kappa) * rmean / jnp.interp(rk, grid, rbar) - 1.0
        return jnp.sum(w * sk * khat), jnp.sum(w * sk)

    num, den = sel.redshift_integrals(cosmo, z_edges, n_per_bin, at_z)
    return num / den, den


def model_response(
    p: GalaxyModel,
    cosmo: Cosmology,
    z_edges,
    m_lim: float = BGS_BRIGHT["r_max"],
    mag_cell: float = 0.1,
    **quadrature,
) -> Response:
    """eta of the paper estimator per bin from the galaxy model: d<kappa_hat>/d kappa at
    kappa = 0 by jax.jacfwd of :func:`model_estimator_mean`."""
    z_edges = np.asarray(z_edges, dtype=float)
    n_m = quadrature.get("n_m", 600)
    n_obs = quadrature.get("n_obs", 700)
    s = p.sample
    spacing = max((float(s["m_faint"]) - float(s["m_bright"])) / (n_m - 1), 12.5 / (n_obs - 1))
    if not mag_cell / math.sqrt(12.0) >= 1.5 * spacing:
        raise ConfigError(
            f"model_response mag_cell = {mag_cell!r}: its kernel (width mag_cell/sqrt(12)) must span "
            f">= 1.5 grid spacings ({spacing:.4f} mag); raise n_m and n_obs"
        )
    eta = jax.jacfwd(
        lambda k: model_estimator_mean(k, p, cosmo, z_edges, m_lim, mag_cell, **quadrature)[0]
    )(0.0)
    _, counts = model_estimator_mean(0.0, p, cosmo, z_edges, m_lim, mag_cell, **quadrature)
    return Response(
        z_edges=tuple(float(z) for z in z_edges),
        eta=np.asarray(eta),
        eta_error=np.full(len(z_edges) - 1, np.nan),
        n_galaxies=np.asarray(counts),
        method="model",
    )
