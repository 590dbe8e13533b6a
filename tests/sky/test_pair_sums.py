"""The sky's pair sums (jaxdipole/sky): the grid against the exact pair count, both
against the box estimator, and the distance table."""

import numpy as np
import pytest
from tolerances import CATALOGUE_VS_BOX, DISTANCE_TABLE_MPC_H, GRID_VS_PAIRS

from jaxdipole.cosmology import PLANCK18_PAPER, comoving_distance_mpc_h
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.geometry import distance_table, positions_mpc_h
from jaxdipole.sky.grid import grid_pair_sums
from jaxdipole.sky.pairs import pair_sums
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
