"""The pair sums of the catalogue estimator by an explicit pair count (a cell list, numba).

For number-count objects i (position x_i, line of sight n_i, weight w_i) and kappa objects
j (position y_j, value v_j), per separation bin b = [d - w/2, d + w/2):

    S_m(b) = sum_{i, j: |y_j - x_i| in b} w_i v_j mu_ij^m,   mu_ij = (y_j - x_i) . n_i / |y_j - x_i|,

m = 1 for the signal (v = w_K kappa_hat) and m = 2 for the normalisation (v = w_K): the
end-point line of sight at the number-count galaxy, the paper's (docs/physics.md section
12). Exact for any catalogue: the binning is that of
:func:`jaxdipole.separations.bin_membership` (the same edges, with its 1e-9 tolerance), the
check of the grid (FFT) implementation, the method for small catalogues, and the small-d
part of the default ``hybrid`` measurement (measure/estimator.py).

How: both catalogues are sorted into cubic cells of side s; a pair of cells is visited only
when the range of separations between their points, [per-axis gaps, per-axis spans], meets
a bin, so the bins' shells are counted without the volume between them; each visited
pair of points is tested against the bins exactly. Cells are split among threads in a
fixed number of chunks (CHUNKS), each summing into its own accumulator, so the sums are the
same whatever the number of threads. The k-d tree count this replaced is kept as the
tests' independent oracle (tests/oracles/kdtree_pairs.py).
"""

from __future__ import annotations

import numba
import numpy as np

CHUNKS = 64
# dense cell tables of at most this many cells (two int64 arrays): the side grows to fit
MAX_TABLE_CELLS = 1 << 24
PER_CELL = 4.0


def _bin_edges(d_mpc_h, width_mpc_h):
    """(lo, hi, order) of the bins sorted by d, with bin_membership's tolerance."""
    d = np.asarray(d_mpc_h, dtype=float)
    eps = 1e-9 * width_mpc_h
    order = np.argsort(d, kind="stable")
    return d[order] - 0.5 * width_mpc_h - eps, d[order] + 0.5 * width_mpc_h - eps, order


def _cells(x_mpc_h, y_mpc_h, r_max_mpc_h: float):
    """(origin [3], side s, shape [3]) of the cell list: s about r_max / 8 (few cells to
    visit per cell, few points per visited cell outside the shells), larger where the kappa
    objects are sparse (visiting empty cells costs more than testing pairs: s grows until
    a kappa object's cell holds about PER_CELL others, from their mean count at r_max / 8,
    sum n_c^2 / n - 1, which is the local density's, clustering and footprint included) or
    where the catalogues' box would need more than MAX_TABLE_CELLS cells."""
    lo = np.minimum(x_mpc_h.min(axis=0), y_mpc_h.min(axis=0))
    hi = np.maximum(x_mpc_h.max(axis=0), y_mpc_h.max(axis=0))
    span = np.maximum(hi - lo, 1e-6)
    side = r_max_mpc_h / 8.0
    _, counts = np.unique(
        np.floor((y_mpc_h - lo) / side).astype(np.int64), axis=0, return_counts=True
    )
    neighbours = float(np.sum(counts.astype(float) ** 2) / len(y_mpc_h) - 1.0)
    if neighbours < PER_CELL:
        side *= min((PER_CELL / max(neighbours, 1e-3)) ** (1.0 / 3.0), 8.0)
    side = max(side, float(np.prod(span) / MAX_TABLE_CELLS) ** (1.0 / 3.0))
    shape = np.maximum(np.ceil(span / side).astype(np.int64), 1) + 1
    while int(np.prod(shape)) > MAX_TABLE_CELLS:
        side *= 1.1
        shape = np.maximum(np.ceil(span / side).astype(np.int64), 1) + 1
    return lo, side, shape


def _cell_ids(p, origin, side, shape):
    idx = np.clip(np.floor((p - origin) / side).astype(np.int64), 0, shape - 1)
    return (idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2]


def _offsets(side: float, lo, hi) -> np.ndarray:
    """Cell offsets [k, 3] whose pairs of points can fall in a bin [lo_b, hi_b)."""
    k = int(np.ceil(hi.max() / side)) + 1
    r = np.arange(-k, k + 1)
    o = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    a = np.abs(o)
    near = np.sqrt(np.sum((np.maximum(a - 1, 0) * side) ** 2, axis=1))
    far = np.sqrt(np.sum(((a + 1) * side) ** 2, axis=1))
    meets = (near[:, None] < hi[None, :]) & (far[:, None] >= lo[None, :])
    return o[meets.any(axis=1)].astype(np.int64)


@numba.njit(parallel=True, cache=True)
def _kernel(
    x, los, wx, rx, cells_x, starts_x, y, vals, powers, ry, start_y, count_y, shape, offsets,
    lo, hi, n_regions, by_region, chunk_edges,
):  # fmt: skip
    n_chunks = len(chunk_edges) - 1
    n_vals, n_bins = vals.shape[0], len(lo)
    acc = np.zeros((n_chunks, n_vals, 3, n_regions, n_bins))
    lo2 = lo[0] * lo[0] * (1.0 - 1e-12) if lo[0] > 0 else -1.0
    hi2 = hi[n_bins - 1] * hi[n_bins - 1] * (1.0 + 1e-12)
    for c in numba.prange(n_chunks):
        for ci in range(chunk_edges[c], chunk_edges[c + 1]):
            cid = cells_x[ci]
            iz = cid % shape[2]
            iy = (cid // shape[2]) % shape[1]
            ix = cid // (shape[2] * shape[1])
            for o in range(offsets.shape[0]):
                jx, jy, jz = ix + offsets[o, 0], iy + offsets[o, 1], iz + offsets[o, 2]
                if jx < 0 or jy < 0 or jz < 0 or jx >= shape[0] or jy >= shape[1]:
                    continue
                if jz >= shape[2]:
                    continue
                cj = (jx * shape[1] + jy) * shape[2] + jz
                q0 = start_y[cj]
                q1 = q0 + count_y[cj]
                if q0 == q1:
                    continue
                for p in range(starts_x[ci], starts_x[ci + 1]):
                    x0, x1, x2 = x[p, 0], x[p, 1], x[p, 2]
                    n0, n1, n2 = los[p, 0], los[p, 1], los[p, 2]
                    wp, rp = wx[p], rx[p]
                    for q in range(q0, q1):
                        dx = y[q, 0] - x0
                        dy = y[q, 1] - x1
                        dz = y[q, 2] - x2
                        r2 = dx * dx + dy * dy + dz * dz
                        # squared edges with a margin only skip far pairs; the test is on dist
                        if r2 < lo2 or r2 >= hi2:
                            continue
                        dist = np.sqrt(r2)
                        if dist <= 0.0:
                            continue
                        b = -1
                        for k in range(n_bins):
                            if lo[k] <= dist and dist < hi[k]:
                                b = k
                                break
                        if b < 0:
                            continue
                        mu = (dx * n0 + dy * n1 + dz * n2) / dist
                        for v in range(n_vals):
                            t = wp * vals[v, q] * (mu if powers[v] == 1 else mu * mu)
                            acc[c, v, 0, rp, b] += t
                            if by_region:
                                rq = ry[q]
                                acc[c, v, 1, rq, b] += t
                                if rp == rq:
                                    acc[c, v, 2, rp, b] += t
    return acc


def _accumulate(x_mpc_h, los, weight, region_x, y_mpc_h, region_y, n_regions, d, width, ov):
    """[n_vals, 3, n_regions, n_d]: per (order, value) of ``ov``, the pair sums by the
    number-count end's region, by the kappa end's, and of the pairs inside one region,
    in the order of ``d`` (without regions, ``region_x is None``: the first only)."""
    by_region = region_x is not None
    if not by_region:
        n_regions = 1
        region_x = np.zeros(len(x_mpc_h), np.int64)
        region_y = np.zeros(len(y_mpc_h), np.int64)
    x = np.ascontiguousarray(x_mpc_h, dtype=float)
    y = np.ascontiguousarray(y_mpc_h, dtype=float)
    lo, hi, order = _bin_edges(d, width)
    n_vals = len(ov)
    out = np.zeros((n_vals, 3, n_regions, len(d)))
    if len(x) == 0 or len(y) == 0:
        return out
    origin, side, shape = _cells(x, y, float(hi.max()))
    cx, cy = _cell_ids(x, origin, side, shape), _cell_ids(y, origin, side, shape)
    sx, sy = np.argsort(cx, kind="stable"), np.argsort(cy, kind="stable")
    cells_x, starts = np.unique(cx[sx], return_index=True)
    starts_x = np.append(starts, len(x)).astype(np.int64)
    count_y = np.bincount(cy, minlength=int(np.prod(shape))).astype(np.int64)
    start_y = np.concatenate([[0], np.cumsum(count_y)[:-1]]).astype(np.int64)
    # chunks of about equal numbers of number-count objects, at cell boundaries
    target = np.linspace(0, len(x), CHUNKS + 1)
    chunk_edges = np.searchsorted(starts_x, target, side="left").astype(np.int64)
    chunk_edges[0], chunk_edges[-1] = 0, len(cells_x)
    vals = np.ascontiguousarray([np.asarray(v, dtype=float)[sy] for _, v in ov])
    powers = np.asarray([m for m, _ in ov], dtype=np.int64)
    if np.any((powers != 1) & (powers != 2)):
        raise ValueError(f"orders {powers.tolist()}: each must be 1 or 2")
    acc = _kernel(
        x[sx], np.ascontiguousarray(los, dtype=float)[sx], np.asarray(weight, float)[sx],
        np.asarray(region_x, np.int64)[sx], cells_x.astype(np.int64), starts_x,
        y[sy], vals, powers, np.asarray(region_y, np.int64)[sy], start_y, count_y,
        shape.astype(np.int64), _offsets(side, lo, hi), lo, hi, int(n_regions), by_region,
        chunk_edges,
    )  # fmt: skip
    out[..., order] = acc.sum(axis=0)
    return out


def pair_sums(
    x_mpc_h, los, weight, y_mpc_h, value, d_mpc_h, width_mpc_h, order: int, progress=None
):
    """S_order(b) [n_d] (module docstring) for number-count objects (x [n, 3], los [n, 3],
    weight [n]) and kappa objects (y [m, 3], value [m]). ``progress(n)`` is called with
    the number of number-count objects once they are done."""
    acc = _accumulate(
        x_mpc_h, los, weight, None, y_mpc_h, None, 1, d_mpc_h, width_mpc_h, ((order, value),)
    )
    if progress is not None:
        progress(len(x_mpc_h))
    return acc[0, 0, 0]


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
    acc = _accumulate(
        x_mpc_h, los, weight, region_x, y_mpc_h, region_y, n_regions, d_mpc_h, width_mpc_h,
        tuple(orders_values),
    )  # fmt: skip
    return [(a[0].sum(axis=0), a[0] + a[1] - a[2], a[2].copy()) for a in acc]
