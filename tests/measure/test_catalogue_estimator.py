"""The catalogue estimator (jaxdipole/measure): grid against pair count, against the box
estimator, the distance table, randoms of two densities."""

import dataclasses

import numpy as np
import pytest
from tolerances import CATALOGUE_VS_BOX, DISTANCE_TABLE_MPC_H, GRID_VS_PAIRS

from jaxdipole.cosmology import PLANCK18_PAPER, comoving_distance_mpc_h
from jaxdipole.errors import ConfigError
from jaxdipole.measure.catalogues import SkyCatalogue
from jaxdipole.measure.estimator import MeasureConfig, measure_dipole
from jaxdipole.measure.geometry import distance_table, positions_mpc_h
from jaxdipole.measure.grid import grid_pair_sums
from jaxdipole.measure.pairs import pair_sums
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


def _patch(rng, n, z_lo=0.1, z_hi=0.2, ra=(150.0, 160.0), dec=(0.0, 10.0), kappa=None):
    """Points uniform in volume in an RA-Dec rectangle between two redshifts (by
    rejection in sin Dec and r^3, with z from the linear r(z) near z ~ 0.15)."""
    table = distance_table(PLANCK18_PAPER, z_hi)
    r_lo, r_hi = np.interp([z_lo, z_hi], *table)
    r = np.cbrt(rng.uniform(r_lo**3, r_hi**3, n))
    z = np.interp(r, table[1], table[0])
    sd = rng.uniform(*np.sin(np.radians(dec)), n)
    return SkyCatalogue(
        ra_deg=rng.uniform(*ra, n),
        dec_deg=np.degrees(np.arcsin(sd)),
        z=z,
        weight=np.ones(n),
        kappa_hat=kappa,
        name="patch",
    )


def test_randoms_of_two_densities_agree_within_their_noise():
    """Unclustered galaxies, kappa = pure noise: xi is zero up to noise, and swapping the
    randoms for ones three times denser moves it by less than four times the spread that
    independent random catalogues of the first density give."""
    rng = np.random.default_rng(4)
    numbers = _patch(rng, 1500)
    kappa = _patch(rng, 1500, kappa=rng.normal(size=1500))
    config = MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=(20.0, 40.0), width_mpc_h=20.0)
    xi = lambda r: measure_dipole(numbers, r, kappa, PLANCK18_PAPER, config)[0]["xi"]  # noqa: E731
    sparse = np.array([xi(_patch(rng, 6000)) for _ in range(5)])
    dense = xi(_patch(rng, 18000))
    spread = sparse.std(axis=0, ddof=1)
    assert np.all(np.abs(dense - sparse.mean(axis=0)) < 4 * spread)
    assert np.all(spread > 0)


def test_noise_errors_are_the_estimator_s_linear_map():
    """xi_hat is linear in kappa_hat: one-hot kappa catalogues give the map L [n_d, n_kappa]
    column by column, and the reported noise covariance is var(kappa_hat) L L^T to rounding."""
    rng = np.random.default_rng(9)
    numbers, randoms = _patch(rng, 1500), _patch(rng, 6000)
    kappa = _patch(rng, 30, kappa=rng.normal(scale=0.3, size=30))
    config = MeasureConfig(
        z_edges=(0.1, 0.2), d_mpc_h=(20.0, 40.0), width_mpc_h=20.0, noise_errors=True
    )
    res = measure_dipole(numbers, randoms, kappa, PLANCK18_PAPER, config)[0]
    columns = []
    for j in range(len(kappa.z)):
        one = dataclasses.replace(kappa, kappa_hat=np.eye(len(kappa.z))[j])
        columns.append(measure_dipole(numbers, randoms, one, PLANCK18_PAPER, config)[0]["xi"])
    lin = np.array(columns).T
    var = np.var(kappa.kappa_hat)
    np.testing.assert_allclose(res["noise_cov"], var * lin @ lin.T, rtol=1e-9)
    assert float(res["kappa_hat_variance"]) == pytest.approx(var)
    np.testing.assert_allclose(res["xi"], lin @ kappa.kappa_hat, rtol=1e-9)
    with pytest.raises(ConfigError, match="noise_errors = 'yes'"):
        MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=(20.0,), width_mpc_h=20.0, noise_errors="yes")
