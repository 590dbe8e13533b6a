"""xi_dip and each covariance term against the independent quad reference, and exact laws."""

import dataclasses
import functools

import jax.numpy as jnp
import numpy as np
import pytest
from reference import reference_integrals
from tolerances import COV_VS_QUAD, EXACT, FLOOR_CORR, SIGNAL_VS_QUAD

import jaxdipole as jd
from jaxdipole.dipole.kernels import integrate_kernels, make_kernels
from jaxdipole.dipole.pipeline import forecast, forecast_from_integrals
from jaxdipole.dipole.quadrature import j1_table, make_kgrid
from jaxdipole.survey import survey_numbers

D_CHECK = np.array([10.0, 20.0, 50.0, 150.0, 310.0])


def _assert_cov_close(got, ref, tol):
    """Relative per element, except elements with |rho| < FLOOR_CORR, compared at FLOOR_CORR scale."""
    scale = np.sqrt(np.outer(np.diag(ref), np.diag(ref)))
    denom = np.maximum(np.abs(ref), FLOOR_CORR * scale)
    err = np.abs(got - ref) / denom
    assert err.max() < tol, (
        f"max scaled error {err.max():.2e} at {np.unravel_index(err.argmax(), err.shape)}"
    )


@functools.cache
def _cached_integrals(cosmo, z):
    return reference_integrals(cosmo, z, D_CHECK)


def _reference_forecast(cosmo, survey, ib, noise):
    """Signal and Xi_1..Xi_4 of bin ``ib`` assembled from the quad integrals and paper formulas."""
    z_lo, z_hi = survey.z_edges[ib], survey.z_edges[ib + 1]
    z = 0.5 * (z_lo + z_hi)
    i_nu, i_pp, i_k2p, i_p = _cached_integrals(cosmo, z)
    calh = float(jd.conformal_hubble_h_mpc(cosmo, z))
    r = float(jd.comoving_distance_mpc_h(cosmo, z))
    f = float(jd.growth_rate(cosmo, z))
    b, nbar, sk = survey.b[ib], survey.nbar_h3_mpc3[ib], survey.sigma_kappa[ib]
    lp = survey.l_p_mpc_h
    vol = float(jd.shell_volume_mpc3_h3(cosmo, z_lo, z_hi, survey.area_deg2))
    pref = 1 - 1 / (calh * r)
    xi = pref * f * calh * (b + 3 * f / 5) * i_nu / (2 * np.pi**2)
    nk = sk**2 * lp**3 if noise == "cell" else sk**2 / nbar
    xi1 = (
        9 / vol * pref**2 * (b**2 / 5 + 2 * b * f / 7 + f**2 / 9) * f**2 * calh**2 / np.pi**2 * i_pp
    )
    xi2 = 9 / 2 * nk / vol * (b**2 / 3 + 2 * b * f / 5 + f**2 / 7) / np.pi**2 * i_k2p
    # Paper Eq. (cov3) as printed, with sigma^2 l_p^3 -> N_kappa for the galaxy model.
    xi3 = 3 / (4 * np.pi) * (nk / lp**3) / (nbar * vol) * np.diag((lp / D_CHECK) ** 2)
    xi4 = 9 / vol / (2 * np.pi**2) * pref**2 * f**2 * calh**2 / (5 * nbar) * i_p
    return xi, xi1, xi2, xi3, xi4


@pytest.fixture(scope="module")
def check_kernels(cosmo, preset):
    return integrate_kernels(
        make_kernels(cosmo, jnp.asarray(preset.z_edges), D_CHECK, make_kgrid(), depth="infinite")
    )


# slow: scipy quad of every term (56 s cold); the exact laws and the paper S/N stay in the default run
@pytest.mark.slow
@pytest.mark.parametrize("ib", [0])
def test_against_quad_reference(cosmo, preset, check_kernels, ib):
    numbers = survey_numbers(preset, cosmo)
    for noise in ("cell", "galaxy"):
        res = forecast_from_integrals(numbers, check_kernels, noise=noise)
        ref = _reference_forecast(cosmo, preset, ib, noise)
        np.testing.assert_allclose(np.asarray(res.xi[ib]), ref[0], rtol=SIGNAL_VS_QUAD)
        for got, want in zip((res.terms.xi1, res.terms.xi2, res.terms.xi3, res.terms.xi4), ref[1:]):
            _assert_cov_close(np.asarray(got[ib]), want, COV_VS_QUAD)
        _assert_cov_close(np.asarray(res.cov[ib]), sum(ref[1:4]), COV_VS_QUAD)


@pytest.mark.slow
@pytest.mark.parametrize("ib", [1, 2, 3])
def test_against_quad_reference_other_bins(cosmo, preset, check_kernels, ib):
    test_against_quad_reference(cosmo, preset, check_kernels, ib)


def test_shell_average_limit():
    # A vanishing shell width gives back the point kernel; a finite one equals a brute
    # average over the shell with weight s^2.
    k = np.geomspace(1e-4, 5, 300)
    d = np.array([10.0, 100.0])
    np.testing.assert_allclose(j1_table(k, d, 1e-4), j1_table(k, d), rtol=1e-6, atol=1e-12)
    s = np.linspace(95, 105, 20001)
    brute = np.trapezoid(s**2 * np.asarray(j1_table(k, s)).T, s, axis=1) / np.trapezoid(s**2, s)
    np.testing.assert_allclose(np.asarray(j1_table(k, d, 10.0))[1], brute, rtol=1e-6, atol=1e-10)


def _numbers(preset_forecast):
    return preset_forecast[1], preset_forecast[2]


def test_snr_scales_as_sqrt_area(preset_forecast):
    numbers, kern = _numbers(preset_forecast)
    a = forecast_from_integrals(numbers, kern)
    b = forecast_from_integrals(dataclasses.replace(numbers, area_deg2=numbers.area_deg2 * 4), kern)
    np.testing.assert_allclose(np.asarray(b.snr_bins), 2 * np.asarray(a.snr_bins), rtol=EXACT)


def test_noise_terms_scale(preset_forecast):
    numbers, kern = _numbers(preset_forecast)
    for noise in ("cell", "galaxy"):
        a = forecast_from_integrals(numbers, kern, noise=noise).terms
        s2 = forecast_from_integrals(
            dataclasses.replace(numbers, sigma_kappa=numbers.sigma_kappa * 3), kern, noise=noise
        ).terms
        for x, y in ((a.xi2, s2.xi2), (a.xi3, s2.xi3)):
            np.testing.assert_allclose(np.asarray(y), 9 * np.asarray(x), rtol=EXACT)
        np.testing.assert_allclose(np.asarray(s2.xi1), np.asarray(a.xi1), rtol=EXACT)
    # Xi_3 proportional to 1/nbar of the Delta tracer at fixed kappa noise.
    a = forecast_from_integrals(numbers, kern, noise="cell").terms
    n2 = forecast_from_integrals(
        dataclasses.replace(numbers, nbar_h3_mpc3=numbers.nbar_h3_mpc3 * 5), kern, noise="cell"
    ).terms
    np.testing.assert_allclose(np.asarray(n2.xi3), np.asarray(a.xi3) / 5, rtol=EXACT)
    np.testing.assert_allclose(np.asarray(n2.xi2), np.asarray(a.xi2), rtol=EXACT)


def test_cell_equals_galaxy_at_unit_occupation(preset_forecast):
    numbers, kern = _numbers(preset_forecast)
    unit = dataclasses.replace(numbers, nbar_kappa_h3_mpc3=jnp.full(4, 1.0 / 4.0**3))
    cell = forecast_from_integrals(unit, kern, noise="cell")
    gal = forecast_from_integrals(unit, kern, noise="galaxy")
    np.testing.assert_allclose(np.asarray(gal.cov), np.asarray(cell.cov), rtol=EXACT)


def test_signal_linear_in_b(preset_forecast):
    numbers, kern = _numbers(preset_forecast)
    xi = lambda b: np.asarray(forecast_from_integrals(dataclasses.replace(numbers, b=b), kern).xi)  # noqa: E731
    b = numbers.b
    np.testing.assert_allclose(xi(2 * b) - xi(b), xi(b) - xi(0 * b), rtol=1e-9, atol=0)
    # and the b-intercept is the 3f/5 of the Kaiser term
    ratio = xi(0 * b) / xi(b)
    np.testing.assert_allclose(
        ratio, (0.6 * numbers.f / (b + 0.6 * numbers.f))[:, None] * np.ones_like(ratio), rtol=1e-9
    )


def test_signal_sign_and_shape(preset_forecast):
    res = preset_forecast[0]
    xi = np.asarray(res.xi)
    assert np.all(xi < 0)  # 1 - 1/(calH r) < 0 for z < 0.5
    # |xi| falls with z at fixed d (paper Sec. 4)
    assert np.all(np.diff(np.abs(xi), axis=0) < 0)


def test_covariance_symmetric_positive(preset_forecast):
    cov = np.asarray(preset_forecast[0].cov)
    np.testing.assert_allclose(cov, np.swapaxes(cov, 1, 2), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_paper_snr(cosmo):
    """Cell model on the paper's set-up (preset ye2025): its figures within the required 20%."""
    fc = jd.forecast(
        jd.load_preset("ye2025", cosmo), cosmo, noise="cell", shells="paper", depth="infinite"
    )
    res = fc.result
    paper = np.array([12.98, 12.97, 12.66, 10.41])
    np.testing.assert_allclose(np.asarray(res.snr_bins), paper, rtol=0.2)
    peak = np.asarray(res.snr_d).max(axis=1)
    np.testing.assert_allclose(peak[:3], [8, 8, 7], rtol=0.15)
    d_peak = np.array(fc.integ.d_mpc_h)[np.asarray(res.snr_d).argmax(axis=1)]
    assert np.all((d_peak[:3] >= 10) & (d_peak[:3] <= 25))


# S/N per bin of the release before contiguous shells and nonlinear spectra existed
# (commit a5b23cd, its only convention): --shells paper --depth infinite must reproduce
# them. That release's default preset is desi-bgs-lsst-y1-bound now (the known-model
# bound on sigma_kappa; the default holds the learned estimator's). Its k-integrals took
# P(k) at all 4192 nodes; interpolating it from the smooth nodes (dipole/quadrature.py)
# moves these S/N by 8e-7 (measured), so they are held to 2e-6 instead of rounding.
PAPER_SHELLS_RTOL = 2e-6
PAPER_SHELLS_RELEASE = {
    ("desi-bgs-lsst-y1-bound", "galaxy"): [
        11.135218876076435,
        6.39246555252125,
        2.9661309107164593,
        0.725005310281102,
    ],
    ("desi-bgs-lsst-y1-bound", "cell"): [
        10.334414597532323,
        10.702067393130399,
        10.284413990059784,
        7.668944107073172,
    ],
    ("ye2025", "galaxy"): [
        12.229659341875022,
        7.219549774575269,
        3.559092492543664,
        0.835978968181292,
    ],
    ("ye2025", "cell"): [
        11.360456319334165,
        12.010500589707105,
        12.096888256720083,
        8.68551035201466,
    ],
}


@pytest.mark.parametrize("key", sorted(PAPER_SHELLS_RELEASE))
def test_paper_shells_reproduce_the_previous_release(cosmo, key):
    fc = jd.forecast(
        jd.load_preset(key[0], cosmo),
        cosmo,
        noise=key[1],
        shells="paper",
        depth="infinite",
        power="eh",
        sky="flat",
    )
    np.testing.assert_allclose(fc.snr_bins, PAPER_SHELLS_RELEASE[key], rtol=PAPER_SHELLS_RTOL)


def test_total_matches_dense_solve(preset_forecast):
    res = preset_forecast[0]
    xi, cov = np.asarray(res.xi), np.asarray(res.cov)
    dense = np.sqrt([x @ np.linalg.solve(c, x) for x, c in zip(xi, cov)])
    np.testing.assert_allclose(np.asarray(res.snr_bins), dense, rtol=1e-9)
    np.testing.assert_allclose(float(res.snr_all), np.sqrt(np.sum(dense**2)), rtol=1e-9)


def test_kappa_shot_option(preset, cosmo):
    with_x4 = forecast(preset, cosmo, kappa_shot=True).result
    without = forecast(preset, cosmo).result
    np.testing.assert_allclose(
        np.asarray(with_x4.cov - without.cov), np.asarray(without.terms.xi4), rtol=1e-8
    )
    assert np.all(np.asarray(with_x4.snr_bins) < np.asarray(without.snr_bins))


def test_a_survey_limited_by_kappa_shot_noise_is_told(preset, cosmo):
    """Xi_4 is left out by default; where it would be more than a tenth of the rest of the
    covariance's diagonal (no size noise: S/N 350 without it, 315 with it) the forecast
    says so and names --kappa-shot; the preset, where it is < 1%, gets no note."""
    from jaxdipole.cli.forecast_table import kappa_shot_note

    assert kappa_shot_note(jd.forecast(preset, cosmo)) is None
    exact = preset.replace(sigma_kappa=(0.0,) * 4, sigma_kappa_measured=None)
    note = kappa_shot_note(jd.forecast(exact, cosmo))
    assert note and "--kappa-shot" in note and "Xi_4" in note
    assert kappa_shot_note(jd.forecast(exact, cosmo, kappa_shot=True)) is None
