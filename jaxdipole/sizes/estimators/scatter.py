"""Size noise: intrinsic sigma_kappa from a catalogue, and the measured part from stamps.

Intrinsic (paper Section 3.2): bin the galaxies in cells of (m_r, z); in each cell
sigma_kappa^2 = (std(R) / mean(R))^2; per redshift bin, the count-weighted mean of the
cells' sigma_kappa^2, so sigma_kappa,intrinsic = sqrt(sum_c N_c s_c^2 / sum_c N_c).
Beside it, the Alsing et al. (2015) definition: kappa shifts lambda = ln R, so
sigma_kappa = sigma_lambda = std(ln R) per cell, combined the same way. The two agree for
a narrow distribution (std(R)/mean(R) -> std(ln R)); for a lognormal of width s (in ln R)
std(R)/mean(R) = sqrt(exp(s^2) - 1) > s, e.g. 0.49 against 0.46 at 0.2 dex.

Measured (paper Section 3.4), over the simulated galaxies of each bin:
sigma_kappa,measured = sqrt(<((R_meas - R_true)/R_true)^2>) and b_kappa = <R_meas - R_true>
(arcsec), exactly as the paper defines them (so the bias is inside sigma_measured), and
sigma_kappa,total = sqrt(intrinsic^2 + measured^2). Failed measurements are counted per
bin and left out of both, never silently.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class IntrinsicScatter:
    """Per redshift bin: galaxy count, sigma_kappa from std(R)/mean(R) and from std(ln R);
    and the cell table (counts and both sigmas, [n_mag, n_z_fine]) they came from."""

    z_edges: np.ndarray
    n_galaxies: np.ndarray
    sigma_ratio: np.ndarray
    sigma_lnr: np.ndarray
    mag_edges: np.ndarray
    z_fine_edges: np.ndarray
    cell_counts: np.ndarray
    cell_sigma_ratio: np.ndarray
    cell_sigma_lnr: np.ndarray


def _cell_stats(mag, z, r, mag_edges, z_edges):
    im = np.digitize(mag, mag_edges) - 1
    iz = np.digitize(z, z_edges) - 1
    ok = (im >= 0) & (im < len(mag_edges) - 1) & (iz >= 0) & (iz < len(z_edges) - 1)
    shape = (len(mag_edges) - 1, len(z_edges) - 1)
    flat = np.ravel_multi_index((im[ok], iz[ok]), shape)
    size = shape[0] * shape[1]
    n = np.bincount(flat, minlength=size).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        s1 = np.bincount(flat, weights=r[ok], minlength=size)
        s2 = np.bincount(flat, weights=r[ok] ** 2, minlength=size)
        mean = s1 / n
        var = (s2 - n * mean**2) / (n - 1)  # sample variance (ddof = 1)
        ratio = np.sqrt(np.maximum(var, 0.0)) / mean
        lr = np.log(r[ok])
        l1 = np.bincount(flat, weights=lr, minlength=size)
        l2 = np.bincount(flat, weights=lr**2, minlength=size)
        lvar = (l2 - l1**2 / n) / (n - 1)
        lnr = np.sqrt(np.maximum(lvar, 0.0))
    usable = n >= 2  # a cell of one galaxy has no scatter to measure
    ratio = np.where(usable, ratio, np.nan)
    lnr = np.where(usable, lnr, np.nan)
    return n.reshape(shape), ratio.reshape(shape), lnr.reshape(shape)


def intrinsic_scatter(cat, z_edges, mag_edges=None, z_fine_edges=None) -> IntrinsicScatter:
    """sigma_kappa,intrinsic per redshift bin (module docstring).

    mag_edges default: 0.1 mag cells over the catalogue's m_r range; z_fine_edges default:
    0.01-wide cells over [z_edges[0], z_edges[-1]], aligned with the bin edges. Cells with
    fewer than two galaxies carry no scatter and are left out of the weighted means (their
    galaxies are still counted in n_galaxies).
    """
    z_edges = np.asarray(z_edges, dtype=float)
    if mag_edges is None:
        lo, hi = np.floor(cat.mag_r.min() * 10) / 10, np.ceil(cat.mag_r.max() * 10) / 10 + 0.1
        mag_edges = np.arange(lo, hi + 1e-9, 0.1)
    if z_fine_edges is None:
        z_fine_edges = np.round(np.arange(z_edges[0], z_edges[-1] + 1e-9, 0.01), 10)
    mag_edges, z_fine_edges = np.asarray(mag_edges, float), np.asarray(z_fine_edges, float)
    if not np.all(np.isin(np.round(z_edges, 10), np.round(z_fine_edges, 10))):
        raise ValueError(f"z_fine_edges must include every bin edge {z_edges.tolist()}")
    n, ratio, lnr = _cell_stats(cat.mag_r, cat.z, cat.r_half_arcsec, mag_edges, z_fine_edges)
    z_mid_fine = 0.5 * (z_fine_edges[1:] + z_fine_edges[:-1])
    nb = len(z_edges) - 1
    out_n, out_r, out_l = np.zeros(nb), np.zeros(nb), np.zeros(nb)
    for i in range(nb):
        cols = (z_mid_fine >= z_edges[i]) & (z_mid_fine < z_edges[i + 1])
        cn, cr, cl = n[:, cols], ratio[:, cols], lnr[:, cols]
        use = np.isfinite(cr)
        out_n[i] = cn.sum()
        w = np.where(use, cn, 0.0)
        out_r[i] = (
            np.sqrt(np.sum(w * np.where(use, cr, 0.0) ** 2) / w.sum()) if w.sum() > 0 else np.nan
        )
        out_l[i] = (
            np.sqrt(np.sum(w * np.where(use, cl, 0.0) ** 2) / w.sum()) if w.sum() > 0 else np.nan
        )
    return IntrinsicScatter(
        z_edges=z_edges,
        n_galaxies=out_n,
        sigma_ratio=out_r,
        sigma_lnr=out_l,
        mag_edges=mag_edges,
        z_fine_edges=z_fine_edges,
        cell_counts=n,
        cell_sigma_ratio=ratio,
        cell_sigma_lnr=lnr,
    )


def fine_curve(scatter: IntrinsicScatter):
    """<sigma_kappa,intrinsic>(z) in the fine z cells, count-weighted over m_r: (z_mid, sigma)."""
    n, r = scatter.cell_counts, scatter.cell_sigma_ratio
    use = np.isfinite(r)
    w = np.where(use, n, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        sig = np.sqrt(np.sum(w * np.where(use, r, 0.0) ** 2, axis=0) / w.sum(axis=0))
    return 0.5 * (scatter.z_fine_edges[1:] + scatter.z_fine_edges[:-1]), sig


def measured_scatter(z, r_true, r_meas, ok, z_edges):
    """Per bin: (n, n_failed, sigma_kappa,measured, b_kappa [arcsec]) as the paper defines them."""
    z_edges = np.asarray(z_edges, dtype=float)
    ib = np.digitize(z, z_edges) - 1
    rows = []
    for i in range(len(z_edges) - 1):
        sel = ib == i
        good = sel & ok
        frac = (r_meas[good] - r_true[good]) / r_true[good]
        rows.append(
            (
                int(sel.sum()),
                int((sel & ~ok).sum()),
                float(np.sqrt(np.mean(frac**2))) if good.any() else np.nan,
                float(np.mean(r_meas[good] - r_true[good])) if good.any() else np.nan,
            )
        )
    return rows
