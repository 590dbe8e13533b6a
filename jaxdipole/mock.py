"""The built-in BGS-like mock catalogue: a flux-limited sample drawn from a published
evolving r-band luminosity function, with K-corrected magnitudes and model sizes.

Every parameter and its source is in ``data/bgs_mock.toml``:
- the GAMA 0.1r-band LF of Loveday et al. (2012) with its luminosity (Q) and density (P)
  evolution;
- the Smith et al. (2017) GAMA K-correction polynomials (r and g) for the median colour;
- the cosmoDC2 disk size model (Zhang & Yang 2017 form).
Apparent magnitudes: m = M + 5 log10(D_L / (Mpc/h)) + 25 + K(z), with M = M - 5 log10 h.
Observed g - r = 0.1(g-r) + K_g(z) - K_r(z). The mock has no z band (no K-correction for
it was found), so its ``mag_z`` is NaN and the BGS r - z cut is not applied to it
(catalogue.py says so when it happens). Sizes need the rest-frame 0.0r absolute magnitude
in true-h units: M_0.0r = (M - 5 log10 h) + 5 log10 h + K_r(z = 0), the last term being
the 0.1r -> 0.0r shift of the same polynomial; R in physical kpc becomes arcsec through
the angular-diameter distance of the preset cosmology.

Known limit (docs/sizes.md): with these published LFs the r < 19.5 counts are within 20%
of the DESI FDR dN/dz below z = 0.3 but 1.7x, 3.7x above it (:func:`counts_vs_fdr`).
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from .catalogue import Catalogue
from .cosmology import PLANCK18_PAPER, Cosmology, comoving_distance_mpc_h, efunc

C_KM_S = 299792.458
FDR_DNDZ_PER_DEG2 = (1165.0, 3074.0, 1909.0, 732.0, 120.0)  # DESI FDR Table 2.5, z = 0-0.5 in 0.1 bins
FDR_Z_EDGES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)


def load_mock_params(path=None) -> dict:
    if path is None:
        text = resources.files("jaxdipole").joinpath("data/bgs_mock.toml").read_text()
    else:
        text = Path(path).read_text()
    return tomllib.loads(text)


def k_poly(coef, z):
    """Smith et al. (2017) K-correction to the 0.1 band: sum_i c_i (z - 0.1)^(4 - i)."""
    x = np.asarray(z, dtype=float) - 0.1
    a, b, c, d, e = coef
    return a * x**4 + b * x**3 + c * x**2 + d * x + e


def _geometry(cosmo: Cosmology, z):
    chi = np.asarray(comoving_distance_mpc_h(cosmo, np.asarray(z, dtype=float)))
    dist_mod = 5.0 * np.log10(chi * (1.0 + z)) + 25.0
    dv_dz_deg2 = chi**2 * (C_KM_S / 100.0) / np.asarray(efunc(cosmo, np.asarray(z, dtype=float))) * (math.pi / 180.0) ** 2
    return chi, dist_mod, dv_dz_deg2


def _schechter(lf, mags, z):
    """phi(M, z) [h^3 Mpc^-3 mag^-1] on the grid mags [n_m] for redshifts z [n_z]."""
    m_star = lf["m_star"] - lf["Q"] * (z - lf["z_ref"])
    phi_star = 10 ** lf["log10_phi_star_h3_mpc3"] * 10 ** (0.4 * lf["P"] * (z - lf["z_ref"]))
    x = 10 ** (0.4 * (m_star[:, None] - mags[None, :]))
    return 0.4 * math.log(10) * phi_star[:, None] * x ** (lf["alpha"] + 1) * np.exp(-x)


def _tables(params, cosmo, n_z=3000, n_m=3000):
    lf, s = params["luminosity_function"], params["sample"]
    z = np.linspace(s["z_min"], s["z_max"], n_z)
    chi, dist_mod, dv = _geometry(cosmo, z)
    m_lim = s["r_max"] - dist_mod - k_poly(params["k_correction"]["r"], z)
    mags = np.linspace(lf["m_bright"], lf["m_faint"], n_m)
    phi = _schechter(lf, mags, z) * (mags[None, :] < m_lim[:, None])
    dm = mags[1] - mags[0]
    cum_m = np.concatenate([np.zeros((n_z, 1)), np.cumsum(0.5 * (phi[:, 1:] + phi[:, :-1]) * dm, axis=1)], axis=1)
    dndz = cum_m[:, -1] * dv  # per deg^2 per unit z
    return z, mags, cum_m, dndz, chi


def counts_per_deg2(params=None, cosmo: Cosmology = PLANCK18_PAPER, z_edges=FDR_Z_EDGES):
    """Expected r < r_max counts per deg^2 per unit z in each bin (the LF integral)."""
    params = load_mock_params() if params is None else params
    z, _, _, dndz, _ = _tables(params, cosmo)
    out = []
    for lo, hi in zip(z_edges[:-1], z_edges[1:]):
        sel = (z >= lo) & (z <= hi)
        out.append(np.trapezoid(dndz[sel], z[sel]) / (hi - lo))
    return np.array(out)


def counts_vs_fdr(params=None, cosmo: Cosmology = PLANCK18_PAPER):
    """(mock counts, FDR counts, ratio) per 0.1 bin in z = 0-0.5, per deg^2 per unit z."""
    mock = counts_per_deg2(params, cosmo)
    fdr = np.array(FDR_DNDZ_PER_DEG2)
    return mock, fdr, mock / fdr


def bgs_mock(seed: int = 0, cosmo: Cosmology = PLANCK18_PAPER, params=None, area_deg2: float | None = None) -> Catalogue:
    """Draw the mock: N ~ Poisson(area x counts), z from dN/dz, M from the LF above the limit."""
    params = load_mock_params() if params is None else params
    s, kc, sz = params["sample"], params["k_correction"], params["sizes"]
    area = float(s["area_deg2"] if area_deg2 is None else area_deg2)
    if not area > 0:
        raise ValueError(f"mock area_deg2 = {area!r}: must be > 0")
    rng = np.random.default_rng(seed)
    z_grid, mags, cum_m, dndz, chi_grid = _tables(params, cosmo)
    cum_z = np.concatenate([[0.0], np.cumsum(0.5 * (dndz[1:] + dndz[:-1]) * np.diff(z_grid))])
    n = rng.poisson(area * cum_z[-1])
    z = np.interp(rng.uniform(0, cum_z[-1], n), cum_z, z_grid)
    iz = np.clip(np.rint((z - z_grid[0]) / (z_grid[1] - z_grid[0])).astype(int), 0, len(z_grid) - 1)
    chi, dist_mod, _ = _geometry(cosmo, z)
    # the LF of the nearest z-grid row, cut at this galaxy's own limit: exactly r < r_max
    m_lim = s["r_max"] - dist_mod - k_poly(kc["r"], z)
    f_lim = np.array([np.interp(m, mags, cum_m[i]) for m, i in zip(m_lim, iz)])
    u = rng.uniform(0, 1, n) * f_lim
    absmag = np.array([np.interp(ui, cum_m[i], mags) for ui, i in zip(u, iz)])
    mag_r = absmag + dist_mod + k_poly(kc["r"], z)
    mag_g = mag_r + kc["rest_gmr"] + k_poly(kc["g"], z) - k_poly(kc["r"], z)
    m_rest = absmag + 5 * math.log10(cosmo.h) + k_poly(kc["r"], 0.0)
    lum = 10 ** (-0.4 * (m_rest - sz["m0"]))
    r_med_kpc = sz["gamma_kpc"] * lum ** sz["alpha"] * (1 + lum) ** (sz["beta"] - sz["alpha"])
    r_med_kpc = r_med_kpc / (1 + 1 / (1 + np.exp(-4 * (z - 1))))
    r_kpc = r_med_kpc * 10 ** (sz["scatter_dex"] * rng.standard_normal(n))
    d_a_kpc = chi / (1 + z) / cosmo.h * 1e3
    r_arcsec = r_kpc / d_a_kpc * (180 / math.pi * 3600)
    return Catalogue(z=z, mag_g=mag_g, mag_r=mag_r, mag_z=np.full(n, np.nan), r_half_arcsec=r_arcsec,
                     source=f"built-in BGS-like mock (seed {seed}, {area:g} deg^2)")
