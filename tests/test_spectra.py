"""Nonlinear spectra and fingers of god: the fitting functions' own
numbers, halofit against CAMB's, the linear limits, and gradients against finite
differences for every spectra option."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import tolerances as tol

import jaxdipole as jd
from jaxdipole.dipole.options import ForecastOptions
from jaxdipole.dipole.pipeline import forecast_from_integrals, run_prepared
from jaxdipole.dipole.prepare import integrals, prepare
from jaxdipole.errors import ConfigError
from jaxdipole.fog import MU_NODES, mu_weights
from jaxdipole.power import linear_power
from jaxdipole.spectra import SPECTRA, bel2019_suppression, halofit_power, spectra_table

NONLINEAR = [s for s in SPECTRA if s != "linear"]


@pytest.fixture(scope="module")
def short(preset):
    """The preset at separations 10-100 Mpc/h, where the S/N is."""
    return preset.replace(separations_mpc_h=tuple(np.arange(10.0, 110.0, 10.0)))


@pytest.fixture(scope="module")
def preps(short, cosmo):
    """The short survey prepared with each spectra option (built on first use)."""
    cache = {}

    def get(spectra):
        if spectra not in cache:
            cache[spectra] = prepare(
                short, cosmo, ForecastOptions(nonlinear=jd.Nonlinear(spectra=spectra))
            )
        return cache[spectra]

    return get


def test_bel2019_velocity_suppression_is_the_published_formula():
    """P_tt / P_lin at sigma_8(z) = 0.75: 0.871 at k = 0.1 and 0.718 at k = 0.3 h/Mpc
    (the formula's values to the three digits quoted)."""
    tt, _ = bel2019_suppression(np.array([0.1, 0.3]), 0.75)
    np.testing.assert_allclose(np.asarray(tt), [0.871, 0.718], atol=5e-4)


def test_bel2019_is_not_linear_as_sigma8_vanishes():
    """A limitation the docs state with these numbers: the fit is calibrated at sigma_8(z)
    ~ 0.4-0.9 and at sigma_8(z) = 0 gives P_tt / P_lin = 1.077 (k = 0.1), 1.220 (k = 0.3)."""
    tt, _ = bel2019_suppression(np.array([0.1, 0.3]), 0.0)
    np.testing.assert_allclose(np.asarray(tt), [1.077, 1.220], atol=5e-4)


@pytest.mark.slow
def test_halofit_matches_camb_takahashi(cosmo):
    """Same linear P(k) (CAMB's, A_s tuned to sigma_8 = 0.811), same Takahashi et al. 2012
    formulae: agreement to tol.HALOFIT_VS_CAMB for 0.01 <= k <= 5 h/Mpc at z = 0-1 (measured
    5.2e-5), 3e-3 below (CAMB's nonlinear ratio is interpolated there; measured 2.8e-3)."""
    camb = pytest.importorskip("camb")
    from jaxdipole.power import camb_params, make_power_table

    def run(a_s):
        pars = camb_params(cosmo, 20.0, redshifts=(1.0, 0.5, 0.15, 0.0))
        pars.InitPower.set_params(As=a_s, ns=float(cosmo.n_s))
        pars.NonLinear = camb.model.NonLinear_pk
        pars.NonLinearModel.set_params(halofit_version="takahashi")
        return camb.get_results(pars)

    res = run(2.1e-9)
    res = run(2.1e-9 * (float(cosmo.sigma8) / res.get_sigma8_0()) ** 2)
    kw = dict(hubble_units=True, k_hunit=True, extrap_kmax=100)
    p_nl = res.get_matter_power_interpolator(nonlinear=True, **kw)
    p_lin = res.get_matter_power_interpolator(nonlinear=False, **kw)
    kk = np.logspace(-5, np.log10(24.0), 800)
    table = make_power_table(kk, p_lin.P(0.0, kk))
    k = np.logspace(-3, np.log10(5.0), 60)
    for z in (0.0, 0.15, 0.5, 1.0):
        ratio = np.asarray(halofit_power(cosmo, k, np.array([z]), table))[0] / p_nl.P(z, k)
        assert np.max(np.abs(ratio[k >= 0.01] - 1)) < tol.HALOFIT_VS_CAMB, z
        assert np.max(np.abs(ratio[k < 0.01] - 1)) < 3e-3, z


def test_halofit_is_linear_as_sigma8_vanishes(cosmo):
    """sigma_8 traced (so the range check does not apply): the departure from linear theory
    falls as sigma_8^2 (the quasi-linear term, Delta_L^2 (beta - alpha)) and is below 3e-4
    at k <= 1 h/Mpc for sigma_8 = 1e-3; P_dt = P_tt = P_lin in the 'halofit' option."""
    k = np.logspace(-2, 0, 12)
    z = jnp.array([0.15])

    @jax.jit
    def departure(s8):
        c = dataclasses.replace(cosmo, sigma8=s8)
        return spectra_table(c, k, z, "halofit")[0] / linear_power(c, k, z[:, None]) - 1.0

    d = {s: np.asarray(departure(jnp.asarray(s))) for s in (1e-3, 0.02, 0.04)}
    assert np.max(np.abs(d[1e-3])) < 3e-4
    np.testing.assert_allclose(d[0.02][0, 4:], d[0.04][0, 4:] / 4, rtol=0.1)
    np.testing.assert_allclose(d[0.02][1:], 0.0, atol=1e-14)


def test_every_option_is_linear_on_large_scales(cosmo):
    """k = 1e-4 h/Mpc: every spectrum within 1e-3 of linear theory at z = 0.15."""
    k = np.array([1e-4, 2e-4])

    @jax.jit
    def ratios():
        lin = linear_power(cosmo, k, 0.15)
        return [spectra_table(cosmo, k, jnp.array([0.15]), s)[0] / lin for s in NONLINEAR]

    for s, r in zip(NONLINEAR, ratios()):
        np.testing.assert_allclose(np.asarray(r), 1.0, atol=1e-3, err_msg=s)


@pytest.mark.slow  # 13 s of compilation (three sigma_v)
def test_fog_moments_and_the_sigma_v_limit(short, preps, cosmo):
    """The mu nodes integrate polynomials exactly and the Gaussian damping's moments
    analytically (incomplete gamma); sigma_v = 0 is linear theory to rounding and sigma_v
    -> 0 is continuous, for both models. (Its sign is not fixed: G^2 damps P_DD in Xi_1 and
    Xi_2 more than G damps the signal, docs/physics.md section 6.)"""
    from scipy.special import gamma, gammainc

    w = np.asarray(mu_weights(np.array([0.3]), 0.0, "gaussian", 2))[0]
    for n in range(0, 23, 2):
        assert w @ MU_NODES**n == pytest.approx(1.0 / (n + 1), rel=1e-13)
    for k in (0.1, 1.0, 10.0, 100.0):
        a = (5.0 * k) ** 2  # G^2 = exp(-(k mu sigma_v)^2) with sigma_v = 5 Mpc/h
        w = np.asarray(mu_weights(np.array([k]), 5.0, "gaussian", 2))[0]
        exact = gammainc(2.5, a) * gamma(2.5) / (2 * a**2.5)
        assert w @ MU_NODES**4 == pytest.approx(exact, rel=1e-9)
    prep = preps("linear")
    base = run_prepared(prep).snr_bins
    z, d = jnp.asarray(short.z_edges), jnp.asarray(short.separations_mpc_h)
    for fog in ("gaussian", "lorentzian"):
        tables = dataclasses.replace(prep.tables, fog=fog)
        for v, rtol in ((0.0, 1e-15), (1e-3, 1e-6)):
            t = dataclasses.replace(tables, fog_sigma_v_mpc_h=v)
            got = forecast_from_integrals(prep.numbers, integrals(cosmo, z, d, t)).snr_bins
            np.testing.assert_allclose(np.asarray(got), base, rtol=rtol)


@pytest.mark.slow  # 10 s of compilation
def test_bel2019_lowers_the_snr_in_every_bin(preps):
    lin = run_prepared(preps("linear")).snr_bins
    assert np.all(run_prepared(preps("bel2019")).snr_bins < lin)


def _central(fun, x, h):
    return (fun(x + h) - fun(x - h)) / (2 * h)


@pytest.mark.parametrize(
    "spectra",
    # slow: 17 s cold each; the linear forecast's gradients are in tests/dipole/test_gradients.py
    [
        pytest.param(s, marks=pytest.mark.slow)
        for s in ("bel2019", "linear", "halofit", "jennings2012")
    ],
)
def test_snr_gradients_match_finite_differences(short, preps, cosmo, spectra):
    """d(S/N)/d(every survey number) at fixed integrals and d(S/N)/d sigma_v through the
    integrals (at sigma_v = 3 Mpc/h), against central differences (relative step 1e-4)."""
    prep = preps(spectra)
    z, d = jnp.asarray(short.z_edges), jnp.asarray(short.separations_mpc_h)
    tables = dataclasses.replace(prep.tables, fog_sigma_v_mpc_h=3.0)
    nums = prep.numbers
    integ = integrals(cosmo, z, d, tables)

    def snr_nums(n):
        return forecast_from_integrals(n, integ).snr_all

    grads = jax.grad(snr_nums)(nums)
    for field in ("b", "nbar_h3_mpc3", "sigma_kappa", "f"):
        x0 = np.asarray(getattr(nums, field), dtype=float)
        for i in (0, 2):

            def one(v, field=field, i=i, x0=x0):
                n = dataclasses.replace(nums, **{field: jnp.asarray(x0).at[i].set(v)})
                return float(snr_nums(n))

            fd = _central(one, x0[i], 1e-4 * x0[i])
            assert float(getattr(grads, field)[i]) == pytest.approx(fd, rel=tol.GRAD_VS_FD), field
    area = float(nums.area_deg2)
    fd = _central(
        lambda a: float(snr_nums(dataclasses.replace(nums, area_deg2=jnp.asarray(a)))),
        area,
        1e-4 * area,
    )
    assert float(grads.area_deg2) == pytest.approx(fd, rel=tol.GRAD_VS_FD)

    @jax.jit
    def snr_sigma(s):
        integ = integrals(cosmo, z, d, dataclasses.replace(tables, fog_sigma_v_mpc_h=s))
        return forecast_from_integrals(nums, integ).snr_all

    g = float(jax.grad(snr_sigma)(3.0))
    fd = _central(lambda s: float(snr_sigma(s)), 3.0, 3e-4)
    assert g == pytest.approx(fd, rel=tol.GRAD_VS_FD)


@pytest.mark.slow
@pytest.mark.parametrize("spectra", NONLINEAR)
def test_snr_gradient_in_sigma8_through_halofit(short, preps, cosmo, spectra):
    """d(S/N)/d sigma_8 through the spectra (halofit's sigma(R) = 1 root by Newton, the
    fits' sigma_8(z)), f(z) held fixed, against central differences."""
    prep = preps(spectra)
    z, d = jnp.asarray(short.z_edges), jnp.asarray(short.separations_mpc_h)

    @jax.jit
    def snr(s8):
        c = dataclasses.replace(cosmo, sigma8=s8)
        return forecast_from_integrals(prep.numbers, integrals(c, z, d, prep.tables)).snr_all

    g = float(jax.grad(snr)(jnp.asarray(0.811)))
    fd = _central(lambda s: float(snr(jnp.asarray(s))), 0.811, 0.811e-4)
    assert g == pytest.approx(fd, rel=tol.GRAD_VS_FD)


def test_jd_exports_the_options():
    assert {"linear", "bel2019", "jennings2012"} <= set(jd.SPECTRA)


@pytest.mark.parametrize("spectra", ["bel2019", "jennings2012"])
def test_velocity_fits_are_refused_outside_their_sigma8(cosmo, spectra):
    """Bins at z = 3-5 (sigma_8(z) ~ 0.2) are refused before any work, naming the option;
    Bel et al.'s exponent there has a negative slope and gave S/N ~ 2e4."""
    survey = jd.load_preset("desi-bgs-lsst-y1", cosmo).replace(z_edges=(3.0, 3.5, 4.0, 4.5, 5.0))
    with pytest.raises(ConfigError, match=rf"'spectra' = '{spectra}'.*z = 5, where sigma_8"):
        jd.prepare(survey, cosmo, jd.ForecastOptions(nonlinear=jd.Nonlinear(spectra=spectra)))
