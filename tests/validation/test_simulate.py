"""Simulation check: estimator, sampler, lattice theory, runner, resume."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import tolerances as tol
from scipy import stats

from jaxdipole.validation.estimator import (
    dipole_estimator,
    dipole_pair_sum,
    grid_catalogue,
    make_separation_bins,
)
from jaxdipole.validation.lattice import lattice_covariance, lattice_mean, lattice_spectra
from jaxdipole.validation.run import (
    ValidationConfig,
    _measure_chunk,
    _measure_one,
    case_key,
    load_case,
    run_case,
)
from jaxdipole.validation.simulate import (
    Box,
    FieldParams,
    cell_noise,
    galaxy_noise,
    gaussian_fields,
    make_lattice_power,
    poisson_counts,
    realisation_key,
)
from jaxdipole.validation.theory import kappa_noise_per_cell, mean_count_noise


def _params(nbar, sigma=0.4):
    return FieldParams(
        b=jnp.asarray(1.45),
        f=jnp.asarray(0.61),
        calH_h_mpc=jnp.asarray(3.4e-4),
        r_mpc_h=jnp.asarray(430.0),
        sigma_kappa=jnp.asarray(sigma),
        nbar_h3_mpc3=jnp.asarray(nbar),
    )


@pytest.fixture(scope="module")
def small(cosmo):
    box = Box(n_side=16, l_p_mpc_h=4.0)
    return box, make_lattice_power(cosmo, box, 0.15), make_separation_bins(box, [10.0, 20.0, 30.0])


@pytest.mark.parametrize(
    # slow: the explicit pair loop costs 17 s on 10^3; one normalisation, on 8^3, by default
    "normalisation",
    ["counted", pytest.param("paper", marks=pytest.mark.slow)],
)
def test_fft_estimator_equals_direct_pair_sum(cosmo, normalisation):
    n_side = 10 if normalisation == "paper" else 8  # the pair loop costs n_side^6
    box = Box(n_side=n_side, l_p_mpc_h=4.0)
    lp = make_lattice_power(cosmo, box, 0.15)
    pr = _params(1e-2)
    delta, kappa = gaussian_fields(realisation_key(1, 0), box, lp, pr)
    delta, kappa, _ = galaxy_noise(realisation_key(1, 1), box, pr, delta, kappa)
    d = [6.0, 10.0, 14.0, 18.0][: 4 if n_side == 10 else 3]  # within half the box
    bins = make_separation_bins(box, d)
    fft = np.asarray(dipole_estimator(delta, kappa, bins, normalisation))
    direct = dipole_pair_sum(delta, kappa, box, d, normalisation=normalisation)
    np.testing.assert_allclose(fft, direct, rtol=tol.FFT_VS_PAIRS)


def test_paper_normalisation_is_the_shell_count(cosmo):
    """a_N assumes 4 pi d^2 l_p / l_p^3 lags per bin with <cos^2> = 1/3: close at large d/l_p.

    A shell one cell thick holds a lattice-point count that fluctuates by a few per cent
    about its volume even at d/l_p = 25-60 (measured: 2.3% at d = 100), hence 3%.
    """
    box = Box(n_side=128, l_p_mpc_h=4.0)
    bins = make_separation_bins(box, [10.0, 100.0, 250.0])
    ratio = np.asarray(bins.norm_paper) / np.asarray(bins.norm_counted)
    assert abs(ratio[0] - 1) > 0.1  # d/l_p = 2.5: the lattice miscounts the shell
    np.testing.assert_allclose(ratio[1:], 1.0, atol=0.03)


@pytest.mark.parametrize("lam", [0.05, 1.2, 8.0])
@pytest.mark.parametrize("per_cell", [False, True])
def test_poisson_sampler(lam, per_cell):
    n = 200_000
    rate = lam * jnp.ones(n) if per_cell else lam
    x = np.asarray(poisson_counts(jax.random.PRNGKey(7), rate, (n,)))
    assert abs(x.mean() - lam) < 5 * np.sqrt(lam / n)
    vals, counts = np.unique(x, return_counts=True)
    expect = stats.poisson(lam).pmf(vals) * n
    keep = expect > 20
    chi2 = np.sum((counts[keep] - expect[keep]) ** 2 / expect[keep])
    assert stats.chi2(keep.sum() - 1).sf(chi2) > 1e-4


def test_mean_count_noise_limits():
    # sparse: one galaxy per occupied cell, so variance sigma^2 / lam (the galaxy model)
    assert abs(mean_count_noise(1e-3) * 1e-3 - 1) < 1e-3
    # dense: every cell holds ~lam galaxies, E[1/N] -> 1/lam
    assert abs(mean_count_noise(200.0) * 200.0 - 1) < 0.01
    assert kappa_noise_per_cell("cell", 0.5, 0.1) == 0.25


def test_field_variance_and_kaiser_sign(cosmo, small):
    """Cell variance of Delta and kappa over realisations equals the lattice sum of its power."""
    box, lp, bins = small
    pr = _params(1e-2)
    keys = jax.vmap(lambda i: realisation_key(3, i))(jnp.arange(200))
    d, k = jax.vmap(lambda key: gaussian_fields(key, box, lp, pr))(keys)
    s_dd, s_kk, _ = lattice_spectra(box, lp, pr, 0.0, 0.0)
    mult = np.r_[1.0, np.full(box.n_side // 2 - 1, 2.0), 1.0]
    for field, s in ((d, s_dd), (k, s_kk)):
        expect = np.sum(s * mult) / box.n_cells
        got = float(jnp.var(field))
        # 200 boxes of 4096 correlated cells: the k-space sum has ~800 independent modes per box
        assert abs(got / expect - 1) < 0.03


def _many(box, lp, bins, pr, treatment, n, seed):
    def one(key):
        kf, kn = jax.random.split(key)
        delta, kappa = gaussian_fields(kf, box, lp, pr)
        if treatment == "cell":
            do, ko, _ = cell_noise(kn, box, pr, delta, kappa)
        else:
            do, ko, _ = galaxy_noise(kn, box, pr, delta, kappa, gridding=treatment)
        return dipole_estimator(do, ko, bins)

    keys = jax.vmap(lambda i: realisation_key(seed, i))(jnp.arange(n))
    return np.asarray(jax.lax.map(one, keys))


@pytest.mark.parametrize(
    "treatment,nbar,model",
    [
        pytest.param("cell", 2e-2, "cell", marks=pytest.mark.slow),
        pytest.param("sum", 2e-2, "galaxy", marks=pytest.mark.slow),
        ("sum", 1e-3, "galaxy"),  # the sparse case, where the noise models differ most
        pytest.param("mean", 1e-3, "galaxy_mean", marks=pytest.mark.slow),
    ],
)
def test_small_boxes_against_lattice_theory(cosmo, small, treatment, nbar, model):
    """Mean and variance of 600 small boxes against the exact lattice prediction.

    Tolerances follow from n = 600: the mean's chi^2 (Hartlap-corrected sample covariance)
    must not be rejected at p < 1e-3, and each variance ratio is within 5 sigma of 1 with
    sigma = sqrt(2 / (n - 1)) = 5.8%.
    """
    box, lp, bins = small
    pr = _params(nbar)
    n = 600
    x = _many(box, lp, bins, pr, treatment, n, seed=11)
    lam = nbar * box.l_p_mpc_h**3
    s_dd, s_kk, g = lattice_spectra(box, lp, pr, kappa_noise_per_cell(model, 0.4, lam), 1.0 / lam)
    mean = lattice_mean(box, bins, g)
    cov = lattice_covariance(box, bins, s_dd, s_kk, g)
    r = x.mean(0) - mean
    chi2 = (n - 3 - 2) / (n - 1) * r @ np.linalg.solve(np.cov(x, rowvar=False) / n, r)
    assert stats.chi2(3).sf(chi2) > 1e-3
    ratio = x.var(0, ddof=1) / np.diag(cov)
    np.testing.assert_allclose(ratio, 1.0, atol=5 * np.sqrt(2 / (n - 1)))
    if model == "galaxy" and nbar == 1e-3:  # lam = 0.064: the cell model is 16x too low
        s_dd_c, s_kk_c, _ = lattice_spectra(box, lp, pr, 0.4**2, 1.0 / lam)
        cell = np.diag(lattice_covariance(box, bins, s_dd_c, s_kk_c, g))
        assert np.all(x.var(0, ddof=1) / cell > 5)


def test_grid_catalogue_rules():
    box = Box(n_side=4, l_p_mpc_h=2.0)
    pos = np.array([[0.5, 0.5, 0.5], [0.7, 0.1, 1.9], [7.9, 7.9, 7.9]])
    kap = np.array([0.2, 0.4, -0.3])
    delta, kappa = grid_catalogue(pos, kap, box, "sum")
    nbar = 3 / 64
    assert delta[0, 0, 0] == pytest.approx(2 / nbar - 1) and delta[1, 1, 1] == pytest.approx(-1)
    assert kappa[0, 0, 0] == pytest.approx(0.6 / nbar) and kappa[3, 3, 3] == pytest.approx(
        -0.3 / nbar
    )
    _, kmean = grid_catalogue(pos, kap, box, "mean")
    assert kmean[0, 0, 0] == pytest.approx(0.3 / (2 / 64)) and kmean[1, 1, 1] == 0.0
    with pytest.raises(ValueError, match="positions_mpc_h: must lie in"):
        grid_catalogue(pos + 1.0, kap, box)
    with pytest.raises(ValueError, match="kappa_hat: shape"):
        grid_catalogue(pos, kap[:2], box)
    with pytest.raises(ValueError, match="kappa gridding 'median'"):
        grid_catalogue(pos, kap, box, "median")


def test_bad_boxes_and_bins():
    with pytest.raises(ValueError, match="n_side = 15"):
        Box(n_side=15, l_p_mpc_h=4.0)
    with pytest.raises(ValueError, match="exceeds half the box"):
        make_separation_bins(Box(n_side=16, l_p_mpc_h=4.0), [10.0, 40.0])
    with pytest.raises(ValueError, match="validation 'n_realisations' = 2"):
        ValidationConfig(n_realisations=2, n_side=16, d_max_mpc_h=30.0)
    with pytest.raises(ValueError, match="validation 'counts' = 'lognormal'"):
        ValidationConfig(counts="lognormal", n_side=16, d_max_mpc_h=30.0)


def _case(small, folder, n, chunk, stop_after=None):
    box, lp, bins = small
    cfg = ValidationConfig(
        n_side=16, d_max_mpc_h=30.0, n_realisations=n, chunk=chunk, seed=5, shells="paper"
    )
    calls = []

    def progress(k):
        calls.append(k)
        if stop_after is not None and len(calls) >= stop_after:
            raise KeyboardInterrupt  # a kill between two chunk files

    return run_case(
        cfg, 0, folder, lp, _params(1e-3), make_separation_bins(box, [10.0, 20.0, 30.0]), progress
    )


def test_resume_after_kill_finds_every_realisation_once(small, tmp_path):
    # 12 and 15 realisations in chunks of 3 (and 12 in chunks of 4): one compilation, each
    # realisation its own call
    with pytest.raises(KeyboardInterrupt):
        _case(small, tmp_path / "killed", n=12, chunk=3, stop_after=2)
    (tmp_path / "killed" / ".partial_real_000006_000008.npz").write_bytes(
        b"half a file"
    )  # killed mid-write
    ran = _case(small, tmp_path / "killed", n=12, chunk=3)
    assert ran == 6  # 6 were on disk
    resumed = load_case(tmp_path / "killed", 12)
    _case(small, tmp_path / "straight", n=12, chunk=3)
    straight = load_case(tmp_path / "straight", 12)
    for name, arr in straight.items():
        np.testing.assert_array_equal(resumed[name], arr)
    _case(small, tmp_path / "other_chunks", n=12, chunk=4)
    for name, arr in load_case(tmp_path / "other_chunks", 12).items():
        np.testing.assert_array_equal(arr, straight[name])
    # asking for more realisations extends the run; asking again does nothing
    assert _case(small, tmp_path / "straight", n=15, chunk=3) == 3
    assert _case(small, tmp_path / "straight", n=15, chunk=3) == 0
    shorter = load_case(tmp_path / "straight", 12)  # the first 12 of the longer run
    for name, arr in straight.items():
        np.testing.assert_array_equal(shorter[name], arr)


def test_measure_chunk_traces_once(small):
    box, lp, bins = small
    keys = jax.vmap(lambda i: case_key(0, 0, i))(jnp.arange(3))
    _measure_chunk(keys, box, lp, _params(1e-3), bins, "unclustered")
    after_first = _measure_one._cache_size()
    # new keys, numbers and chunk length: no retrace
    _measure_chunk(keys[:2] + 1, box, lp, _params(2e-3, sigma=0.3), bins, "unclustered")
    assert _measure_one._cache_size() == after_first


def test_chi2_p_value_is_hotellings():
    from jaxdipole.validation.theory import chi2_mean

    x = np.random.default_rng(0).normal(size=(60, 5))
    chi2, k, p = chi2_mean(x, np.zeros(5))
    t2 = chi2 / ((60 - 5 - 2) / 59)
    assert p == pytest.approx(stats.f(5, 55).sf(t2 * 55 / (5 * 59)), rel=1e-10)
