"""Autodiff against central finite differences, vmap, and trace counts."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tolerances import GRAD_VS_FD

import jaxdipole as jd
from jaxdipole.dipole.pipeline import forecast_from_cosmology, forecast_from_integrals
from jaxdipole.dipole.quadrature import make_kgrid

FIELDS = ("b", "f", "sigma_kappa", "nbar_h3_mpc3", "area_deg2", "l_p_mpc_h")
NOISES = ("cell", "galaxy")


def _central_fd(fun, x, rel=1e-4):
    x = np.asarray(x, dtype=float)
    out = []
    for i in np.ndindex(x.shape):
        h = rel * abs(x[i])
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        out.append((np.asarray(fun(jnp.asarray(xp))) - np.asarray(fun(jnp.asarray(xm)))) / (2 * h))
    return np.stack(out, axis=-1).reshape(np.shape(fun(jnp.asarray(x))) + x.shape)


def _with(numbers, field, value):
    return dataclasses.replace(numbers, **{field: value})


@functools.cache
def _compiled(noise, what):
    """One jit per noise model and output for every field (the derivative with respect to
    all six fields at once): the per-field tests below share one compilation, where eager
    autodiff paid about 1.4 s per field."""

    def out(fields, numbers, kern):
        res = forecast_from_integrals(dataclasses.replace(numbers, **fields), kern, noise=noise)
        # one bin's covariance keeps the Jacobian small; per-bin fields enter bin 1 only
        return res.snr_all if what == "snr" else res.cov[1]

    deriv = jax.grad(out) if what == "snr" else jax.jacfwd(out)
    return jax.jit(out), jax.jit(deriv)


def _derivative_and_fd(preset_forecast, field, noise, what):
    _, numbers, kern = preset_forecast
    value, deriv = _compiled(noise, what)
    fields = {name: getattr(numbers, name) for name in FIELDS}
    got = np.asarray(deriv(fields, numbers, kern)[field])
    fun = lambda v: value({**fields, field: v}, numbers, kern)  # noqa: E731
    return got, _central_fd(fun, fields[field])


@pytest.mark.parametrize("noise", NOISES)
@pytest.mark.parametrize("field", FIELDS)
def test_grad_total_snr_matches_fd(preset_forecast, field, noise):
    g, fd = _derivative_and_fd(preset_forecast, field, noise, "snr")
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, fd, rtol=GRAD_VS_FD, atol=GRAD_VS_FD * np.abs(g).max())


@pytest.mark.parametrize("noise", NOISES)
@pytest.mark.parametrize("field", FIELDS)
def test_jacfwd_covariance_matches_fd(preset_forecast, field, noise):
    jac, fd = _derivative_and_fd(preset_forecast, field, noise, "cov")
    assert np.all(np.isfinite(jac))
    np.testing.assert_allclose(jac, fd, rtol=GRAD_VS_FD, atol=GRAD_VS_FD * np.abs(fd).max())


# slow: finite differences of the full forecast in cosmology (40 s cold); jacfwd vs FD in every survey number stays in the default run
@pytest.mark.slow
def test_grad_through_cosmology_matches_fd(preset, cosmo, preset_forecast):
    _, numbers, _ = preset_forecast
    kg = make_kgrid()
    # every third separation: the same k-integrals and chain rule at a third of the cost
    z, d = jnp.asarray(preset.z_edges), jnp.asarray(preset.separations_mpc_h)[::3]

    def fun(p):
        c = jd.Cosmology(Omega_c=p[0], Omega_b=cosmo.Omega_b, h=p[1], sigma8=p[2], n_s=p[3])
        return forecast_from_cosmology(c, numbers, z, d, kg).snr_all

    x = jnp.array([cosmo.Omega_c, cosmo.h, cosmo.sigma8, cosmo.n_s])
    g = np.asarray(jax.grad(fun)(x))
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(
        g, _central_fd(fun, x), rtol=GRAD_VS_FD, atol=GRAD_VS_FD * np.abs(g).max()
    )


def test_traced_once_when_numbers_change(preset_forecast):
    _, numbers, kern = preset_forecast
    traces = []

    @jax.jit
    def total(n, k):
        traces.append(1)
        return forecast_from_integrals(n, k).snr_all

    for scale in (1.0, 1.1, 0.7):
        total(
            dataclasses.replace(numbers, area_deg2=numbers.area_deg2 * scale, b=numbers.b * scale),
            kern,
        )
    assert len(traces) == 1


def test_full_forecast_traced_once_when_cosmology_changes(preset, preset_forecast):
    _, numbers, _ = preset_forecast
    kg = make_kgrid()
    z, d = jnp.asarray(preset.z_edges), jnp.asarray(preset.separations_mpc_h)
    traces = []

    @jax.jit
    def total(c, n):
        traces.append(1)
        return forecast_from_cosmology(c, n, z, d, kg).snr_all

    for s8 in (0.8, 0.81, 0.85):
        total(jd.Cosmology(sigma8=s8), numbers)
    assert len(traces) == 1


def test_vmap_over_survey_numbers(preset_forecast):
    _, numbers, kern = preset_forecast
    areas = jnp.array([1000.0, 5900.0, 14000.0])
    out = jax.vmap(lambda a: forecast_from_integrals(_with(numbers, "area_deg2", a), kern).snr_all)(
        areas
    )
    single = [
        float(forecast_from_integrals(_with(numbers, "area_deg2", a), kern).snr_all) for a in areas
    ]
    np.testing.assert_allclose(np.asarray(out), single, rtol=1e-12)
    sig = jnp.linspace(0.2, 0.6, 4)[:, None] * jnp.ones(4)
    out2 = jax.vmap(
        lambda s: forecast_from_integrals(_with(numbers, "sigma_kappa", s), kern).snr_bins
    )(sig)
    assert out2.shape == (4, 4) and np.all(np.diff(np.asarray(out2), axis=0) < 0)
