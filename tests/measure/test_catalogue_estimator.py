"""The catalogue estimator (jaxdipole/measure): randoms of two densities, and the noise
errors as the estimator's linear map."""

import dataclasses

import numpy as np
import pytest

from jaxdipole.cosmology import PLANCK18_PAPER
from jaxdipole.errors import ConfigError
from jaxdipole.measure.estimator import MeasureConfig, measure_dipole
from jaxdipole.sky.randoms import uniform_box


def _patch(rng, n, z_lo=0.1, z_hi=0.2, ra=(150.0, 160.0), dec=(0.0, 10.0), kappa=None):
    """Points uniform in volume in an RA-Dec rectangle between two redshifts
    (sky/randoms.uniform_box)."""
    return uniform_box(rng, n, z_lo, z_hi, ra, dec, PLANCK18_PAPER, kappa, name="patch")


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
    with pytest.raises(ConfigError, match="'noise_errors' = 'yes': must be true or false"):
        MeasureConfig(z_edges=(0.1, 0.2), d_mpc_h=(20.0,), width_mpc_h=20.0, noise_errors="yes")


def test_hybrid_is_the_pair_count_below_its_scale_and_the_grid_above():
    """The default method: the bins wholly below exact_below_mpc_h are the exact pair
    count's, bin for bin, the others the grid's, for xi and for the jackknife's samples
    (regions' parts summed by each method on its own bins); and the default is hybrid."""
    rng = np.random.default_rng(12)
    numbers, randoms = _patch(rng, 1500), _patch(rng, 5000)
    kappa = _patch(rng, 1500, kappa=rng.normal(scale=0.3, size=1500))
    kw = dict(z_edges=(0.1, 0.2), d_mpc_h=(10.0, 20.0, 30.0, 40.0), width_mpc_h=4.0)
    assert MeasureConfig(**kw).method == "hybrid"
    res = {
        m: measure_dipole(
            numbers, randoms, kappa, PLANCK18_PAPER, MeasureConfig(**kw, method=m, jackknife=4)
        )[0]
        for m in ("hybrid", "pairs", "grid")
    }
    exact = MeasureConfig(**kw).exact_bins
    assert exact.tolist() == [True, True, False, False]
    for key in ("xi", "signal_sum", "norm_sum", "xi_jackknife"):
        np.testing.assert_allclose(res["hybrid"][key][..., exact], res["pairs"][key][..., exact])
        np.testing.assert_allclose(res["hybrid"][key][..., ~exact], res["grid"][key][..., ~exact])
    # the grid is not the pair count at these bins as narrow as its cell: the split matters
    assert np.max(np.abs(res["grid"]["xi"][:2] / res["pairs"]["xi"][:2] - 1)) > 0.01
    only = MeasureConfig(**kw, exact_below_mpc_h=32.0).exact_bins
    assert only.tolist() == [True, True, True, False]
