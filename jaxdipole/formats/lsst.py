"""LSST (Rubin) Object tables as the size stage's galaxy columns, matched to DESI targets by
position.

Columns read (sdm_schemas, ``python/lsst/sdm/schemas/dp1.yaml``, table Object): objectId,
coord_ra and coord_dec (deg), ``{b}_cModelFlux`` (nJy) for b = g, r, z, the Gaussian-weighted
adaptive moments ``{b}_ixx, {b}_iyy, {b}_ixy`` of the object and ``{b}_ixxPSF, {b}_iyyPSF,
{b}_ixyPSF`` of the PSF model there (pixel^2) in the size band, refExtendedness (0
point-like, 1 extended) and ebv (E(B-V), SFD98).

The conversions:

- AB magnitude, m = 31.4 - 2.5 log10(f / nJy) (the AB zero point, 3631 Jy, is 2.5 log10(3631
  x 10^9) = 31.4 mag above a nanojansky), less the Galactic extinction A_b = R_b E(B-V)
  with R_b given per band (``extinction``): the package ships no R_b of its own for LSST's
  filters, so the choice, or "none", is the user's and is recorded.
- Half-light radius from the moments: for a Gaussian galaxy seen through a Gaussian PSF the
  galaxy's own second moments are I - I_PSF, and its circularised half-light radius is
  sqrt(2 ln 2) sigma with sigma^2 = sqrt(det(I - I_PSF)); in arcsec,
  R = pixel_scale sqrt(2 ln 2) det(I - I_PSF)^(1/4). For other profiles this is the
  Gaussian-equivalent radius, and the subtraction leaves a PSF-dependent bias: the
  measurer's own response (docs/formats.md). An object whose I - I_PSF is not positive
  definite is unresolved and dropped.
- Point sources (refExtendedness < 0.5) are dropped.

A DESI target and an LSST object share no identifier: :func:`match_on_sky` pairs each
target with its nearest object within ``match_arcsec`` and drops a pair whose object is
the nearest of two targets (counted).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.formats._fits import file_list, fits_columns

BANDS = ("g", "r", "z")
AB_NJY = 31.4
# LSSTCam's pixel (arcsec): the moments' unit
LSSTCAM_PIXEL_ARCSEC = 0.2


def nanojansky_magnitude(flux_njy) -> np.ndarray:
    """AB magnitude of a flux in nJy (module docstring); NaN where not positive."""
    f = np.asarray(flux_njy, dtype=float)
    out = np.full(f.shape, np.nan)
    out[f > 0] = AB_NJY - 2.5 * np.log10(f[f > 0])
    return out


def moments_radius(ixx, iyy, ixy, psf_xx, psf_yy, psf_xy, pixel_arcsec: float) -> np.ndarray:
    """R [arcsec] from adaptive moments less the PSF's (module docstring); NaN where the
    difference is not positive definite."""
    a = np.asarray(ixx, dtype=float) - np.asarray(psf_xx, dtype=float)
    c = np.asarray(iyy, dtype=float) - np.asarray(psf_yy, dtype=float)
    b = np.asarray(ixy, dtype=float) - np.asarray(psf_xy, dtype=float)
    det = a * c - b * b
    ok = (a > 0) & (c > 0) & (det > 0)
    out = np.full(det.shape, np.nan)
    out[ok] = pixel_arcsec * np.sqrt(2.0 * np.log(2.0)) * det[ok] ** 0.25
    return out


def _columns(path, names, optional=()):
    """FITS through formats/_fits.py, Parquet through the package's table reader."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        from jaxdipole._tables import read_columns

        return read_columns(path, list(names), dtype=None, optional=tuple(optional))
    return fits_columns(path, names, optional=optional, what="LSST Object table")


def read_objects(paths, extinction: dict | None, size_band: str = "r",
                 pixel_arcsec: float = LSSTCAM_PIXEL_ARCSEC):  # fmt: skip
    """The extended, resolved objects of LSST Object tables ``paths``: (columns
    ``object_id, ra_deg, dec_deg, mag_g, mag_r, mag_z, r_half_arcsec, ebv``, the rows
    dropped by reason, the rows read per file). ``extinction``: R_b = A_b / E(B-V) per band
    of BANDS, or None for magnitudes not corrected (module docstring)."""
    if extinction is not None and set(extinction) != set(BANDS):
        raise ConfigError(
            f"'extinction' = {extinction}: R_b = A_b / E(B-V) for each of the bands "
            f"{', '.join(BANDS)}, or none",
            fields=("extinction",),
        )
    if size_band not in ("g", "r", "i", "z"):
        raise ConfigError(f"'size_band' = {size_band!r}: one of g, r, i, z", fields=("size_band",))
    if not (np.isfinite(pixel_arcsec) and 0 < pixel_arcsec < 10):
        raise ConfigError(
            f"'pixel_arcsec' = {pixel_arcsec!r}: a pixel scale in (0, 10) arcsec",
            fields=("pixel_arcsec",),
        )
    paths = file_list(paths, "LSST Object tables", "objects")
    b = size_band
    moments = [f"{b}_ixx", f"{b}_iyy", f"{b}_ixy", f"{b}_ixxPSF", f"{b}_iyyPSF", f"{b}_ixyPSF"]
    need = ["objectId", "coord_ra", "coord_dec", "refExtendedness", *moments]
    need += [f"{band}_cModelFlux" for band in BANDS] + (["ebv"] if extinction else [])
    parts, record = [], []
    dropped = {"point-like (refExtendedness < 0.5)": 0, "unresolved (I - I_PSF not positive)": 0}
    for path in paths:
        c = _columns(path, need, optional=("ebv",))
        n = len(c["objectId"])
        record.append({"path": str(path), "rows": int(n)})
        radius = moments_radius(*(c[m] for m in moments), pixel_arcsec)
        point = ~(np.asarray(c["refExtendedness"], dtype=float) >= 0.5)
        small = ~np.isfinite(radius) & ~point
        dropped["point-like (refExtendedness < 0.5)"] += int(point.sum())
        dropped["unresolved (I - I_PSF not positive)"] += int(small.sum())
        keep = ~point & ~small
        ebv = np.asarray(c["ebv"], dtype=float) if "ebv" in c else np.full(n, np.nan)
        part = {
            "object_id": np.asarray(c["objectId"]).astype(np.int64)[keep],
            "ra_deg": np.asarray(c["coord_ra"], dtype=float)[keep],
            "dec_deg": np.asarray(c["coord_dec"], dtype=float)[keep],
        }
        for band in BANDS:
            m = nanojansky_magnitude(c[f"{band}_cModelFlux"])
            if extinction is not None:
                m = m - extinction[band] * ebv
            part[f"mag_{band}"] = m[keep]
        part["r_half_arcsec"] = radius[keep]
        part["ebv"] = ebv[keep]
        parts.append(part)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, dropped, record


def match_on_sky(ra1, dec1, ra2, dec2, match_arcsec: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(indices into the first set, into the second, the pairs dropped as ambiguous): each
    point of the first set with its nearest of the second within ``match_arcsec``; a point
    of the second that is the nearest of two of the first is given to neither."""
    from scipy.spatial import cKDTree

    if not (np.isfinite(match_arcsec) and 0 < match_arcsec <= 60):
        raise ConfigError(
            f"'match_arcsec' = {match_arcsec!r}: a radius in (0, 60] arcsec",
            fields=("match_arcsec",),
        )

    def unit(ra, dec):
        ra, dec = np.radians(np.asarray(ra, float)), np.radians(np.asarray(dec, float))
        return np.column_stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)])

    chord = 2.0 * np.sin(np.radians(match_arcsec / 3600.0) / 2.0)
    dist, j = cKDTree(unit(ra2, dec2)).query(unit(ra1, dec1), distance_upper_bound=chord)
    i = np.flatnonzero(np.isfinite(dist))
    j = j[i]
    u, counts = np.unique(j, return_counts=True)
    shared = np.isin(j, u[counts > 1])
    return i[~shared], j[~shared], int(shared.sum())
