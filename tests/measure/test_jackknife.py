"""Jackknife errors from the data (sky/regions.py, measure/estimator.py): equal-area
regions, the delete-one xi against the catalogues measured again without the region, and
the jackknife variance against the variance over independent noise realisations."""

import numpy as np
import pytest
from test_catalogue_estimator import _patch

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.errors import ConfigError
from jaxdipole.measure.estimator import MeasureConfig, cross_pair_weight, measure_dipole
from jaxdipole.sky.catalogues import SkyCatalogue
from jaxdipole.sky.geometry import distance_table, positions_mpc_h, sky_coordinates
from jaxdipole.sky.pairs import pair_sums, pair_sums_by_region
from jaxdipole.sky.regions import (
    equal_area_regions,
    hartlap_factor,
    jackknife_covariance,
    region_index,
)


def test_regions_hold_equal_randoms_and_do_not_cut_a_footprint_across_ra_zero():
    """A footprint across RA = 0: every region holds n / N randoms to one, and no region
    spans the empty RA interval (each region's RA extent is under the footprint's)."""
    rng = np.random.default_rng(1)
    n = 40_000
    ra = np.mod(rng.uniform(-20.0, 25.0, n), 360.0)
    dec = np.degrees(np.arcsin(rng.uniform(np.sin(np.radians(-10)), np.sin(np.radians(15)), n)))
    regions = equal_area_regions(ra, dec, 50)
    lab = region_index(regions, ra, dec)
    counts = np.bincount(lab, minlength=50)
    assert regions.n_regions == 50 and counts.min() >= n // 50 - 1 and counts.max() <= n // 50 + 1
    shifted = np.mod(ra + 20.0, 360.0)  # the footprint's own RA, 0..45
    for k in range(50):
        extent = np.ptp(shifted[lab == k])
        # 7 stripes of 7-8 segments, each ~800 randoms: widths scatter by 1/sqrt(800)
        assert extent < 45.0 / 7 * 1.15
    # a point outside the randoms still has a region
    assert region_index(regions, [180.0], [-80.0])[0] in range(50)


def _on_lattice(cat: SkyCatalogue, cell_mpc_h: float) -> SkyCatalogue:
    """``cat`` moved to the nearest points of a cubic lattice of spacing ``cell_mpc_h``: the
    grid puts such points at its cell centres whatever its origin (sky/grid.grid_geometry),
    so its sums are the exact pair sums of the moved points."""
    table = distance_table(PLANCK18_PAPER, 0.25)
    x, _ = positions_mpc_h(cat, table)
    r, ra, dec = sky_coordinates(np.round(x / cell_mpc_h) * cell_mpc_h)
    z = np.interp(r, table[1], table[0])
    moved = SkyCatalogue(ra, dec, z, cat.weight, cat.kappa_hat, name=cat.name)
    return moved.take((z >= 0.1) & (z < 0.2))  # the few moved out of the bin


def test_delete_one_xi_is_the_measurement_without_the_region():
    """With the plain delete-one rule, xi with region k left out equals measuring the three
    catalogues with region k's objects removed, alpha and all, to rounding: for pairs (one
    labelled pass) directly; for the grid (the per-cell correlations of sky/grid_regions.py
    and each region's own grid) on points of the grid's lattice, where grid and pair sums
    agree exactly, against the pairs' xi, with either rule."""
    rng = np.random.default_rng(3)
    kappa = _patch(rng, 1200, kappa=rng.normal(scale=0.3, size=1200))
    cats = [_on_lattice(c, 4.0) for c in (_patch(rng, 1200), _patch(rng, 5000), kappa)]
    kw = dict(z_edges=(0.1, 0.2), d_mpc_h=(20.0, 40.0), width_mpc_h=20.0)
    res = {
        (m, rule): measure_dipole(
            *cats, PLANCK18_PAPER, MeasureConfig(**kw, method=m, jackknife=6, jackknife_cross=rule)
        )[0]
        for m in ("pairs", "grid")
        for rule in ("delete-one", "mohammad-percival")
    }
    plain = MeasureConfig(**kw, method="pairs")
    regions = equal_area_regions(cats[1].ra_deg, cats[1].dec_deg, 6)
    jk = res["pairs", "delete-one"]["xi_jackknife"]
    assert jk.shape == (6, 2)
    # the jackknife leaves the measurement itself as it was
    np.testing.assert_array_equal(
        res["pairs", "delete-one"]["xi"], measure_dipole(*cats, PLANCK18_PAPER, plain)[0]["xi"]
    )
    for k in range(6):
        cut = [c.take(region_index(regions, c.ra_deg, c.dec_deg) != k) for c in cats]
        direct = measure_dipole(*cut, PLANCK18_PAPER, plain)[0]["xi"]
        np.testing.assert_allclose(jk[k], direct, rtol=1e-9, atol=1e-15)
    for rule in ("delete-one", "mohammad-percival"):
        np.testing.assert_allclose(
            res["grid", rule]["xi_jackknife"],
            res["pairs", rule]["xi_jackknife"],
            rtol=1e-8,
            atol=1e-14,
        )
    assert np.max(np.abs(res["pairs", "mohammad-percival"]["xi_jackknife"] - jk)) > 1e-5


def test_region_parts_of_the_pair_sums_are_the_sums_over_those_pairs():
    """The labelled pass's T_k (pairs with an end in k) and C_k (both ends in k) against
    pair sums over the subsets (sky/pairs.pair_sums): T_k = S - S(not k, not k), C_k =
    S(k, k); the Mohammad-Percival weight at n = 1 and its large-n limit 1/sqrt(2)."""
    rng = np.random.default_rng(8)
    table = distance_table(PLANCK18_PAPER, 0.25)
    num, kap = _patch(rng, 800), _patch(rng, 900, kappa=rng.normal(size=900))
    (x, n), (y, _) = positions_mpc_h(num, table), positions_mpc_h(kap, table)
    w, v = rng.uniform(0.5, 1.5, len(x)), kap.kappa_hat
    regions = equal_area_regions(
        np.r_[num.ra_deg, kap.ra_deg], np.r_[num.dec_deg, kap.dec_deg], 5, 2
    )
    lx, ly = (region_index(regions, c.ra_deg, c.dec_deg) for c in (num, kap))
    d = (15.0, 35.0)
    for order in (1, 2):
        ((s, t, c),) = pair_sums_by_region(x, n, w, lx, y, ly, 5, d, 20.0, ((order, v),))
        np.testing.assert_allclose(s, pair_sums(x, n, w, y, v, d, 20.0, order), rtol=1e-12)
        for k in range(5):
            a, b = lx == k, ly == k
            out = pair_sums(x[~a], n[~a], w[~a], y[~b], v[~b], d, 20.0, order)
            inside = pair_sums(x[a], n[a], w[a], y[b], v[b], d, 20.0, order)
            np.testing.assert_allclose(t[k], s - out, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(c[k], inside, rtol=1e-10, atol=1e-12)
    assert cross_pair_weight("mohammad-percival", 1) == pytest.approx(0.5)
    assert cross_pair_weight("mohammad-percival", 10**6) == pytest.approx(2**-0.5, rel=1e-5)
    assert cross_pair_weight("delete-one", 100) == 1.0


@pytest.mark.slow
def test_jackknife_variance_of_pure_noise_matches_the_exact_noise_covariance():
    """kappa_hat pure noise on unclustered galaxies: the noise covariance is exact
    (sky/noise.py). Over 16 noise realisations with 100 regions the jackknife variance of xi
    with the Mohammad-Percival weight is that covariance within 3 standard errors of the
    realisations' mean (measured 1.08 and 1.13 at d = 20, 40 with 6 realisations, standard
    error 0.1 and 0.07); the plain delete-one jackknife, which counts the noise of pairs
    with one end in the region twice, is 1.4 times it or more (measured 1.8 and 2.1)."""
    rng = np.random.default_rng(5)
    ra, dec = (150.0, 190.0), (0.0, 20.0)
    numbers, randoms = _patch(rng, 6000, ra=ra, dec=dec), _patch(rng, 24000, ra=ra, dec=dec)
    kpos = _patch(rng, 6000, ra=ra, dec=dec, kappa=np.zeros(6000))
    kw = dict(z_edges=(0.1, 0.2), d_mpc_h=(20.0, 40.0), width_mpc_h=20.0, method="pairs")
    ratios = {"mohammad-percival": [], "delete-one": []}
    for _ in range(16):
        kap = SkyCatalogue(
            kpos.ra_deg, kpos.dec_deg, kpos.z, kpos.weight, rng.normal(scale=0.3, size=6000)
        )
        for rule, out in ratios.items():
            config = MeasureConfig(**kw, jackknife=100, noise_errors=True, jackknife_cross=rule)
            res = measure_dipole(numbers, randoms, kap, PLANCK18_PAPER, config)[0]
            var = np.diag(jackknife_covariance(res["xi_jackknife"]))
            out.append(var / np.diag(res["noise_cov"]))
    mp = np.asarray(ratios["mohammad-percival"])
    sem = mp.std(axis=0, ddof=1) / np.sqrt(len(mp))
    assert np.all(np.abs(mp.mean(axis=0) - 1) < 3 * sem), (mp.mean(axis=0), sem)
    assert np.all(np.mean(ratios["delete-one"], axis=0) > 1.4)


def test_jackknife_refusals_name_the_field():
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="'jackknife' = 1: one region"):
        MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=(20.0,), width_mpc_h=20.0, jackknife=1)
    with pytest.raises(ConfigError, match="'jackknife' = 50 regions: 400 randoms"):
        equal_area_regions(rng.uniform(0, 10, 400), rng.uniform(0, 10, 400), 50)
    with pytest.raises(ConfigError, match="'jackknife' = 20 regions for the covariance of 30"):
        hartlap_factor(20, 30)
    assert hartlap_factor(100, 30) == pytest.approx(68 / 99)
