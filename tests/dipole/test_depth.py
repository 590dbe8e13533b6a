"""Finite depth (dipole/depth.py): the window's moments against quadrature, the limits, the
pair counts and mean estimator of a slab on the lattice, and the simulation check."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import quad

import jaxdipole as jd
from jaxdipole.dipole.depth import (
    covariance_factor,
    effective_separation,
    octupole_leakage,
    pair_window,
)
from jaxdipole.dipole.pipeline import forecast_from_integrals
from jaxdipole.dipole.wide_angle import with_depth
from jaxdipole.validation.estimator import _sum_per_bin, lattice_lags, make_separation_bins
from jaxdipole.validation.lattice import lattice_spectra
from jaxdipole.validation.run import case_params
from jaxdipole.validation.simulate import Box, make_lattice_power
from jaxdipole.validation.slab import constant_profile, slab_norm

X = [0.05, 0.3, 0.9, 1.0, 1.7, 4.0]  # both sides of x = 1, where (1 - x mu)_+ starts to clip


@pytest.mark.parametrize("x", X)
def test_window_moments_against_quad(x):
    win = lambda m: max(0.0, 1.0 - x * m)  # noqa: E731
    mu2 = quad(lambda m: m**2 * win(m), 0, 1, points=[min(1.0, 1 / x)])[0]
    oct_ = quad(lambda m: m * 0.5 * (5 * m**3 - 3 * m) * win(m), 0, 1, points=[min(1.0, 1 / x)])[0]
    np.testing.assert_allclose(float(pair_window(x)), 3 * mu2, rtol=1e-12)
    np.testing.assert_allclose(float(octupole_leakage(x)), oct_ / mu2, rtol=1e-10)


def test_effective_separation_makes_the_shell_window_exact():
    # sum over a contiguous shell of s^2 mu^2 (1 - s mu / L), against wbar at <s^3>/<s^2>
    d, w, depth = np.array([10.0, 40.0]), 10.0, 250.0
    x = np.asarray(effective_separation(d, w, True)) / depth
    for i, di in enumerate(d):
        num = quad(lambda s: s**2 * float(pair_window(s / depth)), di - w / 2, di + w / 2)[0]
        den = quad(lambda s: s**2, di - w / 2, di + w / 2)[0]
        np.testing.assert_allclose(float(pair_window(x[i])), num / den, rtol=1e-12)
    np.testing.assert_allclose(effective_separation(d, w, False), d, rtol=0)


def test_covariance_factor_limits():
    x = jnp.asarray([0.0, 0.1, 0.4])
    f = np.asarray(covariance_factor(x))
    np.testing.assert_allclose(np.diag(f), 1.0 / np.asarray(pair_window(x)), rtol=1e-14)
    assert f[0, 0] == 1.0 and np.allclose(f, f.T)


# slow: two more forecasts to compile (10 s); the window moments stay in the default run
@pytest.mark.slow
def test_deep_bins_are_the_infinite_forecast(preset, cosmo):
    fc = jd.forecast(preset, cosmo)
    z = np.asarray(preset.z_edges)
    deep = with_depth(cosmo, 0.5 * (z[1:] + z[:-1]), fc.integ, fc.integ.depth_mpc_h * 1e9)
    inf = jd.forecast(preset, cosmo, depth="infinite")
    res = forecast_from_integrals(fc.numbers, deep)
    np.testing.assert_allclose(np.asarray(res.xi), np.asarray(inf.result.xi), rtol=1e-8)
    np.testing.assert_allclose(np.asarray(res.cov), np.asarray(inf.result.cov), rtol=1e-8)
    # the default bins' depths: r(z_hi) - r(z_lo); slab S/N below the infinite one
    ze = np.asarray(preset.z_edges)
    r = np.asarray(jd.comoving_distance_mpc_h(cosmo, jnp.asarray(ze)))
    np.testing.assert_allclose(np.asarray(fc.integ.depth_mpc_h), np.diff(r), rtol=1e-12)
    assert np.all(fc.snr_bins < inf.snr_bins)


# slow: 16 s cold (exact lattice sums); the window moments stay in the default run
@pytest.mark.slow
def test_slab_on_the_lattice(preset, cosmo):
    """A slab of 24 planes of 4 Mpc/h in a 192 Mpc/h box, exact lattice sums: the pair count
    against wbar (lattice vs continuum shells: 2e-3 measured, tolerance 5e-3), and the mean
    estimator, whose octupole share depends on b: its change between b = 0.2 and 1.5
    against the model's (measured 2-8%, tolerance 15%); each ratio within 5e-3 (the
    lattice's own anisotropy shifts both b alike by 2-4e-3)."""
    d, w, depth_cells = np.array([10.0, 20, 30, 40, 50]), 10.0, 24
    sv = preset.replace(separations_mpc_h=tuple(d))
    box = Box(n_side=64, l_p_mpc_h=4.0)
    # the lattice is plane parallel and drawn from EH
    prep = jd.prepare(sv, cosmo, jd.ForecastOptions(depth="infinite", sky="flat", power="eh"))
    lp = make_lattice_power(cosmo, box, float(sv.z_mid[0]))
    bins = make_separation_bins(box, d, w)
    idx, cos = np.asarray(bins.lag_index), np.asarray(bins.lag_cos_beta)
    rz = np.broadcast_to(lattice_lags(box)[2], box.shape).ravel()[idx] / box.l_p_mpc_h
    overlap = np.maximum(depth_cells - np.abs(rz), 0) * box.n_side**2
    per_bin = lambda v: np.asarray(_sum_per_bin(jnp.asarray(v), bins))  # noqa: E731
    count = per_bin(cos**2 * overlap) / per_bin(cos**2) / (depth_cells * box.n_side**2)
    x = np.asarray(effective_separation(d, w, True)) / (depth_cells * box.l_p_mpc_h)
    np.testing.assert_allclose(count, np.asarray(pair_window(x)), rtol=5e-3)
    lat, mod = {}, {}
    for b in (0.2, 1.5):
        params = dataclasses.replace(case_params(sv, prep.numbers, prep.integ, 0), b=jnp.asarray(b))
        _, _, g = lattice_spectra(box, lp, params, 0.0, 0.0)
        xi = np.fft.irfftn(1j * g, s=box.shape, axes=(0, 1, 2)).ravel()[idx]
        norm = np.asarray(slab_norm(box, bins, constant_profile(box, params, depth_cells).weight))
        lat[b] = per_bin(cos * xi * overlap) * norm / (per_bin(cos * xi) / per_bin(cos**2))
        nums = dataclasses.replace(prep.numbers, b=prep.numbers.b.at[0].set(b))
        slab = dataclasses.replace(
            prep.integ, depth="slab", depth_mpc_h=jnp.full(4, depth_cells * box.l_p_mpc_h)
        )
        mod[b] = np.asarray(
            forecast_from_integrals(nums, slab).xi[0]
            / forecast_from_integrals(nums, prep.integ).xi[0]
        )
        np.testing.assert_allclose(lat[b], mod[b], atol=5e-3, rtol=0)
    np.testing.assert_allclose(lat[0.2] - lat[1.5], mod[0.2] - mod[1.5], rtol=0.15)


@pytest.mark.slow
def test_slab_simulations():
    """examples/finite_depth.py at 800 boxes: the variance excess within 3 sigma of the window
    model at x <= 0.2, the no-window model 3 sigma off beyond; the light-cone slab's mean
    within 1% of the bin-averaged model and more than 20 sigma from the bin-centre one."""
    import runpy
    from pathlib import Path

    ex = runpy.run_path(str(Path(__file__).parents[2] / "examples" / "finite_depth.py"))
    fd, lc = ex["main"](["--realisations", "800"])
    near = fd["x"] <= 0.2
    assert np.all(np.abs(fd["excess"] - fd["model"])[near] < 3 * fd["excess_err"][near])
    far = ~near
    assert np.mean(fd["excess"][far]) - 1 > 3 * np.mean(fd["excess_err"][far]) / np.sqrt(far.sum())
    assert abs(lc["amp"] / lc["model_amp"] - 1) < 0.01
    assert (lc["amp"] - 1) > 20 * lc["amp_err"]
