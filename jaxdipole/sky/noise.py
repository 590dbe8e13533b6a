"""The kappa-noise covariance of a measurement, exactly, from its catalogues.

The estimator of :mod:`jaxdipole.measure.estimator` is linear in kappa_hat:
xi_hat(d_b) = sum_j v_j kappa_j F_b(y_j) / N_b, with F_b(y) = sum_i w_i mu_i(y) over the
number-count objects and the randoms (weights w_i for D, -alpha w_i for R) whose lag
r = y - x_i falls in shell b, and N_b = alpha S_2(R, K). Noise of variance sigma_j^2 on
each kappa_j, independent between objects, therefore has the covariance

    C_bb' = sum_j v_j^2 sigma_j^2 F_b(y_j) F_b'(y_j) / (N_b N_b'),

the kappa-noise part of the error bars (Xi_2 + Xi_3 of the forecast, for this catalogue's
positions), with no simulation. F_b is a convolution, computed by FFT on the grid of
:mod:`jaxdipole.sky.grid`: F_b = sum_a IFFT[FFT(E_a) FFT(K_ab)], E_a = sum_i w_i n_{i,a}
gridded (nearest grid point) and K_ab(r) = u_a 1[|r| in shell b] on the lags, read at each
kappa object's cell. Exact to rounding for objects at cell centres; otherwise the cell's
smearing of |r| across shell edges, as for the pair sums.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.sky.grid import _assign, _cell_index, _lag_block, grid_geometry


def _shell_fields(x_mpc_h, los, weight, y_mpc_h, d, width_mpc_h, cell_mpc_h):
    """F_b(y_j) [n_d, n_kappa] (module docstring)."""
    from scipy import fft

    r_max = float(d.max() + 0.5 * width_mpc_h)
    origin, shape = grid_geometry([x_mpc_h, y_mpc_h], r_max, cell_mpc_h)
    flat_x = _cell_index(x_mpc_h, origin, shape, cell_mpc_h)
    flat_y = _cell_index(y_mpc_h, origin, shape, cell_mpc_h)
    e_hat = [fft.rfftn(_assign(flat_x, weight * los[:, a], shape), workers=-1) for a in range(3)]
    # the lags that fall in a shell: the block |r_a| <= r_max of the lag grid, as the pair
    # sums take them
    block, b, u, sel = _lag_block(shape, cell_mpc_h, d, width_mpc_h)
    block_shape = tuple(len(ix.ravel()) for ix in block)
    out = np.empty((len(d), len(y_mpc_h)))
    for k in range(len(d)):
        in_k = b == k
        acc = 0.0
        for a in range(3):
            sub = np.zeros(block_shape)
            sub.ravel()[sel[in_k]] = u[a][in_k]
            kernel = np.zeros(shape)
            kernel[block] = sub
            acc = acc + e_hat[a] * fft.rfftn(kernel, workers=-1)
        out[k] = fft.irfftn(acc, s=shape, workers=-1).ravel()[flat_y]
    return out


def noise_covariance(
    x_dr_mpc_h, los_dr, w_dr, y_mpc_h, v_sigma2, norm, d_mpc_h, width_mpc_h, cell_mpc_h
):
    """C [n_d, n_d] of the module docstring: number-count objects and randoms in one list
    (positions [n, 3], lines of sight [n, 3], weights w for D and -alpha w for R), kappa
    objects y [m, 3] with v_j^2 sigma_j^2 [m], the estimator's normalisation N [n_d]."""
    d = np.asarray(d_mpc_h, dtype=float)
    f = _shell_fields(x_dr_mpc_h, los_dr, w_dr, y_mpc_h, d, width_mpc_h, cell_mpc_h)
    n = np.asarray(norm, dtype=float)
    return (f * np.asarray(v_sigma2)) @ f.T / np.outer(n, n)
