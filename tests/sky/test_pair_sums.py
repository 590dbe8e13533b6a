"""The sky's pair sums (jaxdipole/sky): the grid against the exact pair count, both
against the box estimator, and the distance table."""

import numpy as np
import pytest
from oracles import kdtree_pairs
from tolerances import CATALOGUE_VS_BOX, DISTANCE_TABLE_MPC_H, GRID_VS_PAIRS, PAIRS_VS_ORACLE

from jaxdipole.cosmology import PLANCK18_PAPER, comoving_distance_mpc_h
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.geometry import distance_table, positions_mpc_h
from jaxdipole.sky.grid import grid_pair_sums
from jaxdipole.sky.pairs import pair_sums, pair_sums_by_region
from jaxdipole.validation.estimator import lag_sums, make_separation_bins
from jaxdipole.validation.simulate import Box


def _lattice(rng, n, cell, shape, offset):
    """n distinct lattice points (cell centres) of a grid of ``shape`` cells at ``offset``."""
    flat = rng.choice(int(np.prod(shape)), size=n, replace=False)
    return offset + cell * np.column_stack(np.unravel_index(flat, shape)).astype(float)


@pytest.mark.parametrize("order", [1, 2])
def test_grid_equals_pair_count_at_cell_centres(order):
    """Objects on the cells' lattice: the grid's lags are the pairs' separations exactly,
    and each object's own line of sight enters both, so the sums agree to rounding."""
    rng = np.random.default_rng(1)
    cell, offset = 5.0, np.array([300.0, -200.0, 400.0])
    x = _lattice(rng, 600, cell, (24, 20, 16), offset)
    y = _lattice(rng, 500, cell, (24, 20, 16), offset + cell * np.array([3, -2, 1]))
    los = x / np.linalg.norm(x, axis=1, keepdims=True)
    w = rng.uniform(-1, 2, len(x))  # signed, as D - alpha R
    v = rng.normal(size=len(y))
    d, width = np.arange(10.0, 61.0, 10.0), 10.0
    grid = grid_pair_sums(x, los, w, y, v, d, width, order, cell)
    pairs = pair_sums(x, los, w, y, v, d, width, order)
    assert np.max(np.abs(grid - pairs)) <= GRID_VS_PAIRS * np.max(np.abs(pairs))
    assert np.all(np.abs(pairs) > 0)


@pytest.mark.parametrize("lattice", [False, True])
def test_cell_list_pairs_equal_the_kdtree_oracle(lattice):
    """The cell list (sky/pairs.py) against the k-d tree count it replaced
    (tests/oracles/kdtree_pairs.py), both orders and the jackknife's labelled parts, on
    bins of unequal gaps (cell pairs between the shells are skipped) and, on a lattice of
    spacing 1, with many separations exactly on the bins' edges (5, 7, 9, ...) (bin_membership's
    tolerance decides them; the cell list must decide them alike)."""
    rng = np.random.default_rng(7)
    if lattice:
        x = _lattice(rng, 2500, 1.0, (80, 80, 80), np.array([400.0, -40.0, 10.0]))
        y = _lattice(rng, 2000, 1.0, (80, 80, 80), np.array([400.0, -40.0, 10.0]))
    else:
        x = rng.uniform(0, 90, (2500, 3)) + [400.0, -40.0, 10.0]
        y = rng.uniform(0, 90, (2000, 3)) + [400.0, -40.0, 10.0]
    los = x / np.linalg.norm(x, axis=1, keepdims=True)
    w, v = rng.uniform(-1, 2, len(x)), rng.normal(size=len(y))
    d, width = np.array([6.0, 10.0, 20.0, 34.0, 36.0]), 2.0
    for order in (1, 2):
        got = pair_sums(x, los, w, y, v, d, width, order)
        want = kdtree_pairs.pair_sums(x, los, w, y, v, d, width, order)
        assert np.all(want != 0)
        assert np.max(np.abs(got - want)) <= PAIRS_VS_ORACLE * np.max(np.abs(want))
    rx, ry = rng.integers(0, 7, len(x)), rng.integers(0, 7, len(y))
    ov = ((1, v), (2, np.ones(len(y))))
    got = pair_sums_by_region(x, los, w, rx, y, ry, 7, d, width, ov)
    want = kdtree_pairs.pair_sums_by_region(x, los, w, rx, y, ry, 7, d, width, ov)
    for parts_got, parts_want in zip(got, want):
        for a, b in zip(parts_got, parts_want):
            assert np.max(np.abs(a - b)) <= PAIRS_VS_ORACLE * np.max(np.abs(b))


def test_pair_sums_are_the_same_on_any_number_of_threads():
    """The cell list splits its cells into a fixed number of chunks, each summed alone:
    one thread gives the same sums bit for bit as all of them."""
    import numba

    rng = np.random.default_rng(8)
    x = rng.uniform(0, 80, (3000, 3)) + [300.0, 0, 0]
    los = x / np.linalg.norm(x, axis=1, keepdims=True)
    args = (x, los, rng.normal(size=3000), x, rng.normal(size=3000), [10.0, 20.0], 4.0, 1)
    many = pair_sums(*args)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = pair_sums(*args)
    finally:
        numba.set_num_threads(threads)
    np.testing.assert_array_equal(one, many)


def test_grid_off_lattice_within_cell_smearing():
    """Objects anywhere: the grid moves each |r| by up to sqrt(3) cells, so sums of bins
    20 Mpc/h wide on 1 Mpc/h cells differ by a few per cent of the pairs at the edges;
    a wrong line of sight or a lag sign flips whole sums."""
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 120, (800, 3)) + [500.0, 0, 0]
    y = rng.uniform(0, 120, (800, 3)) + [500.0, 0, 0]
    los = x / np.linalg.norm(x, axis=1, keepdims=True)
    d, width = np.array([20.0, 40.0, 60.0]), 20.0
    for order, v in ((2, np.ones(len(y))), (1, y[:, 0] - 560.0)):
        grid = grid_pair_sums(x, los, np.ones(len(x)), y, v, d, width, order, 1.0)
        pairs = pair_sums(x, los, np.ones(len(x)), y, v, d, width, order)
        assert np.allclose(grid, pairs, rtol=0.03), (order, grid / pairs - 1)


def test_catalogue_sums_equal_the_box_estimator():
    """A box of fields zero-padded to twice its side (so the periodic lags do not wrap),
    seen from 1e9 Mpc/h along its last axis: the catalogue estimator's pair sum
    sum Delta_i kappa_j mu_ij equals the box estimator's sum_r cos(beta) C(r) per bin."""
    rng = np.random.default_rng(3)
    n, pad, cell = 10, 20, 4.0
    delta = np.zeros((pad, pad, pad))
    kappa = np.zeros((pad, pad, pad))
    delta[:n, :n, :n] = rng.normal(size=(n, n, n))
    kappa[:n, :n, :n] = rng.normal(size=(n, n, n))
    box = Box(n_side=pad, l_p_mpc_h=cell)
    d = np.arange(8.0, 33.0, 4.0)
    bins = make_separation_bins(box, d, 4.0)
    c = np.asarray(lag_sums(delta, kappa)).ravel()[np.asarray(bins.lag_index)]
    mu = np.asarray(bins.lag_cos_beta)
    start = np.asarray(bins.bin_start)
    box_sums = np.array([np.sum(mu[a:b] * c[a:b]) for a, b in zip(start[:-1], start[1:])])
    pts = cell * np.column_stack(np.unravel_index(np.arange(n**3), (n, n, n))).astype(float)
    pts += [0.0, 0.0, 1e9]
    los = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    w, v = delta[:n, :n, :n].ravel(), kappa[:n, :n, :n].ravel()
    for sums in (
        grid_pair_sums(pts, los, w, pts, v, d, 4.0, 1, cell),
        pair_sums(pts, los, w, pts, v, d, 4.0, 1),
    ):
        assert np.max(np.abs(sums - box_sums)) <= CATALOGUE_VS_BOX * np.max(np.abs(box_sums))


def test_distance_table():
    z = np.array([0.01, 0.1234, 0.3, 0.49, 0.77])
    table = distance_table(PLANCK18_PAPER, 0.5)
    direct = np.asarray(comoving_distance_mpc_h(PLANCK18_PAPER, z))
    cat = SkyCatalogue(ra_deg=np.full(5, 10.0), dec_deg=np.zeros(5), z=z, weight=np.ones(5))
    x, n = positions_mpc_h(cat, table)
    assert np.max(np.abs(np.linalg.norm(x, axis=1) - direct)) < DISTANCE_TABLE_MPC_H
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, rtol=0, atol=1e-14)
