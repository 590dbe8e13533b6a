"""The dipole estimator on a grid, paper Eq. (dipole), by FFT cross-correlation.

    xi_hat(d) = a_N sum_ij Delta_i kappa_j cos(beta_ij) delta^K(d_ij, d),
    a_N = 3 l_p^5 / (4 pi V d^2),

with beta_ij the angle between the separation d_ij (from the Delta cell i to the kappa
cell j) and the line of sight (the last grid axis). The pair sum is, for every lattice lag
r, C(r) = sum_x Delta(x) kappa(x + r) = IFFT[conj(FFT Delta) FFT kappa](r), then a
weighted sum of C over the lags in each separation bin [d - w/2, d + w/2) (minimum image
in the periodic box; bins must lie inside n_side l_p / 2).

Two normalisations:
- 'paper'  : a_N, which assumes 4 pi d^2 w / l_p^3 lags per shell with <cos^2 beta> = 1/3
  and w = l_p;
- 'counted': 1 / (n_cells sum_{r in bin} cos^2 beta), exact for a field whose dipole is
  constant across the bin. The two differ by the lattice's miscount of shell lags, a
  grid effect largest at small d/l_p (see docs/validation.md).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from jaxdipole._pytree import pytree_dataclass, static_field
from jaxdipole.errors import ConfigError
from jaxdipole.separations import bin_membership
from jaxdipole.validation.simulate import Box

NORMALISATIONS = ("counted", "paper")


@pytree_dataclass
class SeparationBins:
    """The lattice lags in each separation bin, and their cos(beta)
    (:func:`make_separation_bins`).

    Parameters
    ----------
    lag_index : jax.Array
        [m] flat indices (into the [n, n, n] lag grid) of the lags in any bin, ordered by
        bin.
    lag_cos_beta : jax.Array
        [m] their cos(beta) to the line of sight.
    bin_start : jax.Array
        [n_d + 1]: bin i holds lag_index[bin_start[i]:bin_start[i + 1]].
    d_mpc_h : jax.Array
        [n_d] the bins' centres in Mpc/h.
    norm_counted, norm_paper : jax.Array
        [n_d] the factor multiplying sum_{r in bin} cos(beta) C(r) in each normalisation
        (module docstring).
    width_mpc_h : float
        The bins' width in Mpc/h (static).
    """

    lag_index: jax.Array
    lag_cos_beta: jax.Array
    bin_start: jax.Array
    d_mpc_h: jax.Array
    norm_counted: jax.Array
    norm_paper: jax.Array
    width_mpc_h: float = static_field()


def lattice_lags(box: Box):
    """Minimum-image lag vectors (rx, ry, rz) in Mpc/h on the full grid, NumPy arrays."""
    n = np.fft.fftfreq(box.n_side, d=1.0 / box.n_side) * box.l_p_mpc_h  # 0, 1, .., -1 cells
    return n[:, None, None], n[None, :, None], n[None, None, :]


def make_separation_bins(
    box: Box, d_mpc_h: ArrayLike, width_mpc_h: float | None = None
) -> SeparationBins:
    """Tabulate the separation bins [d - w/2, d + w/2) of a periodic box's lattice lags.

    Parameters
    ----------
    box : Box
    d_mpc_h : array_like
        The bins' centres in Mpc/h, [n_d]; each bin must lie inside n_side l_p / 2.
    width_mpc_h : float or None
        The bins' width w in Mpc/h (None: l_p, the paper's Kronecker delta).

    Returns
    -------
    SeparationBins
    """
    width = float(box.l_p_mpc_h if width_mpc_h is None else width_mpc_h)
    d = np.asarray(d_mpc_h, dtype=float)
    if d.ndim != 1 or d.size == 0 or not np.all(np.diff(d) > 0) or d[0] - width / 2 <= 0:
        raise ConfigError(f"separations d = {d.tolist()}: must be increasing, with d - width/2 > 0")
    if d[-1] + width / 2 > box.size_mpc_h / 2:
        raise ConfigError(
            f"separation {d[-1]} Mpc/h: bin edge {d[-1] + width / 2} exceeds half the box ({box.size_mpc_h / 2} Mpc/h)"
        )
    rx, ry, rz = lattice_lags(box)
    r = np.sqrt(rx**2 + ry**2 + rz**2)
    idx = bin_membership(r, d, width).ravel()
    cos_b = np.where(r > 0, rz / np.where(r > 0, r, 1.0), 0.0).ravel()
    keep = np.flatnonzero(idx < len(d))
    order = keep[np.argsort(idx[keep], kind="stable")]
    counts = np.bincount(idx[keep], minlength=len(d))
    cos2_sum = np.bincount(idx[keep], weights=cos_b[keep] ** 2, minlength=len(d))
    if np.any(cos2_sum == 0):
        raise ConfigError(
            f"separations d = {d.tolist()}: a bin holds no lattice lag at l_p = {box.l_p_mpc_h}"
        )
    return SeparationBins(
        lag_index=jnp.asarray(order),
        lag_cos_beta=jnp.asarray(cos_b[order]),
        bin_start=jnp.asarray(np.concatenate([[0], np.cumsum(counts)])),
        d_mpc_h=jnp.asarray(d),
        norm_counted=jnp.asarray(1.0 / (box.n_cells * cos2_sum)),
        norm_paper=jnp.asarray(3 * box.l_p_mpc_h**5 / (4 * np.pi * box.volume_mpc3_h3 * d**2)),
        width_mpc_h=width,
    )


def _norm(bins: SeparationBins, normalisation: str):
    if normalisation not in NORMALISATIONS:
        raise ConfigError(
            f"normalisation {normalisation!r}: must be one of {', '.join(NORMALISATIONS)}"
        )
    return bins.norm_counted if normalisation == "counted" else bins.norm_paper


def bin_pair_sums(c_lags, bins: SeparationBins, normalisation: str = "counted"):
    """xi_hat(d) from the lag sums C(r) = sum_x Delta(x) kappa(x + r) on the full grid.

    A gather and a cumulative sum over the lags sorted by bin: a scatter-add
    (segment_sum) over the whole grid is ~10x slower on CPU.
    """
    return _sum_per_bin(bins.lag_cos_beta * c_lags.ravel()[bins.lag_index], bins) * _norm(
        bins, normalisation
    )


def _sum_per_bin(values, bins: SeparationBins):
    """Sum of ``values`` (one per in-bin lag, ordered as bins.lag_index) over each bin."""
    csum = jnp.concatenate([jnp.zeros(1), jnp.cumsum(values)])
    return csum[bins.bin_start[1:]] - csum[bins.bin_start[:-1]]


def lag_sums(delta, kappa):
    """C(r) = sum_x Delta(x) kappa(x + r) for every periodic lag r, by FFT."""
    return jnp.fft.irfftn(jnp.conj(jnp.fft.rfftn(delta)) * jnp.fft.rfftn(kappa), s=delta.shape)


def dipole_estimator(
    delta: ArrayLike, kappa: ArrayLike, bins: SeparationBins, normalisation: str = "counted"
) -> jax.Array:
    """The paper's dipole estimator xi_hat(d) [n_d] for gridded Delta and kappa [n, n, n].

    Jittable and vmappable over leading realisation axes with ``jax.vmap``.

    Parameters
    ----------
    delta : array_like
        The number-count contrast per cell, [n, n, n].
    kappa : array_like
        The convergence per cell, [n, n, n].
    bins : SeparationBins
        From :func:`make_separation_bins` for the same box.
    normalisation : {"counted", "paper"}
        The lattice's own count of shell lags, or the paper's a_N (module docstring).

    Returns
    -------
    jax.Array
        xi_hat(d), [n_d] (dimensionless).
    """
    return bin_pair_sums(lag_sums(delta, kappa), bins, normalisation)


def dipole_pair_sum(delta, kappa, box: Box, d_mpc_h, width_mpc_h=None, normalisation="counted"):
    """The same estimator by an explicit loop over cell pairs (NumPy; small boxes only).

    Independent of the FFT path: it forms every (i, j) pair, its minimum-image separation
    and cos(beta), and sums Delta_i kappa_j cos(beta) per bin.
    """
    width = float(box.l_p_mpc_h if width_mpc_h is None else width_mpc_h)
    n, l_p = box.n_side, box.l_p_mpc_h
    idx = np.indices(box.shape).reshape(3, -1).T  # [n_cells, 3]
    dv, kv = np.asarray(delta).ravel(), np.asarray(kappa).ravel()
    d = np.asarray(d_mpc_h, dtype=float)
    out = np.zeros(len(d))
    cos2 = np.zeros(len(d))
    for i in range(idx.shape[0]):
        sep = (idx - idx[i] + n // 2) % n - n // 2  # minimum image, cells
        sep_mpc = sep * l_p
        r = np.sqrt((sep_mpc**2).sum(axis=1))
        cosb = np.where(r > 0, sep_mpc[:, 2] / np.where(r > 0, r, 1.0), 0.0)
        b = bin_membership(r, d, width)
        keep = b < len(d)
        np.add.at(out, b[keep], dv[i] * kv[keep] * cosb[keep])
        np.add.at(cos2, b[keep], cosb[keep] ** 2)
    if normalisation == "counted":
        return out / cos2
    if normalisation == "paper":
        return out * 3 * l_p**5 / (4 * np.pi * box.volume_mpc3_h3 * d**2)
    raise ConfigError(
        f"normalisation {normalisation!r}: must be one of {', '.join(NORMALISATIONS)}"
    )


def grid_catalogue(
    positions_mpc_h: ArrayLike, kappa_hat: ArrayLike, box: Box, gridding: str = "sum"
):
    """Grid a catalogue onto the box: (Delta, kappa) [n, n, n] by nearest-grid-point.

    positions_mpc_h [n_gal, 3] in [0, n_side l_p) (last axis along the line of sight),
    kappa_hat [n_gal] the per-galaxy convergence estimates. Delta = N / Nbar - 1 with
    Nbar the mean count per cell; kappa by the same rules as simulate.galaxy_noise.

    Parameters
    ----------
    positions_mpc_h : array_like
        [n_gal, 3] in [0, n_side l_p) Mpc/h, the last axis along the line of sight.
    kappa_hat : array_like
        [n_gal] the per-galaxy convergence estimates.
    box : Box
    gridding : {"sum", "mean"}
        kappa per cell as sum kappa_hat / Nbar (empty cells 0) or the cell mean divided by
        the occupied fraction (empty cells 0).

    Returns
    -------
    delta, kappa : numpy.ndarray
        [n, n, n] each.
    """
    pos = np.asarray(positions_mpc_h, dtype=float)
    kap = np.asarray(kappa_hat, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ConfigError(f"positions_mpc_h: shape {pos.shape}, must be [n_gal, 3]")
    if kap.shape != (pos.shape[0],):
        raise ConfigError(
            f"kappa_hat: shape {kap.shape}, must be [{pos.shape[0]}] to match the positions"
        )
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(kap))):
        raise ConfigError("positions_mpc_h / kappa_hat: contain NaN or inf")
    if np.any(pos < 0) or np.any(pos >= box.size_mpc_h):
        raise ConfigError(f"positions_mpc_h: must lie in [0, {box.size_mpc_h}) Mpc/h")
    cell = np.floor(pos / box.l_p_mpc_h).astype(int)
    flat = np.ravel_multi_index(cell.T, box.shape)
    counts = np.bincount(flat, minlength=box.n_cells).astype(float)
    ksum = np.bincount(flat, weights=kap, minlength=box.n_cells)
    nbar = counts.mean()
    delta = counts / nbar - 1.0
    if gridding == "sum":
        kappa = ksum / nbar
    elif gridding == "mean":
        occ = counts > 0
        kappa = np.where(occ, ksum / np.where(occ, counts, 1.0), 0.0) / occ.mean()
    else:
        raise ConfigError(f"kappa gridding {gridding!r}: must be one of sum, mean")
    return delta.reshape(box.shape), kappa.reshape(box.shape)


def multipole_estimator(delta, bins: SeparationBins, ell: int = 0):
    """Clustering multipole xi_hat_l(d) of a gridded Delta [n, n, n], l in {0, 2, 4}.

    (2l + 1) times the mean over cell pairs in each separation bin of
    Delta_i Delta_j L_l(cos beta_ij), by the same FFT lag sums as the dipole.
    """
    if ell not in (0, 2, 4):
        raise ConfigError(f"multipole {ell}: must be 0, 2 or 4")
    mu = bins.lag_cos_beta
    leg = {0: jnp.ones_like(mu), 2: 0.5 * (3 * mu**2 - 1), 4: (35 * mu**4 - 30 * mu**2 + 3) / 8}[
        ell
    ]
    c = lag_sums(delta, delta).ravel()[bins.lag_index]
    count = (bins.bin_start[1:] - bins.bin_start[:-1]).astype(float)
    return (2 * ell + 1) * _sum_per_bin(leg * c, bins) / (delta.size * count)
