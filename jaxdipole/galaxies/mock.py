"""The built-in BGS-like mock catalogue: galaxies drawn from the galaxy model of
``galaxies/selection.py`` (luminosity function, colour-magnitude model, colour-dependent
K-corrections, red/blue size relations), every parameter in ``data/bgs_mock.toml``.

Draws (exact, by thinning a Poisson process): galaxies are first drawn from the LF down
to the loosest limit any colour allows, M < r_max - DM(z) - min_colour K_r(z); each is
given a population (blue with probability f_blue(M, z)) and a colour from that
population's Gaussian; those with r = M + DM + K_r(z, colour) >= r_max are discarded.
Observed g - r = 0.1(g - r) + K_g - K_r. Observed r - z follows from g - r through the
linear relation of the data file's [r_z] table (kcorrect templates, see there), with its
scatter; it is drawn last, so the other draws are those of a mock without it. Sizes:
rest-frame 0.0r magnitude in true-h units, M_0.0r = M + 5 log10 h + K_r(0, colour); red
galaxies take the bulge size relation, blue the disk one; R in physical kpc becomes
arcsec through the angular-diameter distance. Red galaxies then get a velocity dispersion
from the fundamental plane given their R and rest-frame surface brightness (data file,
[velocity_dispersion]), drawn after everything else; blue ones get NaN.

The LF's phi* and Q are calibrated to the DESI FDR dN/dz (:func:`fit_to_fdr`; the data
file records the published values and why): :func:`counts_vs_fdr` is the comparison.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from jaxdipole.cosmology import PLANCK18_PAPER, Cosmology
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies import selection as sel
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.galaxies.observation import Intrinsic, observe
from jaxdipole.survey import preset_dndz

# DESI FDR Table 2.5 (z = 0-0.5 in 0.1 slices), from the preset's [dndz] table
FDR_Z_EDGES, FDR_DNDZ_PER_DEG2 = preset_dndz("desi-bgs-lsst-y1")
PAPER_Z_EDGES = (0.1, 0.2, 0.3, 0.4, 0.5)


def load_mock_params(path=None) -> dict:
    if path is None:
        text = resources.files("jaxdipole").joinpath("data/bgs_mock.toml").read_text()
    else:
        text = Path(path).read_text()
    return tomllib.loads(text)


def with_published_lf(params: dict) -> dict:
    """The same model with Loveday et al.'s own phi* and Q (before the FDR calibration)."""
    out = {**params, "luminosity_function": dict(params["luminosity_function"])}
    lf = out["luminosity_function"]
    lf["log10_phi_star_h3_mpc3"] = lf["published_log10_phi_star_h3_mpc3"]
    lf["Q"] = lf["published_Q"]
    return out


def counts_per_deg2(params=None, cosmo: Cosmology = PLANCK18_PAPER, z_edges=PAPER_Z_EDGES):
    """Expected r < r_max counts per deg^2 per unit z in each bin (the model integral)."""
    params = load_mock_params() if params is None else params
    z_edges = np.asarray(z_edges, dtype=float)
    st = sel.bin_statistics(sel.model_arrays(params), cosmo, z_edges, params["sample"]["r_max"])
    return np.asarray(st.counts_per_deg2) / np.diff(z_edges)


def counts_vs_fdr(params=None, cosmo: Cosmology = PLANCK18_PAPER):
    """(mock counts, FDR counts, ratio) per deg^2 per unit z in the four paper bins."""
    mock = counts_per_deg2(params, cosmo)
    fdr = np.array(FDR_DNDZ_PER_DEG2[1:])
    return mock, fdr, mock / fdr


def fit_to_fdr(params=None, cosmo: Cosmology = PLANCK18_PAPER) -> tuple[float, float]:
    """Least squares in log(counts / FDR) over the paper bins for (log10 phi*, Q),
    starting from the published values; returns the fitted pair."""
    from scipy.optimize import least_squares

    params = load_mock_params() if params is None else params
    start = with_published_lf(params)

    def resid(x):
        trial = {
            **start,
            "luminosity_function": {
                **start["luminosity_function"],
                "log10_phi_star_h3_mpc3": x[0],
                "Q": x[1],
            },
        }
        return np.log(counts_vs_fdr(trial, cosmo)[2])

    lf = start["luminosity_function"]
    res = least_squares(
        resid, [lf["log10_phi_star_h3_mpc3"], lf["Q"]], x_scale=[0.05, 0.5], xtol=1e-10, ftol=1e-12
    )
    return float(res.x[0]), float(res.x[1])


def _bounding_tables(params, cosmo, n_z=3000, n_m=3000):
    """LF integrated to the loosest limit any colour allows, on a (z, M) grid."""
    s = params["sample"]
    p = sel.model_arrays(params)
    z = np.linspace(s["z_min"], s["z_max"], n_z)
    k_rows = np.stack(
        [
            np.asarray(sel.k_correction(p.k_correction["r"], z, c))
            for c in np.asarray(p.k_correction["r"])[:, 5]
        ]
    )
    dm = np.asarray(sel.distance_modulus(cosmo, z))
    m_lim = s["r_max"] - dm - k_rows.min(axis=0)
    mags = np.linspace(s["draw_m_bright"], s["draw_m_faint"], n_m)
    phi = np.asarray(sel.schechter(p.luminosity_function, mags[None, :], z[:, None])) * (
        mags[None, :] < m_lim[:, None]
    )
    dmag = mags[1] - mags[0]
    cum_m = np.concatenate(
        [np.zeros((n_z, 1)), np.cumsum(0.5 * (phi[:, 1:] + phi[:, :-1]) * dmag, axis=1)], axis=1
    )
    dndz = cum_m[:, -1] * np.asarray(sel.dv_dz_deg2(cosmo, z))
    return z, mags, cum_m, dndz, m_lim


def draw_redshifts_and_magnitudes(params, cosmo: Cosmology, area: float, rng):
    """Redshifts and 0.1r absolute magnitudes of the candidates (module docstring): a
    Poisson number over ``area`` deg^2 from dN/dz of the LF integrated to the loosest limit
    any colour allows, then M from that redshift row's LF."""
    z_grid, mags, cum_m, dndz, _ = _bounding_tables(params, cosmo)
    cum_z = np.concatenate([[0.0], np.cumsum(0.5 * (dndz[1:] + dndz[:-1]) * np.diff(z_grid))])
    n = rng.poisson(area * cum_z[-1])
    z = np.interp(rng.uniform(0, cum_z[-1], n), cum_z, z_grid)
    iz = np.clip(np.rint((z - z_grid[0]) / (z_grid[1] - z_grid[0])).astype(int), 0, len(z_grid) - 1)
    # M from the nearest row's LF, cut at the row's bound (the final r cut is exact anyway)
    f_lim = cum_m[iz, -1]
    u = rng.uniform(0, 1, n) * f_lim
    absmag = np.empty(n)
    for i in np.unique(iz):  # one inverse-CDF table per z row
        rows = iz == i
        absmag[rows] = np.interp(u[rows], cum_m[i], mags)
    return z, absmag


def bgs_mock_intrinsic(
    seed: int = 0, cosmo: Cosmology = PLANCK18_PAPER, params=None, area_deg2: float | None = None
) -> Intrinsic:
    """The galaxies of the mock (module docstring) as rest-frame properties at their
    redshift, those with r < r_max at rest kept; every draw from one seeded generator."""
    params = load_mock_params() if params is None else params
    s = params["sample"]
    area = float(s["area_deg2"] if area_deg2 is None else area_deg2)
    if not area > 0:
        raise ConfigError(f"mock area_deg2 = {area!r}: must be > 0")
    p = sel.model_arrays(params)
    col = p.colours
    rng = np.random.default_rng(seed)
    z, absmag = draw_redshifts_and_magnitudes(params, cosmo, area, rng)
    n = len(z)
    blue = rng.uniform(0, 1, n) < np.asarray(sel.fraction_blue(col, absmag, z))
    mean_r, rms_r = (np.asarray(a) for a in sel.red_sequence(col, absmag, z))
    mean_b, rms_b = (np.asarray(a) for a in sel.blue_cloud(col, absmag, z))
    colour = np.where(blue, mean_b, mean_r) + np.where(blue, rms_b, rms_r) * rng.standard_normal(n)
    k_r = np.asarray(sel.k_correction(p.k_correction["r"], z, colour))
    mag_r = absmag + np.asarray(sel.distance_modulus(cosmo, z)) + k_r
    # sizes are drawn for every candidate so that the stream of draws does not depend on the cut
    m_rest = np.asarray(sel.rest_frame_m0r(p, cosmo, absmag, colour))
    size_noise = rng.standard_normal(n)
    r_kpc = np.empty(n)
    for mask, size in ((~blue, p.sizes["bulge"]), (blue, p.sizes["disk"])):
        med = np.asarray(sel.median_size_kpc(size, m_rest[mask], z[mask]))
        r_kpc[mask] = med * 10 ** (float(size["scatter_dex"]) * size_noise[mask])
    keep = mag_r < s["r_max"]
    z, absmag, colour, r_kpc, blue, m_rest = (
        a[keep] for a in (z, absmag, colour, r_kpc, blue, m_rest)
    )
    rz_noise = rng.standard_normal(len(z))
    # drawn last, so that every earlier draw (and so the catalogue without it) is unchanged
    vd = p.velocity_dispersion
    log_sv = np.asarray(
        sel.log10_sigma_v_mean(vd, r_kpc, sel.surface_brightness_rest(m_rest, r_kpc))
    ) + float(vd["scatter_dex"] / vd["a"]) * rng.standard_normal(len(z))
    return Intrinsic(
        z=z,
        m_abs=absmag,
        colour=colour,
        r_kpc=r_kpc,
        rz_noise=rz_noise,
        sigma_v_km_s=np.where(blue, np.nan, 10**log_sv),
        source=f"built-in BGS-like mock (seed {seed}, {area:g} deg^2)",
    )


def bgs_mock(
    seed: int = 0,
    cosmo: Cosmology = PLANCK18_PAPER,
    params=None,
    area_deg2: float | None = None,
    v_over_c=None,
) -> Catalogue:
    """Draw the mock (module docstring) and observe it (``galaxies/observation.py``): at rest,
    or with line-of-sight velocities ``v_over_c`` (v_par / c, one number or one per galaxy
    of the mock at rest, whose r < r_max cut is the one applied)."""
    params = load_mock_params() if params is None else params
    intr = bgs_mock_intrinsic(seed, cosmo, params, area_deg2)
    return observe(sel.model_arrays(params), params["r_z"], intr, cosmo, v_over_c)


def bgs_mock_past_limit(
    seed: int = 0, r_max: float = 19.8, cosmo: Cosmology = PLANCK18_PAPER
) -> Catalogue:
    """The mock drawn to r < ``r_max``, past the BGS limit of 19.5: the galaxies that a
    magnification injection lets into the sample must be in the catalogue to begin with."""
    params = load_mock_params()
    params["sample"] = {**params["sample"], "r_max": float(r_max)}
    return bgs_mock(seed=seed, cosmo=cosmo, params=params)
