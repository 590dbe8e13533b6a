"""The parts of the gridded pair sums a jackknife takes out, per region, at a cost that does
not grow with the number of regions.

With the grid's notation (:mod:`jaxdipole.sky.grid`), S(b) = sum_c sum_x F_c(x) H_cb(x)
where K_cb(r) is the lag weight of component c (u_a or u_a u_b, doubled off the diagonal)
on the lags of bin b and

    H_cb(x) = sum_r K_cb(r) V(x + r) = IFFT[conj(FFT K_cb) FFT V](x),
    J_cb(y) = sum_r K_cb(r) F_c(y - r) = IFFT[FFT K_cb FFT F_c](y).

So the pairs whose number-count end is in region k sum to A_k(b) = sum_c sum_{i in k}
w_i n_{i,c} H_cb(cell_i), those whose kappa end is in k to B_k(b) = sum_{j in k} v_j
J_cb(cell_j): three FFTs per component and bin, whatever the number of regions. The pairs
with both ends in k, C_k, are the grid sums of region k's objects alone, on a grid of
their own (the region plus the largest separation), and T_k = A_k + B_k - C_k. On points of
the grid's lattice every part is the pair count's exactly (tests/measure/test_jackknife.py);
otherwise C_k's grid puts a few objects in other cells than the full grid does, a
difference of the cell's smearing, as between any two grids.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.sky.grid import (
    _assign,
    _cell_index,
    _lag_block,
    grid_geometry,
    grid_pair_sums,
)


def _components(los, order: int):
    if order == 1:
        return [((a,), los[:, a]) for a in range(3)]
    return [((a, c), los[:, a] * los[:, c]) for a in range(3) for c in range(a, 3)]


def grid_pair_sums_by_region(
    x_mpc_h,
    los,
    weight,
    region_x,
    y_mpc_h,
    region_y,
    n_regions: int,
    d_mpc_h,
    width_mpc_h,
    orders_values,
    cell_mpc_h: float,
):
    """(S [n_d], T [n_regions, n_d], C [n_regions, n_d]) per (order, kappa value) in
    ``orders_values``, as :func:`jaxdipole.sky.pairs.pair_sums_by_region` returns them, on
    the grid (module docstring)."""
    from scipy import fft

    d = np.asarray(d_mpc_h, dtype=float)
    nd = len(d)
    r_max = float(d.max() + 0.5 * width_mpc_h)
    origin, shape = grid_geometry([x_mpc_h, y_mpc_h], r_max, cell_mpc_h)
    block, b, u, sel = _lag_block(shape, cell_mpc_h, d, width_mpc_h)
    block_shape = tuple(len(ix.ravel()) for ix in block)
    flat_x = _cell_index(x_mpc_h, origin, shape, cell_mpc_h)
    flat_y = _cell_index(y_mpc_h, origin, shape, cell_mpc_h)
    out = []
    for order, value in orders_values:
        v_hat = fft.rfftn(_assign(flat_y, value, shape), workers=-1)
        s = np.zeros(nd)
        a_k, b_k = np.zeros((n_regions, nd)), np.zeros((n_regions, nd))
        for axes_ab, n_prod in _components(los, order):
            wx = weight * n_prod
            f_hat = fft.rfftn(_assign(flat_x, wx, shape), workers=-1)
            lag_w = np.prod(u[list(axes_ab)], axis=0)
            if len(axes_ab) == 2 and axes_ab[0] != axes_ab[1]:
                lag_w = 2.0 * lag_w
            for j in range(nd):
                kernel = np.zeros(int(np.prod(block_shape)))
                in_bin = b == j
                kernel[sel[in_bin]] = lag_w[in_bin]
                grid = np.zeros(shape)
                grid[block] = kernel.reshape(block_shape)
                k_hat = fft.rfftn(grid, workers=-1)
                h = fft.irfftn(np.conj(k_hat) * v_hat, s=shape, workers=-1).ravel()[flat_x]
                jv = fft.irfftn(k_hat * f_hat, s=shape, workers=-1).ravel()[flat_y]
                s[j] += float(np.sum(wx * h))
                a_k[:, j] += np.bincount(region_x, weights=wx * h, minlength=n_regions)
                b_k[:, j] += np.bincount(region_y, weights=value * jv, minlength=n_regions)
        c_k = np.zeros((n_regions, nd))
        for k in range(n_regions):
            in_x, in_y = region_x == k, region_y == k
            if in_x.any() and in_y.any():
                c_k[k] = grid_pair_sums(
                    x_mpc_h[in_x],
                    los[in_x],
                    weight[in_x],
                    y_mpc_h[in_y],
                    value[in_y],
                    d,
                    width_mpc_h,
                    order,
                    cell_mpc_h,
                )
        out.append((s, a_k + b_k - c_k, c_k))
    return out
