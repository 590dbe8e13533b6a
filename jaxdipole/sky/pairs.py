"""The pair sums of the catalogue estimator by an explicit pair count (a k-d tree).

For number-count objects i (position x_i, line of sight n_i, weight w_i) and kappa objects
j (position y_j, value v_j), per separation bin b = [d - w/2, d + w/2):

    S_m(b) = sum_{i, j: |y_j - x_i| in b} w_i v_j mu_ij^m,   mu_ij = (y_j - x_i) . n_i / |y_j - x_i|,

m = 1 for the signal (v = w_K kappa_hat) and m = 2 for the normalisation (v = w_K): the
end-point line of sight at the number-count galaxy, the paper's (docs/physics.md section
12). Pairs within the largest bin's outer edge come from scipy's cKDTree
(``sparse_distance_matrix``), in chunks of number-count objects; the binning is
:func:`jaxdipole.separations.bin_membership`, the box estimator's. Exact for any
catalogue and O(pairs): the check of the grid (FFT) implementation, and the method for
small catalogues.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.separations import bin_membership

CHUNK = 4096


def pair_sums(
    x_mpc_h, los, weight, y_mpc_h, value, d_mpc_h, width_mpc_h, order: int, progress=None
):
    """S_order(b) [n_d] (module docstring) for number-count objects (x [n, 3], los [n, 3],
    weight [n]) and kappa objects (y [m, 3], value [m])."""
    from scipy.spatial import cKDTree

    d = np.asarray(d_mpc_h, dtype=float)
    r_max = float(d.max() + 0.5 * width_mpc_h)
    tree_k = cKDTree(y_mpc_h)
    out = np.zeros(len(d))
    for start in range(0, len(x_mpc_h), CHUNK):
        sl = slice(start, start + CHUNK)
        pairs = cKDTree(x_mpc_h[sl]).sparse_distance_matrix(tree_k, r_max, output_type="ndarray")
        i, j, dist = pairs["i"], pairs["j"], pairs["v"]
        b = bin_membership(dist, d, width_mpc_h)
        keep = (b < len(d)) & (dist > 0)
        i, j, dist, b = i[keep], j[keep], dist[keep], b[keep]
        sep = y_mpc_h[j] - x_mpc_h[sl][i]
        mu = np.einsum("pa,pa->p", sep, los[sl][i]) / dist
        out += np.bincount(b, weights=weight[sl][i] * value[j] * mu**order, minlength=len(d))
        if progress is not None:
            progress(min(CHUNK, len(x_mpc_h) - start))
    return out
