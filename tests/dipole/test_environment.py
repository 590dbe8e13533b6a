"""The environment term of kappa_hat (dipole/environment.py, sizes/estimators/environment.py).

Independent checks: Gaussian boxes with kappa = b_kappa delta (no Doppler term), whose
dipole estimator cancels pair by pair without shot noise and whose variance with shot
noise is the lattice Wick sum with the even cross-spectrum entering as -h^2; and a
catalogue whose kappa_hat is built from the bias weights, for b_kappa / b."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxdipole as jd
from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.power import linear_power
from jaxdipole.sizes.estimators.environment import bias_weights, environment_bias
from jaxdipole.validation.estimator import dipole_estimator, make_separation_bins
from jaxdipole.validation.lattice import lattice_covariance
from jaxdipole.validation.simulate import Box, make_lattice_power, realisation_key

B, F, B_KAPPA, NBAR = 1.45, 0.61, 0.037, 1.9e-2


def _fields(key, box, lp, shot_var):
    """(Delta, kappa) with Delta = (b + f mu^2) delta + shot, kappa = b_kappa delta."""
    k1, k2 = jax.random.split(key)
    delta_k = jnp.fft.rfftn(jax.random.normal(k1, box.shape)) * jnp.sqrt(
        lp.p_mpc3_h3 / box.l_p_mpc_h**3
    )
    big = jnp.fft.irfftn((B + F * lp.mu2) * delta_k, s=box.shape)
    big = big + jnp.sqrt(shot_var) * jax.random.normal(k2, box.shape)
    return big, jnp.fft.irfftn(B_KAPPA * delta_k, s=box.shape)


@pytest.fixture(scope="module")
def box_setup(cosmo):
    box = Box(n_side=32, l_p_mpc_h=4.0)
    return box, make_lattice_power(cosmo, box, 0.15), make_separation_bins(box, [8.0, 16.0, 24.0])


def test_coherent_fields_give_no_dipole(box_setup):
    """Without shot noise the environment part of kappa is a filtered copy of the density
    modes Delta is made of: the odd-weighted sum over pairs is zero in every realisation
    (to rounding, 1e-10 of the monopole-sized products it sums)."""
    box, lp, bins = box_setup
    big, kappa = _fields(realisation_key(3, 0), box, lp, 0.0)
    xi = np.asarray(dipole_estimator(big, kappa, bins))
    scale = float(jnp.mean(big * kappa))
    assert np.max(np.abs(xi)) < 1e-10 * abs(scale), (xi, scale)


def test_shot_noise_times_environment_power_is_the_variance(box_setup):
    """With shot noise the dipole estimator's variance over 1500 boxes is the lattice Wick
    sum with S_DD S_kk - h^2 = shot x b_kappa^2 P (within 5 sigma of the sampling error of a
    variance, sqrt(2/n)); the +h^2 a |P_Dk|^2 reading would give is 10x larger and refused."""
    box, lp, bins = box_setup
    shot = 1.0 / (NBAR * box.l_p_mpc_h**3)
    n = 1500
    keys = jax.vmap(lambda i: realisation_key(5, i))(jnp.arange(n))
    one = lambda k: dipole_estimator(*_fields(k, box, lp, shot), bins)  # noqa: E731
    x = np.asarray(jax.jit(lambda ks: jax.lax.map(one, ks))(keys))
    p_cell = np.asarray(lp.p_mpc3_h3) / box.l_p_mpc_h**3
    nonzero = p_cell > 0
    kaiser = B + F * np.asarray(lp.mu2)
    s_kk = B_KAPPA**2 * p_cell
    expect = np.diag(lattice_covariance(box, bins, shot * nonzero, s_kk, 0.0 * s_kk))
    h = kaiser * B_KAPPA * p_cell
    wrong = np.diag(lattice_covariance(box, bins, kaiser**2 * p_cell + shot * nonzero, s_kk, h))
    var = x.var(axis=0, ddof=1)
    np.testing.assert_allclose(var, expect, rtol=5 * np.sqrt(2 / n))
    assert np.all(wrong > 3 * expect)


# slow: 17 s cold (a full forecast and the environment terms three times); the default
# run's tests/test_cli.py checks the forecast's report of it
@pytest.mark.slow
def test_forecast_reports_the_environment_term(cosmo):
    """The default preset carries its estimator's b_kappa / b: the forecast reports b_kappa
    = b x that, the extra power's ratio to the white noise at k = 0.1 (b_kappa^2 P_m(0.1) /
    N_kappa, recomputed here), the spurious dipole (linear in the slope: doubling it doubles
    the b G_b part) and an S/N with the environment power that can only be lower."""
    from jaxdipole.dipole.covariance import kappa_noise_power

    preset = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    fc = jd.forecast(preset, cosmo)
    env = fc.environment["terms"]
    b = np.asarray(fc.numbers.b)
    np.testing.assert_allclose(env.b_kappa, b * np.asarray(preset.b_kappa_over_b), rtol=1e-12)
    p01 = np.asarray(linear_power(cosmo, jnp.asarray([0.1]), jnp.asarray(preset.z_mid)[:, None]))[
        :, 0
    ]
    n_k = np.asarray(kappa_noise_power(fc.numbers, "galaxy"))
    np.testing.assert_allclose(
        env.power_ratio, np.asarray(env.b_kappa) ** 2 * p01 / n_k, rtol=1e-10
    )
    assert np.all(fc.environment["snr"] <= fc.snr_bins + 1e-12)
    from jaxdipole.dipole.environment import environment_terms
    from jaxdipole.dipole.prepare import kernels

    prep = fc.prepared
    kern = kernels(prep.cosmo, prep.z_edges, prep.integ.d_mpc_h, prep.tables)

    def xi_env(slope):
        return np.asarray(
            environment_terms(
                kern,
                prep.integ,
                prep.numbers,
                cosmo,
                preset.z_mid,
                preset.b_kappa_over_b,
                slope,
                "galaxy",
            ).xi_env
        )

    flat = xi_env((0.0,) * 4)
    np.testing.assert_allclose(
        xi_env(preset.db_kappa_over_b_dz), np.asarray(env.xi_env), rtol=1e-12
    )
    np.testing.assert_allclose(
        xi_env(tuple(2 * x for x in preset.db_kappa_over_b_dz)) - flat,
        2 * (np.asarray(env.xi_env) - flat),
        rtol=1e-10,
        atol=1e-20,
    )


def test_size_residual_is_the_size_at_fixed_luminosity_and_colour():
    """u_R removes a straight line in (M, colour) within each z slice: for ln R = a(z) +
    b M + c colour + e, u_R = e less its own fit (zero mean, uncorrelated with M)."""
    from jaxdipole.sizes.estimators.environment import size_residual

    rng = np.random.default_rng(2)
    n = 5000
    z = rng.uniform(0.1, 0.3, n)
    m_abs, colour = rng.uniform(-23, -19, n), rng.uniform(0.2, 1.1, n)
    e = 0.3 * rng.standard_normal(n)
    ln_r = 2 * z - 0.25 * m_abs + 0.4 * colour + e
    ones = np.ones(n)
    cat = Catalogue(z=z, mag_g=ones, mag_r=ones, mag_z=ones, r_half_arcsec=np.exp(ln_r))
    u = size_residual(cat, m_abs, colour)
    assert abs(u.mean()) < 1e-12 and abs(np.corrcoef(u, m_abs)[0, 1]) < 1e-10
    assert np.corrcoef(u, e)[0, 1] > 0.99


# slow: the galaxy model's K-corrections and colours, cold (15 s)
@pytest.mark.slow
def test_environment_bias_of_a_built_in_estimator():
    """A kappa_hat that is exactly c (w / <w> - 1) + independent noise has b_kappa / b =
    c Var(w / <w>) per bin (to its sampling error), and a c growing linearly in z gives its
    slope; the bias weights follow Norberg's law (0.85 + 0.15 L/L*, so >= 0.85)."""
    z_edges = [0.1, 0.2, 0.3, 0.4, 0.5]
    rng = np.random.default_rng(7)
    n = 20_000
    z = rng.uniform(0.1, 0.5, n)
    m_r = rng.uniform(15.0, 19.5, n)
    g_r = rng.uniform(0.3, 1.8, n)
    cat = Catalogue(z=z, mag_g=m_r + g_r, mag_r=m_r, mag_z=m_r - 0.4, r_half_arcsec=np.full(n, 1.0))
    w = bias_weights(cat)
    assert np.all(w >= 0.85)
    c = 0.5 + 2.0 * (cat.z - 0.3)
    # the definition: b(x) over its mean in z slices of 0.02 (SLICES_PER_BIN = 5 per bin)
    edges = np.round(np.arange(0.1, 0.5001, 0.02), 10)
    s_idx = np.clip(np.digitize(cat.z, edges) - 1, 0, len(edges) - 2)
    w_mean = np.array([w[s_idx == j].mean() for j in range(len(edges) - 1)])
    rel = w / w_mean[s_idx] - 1
    t = c * rel + 0.3 * rng.standard_normal(len(cat))
    value, error, slope, slope_error = environment_bias(t, w, cat.z, z_edges)
    expect = np.array(
        [
            np.mean((c * rel**2)[(cat.z >= lo) & (cat.z < hi)])
            for lo, hi in zip(z_edges[:-1], z_edges[1:])
        ]
    )
    assert np.all(np.abs(value - expect) < 5 * error + 0.1 * np.abs(expect)), (value, expect)
    assert np.all(slope[:3] > 0) and np.all(np.isfinite(slope_error) & (slope_error > 0))
    with pytest.raises(ConfigError, match="red_over_blue"):
        bias_weights(cat, red_over_blue=0.0)
    with pytest.raises(ConfigError, match="size_slope"):
        bias_weights(cat, size_slope=float("nan"))
    # the size term multiplies by exp(beta u_R): a larger beta tilts toward large galaxies
    cat2 = Catalogue(
        z=z,
        mag_g=m_r + g_r,
        mag_r=m_r,
        mag_z=m_r - 0.4,
        r_half_arcsec=np.exp(rng.normal(0, 0.3, n)),
    )
    ratio = bias_weights(cat2, size_slope=0.2) / bias_weights(cat2)
    assert np.corrcoef(np.log(ratio), np.log(cat2.r_half_arcsec))[0, 1] > 0.99


SLAB_D = np.array([24.0, 40.0, 56.0, 96.0])
SLAB_F, SLAB_E1, SLAB_PLANES = 0.61, 1.0 / 400, 64


def _slab_setup(cosmo):
    """A 512 Mpc/h slab of a 1024 Mpc/h box whose kappa is e1 (chi - chi_c) delta: the
    box, its lattice power, the separation bins, the slab's weights and kappa coefficient."""
    box = Box(n_side=128, l_p_mpc_h=8.0)
    lp = make_lattice_power(cosmo, box, 0.15)
    w = (np.arange(box.n_side) < SLAB_PLANES).astype(float)
    chi = np.arange(box.n_side) * box.l_p_mpc_h
    c_e = SLAB_E1 * (chi - 0.5 * (SLAB_PLANES - 1) * box.l_p_mpc_h) * w
    return box, lp, make_separation_bins(box, SLAB_D, 16.0), w, c_e


def _slab_exact(box, lp, bins, w, c_e, b):
    """The estimator's exact expectation on the slab: sum over the lattice lags of
    cos(beta) xi_{Delta delta}(r) times the slab's pair sums of the kappa coefficient, over
    the sum of cos^2(beta) O(r_z), from the lattice correlation alone."""
    from jaxdipole.validation.estimator import lattice_lags

    p_cell = np.asarray(lp.p_mpc3_h3) / box.l_p_mpc_h**3
    xi = np.fft.irfftn(
        (b + SLAB_F * np.asarray(lp.mu2)) * p_cell, s=box.shape, axes=(0, 1, 2)
    ).ravel()
    lags = range(-box.n_side // 2, box.n_side // 2)
    o = np.array([np.dot(w, np.roll(w, -m)) for m in lags])
    a = np.array([np.dot(w, np.roll(c_e, -m)) for m in lags])
    rz = np.rint(np.broadcast_to(lattice_lags(box)[2], box.shape).ravel() / box.l_p_mpc_h)
    idx, cb, st = (np.asarray(x) for x in (bins.lag_index, bins.lag_cos_beta, bins.bin_start))
    r = rz[idx].astype(int) + box.n_side // 2
    num, den = cb * a[r] * xi[idx], cb**2 * o[r]
    return np.array(
        [num[st[i] : st[i + 1]].sum() / den[st[i] : st[i + 1]].sum() for i in range(len(SLAB_D))]
    )


def _slab_prediction(cosmo, b):
    """spurious_dipole's (d/2) e1 [b X0 + f (X0/3 - (4/15) X2)] with the continuum X0, X2."""
    from jaxdipole.dipole.environment import spurious_dipole
    from jaxdipole.dipole.quadrature import jl_table, make_kgrid

    kg = make_kgrid()
    k, wk = np.asarray(kg.k_h_mpc), np.asarray(kg.w)
    weights = wk * k**2 * np.asarray(linear_power(cosmo, jnp.asarray(k), 0.15)) / (2 * np.pi**2)
    x0 = weights @ np.asarray(jl_table(0, k, SLAB_D, 16.0)).T
    x2 = weights @ np.asarray(jl_table(2, k, SLAB_D, 16.0)).T
    one = lambda v: np.array([v])  # noqa: E731
    return np.asarray(
        spurious_dipole(SLAB_D, one(b), one(SLAB_F), one(SLAB_E1), one(SLAB_E1), x0[None], x2[None])
    )[0]


@pytest.mark.parametrize("b", [1.45, pytest.param(0.0, marks=pytest.mark.slow)])
def test_spurious_dipole_against_the_exact_lattice_expectation(cosmo, b):
    """An even cross-correlation whose kappa end grows linearly along the line of sight,
    kappa = e1 (chi - chi_c) delta in a 512 Mpc/h slab of a 1024 Mpc/h box (uniform
    weights): the estimator's exact expectation (:func:`_slab_exact`, no X0, X2 or mu
    algebra) against spurious_dipole's. Within 5% at d = 24-56 Mpc/h and 10% at 96 (the
    lattice's discreteness and its missing k < 2 pi / 1024, which matter more as d grows;
    the depth window's d/L tilt); b = 0 isolates the f term and its quadrupole (3% at
    d <= 56, 8% at 96; 1-3% with b = 1.45)."""
    box, lp, bins, w, c_e = _slab_setup(cosmo)
    exact = _slab_exact(box, lp, bins, w, c_e, b)
    pred = _slab_prediction(cosmo, b)
    assert np.all(np.abs(exact / pred - 1) < [0.05, 0.05, 0.05, 0.1]), exact / pred


# slow: 100 simulated slabs of 128^3 cells (75 s)
@pytest.mark.slow
def test_spurious_dipole_measured_on_simulated_slabs(cosmo):
    """The light-cone slabs of validation/slab.py with kappa = e1 (chi - chi_c) delta (the
    profile's c_env) and Delta = (b + f mu^2) delta, noise-free: the mean estimator over 100
    Gaussian realisations equals the exact lattice expectation within 4 sigma of its
    sampling error, and the forecast's spurious_dipole within that plus the lattice
    check's 5% (10% at 96 Mpc/h)."""
    from jaxdipole.validation.slab import SlabProfile, run_slabs

    b = 1.45
    box, lp, bins, w, c_e = _slab_setup(cosmo)
    zero = jnp.zeros(box.n_side)
    profile = SlabProfile(
        c_b=jnp.asarray(b * w),
        c_f=jnp.asarray(SLAB_F * w),
        c_k=zero,
        weight=jnp.asarray(w),
        shot_var=zero,
        kappa_var=zero,
        c_env=jnp.asarray(c_e),
    )
    x = run_slabs(5, 100, box, lp, [profile], bins, chunk=20)[:, 0]
    mean, err = x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(len(x))
    exact = _slab_exact(box, lp, bins, w, c_e, b)
    assert np.all(np.abs(mean - exact) < 4 * err), (mean, exact, err)
    pred = _slab_prediction(cosmo, b)
    allow = 4 * err + np.array([0.05, 0.05, 0.05, 0.1]) * np.abs(pred)
    assert np.all(np.abs(mean - pred) < allow), (mean / pred, err / pred)
