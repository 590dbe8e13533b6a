"""The pair sums of the catalogue estimator on a grid, by FFT (Yamamoto-type).

The end-point line of sight makes the pair weight separable: with u = r / |r| for the lag
r = y_j - x_i from the number-count object to the kappa object,

    mu_ij = u . n_i = sum_a u_a n_{i,a},   mu_ij^2 = sum_ab u_a u_b n_{i,a} n_{i,b},

so S_1(b) = sum_a sum_{r in b} u_a C[F_a, V](r) and S_2(b) = sum_ab sum_{r in b} u_a u_b
C[E_ab, V](r), with F_a = sum_i w_i n_{i,a} and E_ab = sum_i w_i n_{i,a} n_{i,b} gridded
from the number-count objects, V = sum_j v_j from the kappa objects, and
C[F, V](r) = sum_x F(x) V(x + r) = IFFT[conj(FFT F) FFT V] (as the box estimator,
validation/estimator.py, with the line of sight per object instead of one axis). Each
object's own n enters exactly (Yamamoto et al. 2006, PASJ 58, 93; Bianchi et al. 2015,
MNRAS 453, L11, for the end-point form); only the separation is gridded: nearest grid
point on cells of ``cell_mpc_h``, so the sums equal the pair count's
(:mod:`jaxdipole.sky.pairs`) to rounding when every object sits at a cell centre
(tests/sky/test_pair_sums.py) and otherwise differ by the cell's smearing of |r|
across bin edges (small for cells well below the bin width). The grid spans the objects
plus the largest separation on every side, so no lag wraps round the periodic FFT.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.errors import ConfigError
from jaxdipole.separations import bin_membership

MAX_CELLS = 512**3  # 1 GiB per float64 grid: refuse before allocating


def _fast_length(n: int) -> int:
    """The smallest 2^a 3^b 5^c >= n (a fast FFT length)."""
    best = 1 << (int(n - 1).bit_length())
    p3 = 1
    while p3 < best:
        p35 = p3
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 5
        p3 *= 3
    return best


def grid_geometry(points, r_max_mpc_h: float, cell_mpc_h: float):
    """(origin [3], shape (nx, ny, nz)) of a grid holding every point of ``points`` (a list
    of [n, 3] arrays) with ``r_max`` + one cell of empty margin on the far side of each
    axis, so that lags up to r_max never wrap. The lowest point sits at a cell centre
    (half a cell above the origin), so points on a lattice of spacing ``cell_mpc_h`` fall
    at cell centres whatever the rounding."""
    lo = np.min([p.min(axis=0) for p in points], axis=0)
    hi = np.max([p.max(axis=0) for p in points], axis=0)
    span = hi - lo
    shape = tuple(_fast_length(int(np.ceil((s + r_max_mpc_h) / cell_mpc_h)) + 2) for s in span)
    n_cells = int(np.prod(shape, dtype=np.int64))
    if n_cells > MAX_CELLS:
        raise ConfigError(
            f"grid of {shape[0]} x {shape[1]} x {shape[2]} cells of {cell_mpc_h:g} Mpc/h for "
            f"a region {span.round(0).tolist()} Mpc/h plus {r_max_mpc_h:g} Mpc/h: above "
            f"{MAX_CELLS:.3g} cells; use a larger 'cell_mpc_h'",
            fields=("cell_mpc_h",),
        )
    return lo - 0.5 * cell_mpc_h, shape


def _cell_index(x_mpc_h, origin, shape, cell_mpc_h) -> np.ndarray:
    """The flat index of each point's nearest-grid-point cell."""
    idx = np.floor((x_mpc_h - origin) / cell_mpc_h).astype(np.int64)
    idx = np.clip(idx, 0, np.asarray(shape) - 1)
    return np.ravel_multi_index(idx.T, shape)


def _assign(flat, weights, shape):
    """Sums of ``weights`` [n] per cell (``flat`` from :func:`_cell_index`), [*shape]."""
    size = int(np.prod(shape, dtype=np.int64))
    return np.bincount(flat, weights=weights, minlength=size).reshape(shape)


def _lag_block(shape, cell_mpc_h, d, width_mpc_h):
    """The lags that can fall in a bin: (index arrays for np.ix_, bin index [m], u [3, m],
    positions [m] within the block), from the block |r_a| <= r_max of the lag grid."""
    r_max = float(d.max() + 0.5 * width_mpc_h)
    axes, lags = [], []
    for n in shape:
        lag = np.fft.fftfreq(n, d=1.0 / n) * cell_mpc_h
        keep = np.flatnonzero(np.abs(lag) <= r_max + 1e-9 * cell_mpc_h)
        axes.append(keep)
        lags.append(lag[keep])
    rx, ry, rz = np.meshgrid(*lags, indexing="ij")
    r = np.sqrt(rx**2 + ry**2 + rz**2).ravel()
    b = bin_membership(r, d, width_mpc_h)
    sel = np.flatnonzero((b < len(d)) & (r > 0))
    u = np.stack([rx.ravel()[sel], ry.ravel()[sel], rz.ravel()[sel]]) / r[sel]
    return np.ix_(*axes), b[sel], u, sel


def grid_pair_sums(
    x_mpc_h, los, weight, y_mpc_h, value, d_mpc_h, width_mpc_h, order: int, cell_mpc_h: float
):
    """S_order(b) [n_d] of :func:`jaxdipole.sky.pairs.pair_sums`, on the grid."""
    from scipy import fft

    d = np.asarray(d_mpc_h, dtype=float)
    r_max = float(d.max() + 0.5 * width_mpc_h)
    origin, shape = grid_geometry([x_mpc_h, y_mpc_h], r_max, cell_mpc_h)
    block, b, u, sel = _lag_block(shape, cell_mpc_h, d, width_mpc_h)
    flat_x = _cell_index(x_mpc_h, origin, shape, cell_mpc_h)
    flat_y = _cell_index(y_mpc_h, origin, shape, cell_mpc_h)
    v_hat = fft.rfftn(_assign(flat_y, value, shape), workers=-1)
    if order == 1:
        comps = [((a,), los[:, a]) for a in range(3)]
    elif order == 2:
        comps = [((a, c), los[:, a] * los[:, c]) for a in range(3) for c in range(a, 3)]
    else:
        raise ValueError(f"order {order}: must be 1 or 2")
    out = np.zeros(len(d))
    for axes_ab, n_prod in comps:
        field = _assign(flat_x, weight * n_prod, shape)
        corr = fft.irfftn(np.conj(fft.rfftn(field, workers=-1)) * v_hat, s=shape, workers=-1)
        lag_w = np.prod(u[list(axes_ab)], axis=0)
        if len(axes_ab) == 2 and axes_ab[0] != axes_ab[1]:
            lag_w = 2.0 * lag_w  # u_a u_c and u_c u_a
        out += np.bincount(b, weights=lag_w * corr[block].ravel()[sel], minlength=len(d))
    return out
