"""The catalogue estimator's pair sums by a k-d tree (scipy's cKDTree): the tests'
independent oracle for jaxdipole/sky/pairs.py's cell list (this was the package's own pair
count until the cell list replaced it; kept as it was).

For number-count objects i (position x_i, line of sight n_i, weight w_i) and kappa objects
j (position y_j, value v_j), per separation bin b = [d - w/2, d + w/2):

    S_m(b) = sum_{i, j: |y_j - x_i| in b} w_i v_j mu_ij^m,   mu_ij = (y_j - x_i) . n_i / |y_j - x_i|.

Pairs within the largest bin's outer edge come from ``sparse_distance_matrix``, in chunks of
number-count objects; the binning is :func:`jaxdipole.separations.bin_membership`.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.separations import bin_membership

CHUNK = 4096


def _pair_terms(x_mpc_h, los, y_mpc_h, d, width_mpc_h, chunk_progress=None):
    """(rows i [p] in x, rows j [p] in y, separation bin [p], mu [p]) of every pair within the
    bins, chunk by chunk of number-count objects (a generator)."""
    from scipy.spatial import cKDTree

    r_max = float(d.max() + 0.5 * width_mpc_h)
    tree_k = cKDTree(y_mpc_h)
    for start in range(0, len(x_mpc_h), CHUNK):
        sl = slice(start, start + CHUNK)
        pairs = cKDTree(x_mpc_h[sl]).sparse_distance_matrix(tree_k, r_max, output_type="ndarray")
        i, j, dist = pairs["i"], pairs["j"], pairs["v"]
        b = bin_membership(dist, d, width_mpc_h)
        keep = (b < len(d)) & (dist > 0)
        i, j, dist, b = i[keep], j[keep], dist[keep], b[keep]
        sep = y_mpc_h[j] - x_mpc_h[sl][i]
        mu = np.einsum("pa,pa->p", sep, los[sl][i]) / dist
        yield i + start, j, b, mu
        if chunk_progress is not None:
            chunk_progress(min(CHUNK, len(x_mpc_h) - start))


def pair_sums(
    x_mpc_h, los, weight, y_mpc_h, value, d_mpc_h, width_mpc_h, order: int, progress=None
):
    """S_order(b) [n_d] (module docstring) for number-count objects (x [n, 3], los [n, 3],
    weight [n]) and kappa objects (y [m, 3], value [m])."""
    d = np.asarray(d_mpc_h, dtype=float)
    out = np.zeros(len(d))
    for i, j, b, mu in _pair_terms(x_mpc_h, los, y_mpc_h, d, width_mpc_h, progress):
        out += np.bincount(b, weights=weight[i] * value[j] * mu**order, minlength=len(d))
    return out


def pair_sums_by_region(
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
):
    """The parts of S_m(b) a jackknife takes out, from one pass over the pairs: per
    (order, kappa value) in ``orders_values``, (S [n_d], T [n_regions, n_d], C [n_regions,
    n_d]) with T_k the pairs with at least one end in region k and C_k those with both
    ends in k. ``region_x`` [n] and ``region_y`` [m] are each object's region
    (sky/regions.py)."""
    d = np.asarray(d_mpc_h, dtype=float)
    nd = len(d)
    size = n_regions * nd
    acc = [np.zeros((4, size)) for _ in orders_values]
    for i, j, b, mu in _pair_terms(x_mpc_h, los, y_mpc_h, d, width_mpc_h):
        rx, ry = region_x[i], region_y[j]
        same = rx == ry
        for (order, value), a in zip(orders_values, acc):
            c = weight[i] * value[j] * mu**order
            a[0, :nd] += np.bincount(b, weights=c, minlength=nd)
            a[1] += np.bincount(rx * nd + b, weights=c, minlength=size)
            a[2] += np.bincount(ry * nd + b, weights=c, minlength=size)
            a[3] += np.bincount(rx[same] * nd + b[same], weights=c[same], minlength=size)
    return [
        (
            a[0, :nd].copy(),
            (a[1] + a[2] - a[3]).reshape(n_regions, nd),
            a[3].reshape(n_regions, nd),
        )
        for a in acc
    ]
