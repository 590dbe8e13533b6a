"""The pair-count window of a redshift bin on a footprint (docs/physics.md section 13).

A bin seen through a footprint is the volume V = {x : r_lo <= |x| < r_hi, x/|x| in the
footprint}. The counted estimator of the dipole normalises by S_2(d) = sum mu^2 over its
pairs (end-point line of sight n_i at the number-count end), and its shot-noise variance
is 1 / S_2; an unbounded volume of the same size would count

    S_2^inf(d) = int_V d^3x n(x)^T M(d) n(x),    M_ab(d) = sum_{s in shell d} u_a u_b,

so the window is K(d) = S_2(d) / S_2^inf(d): the share of the mu^2-weighted pairs the
geometry keeps (1 for d -> 0; the slab's wbar(d / L) for a footprint much wider than d,
dipole/depth.py). It replaces wbar in the covariance: exactly for Xi_3 (1 / K) and in the
aligned-pair approximation for the others (K(max(d, d')) / (K(d) K(d'))).

Both sums are taken on one lattice, so that the lattice's count of lags per shell cancels:
the volume is the set of cells of size c whose centres lie in V (uniform density, as the
forecast's constant nbar per bin), S_2 is the FFT pair sum of
:func:`jaxdipole.sky.grid.grid_pair_sums` over cell centres (exact on the lattice: the
objects sit at cell centres), S_2^inf the same sum with every lag kept. K is tabulated on
lag shells one cell wide and interpolated (linearly, K(0) = 1) at each separation's
pair-weighted <s^3> / <s^2> (dipole/depth.py's effective separation): K is smooth on the
scale of the cell, since it changes on the scale of the volume. The cell is the volume's
extent plus the largest separation over :data:`CELLS_PER_SIDE`.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.sky.footprint import (
    FOOTPRINTS,
    footprint_pixels,
    inside,
    parse_polygons,
    pixel_area_deg2,
    pixel_centres,
    pixel_index,
)
from jaxdipole.sky.geometry import sky_coordinates, unit_vectors
from jaxdipole.sky.grid import _lag_block, grid_pair_sums

CELLS_PER_SIDE = 160
N_DEC = 512  # the footprint on equal-area pixels of 0.079 deg^2


def _bounding_box(pixels: np.ndarray, n_dec: int, r_lo: float, r_hi: float):
    """(lo [3], hi [3]) of the volume: the occupied pixels' corners at r_lo and r_hi (and
    the points of the sphere r_hi along the axes where the footprint reaches them)."""
    band, col = np.divmod(np.flatnonzero(pixels), 2 * n_dec)
    corners = []
    for db in (0.0, 1.0):
        for dc in (0.0, 1.0):
            dec = np.degrees(np.arcsin(np.clip((band + db) / n_dec * 2.0 - 1.0, -1, 1)))
            corners.append(unit_vectors((col + dc) / (2 * n_dec) * 360.0, dec))
    n = np.concatenate(corners)
    pts = np.concatenate([r_lo * n, r_hi * n])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    # a band of pixels can bulge past its corners (a circle of latitude): allow for it
    return np.maximum(lo - 0.05 * r_hi, -r_hi), np.minimum(hi + 0.05 * r_hi, r_hi)


def volume_cells(pixels: np.ndarray, n_dec: int, r_lo: float, r_hi: float, cell_mpc_h: float):
    """Centres [m, 3] (Mpc/h, observer at the origin) of the cells of ``cell_mpc_h`` whose
    centres lie in the volume (``pixels``: bool [2 n_dec^2], the footprint on the equal-area
    pixels of :mod:`jaxdipole.sky.footprint`)."""
    lo, hi = _bounding_box(pixels, n_dec, r_lo, r_hi)
    axes = [np.arange(a, b + cell_mpc_h, cell_mpc_h) for a, b in zip(lo, hi)]
    out = []
    for x in axes[0]:  # one plane at a time: the box of the top bin holds ~10^7 cells
        y, z = np.meshgrid(axes[1], axes[2], indexing="ij")
        p = np.stack([np.full(y.size, x), y.ravel(), z.ravel()], axis=1)
        r, ra, dec = sky_coordinates(p)
        keep = (r >= r_lo) & (r < r_hi)
        p, ra, dec = p[keep], ra[keep], dec[keep]
        out.append(p[pixels[pixel_index(ra, dec, n_dec)]])
    return np.concatenate(out)


def _unbounded_sum(x_mpc_h, s_edges, cell_mpc_h):
    """S_2^inf per lag shell [s_k, s_k+1): sum over cells of n^T M_k n, M_k the lattice sum
    of u u^T over the lags in the shell."""
    d = 0.5 * (s_edges[1:] + s_edges[:-1])
    width = s_edges[1] - s_edges[0]
    n_side = 2 * int(np.ceil(s_edges[-1] / cell_mpc_h)) + 3
    _, b, u, _ = _lag_block((n_side,) * 3, cell_mpc_h, d, width)
    m = np.zeros((len(d), 3, 3))
    for a in range(3):
        for c in range(3):
            m[:, a, c] = np.bincount(b, weights=u[a] * u[c], minlength=len(d))
    los = x_mpc_h / np.linalg.norm(x_mpc_h, axis=1, keepdims=True)
    nn = np.einsum("ia,ic->ac", los, los)  # sum over cells of n n^T
    return np.einsum("kac,ac->k", m, nn)


def window_profile(pixels, n_dec, r_lo, r_hi, s_max_mpc_h, cell_mpc_h=None):
    """(s [n_s + 1] from 0, K(s) [n_s + 1] with K(0) = 1, cell size): the window on lag
    shells one cell wide up to ``s_max_mpc_h``, at the shells' centres."""
    if not r_hi > r_lo > 0:
        raise ConfigError(f"window: radial range [{r_lo}, {r_hi}) Mpc/h must have 0 < r_lo < r_hi")
    if cell_mpc_h is None:
        lo, hi = _bounding_box(pixels, n_dec, r_lo, r_hi)
        cell_mpc_h = float(np.max(hi - lo) + s_max_mpc_h) / CELLS_PER_SIDE
    x = volume_cells(pixels, n_dec, r_lo, r_hi, cell_mpc_h)
    if len(x) == 0:
        raise ConfigError(
            f"window: no cell of {cell_mpc_h:.3g} Mpc/h lies in the footprint between "
            f"r = {r_lo:.1f} and {r_hi:.1f} Mpc/h"
        )
    n_s = int(np.ceil(s_max_mpc_h / cell_mpc_h)) + 1
    edges = np.arange(n_s + 1) * cell_mpc_h
    centres = 0.5 * (edges[1:] + edges[:-1])
    los = x / np.linalg.norm(x, axis=1, keepdims=True)
    ones = np.ones(len(x))
    kept = grid_pair_sums(x, los, ones, x, ones, centres, cell_mpc_h, 2, cell_mpc_h)
    full = _unbounded_sum(x, edges, cell_mpc_h)
    ok = full > 0  # the first shell [0, c) holds no lattice lag but 0
    s = np.concatenate([[0.0], centres[ok]])
    k = np.concatenate([[1.0], kept[ok] / full[ok]])
    return s, k, cell_mpc_h


def pair_count_window(
    pixels, n_dec, r_lo, r_hi, d_eff_mpc_h, s_max_mpc_h=None, cell_mpc_h=None
) -> np.ndarray:
    """K at each effective separation ``d_eff_mpc_h`` [n_d] (module docstring), [n_d]."""
    d = np.asarray(d_eff_mpc_h, dtype=float)
    s_max = float(d.max()) * 1.05 if s_max_mpc_h is None else float(s_max_mpc_h)
    s, k, _ = window_profile(pixels, n_dec, r_lo, r_hi, s_max, cell_mpc_h)
    return np.interp(d, s, k)


def check_footprint(
    footprint, what: str = "forecast option 'footprint'", fields=("footprint",)
) -> None:
    """Refuse a footprint that is neither a name of FOOTPRINTS nor a readable file;
    ``what`` names the field in the error, ``fields`` the options it is (none for a file's
    field)."""
    if not isinstance(footprint, str) or not footprint:
        raise ConfigError(
            f"{what} = {footprint!r}: must be one of {', '.join(FOOTPRINTS)} or a polygon file",
            fields=fields,
        )
    if footprint not in FOOTPRINTS and not Path(footprint).is_file():
        raise ConfigError(
            f"{what} = {footprint!r}: neither one of {', '.join(FOOTPRINTS)} nor a file",
            fields=fields,
        )


def footprint_mask(footprint: str) -> np.ndarray:
    """The footprint (a name of FOOTPRINTS or a polygon file, :func:`parse_polygons`'s
    format) on the equal-area pixels of n_dec = :data:`N_DEC`: bool [2 N_DEC^2]."""
    check_footprint(footprint)
    if footprint in FOOTPRINTS:
        return footprint_pixels(footprint, N_DEC)
    return _polygon_mask(Path(footprint).read_text(), footprint)


@functools.lru_cache(maxsize=8)
def _polygon_mask(text: str, source: str) -> np.ndarray:
    # keyed by the file's text: an edited file is read afresh
    hit = inside(parse_polygons(text, source), *pixel_centres(N_DEC))
    if not hit.any():
        raise ConfigError(
            f"footprint file {source}: its polygons hold no pixel centre of "
            f"{pixel_area_deg2(N_DEC):.3g} deg^2"
        )
    hit.flags.writeable = False
    return hit


def footprint_mask_area_deg2(footprint: str) -> float:
    """The footprint's area on the pixels of :func:`footprint_mask` (deg^2)."""
    return float(np.count_nonzero(footprint_mask(footprint)) * pixel_area_deg2(N_DEC))


@functools.lru_cache(maxsize=16)
def _windows(footprint: str, mask_digest: str, r_edges: tuple, d_eff: tuple) -> np.ndarray:
    # mask_digest keys the cache on the footprint's pixels, not on its name or path
    pixels = footprint_mask(footprint)
    return np.stack(
        [
            pair_count_window(pixels, N_DEC, lo, hi, np.asarray(d_eff))
            for lo, hi in zip(r_edges[:-1], r_edges[1:])
        ]
    )


def footprint_digest(footprint: str) -> str:
    """SHA-256 of the footprint's pixels: what caches of its windows are keyed on (not its
    name or path, so an edited file is never served stale)."""
    return hashlib.sha256(footprint_mask(footprint).tobytes()).hexdigest()


def footprint_windows(footprint: str, cosmo, z_edges, d_eff_mpc_h) -> np.ndarray:
    """K [n_bins, n_d] of each bin [z_lo, z_hi) of ``z_edges`` through ``footprint`` at the
    effective separations ``d_eff_mpc_h`` (comoving distances of ``cosmo``); built once per
    distinct input in a process (a few seconds per bin)."""
    from jaxdipole.cosmology import comoving_distance_mpc_h

    r = np.asarray(comoving_distance_mpc_h(cosmo, np.asarray(z_edges, dtype=float)))
    return _windows(
        footprint,
        footprint_digest(footprint),
        tuple(float(x) for x in r),
        tuple(float(x) for x in np.asarray(d_eff_mpc_h)),
    ).copy()
