"""The response calibrated from the observed catalogue (sizes/estimators/calibration.py): against the
analytic response of a power-law population, and against two-sided injection into the
deep truth on both mock families."""

import numpy as np
import pytest
from scipy.stats import norm, qmc

from jaxdipole.errors import ConfigError
from jaxdipole.galaxies.catalogue import Catalogue
from jaxdipole.sizes.estimators.calibrated import ESTIMATORS
from jaxdipole.sizes.estimators.calibration import (
    data_response,
    extrapolate_to_zero,
    one_sided_differences,
    paired_response,
)
from jaxdipole.sizes.estimators.response import selected_mask
from tests.tolerances import ANALYTIC_RESPONSE, RESPONSE_VS_INJECTION_SIGMA

Z_EDGES = np.array([0.1, 0.2, 0.3, 0.4, 0.5])


def power_law_population(alpha, n=2**19, beta=0.6, span_mag=14.0, seed=0):
    """dN/dm ~ 10^(beta m) over span_mag below r = 19.5 at every z, and R ~ L^alpha with a
    log-normal scatter (0.3 in ln R) and a z-dependent normalisation; a Sobol sequence
    stratifies (z, m, scatter), so the integrals converge like 1/n. Through a flux limit
    the mean R of the selected sample scales as L_lim^alpha, so the estimator 'redshift'
    (R over its z cell's mean) has <kappa_hat>(kappa) = (1 + kappa)(1 + 2 kappa)^-alpha - 1,
    response 1 - 2 alpha. The bright end must be far (span_mag): R-weighted, the LF
    converges like 10^((beta - 0.4 alpha) m)."""
    u = qmc.Sobol(3, seed=seed).random(n)
    z = 0.1 + 0.4 * u[:, 0]
    x = np.log10(1 + u[:, 1] * (10 ** (beta * span_mag) - 1)) / beta - span_mag
    mag_r = 19.5 + x
    m_abs = mag_r - 5 * np.log10(z / 0.1) - 20.0
    ln_r = (
        np.log(2.0)
        - 0.4 * np.log(10) * alpha * (m_abs + 20)
        + 0.3 * norm.ppf(u[:, 2])
        - np.log(z / 0.1)
    )
    return Catalogue(
        z=z,
        mag_g=mag_r + 0.7,
        mag_r=mag_r,
        mag_z=mag_r - 0.4,
        r_half_arcsec=np.exp(ln_r),
        source=f"power law alpha = {alpha}",
    )


@pytest.mark.parametrize("alpha", [0.3, 0.6])
def test_one_sided_response_matches_the_analytic_one(alpha):
    cat = power_law_population(alpha)
    z_edges = np.array([0.1, 0.3, 0.5])
    est = ESTIMATORS["redshift"]

    def select(c):
        return selected_mask(c, z_edges)

    base = cat.take(select(cat))
    steps = (0.01, 0.02, 0.03, 0.04)
    d, t0, _ = one_sided_differences(
        base, z_edges, est, est.calibrate(base, z_edges), steps, select
    )
    np.testing.assert_allclose(t0, 0.0, atol=1e-12)  # a calibration's own mean
    # the one-sided differences follow the analytic curve, O(k) term included ...
    exact = np.array([-((1 - k) * (1 - 2 * k) ** -alpha - 1) / k for k in steps])
    np.testing.assert_allclose(d, np.repeat(exact[:, None], 2, axis=1), atol=ANALYTIC_RESPONSE)
    # ... and the extrapolation to k = 0 gives 1 - 2 alpha
    np.testing.assert_allclose(
        extrapolate_to_zero(steps, d, degree=2), 1 - 2 * alpha, atol=ANALYTIC_RESPONSE
    )


def test_paired_check_on_the_power_law_population():
    """paired_response on a population whose responses are analytic: the data response is
    1 - 2 alpha, the two-sided injection ((1 + k)(1 + 2k)^-alpha - (1 - k)(1 - 2k)^-alpha)
    / 2k (both to ANALYTIC_RESPONSE plus 3 of their bootstrap errors: the Sobol points are
    resampled as random ones), and the paired error of the difference is below the two
    errors combined in quadrature (the galaxies both see are counted once)."""
    alpha, k = 0.3, 0.02
    deep = power_law_population(alpha, n=2**17)
    z_edges = np.array([0.1, 0.3, 0.5])
    est = ESTIMATORS["redshift"]
    # the population stops at r = 19.5: the survey's limit at 19.4 leaves 0.1 mag past it
    # for the injection (a magnification of 0.02 moves galaxies by 0.043 mag)
    base = deep.take(selected_mask(deep, z_edges, 19.4))
    res = paired_response(deep, z_edges, est, est.calibrate(base, z_edges), n_boot=50, r_max=19.4)
    exact_truth = ((1 + k) * (1 + 2 * k) ** -alpha - (1 - k) * (1 - 2 * k) ** -alpha) / (2 * k)
    assert np.all(np.abs(res.data - (1 - 2 * alpha)) < ANALYTIC_RESPONSE + 3 * res.data_error)
    assert np.all(np.abs(res.truth - exact_truth) < ANALYTIC_RESPONSE + 3 * res.truth_error)
    assert np.all(res.difference_error < np.hypot(res.data_error, res.truth_error))


def test_extrapolation_is_exact_for_polynomials():
    k = (0.01, 0.02, 0.03)
    vals = [0.4 - 0.7 * x + 2.0 * x**2 for x in k]
    assert extrapolate_to_zero(k, vals, degree=2) == pytest.approx(0.4, abs=1e-12)
    assert extrapolate_to_zero(k[:2], vals[:2], degree=1) == pytest.approx(
        2 * vals[0] - vals[1], abs=1e-12
    )  # two steps: Richardson


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"steps": (0.02,)}, "steps"),
        ({"steps": (0.02, 0.02)}, "steps"),
        ({"steps": (0.01, 0.3)}, "steps"),
        ({"steps": (0.01, 0.02), "degree": 2}, "degree"),
        ({"n_boot": 1}, "n_boot"),
    ],
)
def test_bad_options_are_refused(kwargs, field):
    cat = power_law_population(0.3, n=2**10)
    with pytest.raises(ConfigError, match=field):
        data_response(cat, Z_EDGES, ESTIMATORS["redshift"], **kwargs)


@pytest.fixture(scope="module")
def deep_mock():
    from jaxdipole.galaxies.mock import bgs_mock_past_limit

    return bgs_mock_past_limit(seed=1)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "invariant"])
def test_data_response_matches_injection_on_the_package_mock(deep_mock, name):
    """The observed sample is the deep draw cut at r < 19.5: the data response sees only
    that; two-sided injection (kappa = +-0.02) into the same galaxies sees the ones past the
    limit too. Both with the calibration of the observed sample held fixed, and one paired
    bootstrap over the deep galaxies for the error of their difference (paired_response:
    0.018-0.035 in the three lowest bins, where the two bootstraps combined in quadrature,
    which count the shared galaxies twice, gave up to 0.051)."""
    est = ESTIMATORS[name]
    base = deep_mock.take(selected_mask(deep_mock, Z_EDGES))
    res = paired_response(deep_mock, Z_EDGES, est, est.calibrate(base, Z_EDGES))
    data, truth, err = res.data, res.truth, res.difference_error
    # the library's data response is the one computed here
    np.testing.assert_allclose(
        data_response(deep_mock, Z_EDGES, est, n_boot=2).eta, data, rtol=1e-10
    )
    pulls = np.abs(data - truth) / err
    assert np.all(pulls < RESPONSE_VS_INJECTION_SIGMA), (data, truth, err)
    assert np.all(err[:3] < 0.1), err


@pytest.mark.slow
@pytest.mark.parametrize("fam", ["mock", "blanton-shen", "blanton-shen-bluer"])
def test_calibrated_estimators_on_both_families(fam):
    """examples/kappa_calibration.py on one population: for every estimator the response
    from the data agrees with two-sided injection into the deep truth (3 sigma); the learned
    estimator's sigma_kappa,effective is within 25% of the population's bound in the two
    lowest bins and, within errors, not below it."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "kappa_calibration.py"
    spec = importlib.util.spec_from_file_location("kappa_calibration", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rows = mod.main([fam], n_boot=12, seed=1)[fam]
    for name, r in rows.items():
        assert np.all(np.abs(r["pull"]) < RESPONSE_VS_INJECTION_SIGMA), (name, r["pull"])
    bound = rows["optimal" if fam == "mock" else "true score"]
    learned = np.array(rows["learned"]["sigma_kappa_effective"][:2])
    ratio = learned / np.array(bound["sigma_kappa_effective"][:2])
    assert np.all(ratio < 1.25), ratio
    # not below the bound (Cramer-Rao) by more than 3 of the ratio's error, the data
    # response's fractional error
    eta = np.abs(np.array(rows["learned"]["data_response"][:2]))
    floor = 1.0 - 3.0 * np.array(rows["learned"]["data_response_error"][:2]) / eta
    assert np.all(ratio > floor), (ratio, floor)
